"""The `blocksim` command: run, validate, blocks. Errors become `error: FILE:LINE: ...` lines
on stderr and exit codes (0 done, 1 the simulation failed, 2 the diagram or command is wrong);
never a traceback."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from .errors import BlocksimError, DiagramError, DiagramErrors, SimulationError


def _report(error: BlocksimError) -> None:
    errors = error.errors if isinstance(error, DiagramErrors) else [error]
    for each in errors:
        click.echo(f"error: {each}", err=True)


def _overrides(items) -> dict:
    values = {}
    for item in items:
        name, equals, value = item.partition("=")
        if not equals or not name.strip():
            raise DiagramError(f"--set {item!r}: expected NAME=VALUE",
                               hint="e.g. --set Gamma=10 or --set gamma.gain=10")
        values[name.strip()] = value.strip()
    return values


def _load(path, overrides=None):
    from .diagram import load
    return load(path, overrides)


def _progress(total_hint: int):
    """A tqdm bar on a terminal for runs longer than about 2 s; None otherwise."""
    if not sys.stderr.isatty():
        return None, None
    from tqdm import tqdm
    bar = tqdm(total=total_hint, delay=2.0, unit="sample", unit_scale=True, leave=False)

    def update(k, total):
        if k % 1000 == 0 or k == total:
            bar.update(k - bar.n)
    return update, bar


class _Group(click.Group):
    """Turns every blocksim error into its message and exit code."""

    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except DiagramError as error:
            _report(error)
            ctx.exit(2)
        except SimulationError as error:
            _report(error)
            ctx.exit(130 if type(error).__name__ == "Interrupted" else 1)
        except KeyboardInterrupt:
            click.echo("error: interrupted", err=True)
            ctx.exit(130)
        except (click.exceptions.Exit, click.ClickException, SystemExit):
            raise
        except Exception as error:  # a bug of blocksim's: still one line, never a traceback
            click.echo(f"error: internal error: {type(error).__name__}: {error}; please report "
                       "it with the diagram file", err=True)
            ctx.exit(1)


@click.group(cls=_Group)
@click.version_option(package_name="blocksim")
def main():
    """Block-diagram simulator for robot kinematic control."""


@main.command()
@click.argument("diagram")
@click.option("-o", "--out", type=click.Path(file_okay=False), help="output folder "
              "(default runs/<diagram stem>/)")
@click.option("--set", "sets", multiple=True, metavar="NAME=VALUE",
              help="override a parameter (Gamma=10) or a block's parameter (gamma.gain=10)")
@click.option("--t-final", type=float, help="simulated time [s]")
@click.option("--dt", type=float, help="step of fixed-step solvers and sample interval [s]")
@click.option("--solver", help="euler, rk4, rk45, rk23, dop853, radau, bdf, lsoda")
@click.option("--log-every", type=int, help="keep every N-th sample in the traces")
@click.option("--no-plots", is_flag=True, help="write traces and run.json only")
def run(diagram, out, sets, t_final, dt, solver, log_every, no_plots):
    """Simulate DIAGRAM and write traces.csv, traces.npz, run.json and plots/ into OUT."""
    model = _load(diagram, _overrides(sets))
    out = Path(out) if out else Path("runs") / Path(diagram).stem
    steps = round((t_final or model.settings.t_final) / (dt or model.settings.dt))
    progress, bar = _progress(steps)
    failure = None
    try:
        result = model.run(t_final=t_final, dt=dt, solver=solver, log_every=log_every,
                           progress=progress)
    except SimulationError as error:
        failure, result = error, error.partial
    finally:
        if bar is not None:
            bar.close()
    if result is None:
        raise failure
    if failure is not None:
        _report(failure)
    result.save(out)
    if not no_plots and len(result.t):
        result.plot(out=out / "plots")
    if failure is not None:
        kept = f"up to t = {result.t[-1]:g} s" if len(result.t) else "(none were computed)"
        click.echo(f"the traces {kept} are in {out}/", err=True)
        sys.exit(130 if type(failure).__name__ == "Interrupted" else 1)
    click.echo(f"{Path(diagram).name}: {len(result.t)} samples of {len(result.names)} signals "
               f"({result.settings.solver}, dt = {result.settings.dt:g} s) in "
               f"{result.wall_time:.3f} s -> {out}/")


@main.command()
@click.argument("diagram")
@click.option("--set", "sets", multiple=True, metavar="NAME=VALUE", help="as for run")
def validate(diagram, sets):
    """Check DIAGRAM (file, parameters, blocks, wires, shapes, loops) without simulating it."""
    model = _load(diagram, _overrides(sets))
    click.echo(f"{diagram}: ok: {len(model.blocks)} blocks, {len(model.wires)} wires, "
               f"{len(model.signals)} signals, {model.x0.size} states")


@main.command()
@click.argument("type_name", required=False, metavar="[TYPE]")
def blocks(type_name):
    """The block catalogue, or one block type's ports, parameters and equation."""
    from .catalogue import describe, overview
    click.echo(describe(type_name) if type_name else overview())
