"""The errors blocksim reports to users: what is wrong, where, and what to do."""

from __future__ import annotations


class BlocksimError(Exception):
    """Base of every error blocksim reports, as `FILE:LINE: what is wrong; hint`."""

    def __init__(self, message: str, *, file: str | None = None, line: int | None = None,
                 block: str | None = None, port: str | None = None, hint: str | None = None):
        super().__init__(message)
        self.message = message
        self.file = file
        self.line = line
        self.block = block
        self.port = port
        self.hint = hint

    def where(self) -> str:
        """`FILE:LINE: ` (or the part of it that is known)."""
        if self.file and self.line:
            return f"{self.file}:{self.line}: "
        if self.file:
            return f"{self.file}: "
        return ""

    def __str__(self) -> str:
        text = f"{self.where()}{self.message}"
        return f"{text}; {self.hint}" if self.hint else text


class DiagramError(BlocksimError, ValueError):
    """The diagram or the command line is wrong; nothing was simulated (exit 2)."""


class DiagramErrors(DiagramError):
    """Several DiagramErrors of one file, reported together."""

    def __init__(self, errors: list[DiagramError]):
        self.errors = list(errors)
        first = self.errors[0]
        super().__init__(first.message, file=first.file, line=first.line,
                         block=first.block, port=first.port, hint=first.hint)

    def __str__(self) -> str:
        return "\n".join(str(error) for error in self.errors)


class AlgebraicLoopError(DiagramError):
    """A cycle of wires through direct-feedthrough ports only."""


class SimulationError(BlocksimError, RuntimeError):
    """The simulation failed while running (exit 1); `partial` holds the result up to that instant."""

    def __init__(self, message: str, *, block: str | None = None, port: str | None = None,
                 time: float | None = None, hint: str | None = None):
        super().__init__(message, block=block, port=port, hint=hint)
        self.time = time
        self.partial = None

    def __str__(self) -> str:
        text = self.message if self.time is None else f"{self.message} at t = {self.time:.6g} s"
        return f"{text}; {self.hint}" if self.hint else text


class BlockFailure(SimulationError):
    """A block's code raised an exception of its own (a bug in the block, not in the diagram):
    the message names the block, the exception and the time, but no cause a user can act on."""


class Interrupted(SimulationError):
    """The run was stopped by the user (SIGINT/SIGTERM); `partial` holds what was computed."""


class ParameterError(DiagramError):
    """A block's or a robot's parameter `param` is wrong; the loader adds file, line and block."""

    def __init__(self, param: str | None, message: str, *, hint: str | None = None):
        super().__init__(message, hint=hint)
        self.param = param


class ShapeError(DiagramError):
    """An input `port` of a block has a shape the block cannot take."""

    def __init__(self, port: str, message: str, *, hint: str | None = None):
        super().__init__(message, port=port, hint=hint)


def suggest(name: str, choices, cutoff: float = 0.6) -> str | None:
    """`did you mean 'X'?` for the closest of `choices`, or None; letters' case aside (`kd`
    for `Kd`), then as written."""
    import difflib  # here: only a wrong name needs it
    choices = [str(c) for c in choices]
    lower = {}
    for choice in choices:
        lower.setdefault(choice.lower(), choice)
    close = ([lower[c] for c in difflib.get_close_matches(str(name).lower(), lower, n=1,
                                                          cutoff=cutoff)]
             or difflib.get_close_matches(str(name), choices, n=1, cutoff=cutoff))
    return f"did you mean '{close[0]}'?" if close else None
