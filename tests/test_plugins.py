"""Block types from installed packages: the example plugin (tests/plugin_example) installed by
pip into a folder of the test's own, its entry point in the group `blocksim.blocks` found by
the command line, and a broken or clashing plugin reported in one line.

pip installs into a folder (`--target`) put on the path of the commands the test runs, rather
than into the venv, which would show the plugin to every other test running meanwhile.
"""

import json
import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from blocksim.errors import DiagramError
from blocksim.library import Gain, Registry

PLUGIN = Path(__file__).resolve().parent / "plugin_example"
PROJECT = tomllib.loads((PLUGIN / "pyproject.toml").read_text())["project"]
BLOCKSIM = Path(sys.executable).parent / "blocksim"
LAG = '''
simulation: {t_final: 2.0, dt: 0.001, solver: rk4}
blocks:
  u:   {type: Constant, value: [1.0, 3.0]}
  lag: {type: Lag, tau: 0.4, y0: [0.0, 1.0]}
wires:
  - u -> lag
'''


def install(folder: Path, extra: dict[str, str] | None = None) -> Path:
    """The example plugin installed by pip into `folder`, with `extra` entry points added to
    its own (a copy of the package, then, with those in its pyproject.toml)."""
    source = PLUGIN
    if extra:
        source = folder.parent / "plugin_source"
        shutil.copytree(PLUGIN, source)
        lines = "".join(f'{name} = "{value}"\n' for name, value in extra.items())
        toml = source / "pyproject.toml"
        toml.write_text(toml.read_text().replace('[project.entry-points."blocksim.blocks"]\n',
                                                 '[project.entry-points."blocksim.blocks"]\n' + lines))
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--target",
                    str(folder), str(source)], check=True, capture_output=True, timeout=300)
    return folder


def blocksim(site: Path, *args) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(site)}
    return subprocess.run([str(BLOCKSIM), *map(str, args)], env=env, capture_output=True,
                          text=True, timeout=300)


def test_a_plugins_block_runs_from_yaml_on_the_command_line(tmp_path):
    site = install(tmp_path / "site")
    diagram = tmp_path / "lag.yaml"
    diagram.write_text(LAG)
    run = blocksim(site, "run", diagram, "-o", tmp_path / "out", "--no-plots")
    assert run.returncode == 0, run.stderr
    traces = np.load(tmp_path / "out" / "traces.npz")
    t, u, y0 = traces["t"][:, None], np.array([1.0, 3.0]), np.array([0.0, 1.0])
    assert np.abs(traces["lag.y"] - (u + (y0 - u) * np.exp(-t / 0.4))).max() < 1e-12


def test_a_plugins_block_declares_events_the_solver_locates(tmp_path):
    site = install(tmp_path / "site")
    diagram = tmp_path / "ball.yaml"
    diagram.write_text("simulation: {t_final: 3.0, dt: 0.001}\n"
                       "blocks:\n  ball: {type: Ball, h0: 1.0, e: 0.8}\n")
    run = blocksim(site, "run", diagram, "-o", tmp_path / "out", "--no-plots")
    assert run.returncode == 0, run.stderr
    info = json.loads((tmp_path / "out" / "run.json").read_text())
    first = np.sqrt(2 / 9.81)  # then each flight 2 e^k sqrt(2 g h0) / g
    expected = first + np.concatenate([[0], np.cumsum(2 * 0.8 ** np.arange(1, 5) * np.sqrt(
        2 * 9.81) / 9.81)])
    times = [e["t"] for e in info["events"]]
    assert [e["kind"] for e in info["events"]] == ["bounce"] * len(times)
    np.testing.assert_allclose(times[:5], expected, rtol=0, atol=1e-9)


def test_the_catalogue_names_the_plugins_distribution(tmp_path):
    site = install(tmp_path / "site")
    listed = blocksim(site, "blocks")
    row = next(line for line in listed.stdout.splitlines() if line.startswith("Lag "))
    assert row.split()[:4] == ["Lag", "u", "y", PROJECT["name"]]
    described = blocksim(site, "blocks", "Lag").stdout
    assert f"  origin:   {PROJECT['name']}" in described and "    tau " in described


def test_a_broken_plugin_is_one_line_naming_its_entry_point(tmp_path):
    site = install(tmp_path / "site", {"Broken": "blocksim_example_missing:Broken"})
    diagram = tmp_path / "broken.yaml"
    diagram.write_text(LAG.replace("type: Lag, tau: 0.4, y0: [0.0, 1.0]", "type: Broken"))
    run = blocksim(site, "run", diagram, "-o", tmp_path / "out", "--no-plots")
    assert run.returncode == 2
    assert run.stderr == (
        "error: block type 'Broken': the entry point 'Broken = blocksim_example_missing:Broken' of "
        f"{PROJECT['name']} cannot be loaded: ModuleNotFoundError: No module named "
        f"'blocksim_example_missing'; fix or uninstall {PROJECT['name']}\n")
    assert blocksim(site, "validate", diagram).stderr == run.stderr


def test_entry_points_are_read_once_and_each_plugin_loaded_on_its_first_lookup(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(install(tmp_path / "site", {"Wrong": "blocksim_example_plugin:Lag"})))
    monkeypatch.delitem(sys.modules, "blocksim_example_plugin", raising=False)
    registry = Registry((Gain,))
    assert list(registry) == ["Gain", "Ball", "Lag", "Wrong"] and "blocksim_example_plugin" not in sys.modules
    lag = registry["Lag"]
    assert lag.origin == PROJECT["name"] and registry["Lag"] is lag and lag.type_name == "Lag"
    with pytest.raises(DiagramError) as caught:
        registry["Wrong"]
    assert str(caught.value) == (f"block type 'Wrong': the entry point 'Wrong = blocksim_example_"
                                 f"plugin:Lag' of {PROJECT['name']} gives the block type 'Lag', not "
                                 f"'Wrong'; fix or uninstall {PROJECT['name']}")
    with pytest.raises(ValueError) as caught:
        registry.register(type("Wrong", (Gain,), {}))
    assert str(caught.value) == (f"block type 'Wrong' is taken by the entry point 'Wrong = "
                                 f"blocksim_example_plugin:Lag' of {PROJECT['name']}; give your "
                                 "class another name")


def test_a_plugin_naming_a_built_in_type_is_reported(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(install(tmp_path / "site", {"Gain": "blocksim_example_plugin:Lag"})))
    registry = Registry((Gain,))
    assert registry["Gain"] is Gain  # the built-in types never wait for the plugins
    with pytest.raises(DiagramError) as caught:
        list(registry)
    assert str(caught.value) == (f"the entry point 'Gain = blocksim_example_plugin:Lag' of "
                                 f"{PROJECT['name']} names block type 'Gain', which is taken by "
                                 "blocksim.library.math.Gain (from blocksim); uninstall one of them "
                                 f"(pip uninstall {PROJECT['name']})")
