"""Traces of a run: every kept signal at the samples, the memory check, traces.csv."""

from __future__ import annotations

import csv
import math
import os
from pathlib import Path

import numpy as np

from ..errors import DiagramError, SimulationError

MAX_STEPS = 2 ** 52        # beyond, k dt and (k + 1) dt are no longer different floats
IMPLICIT = ("radau", "bdf", "lsoda")  # they keep n x n Jacobians (and factors) of the state
CSV_ROWS = 1_000           # rows of traces.csv formatted at a time (a copy of them is made;
                           # 1,000 take a tenth less time than 10,000: less memory to go through)


def available_memory() -> int | None:
    """Bytes a run may still allocate: the system's MemAvailable, within any cgroup limit."""
    found = []
    try:
        with open("/proc/meminfo") as handle:
            found += [int(line.split()[1]) * 1024 for line in handle
                      if line.startswith("MemAvailable:")]
    except (OSError, ValueError, IndexError):
        try:
            found.append(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
        except (ValueError, OSError, AttributeError):
            pass
    try:
        limit = Path("/sys/fs/cgroup/memory.max").read_text().strip()
        if limit != "max":
            found.append(int(limit) - int(Path("/sys/fs/cgroup/memory.current").read_text()))
    except (OSError, ValueError):
        pass
    return min(found) if found else None


def _size(count: float) -> str:
    for unit, scale in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if count >= scale:
            return f"{count / scale:.3g} {unit}"
    return f"{count:.0f} bytes"


def check_memory(settings, signals, x0, batch=(), force: bool = False, file=None) -> None:
    """DiagramError, before anything is allocated, for a run that cannot keep what it computes.

    A run keeps its time grid, and at every kept sample its state and the kept signals, as
    float64: (steps + 1 + samples (states + values)) 8 bytes, plus the n x n Jacobians of an
    implicit solver. More than the memory available is refused unless `force`; more than
    MAX_STEPS steps always is.
    """
    steps = settings.t_final / settings.dt
    if not steps < MAX_STEPS:
        raise DiagramError(f"simulation: t_final / dt = {steps:.3g} steps are too many (at most "
                           f"{MAX_STEPS:.3g})", file=file,
                           hint="give a longer dt or a shorter t_final")
    samples = math.ceil(steps) // settings.log_every + 1
    values = math.prod(batch) * sum(math.prod(s.shape) for s in signals) + np.size(x0)
    jacobians = 3 * np.size(x0) ** 2 if settings.solver in IMPLICIT else 0
    needed = 8 * (steps + 1 + samples * values + jacobians)
    available = available_memory()
    if force or available is None or needed <= available:
        return
    every = settings.log_every * math.ceil(8 * samples * values / max(available / 2, 1))
    raise DiagramError(
        f"the run would keep {_size(needed)}: {samples} samples of {values} values, "
        f"8 bytes each; only {_size(available)} of memory is available", file=file,
        hint=f"keep every {every}-th sample with --log-every {every} (log_every: {every} under "
             "simulation:), shorten t_final, or run it anyway with --force")


class Traces:
    """The kept signals at the sample instants, filled a block of consecutive samples at a time."""

    def __init__(self, signals, grid, log_every: int = 1):
        self.signals = signals
        self.log_every = log_every
        self.times = grid[::log_every]
        self.arrays: list[np.ndarray] | None = None
        self.count = 0

    def extend(self, columns, check: bool = True) -> None:
        """Keep the next samples: one array (samples, *batch, *shape) per signal, in order."""
        if self.arrays is None:
            self.arrays = [np.empty((len(self.times),) + column.shape[1:]) for column in columns]
        if check:
            self._check(columns)
        for array, column in zip(self.arrays, columns):
            array[self.count:self.count + len(column)] = column
        self.count += len(columns[0]) if columns else 0

    def adopt(self, arrays, count: int) -> None:
        """Keep `arrays`, one per signal in order, (samples, *batch, *shape), filled and checked
        up to sample `count`, as the traces themselves (no copy)."""
        self.arrays, self.count = list(arrays), count

    def _check(self, columns) -> None:
        """SimulationError at the first sample where a signal is not finite (first in order)."""
        first, culprit = None, None
        for signal, column in zip(self.signals, columns):
            bad = ~np.isfinite(column.reshape(len(column), -1)).all(axis=1)
            if bad.any() and (first is None or bad.argmax() < first):
                first, culprit = int(bad.argmax()), signal
        if culprit is None:
            return
        for array, column in zip(self.arrays, columns):
            array[self.count:self.count + first] = column[:first]
        self.count += first
        raise SimulationError(f"block '{culprit.block}': signal '{culprit.name}' is not finite",
                              block=culprit.block, port=culprit.port,
                              time=float(self.times[self.count]),
                              hint="the traces up to that instant are kept")

    def as_dict(self) -> dict[str, np.ndarray]:
        if self.arrays is None:
            return {s.name: np.empty((0,) + s.shape) for s in self.signals}
        return {s.name: a[:self.count] for s, a in zip(self.signals, self.arrays)}


def column_names(name: str, shape: tuple) -> list[str]:
    """`block.port`, `block.port[i]` or `block.port[i,j]` for each component."""
    if not shape:
        return [name]
    return [f"{name}[{','.join(map(str, index))}]" for index in np.ndindex(*shape)]


def write_csv(handle, names: list[str], table, count: int) -> None:
    """traces.csv into the text file `handle` (opened with newline=""): the header `names`,
    then the `count` rows of `table(rows)`, the (rows, columns) array of the slice `rows`,
    each number as `%.17g` (it reads back as the same float). The bytes of numpy's savetxt,
    in a quarter less time: one format of CSV_ROWS rows of Python floats, not one a row."""
    csv.writer(handle).writerow(names)
    line = ",".join(["%.17g"] * len(names)) + "\n"
    for start in range(0, count, CSV_ROWS):
        rows = table(slice(start, start + CSV_ROWS))
        handle.write(line * len(rows) % tuple(rows.ravel().tolist()))
