"""The `blocksim` command: run, sweep, tune, validate, draw, linearize, blocks, serve. Errors become
`error: FILE:LINE: ...` lines on stderr and exit codes (0 done, 1 the simulation failed, 2 the
diagram or command is wrong); never a traceback."""

from __future__ import annotations

import signal
import sys
import threading
import time
from contextlib import contextmanager
from pathlib import Path

import click

from .errors import BlocksimError, DiagramError, DiagramErrors, Interrupted, SimulationError
from .progress import Progress, bar, shown_once

ENGINE = ("the engine: auto (the compiled fused loop where it is exact and pays, else "
          "numpy), numpy, or fused (euler, rk4; compiled), the same results to 1e-12")
FUSED = "the same as --engine fused"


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
    from .files.load import load
    return load(path, overrides)


def _builder():
    """How the painter's process makes the run's diagram anew from its spec and overrides:
    blocksim.files.batch.single_run, which it imports there while the run goes on."""
    from .files.batch import single_run
    return single_run


def _engine(engine: str, fused: bool) -> str:
    """--engine, with --fused as --engine fused."""
    if fused and engine not in ("auto", "fused"):
        raise DiagramError(f"--fused and --engine {engine}: give one",
                           hint="--fused is --engine fused")
    return "fused" if fused else engine


def _interrupt(signum, frame):
    raise KeyboardInterrupt


@contextmanager
def _interruptible():
    """SIGTERM stops what runs inside as Ctrl-C (SIGINT) does, by KeyboardInterrupt, so a run
    stopped either way keeps its traces; the handler before is back afterwards."""
    if (threading.current_thread() is not threading.main_thread()
            or signal.getsignal(signal.SIGTERM) is signal.SIG_IGN):
        yield
        return
    before = signal.signal(signal.SIGTERM, _interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_DFL if before is None else before)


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
            ctx.exit(130 if isinstance(error, Interrupted) else 1)
        except KeyboardInterrupt:
            click.echo("error: interrupted", err=True)
            ctx.exit(130)
        except (click.exceptions.Exit, click.ClickException, SystemExit):
            raise
        except OSError as error:  # a disk full, a folder not writable: not a bug
            where = f"{error.filename}: " if error.filename else ""
            click.echo(f"error: {where}{error.strerror or error}", err=True)
            ctx.exit(1)
        except MemoryError:
            click.echo("error: out of memory; keep fewer samples (--log-every N) or shorten "
                       "t_final", err=True)
            ctx.exit(1)
        except Exception as error:  # a bug of blocksim's: still one line, never a traceback
            click.echo(f"error: internal error: {type(error).__name__}: {error}; please report "
                       "it with the diagram file", err=True)
            ctx.exit(1)


@click.group(cls=_Group)
@click.version_option(package_name="blocksim")
def main():
    """Block-diagram simulator for robot kinematic control."""


def entry() -> None:
    """The `blocksim` script: the command, then the process ends without Python tearing
    itself down (freeing every object of numpy, llvmlite and blocksim, 30 to 45 ms, a tenth
    of a run): its exit handlers run (the compiler's process stopped, temporary folders
    removed) and its output flushed, as at any exit. A command that leaves a thread running,
    or whose output cannot be flushed, ends as Python ends it."""
    import atexit
    import os
    try:
        main()
        code = 0
    except SystemExit as done:
        code = done.code
    if threading.active_count() > 1 or not isinstance(code, (int, type(None))):
        sys.exit(code)
    atexit._run_exitfuncs()
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except OSError:  # a closed pipe: Python says so as it ends
        sys.exit(code)
    os._exit(code or 0)


def _simulate(model, t_final, dt, solver, log_every, force, engine):
    """The run's Result and its SimulationError (None if it did not fail), said on stderr."""
    steps = (t_final or model.settings.t_final) / (dt or model.settings.dt)
    progress = Progress(round(steps) if 0 < steps < 2 ** 52 else None)
    failure = None
    try:
        with _interruptible(), shown_once(lambda: [progress]):
            result = model.run(t_final=t_final, dt=dt, solver=solver, log_every=log_every,
                               progress=progress, force=force, engine=engine)
    except SimulationError as error:
        failure, result = error, error.partial
    finally:
        progress.close()
    if result is None:
        raise failure
    if failure is not None:
        _report(failure)
    if result.stopped is not None:  # SPEC 7.2: a Stop ended it, exit 0
        click.echo(f"stopped at t = {result.stopped:.10g} s by block "
                   f"'{result.events[-1]['block']}'", err=True)
    return result, failure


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
@click.option("--force", is_flag=True, help="run even when the traces would not fit in the "
              "memory available")
@click.option("--no-plots", is_flag=True, help="write traces and run.json only")
@click.option("--report", is_flag=True, help="also write report.html: the picture, the "
              "settings, final values and interactive plots of every wire, in one offline file")
@click.option("--animate", is_flag=True, help="also write plots/<robot>.gif: the arm "
              "(planar, or in 3D: DH, URDF) moving along its path")
@click.option("--engine", type=click.Choice(["auto", "numpy", "fused"]), default="auto",
              show_default=True, help=ENGINE)
@click.option("--fused", is_flag=True, help=FUSED)
def run(diagram, out, sets, t_final, dt, solver, log_every, force, no_plots, report, animate,
        engine, fused):
    """Simulate DIAGRAM and write traces.csv, traces.npz, run.json and plots/ into OUT."""
    started = time.perf_counter()
    engine = _engine(engine, fused)
    overrides = _overrides(sets)
    painter = None
    if not no_plots:
        import numpy  # noqa: F401: both processes need it; imported once, before the fork
        from .present.painting import Painter
        painter = Painter(builder=_builder)  # forked now: it imports as we read the file
    try:
        model = _load(diagram, overrides)
        if animate:
            from .present.animate import arms
            arms(model)  # a DiagramError (exit 2) before simulating when there is no planar arm
        out = Path(out) if out else Path("runs") / Path(diagram).stem
        result, failure = _simulate(model, t_final, dt, solver, log_every, force, engine)
        drawing = painter.draw(result, out / "plots") if painter and len(result.t) else None
        result.save(out)  # while the PNGs are drawn
        if drawing is not None:
            drawing.wait()
    finally:
        if painter is not None:
            painter.cancel()
    if animate and len(result.t):
        from .present.animate import animate as write_gifs
        write_gifs(result, out / "plots")
    if report:
        from .present.report import write_report
        write_report(result, out / "report.html")
    if failure is not None:
        kept = f"up to t = {result.t[-1]:g} s" if len(result.t) else "(none were computed)"
        click.echo(f"the traces {kept} are in {out}/", err=True)
        sys.exit(130 if isinstance(failure, Interrupted) else 1)
    click.echo(f"{Path(diagram).name}: {len(result.t)} samples of {len(result.names)} signals "
               f"({result.settings.solver}, dt = {result.settings.dt:g} s): run in "
               f"{result.wall_time:.3f} s, {time.perf_counter() - started:.3f} s in all with "
               f"its files -> {out}/")


@main.command()
@click.argument("diagram")
@click.option("--set", "sets", multiple=True, metavar="NAME=VALUE", help="as for run")
def validate(diagram, sets):
    """Check DIAGRAM (file, parameters, blocks, wires, shapes, loops) without simulating it."""
    model = _load(diagram, _overrides(sets))
    model.check()  # what run checks before its first step: sample times against dt, memory
    click.echo(f"{diagram}: ok: {len(model.blocks)} blocks, {len(model.wires)} wires, "
               f"{len(model.signals)} signals, {model.x0.size} states")


@main.command()
@click.argument("diagram")
@click.option("-o", "--out", type=click.Path(dir_okay=False),
              help="the picture, FIGURE.svg or FIGURE.png (default <diagram stem>.svg)")
@click.option("--set", "sets", multiple=True, metavar="NAME=VALUE", help="as for run")
@click.option("--expand", is_flag=True, help="draw each subsystem's inside, framed, instead "
              "of one box")
def draw(diagram, out, sets, expand):
    """Draw DIAGRAM as the lecture draws it: blocks left to right, feedback underneath."""
    from .present.draw import draw as draw_picture
    model = _load(diagram, _overrides(sets))
    out = draw_picture(model, out or f"{Path(diagram).stem}.svg", expand)
    click.echo(f"{Path(diagram).name}: {len(model.blocks)} blocks, {len(model.wires)} wires "
               f"-> {out}")


@main.command()
@click.argument("diagram")
@click.option("--at", "at", type=float, required=True, metavar="T",
              help="the time on the trajectory to linearise about [s]")
@click.option("--inputs", default="", metavar="B.P,...",
              help="signals perturbed as inputs: the columns of B and D")
@click.option("--outputs", default="", metavar="B.P,...",
              help="signals read as outputs: the rows of C and D")
@click.option("-o", "--out", type=click.Path(dir_okay=False),
              help="the JSON file (default runs/<diagram stem>/linearize.json)")
@click.option("--set", "sets", multiple=True, metavar="NAME=VALUE", help="as for run")
def linearize(diagram, at, inputs, outputs, out, sets):
    """Linearise DIAGRAM about its trajectory at time T: print A, B, C, D and the eigenvalues
    of A, and write them as JSON."""
    from .analysis.linearize import write
    model = _load(diagram, _overrides(sets))
    result = model.linearize(t=at, inputs=_names(inputs), outputs=_names(outputs))
    path = write(result, out or Path("runs") / Path(diagram).stem / "linearize.json")
    click.echo(result.table())
    click.echo(f"-> {path}")


def _names(listed: str) -> list[str]:
    """`--inputs a.out,b.out` as ["a.out", "b.out"]."""
    return [name.strip() for name in listed.split(",") if name.strip()]


@main.command()
@click.argument("type_name", required=False, metavar="[TYPE]")
def blocks(type_name):
    """The block catalogue, or one block type's ports, parameters and equation."""
    from .present.catalogue import describe, overview
    click.echo(describe(type_name) if type_name else overview())


@main.group()
def cache():
    """The fused engine's machine code kept on disk ($BLOCKSIM_CACHE, else
    ~/.cache/blocksim/fused), pruned to its size and age limits, least recently used first."""


@cache.command("info")
def cache_info():
    """Where the cache is, its files and their size, and its limits."""
    from .backends.cache import MAX_AGE, MAX_BYTES, folder, info as described
    info = described(folder(create=False))
    click.echo(f"cache: {info['folder']}")
    for kind, (count, size) in info["files"].items():
        click.echo(f"  {kind}: {count} files, {size / 2 ** 20:.1f} MB")
    click.echo(f"  limits: {MAX_BYTES / 2 ** 20:.0f} MB, {MAX_AGE // 86400:.0f} "
               "days unused (least recently used removed first)")


@cache.command("clear")
def cache_clear():
    """Remove every file of the cache (each run compiles anew, once)."""
    from .backends.cache import clear, folder
    path = folder(create=False)
    click.echo(f"cache: {path}: {clear(path)} files removed")


@main.command()
@click.argument("diagram", required=False)
@click.option("--new", "new", metavar="FILE.yaml", help="start a new diagram file: empty, or "
              "the lecture's scheme --template NAME")
@click.option("--template", metavar="NAME", help="with --new: the lecture's scheme to start "
              "from (task_space_control, joint_space_control, ...)")
@click.option("--port", type=click.IntRange(0, 65535), default=8765, show_default=True,
              help="the port to listen on (0: a free one)")
@click.option("--host", default="127.0.0.1", show_default=True,
              help="the address to listen on; 127.0.0.1 is this machine alone")
@click.option("--no-browser", is_flag=True, help="print the URL, do not open a browser")
@click.option("--max-seconds", type=click.FloatRange(min=0, min_open=True), default=30.0,
              show_default=True, help="wall time after which a run is stopped")
def serve(diagram, new, template, port, host, no_browser, max_seconds):
    """Open DIAGRAM in the browser, an editor: draw blocks and wires on its drawing, a slider
    on each parameter, the report's plots redrawn after every change, and the YAML in an
    editor checked as you type. Needs blocksim[serve]; the URL carries a token, and only
    DIAGRAM's folder is read or written."""
    from .serve import new_diagram
    from .serve import serve as start
    if (diagram is None) == (new is None):
        raise DiagramError("give a DIAGRAM to open, or --new FILE.yaml to start one",
                           hint="e.g. blocksim serve --new arm.yaml --template task_space_control")
    if template is not None and new is None:
        raise DiagramError("--template goes with --new FILE.yaml")
    if new is not None:
        diagram = str(new_diagram(new, template))

    def echo(url):
        click.echo(f"blocksim serve: {Path(diagram).name} at {url}  (Ctrl-C stops)")
    start(diagram, host, port, not no_browser, max_seconds, echo)


@main.command()
@click.argument("diagram")
@click.option("--grid", "grids", multiple=True, required=True, metavar="NAME=VALUES",
              help="sweep NAME (Gamma, gamma.gain, robot.q0) over VALUES: START:STOP:COUNT or "
                   "a list such as [1, 2, 5]; several --grid sweep every combination")
@click.option("-o", "--out", type=click.Path(file_okay=False), help="output folder "
              "(default runs/<diagram stem>-sweep/)")
@click.option("--set", "sets", multiple=True, metavar="NAME=VALUE", help="as for run, in every variant")
@click.option("--t-final", type=float, help="simulated time [s]")
@click.option("--dt", type=float, help="step of fixed-step solvers and sample interval [s]")
@click.option("--solver", help="euler, rk4, rk45, rk23, dop853, radau, bdf, lsoda")
@click.option("--metric-signal", metavar="BLOCK.PORT", help="the error the metrics measure "
              "(default: the output of the Sum that takes the planner's pos)")
@click.option("--keep-traces", is_flag=True, help="also write traces.npz: every signal, "
              "shape (samples, variants, *signal shape)")
@click.option("--dask", "address", metavar="ADDRESS", help="run chunks of variants on the "
              "dask.distributed scheduler at ADDRESS (tcp://HOST:8786)")
@click.option("--workers", type=click.IntRange(min=1), help="run chunks of variants on a local "
              "dask cluster of N worker processes")
@click.option("--chunk", type=click.IntRange(min=1), help="variants per batched run "
              "(default: as many as fit in memory; with dask, a few chunks per worker)")
@click.option("--engine", type=click.Choice(["auto", "numpy", "fused"]), default="auto",
              show_default=True, help=ENGINE + "; fused runs the variants on every core")
@click.option("--fused", is_flag=True, help=FUSED)
def sweep(diagram, grids, out, sets, t_final, dt, solver, metric_signal, keep_traces, address,
          workers, chunk, engine, fused):
    """Run every variant of DIAGRAM over the --grid values in vectorised batches; write
    sweep.csv (one row per variant: its parameters, final and RMS error, settling time, peak
    joint speed) and sweep.json into OUT."""
    from .analysis.sweep import run as run_sweep
    from .analysis.sweep import write
    if address and workers:
        raise DiagramError("--dask and --workers: give one", hint="--dask ADDRESS uses a running "
                           "cluster; --workers N starts one here")
    engine = _engine(engine, fused)
    model = _load(diagram, _overrides(sets))
    out = Path(out) if out else Path("runs") / f"{Path(diagram).stem}-sweep"
    bars = {}

    def progress(done, total, unit):
        if unit not in bars:
            bars[unit] = bar(total, unit)
        if bars[unit] is not None and (done % 1000 == 0 or done == total or unit == "variant"):
            bars[unit].update(done - bars[unit].n)
    try:
        with shown_once(lambda: list(bars.values())):
            swept = run_sweep(model, grids, {"t_final": t_final, "dt": dt, "solver": solver,
                                             "engine": engine},
                              metric_signal, keep_traces, chunk, address, workers, progress)
    finally:
        for shown in bars.values():
            if shown is not None:
                shown.close()
    write(out, swept["table"], swept["traces"], swept["info"])
    info = swept["info"]
    click.echo(f"{Path(diagram).name}: {info['variants']} variants "
               f"({' x '.join(map(str, info['points']))}) in {info['wall_time']:.3f} s -> "
               f"{out}/sweep.csv")


@main.command()
@click.argument("diagram")
@click.option("--vary", "varies", multiple=True, required=True, metavar="NAME=LO:HI",
              help="a parameter to tune (lambda, gain.gain, planner.radius) and its bounds")
@click.option("--minimize", required=True, metavar="OBJECTIVE", help="an expression over "
              "metrics of signals: ise, iae, itae, max_abs, final_abs, overshoot(S, target), "
              "settling_time(S, tol), e.g. 'ise(error.out) + 0.0625 * ise(gain.out)'")
@click.option("--subject-to", "constraints", multiple=True, metavar="METRIC <= VALUE",
              help="a constraint, e.g. 'overshoot(joint.out, 1) <= 0.05'")
@click.option("--method", type=click.Choice(["auto", "gradient", "population"]),
              default="auto", show_default=True, help="gradient (scipy's L-BFGS-B on exact "
              "sensitivities), population (differential evolution, a generation per batched "
              "run), or auto")
@click.option("--max-evals", type=click.IntRange(min=1), help="runs at most (a generation is "
              "one; default 30 gradient, 20 population)")
@click.option("--seed", type=int, default=0, show_default=True, help="the population's seed")
@click.option("-o", "--out", type=click.Path(file_okay=False), help="output folder "
              "(default runs/<diagram stem>-tune/)")
@click.option("--set", "sets", multiple=True, metavar="NAME=VALUE", help="as for run")
@click.option("--t-final", type=float, help="simulated time [s]")
@click.option("--dt", type=float, help="step of fixed-step solvers and sample interval [s]")
@click.option("--solver", help="euler, rk4, rk45, rk23, dop853, radau, bdf, lsoda")
def tune(diagram, varies, minimize, constraints, method, max_evals, seed, out, sets, t_final,
         dt, solver):
    """Tune the --vary parameters of DIAGRAM to minimise OBJECTIVE; write tune.json,
    convergence.png and tuned.yaml (the diagram with the tuned values, comments kept)."""
    from .analysis.tune import tune as run_tune
    from .analysis.tune import write
    from .present.tuning import convergence
    model = _load(diagram, _overrides(sets))
    out = Path(out) if out else Path("runs") / f"{Path(diagram).stem}-tune"
    with shown_once(lambda: []):
        tuned = run_tune(model, varies, minimize, constraints, method, max_evals,
                         {"t_final": t_final, "dt": dt, "solver": solver}, seed)
    write(out, model, tuned)
    convergence(tuned, out / "convergence.png")
    values = ", ".join(f"{name} = {value:.10g}" for name, value in tuned["best"].items())
    feasible = "" if tuned["violation"] == 0 else f" (constraints violated by {tuned['violation']:.3g})"
    click.echo(f"{Path(diagram).name}: {values}; objective {tuned['objective']:.10g}{feasible}; "
               f"{tuned['runs']} runs ({tuned['method']}, {tuned['variants']} points) -> "
               f"{out}/tune.json")


