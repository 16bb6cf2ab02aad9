#!/bin/sh
# The pictures in docs/images/: every lecture diagram drawn, and the task-space run's plots
# and GIF. (The gallery's pictures are made by the site's build, docs/_ext/.)
set -e
cd "$(dirname "$0")/.."
for diagram in diagrams/lecture38/*.yaml; do
    .venv/bin/blocksim draw "$diagram" -o "docs/images/$(basename "$diagram" .yaml).png"
done
out=$(mktemp -d)
.venv/bin/blocksim run diagrams/lecture38/task_space_control.yaml -o "$out" --animate
cp "$out/plots/error.norm.png" docs/images/task_space_error_norm.png
cp "$out/plots/fk.xy.png" docs/images/task_space_xy.png
cp "$out/plots/robot.gif" docs/images/task_space_arm.gif
rm -r "$out"
.venv/bin/python examples/digital_staircase.py docs/images/digital_staircase.png
# The Puma 560 under computed torque, in 3D: the animation's first and last frames.
out=$(mktemp -d)
.venv/bin/blocksim run diagrams/dynamics/computed_torque_puma560.yaml --t-final 2 --animate --no-plots -o "$out"
.venv/bin/python -c "
from PIL import Image
im = Image.open('$out/plots/robot.gif')
im.seek(0); im.convert('RGB').save('docs/images/puma560_computed_torque_first.png')
im.seek(im.n_frames - 1); im.convert('RGB').save('docs/images/puma560_computed_torque_last.png')"
rm -r "$out"
# The explorer (blocksim serve) in headless Chromium, Gamma moved to 8.
.venv/bin/python benchmarks/serve_latency.py --moves 5 --screenshot docs/images/explorer.png
