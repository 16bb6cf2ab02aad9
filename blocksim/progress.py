"""What a command shows while it works: a progress bar with the time left, made only once the
work has gone on for DELAY s (so a short run never imports tqdm), redrawn on a terminal and
a line every LOG_INTERVAL s elsewhere; and each kind of warning once, as a `warning: ...`
line and in the bar."""

from __future__ import annotations

import sys
import threading
import time
import warnings
from contextlib import contextmanager

import click

DELAY = 2.0          # seconds of work before a progress bar shows
LOG_INTERVAL = 20.0  # seconds between the progress lines written where stderr is no terminal


class _Lines:
    """A stream for tqdm where stderr is not a terminal (a log, CI): each refresh on a line of
    its own instead of redrawn with carriage returns."""

    def __init__(self, stream):
        self.stream = stream

    def write(self, text: str) -> None:
        text = text.replace("\r", "").strip()
        if text:
            self.stream.write(f"{text}\n")

    def flush(self) -> None:
        self.stream.flush()


def bar(total: int, unit: str, delay: float | None = None, initial: int = 0):
    """A tqdm bar with the time left, shown once the work has run for `delay` s: redrawn on a
    terminal, else one line every LOG_INTERVAL s; `initial` of `total` done."""
    from tqdm import tqdm
    delay = DELAY if delay is None else delay
    tqdm.monitor_interval = 0  # no monitor thread: the bars are updated often, and plots fork
    tqdm.set_lock(threading.RLock())  # one process's bars: no multiprocessing lock to import
    if sys.stderr.isatty():
        return tqdm(total=total, initial=initial, delay=delay, unit=unit, unit_scale=True,
                    leave=False)
    return tqdm(total=total, initial=initial, delay=delay, unit=unit, unit_scale=True,
                leave=False, ascii=True,
                file=_Lines(sys.stderr), mininterval=LOG_INTERVAL, maxinterval=LOG_INTERVAL,
                ncols=100)  # room for a warning after the rate


@contextmanager
def shown_once(bars):
    """The warnings of a run (a stiff system, an engine fallback) as one `warning: ...` line
    on stderr each, the first of each kind only, and in the progress line (`bars()`: the
    bars shown)."""
    shown = set()

    def show(message, category, filename, lineno, file=None, line=None):
        if category in shown:
            return
        shown.add(category)
        click.echo(f"warning: {message}", err=True)
        for bar in bars():
            if bar is not None and getattr(message, "short", None):
                bar.set_postfix_str(message.short, refresh=False)

    with warnings.catch_warnings():
        warnings.showwarning = show
        yield


class Progress:
    """A run's progress: a tqdm bar with the time left (see bar), made once the run has gone
    on for DELAY s, so that a short run never imports tqdm. Called with (step, steps)."""

    def __init__(self, total_hint: int | None):
        self.total, self.bar, self.started = total_hint, None, time.perf_counter()
        self.postfix = ""

    def __call__(self, k, total):
        if k % 1000 and k != total:
            return
        if self.bar is None and time.perf_counter() - self.started >= DELAY:
            self.bar = bar(self.total, "sample", delay=0.0, initial=k)
            self.bar.set_postfix_str(self.postfix, refresh=False)
        if self.bar is not None:
            self.bar.update(k - self.bar.n)

    def set_postfix_str(self, text: str, refresh: bool = False) -> None:
        """`text` after the rate, in the bar shown now or later (a warning's short form)."""
        self.postfix = text
        if self.bar is not None:
            self.bar.set_postfix_str(text, refresh=refresh)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


__all__ = ["Progress", "bar", "shown_once"]
