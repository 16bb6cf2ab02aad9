"""Diagrams from files or mappings: `blocksim.load`."""

from __future__ import annotations

from typing import Any, Mapping

from ..framework.diagram import Diagram
from . import spec as spec_module
from .batch import single_run


def load(source, overrides: Mapping[str, Any] | None = None) -> Diagram:
    """A Diagram from a YAML file path or from a mapping laid out like one."""
    if isinstance(source, Mapping):
        spec = spec_module.from_data(source)
    else:
        spec = spec_module.read(source)
    return single_run(spec, overrides)


__all__ = ["load"]
