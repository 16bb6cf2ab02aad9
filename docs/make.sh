#!/bin/sh
# The README's pictures: every lecture diagram drawn, and the task-space run's plots and GIF.
set -e
cd "$(dirname "$0")/.."
for diagram in diagrams/lecture38/*.yaml; do
    .venv/bin/blocksim draw "$diagram" -o "docs/$(basename "$diagram" .yaml).png"
done
out=$(mktemp -d)
.venv/bin/blocksim run diagrams/lecture38/task_space_control.yaml -o "$out" --animate
cp "$out/plots/error.norm.png" docs/task_space_error_norm.png
cp "$out/plots/fk.xy.png" docs/task_space_xy.png
cp "$out/plots/robot.gif" docs/task_space_arm.gif
rm -r "$out"
