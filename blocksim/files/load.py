"""Diagrams from files or mappings: `blocksim.load`."""

from __future__ import annotations

from typing import Any, Mapping

from ..framework.diagram import Diagram
from . import spec as spec_module
from .batch import single_run


def load(source, overrides: Mapping[str, Any] | None = None) -> Diagram:
    """A Diagram from a YAML file path or from a mapping laid out like one.

    `source`: a path (str or pathlib.Path) to a diagram file, or a dict with its sections
    (`parameters`, `robots`, `simulation`, `blocks`, `wires`). `overrides`: values set as
    `--set` sets them, e.g. {"Gamma": 10, "robot.q0": [0.3, 1.2]}. The file is read as
    untrusted input (a safe YAML loader, a restricted evaluator, bounded sizes) and checked
    whole: every shape, every input wired once, no algebraic loop. A wrong diagram raises
    DiagramError (DiagramErrors for several), with the file, line, block, port and a hint.
    """
    if isinstance(source, Mapping):
        spec = spec_module.from_data(source)
    else:
        spec = spec_module.read(source)
    return single_run(spec, overrides)


__all__ = ["load"]
