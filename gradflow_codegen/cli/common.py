"""What the commands share: loading a model under a time budget, deriving and generating
under the derivation budget, the feasibility lines, and checks of output paths."""

from __future__ import annotations

import contextlib
import math
import os
import shutil
import sys
import time
from pathlib import Path

from ..budget import alarm, derivation_budget, seconds_from_environment
from ..errors import ModelError, UsageError
from ..runtime.constants import MIN_LIMIT, SAMPLING

#: Longest the command line lets the loading of one model file take, in seconds
#: ($GRADFLOW_LOAD_SECONDS overrides). Shipped models load in about a second; the limits of
#: the expression language keep hostile files far below this: it is a last safety net.
LOAD_SECONDS = 30.0


def load(path: str):
    """load_model under a wall-clock budget (the CLI runs in the main thread: a timer signal)."""
    from ..frontend.model import load_model

    seconds = seconds_from_environment("GRADFLOW_LOAD_SECONDS", LOAD_SECONDS)
    with alarm(seconds, lambda: ModelError(f"loading took longer than {seconds:g} s: the "
                                           "expressions are too costly to build", file=path)):
        return load_model(path)


def derive_model(path: str):
    """The derivation of a model file, under the load and derivation budgets."""
    from ..derivation.derive import derive

    model = load(path)
    with derivation_budget(model.file):
        return derive(model)


def print_warnings(model) -> None:
    """The model's load-time warnings, one line each on stderr."""
    for warning in model.warnings:
        print(f"gradflow-gen: warning: {warning}", file=sys.stderr)


#: When the running command began (set by main): the times commands report include
#: their imports and the model's loading, not only the stage they end with.
STARTED = [time.perf_counter()]


def elapsed() -> float:
    """Seconds since the running command began."""
    return time.perf_counter() - STARTED[0]


def package_outdir(model, outdir, create: bool = False) -> Path:
    """The folder that gets the command's package: -o OUTDIR when given, else this model's
    folder in the per-user cache (where compile_model looks too), made private on first use
    when ``create``."""
    from ..codegen.pipeline import cache_location, cached_outdir

    if outdir is not None:
        return Path(outdir)
    return cached_outdir(model) if create else cache_location(model)


def generated(model, outdir, derivation=None):
    """generate_model under the derivation budget into -o OUTDIR (None: the per-user cache),
    with the model's warnings on stderr (``derivation``: the model's, when the caller has it
    already)."""
    from ..codegen.pipeline import generate_model

    print_warnings(model)
    with derivation_budget(model.file):
        return generate_model(model, package_outdir(model, outdir, create=True), derivation)


def package_line(result) -> str:
    """Where the command's package is, and whether it was made or reused."""
    return f"package: {result.path} ({'reused' if result.cached else 'generated'})"


@contextlib.contextmanager
def removed_on_failure(outdir, name: str):
    """A failed run (a refusal, a failed simulation: exit 2) leaves the output folder as it
    was: the package generated for it is removed again when it was not there before (with
    OUTDIR when the run created it), and a package it replaced is put back. The old package
    is kept aside as hard links for the run (generation never edits a package's files in
    place: it swaps whole folders), so that costs no copy."""
    folder, target = Path(outdir), Path(outdir) / name
    lock = folder / f".{name}.lock"  # the generation's lock file
    existed, package_existed = folder.exists(), os.path.lexists(target)
    lock_existed = os.path.lexists(lock)
    kept = _kept_aside(target) if package_existed else None
    try:
        yield
    except (UsageError, ModelError):
        if not package_existed and target.is_dir() and not target.is_symlink():
            shutil.rmtree(target, ignore_errors=True)
            if not lock_existed and lock.is_file():
                lock.unlink()
        elif kept is not None:
            _put_back(kept, target)
            kept = None
        if not existed and folder.is_dir() and not folder.is_symlink():
            try:  # the run made it: gone again unless another run put something there
                folder.rmdir()
            except OSError:
                pass
        raise
    finally:
        if kept is not None:
            shutil.rmtree(kept, ignore_errors=True)


def _kept_aside(target: Path) -> Path | None:
    """A hard-linked copy of an existing package beside it, or None when it is not a plain
    package folder of ours (a symlink, a foreign folder: generation refuses those anyway)."""
    from ..codegen.files import HASH_FILE

    if target.is_symlink() or not (target / HASH_FILE).is_file():
        return None
    aside = target.parent / f".{target.name}.kept-{os.getpid()}"
    shutil.rmtree(aside, ignore_errors=True)
    try:
        shutil.copytree(target, aside, symlinks=True, copy_function=os.link)
    except OSError:
        shutil.rmtree(aside, ignore_errors=True)
        return None
    return aside


def _put_back(kept: Path, target: Path) -> None:
    """The kept package in place of the one the failed run installed, under the
    generation's lock (never through a planted symlink)."""
    import fcntl

    try:
        descriptor = os.open(target.parent / f".{target.name}.lock",
                             os.O_WRONLY | os.O_CREAT | os.O_APPEND | os.O_NOFOLLOW, 0o666)
    except OSError:
        return  # the kept copy is removed; the new package stays
    with os.fdopen(descriptor, "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if target.is_dir() and not target.is_symlink():
            shutil.rmtree(target, ignore_errors=True)
        if not os.path.lexists(target):
            os.rename(kept, target)


def feasibility_lines(package, model, trajectory, settings: dict, unlimited=None,
                      hint: bool = True):
    """The lines that say what a run asks of the actuators and what limits cost in time
    (``settings``: the run's keyword arguments, with its limits and rate limits; ``hint``:
    say how to declare limits when the run has none)."""
    from ..analysis.feasibility import (REACH_TOLERANCE, control_statistics, format_statistics,
                                        reach_time, schedule_lag, schedule_lines)

    limits, rates = settings.get("limits") or {}, settings.get("rate_limits") or {}
    epsilon = trajectory.epsilon or model.controller.epsilon
    lines = format_statistics(control_statistics(package, trajectory, limits, rates,
                                                 params=settings.get("params")))
    if trajectory.mode == "gradient":
        return lines
    if not limits and not rates and hint:
        lines.append("  no actuator limits: declare controller.limits, rate_limits or "
                     "actuators, or give --limit NAME=U, --rate-limit NAME=A")
    reached = reach_time(package, trajectory)
    if package.TARGET is not None:
        text = "never" if reached != reached else f"at t = {reached:.4g}"
        if unlimited is not None:
            free = reach_time(package, unlimited)
            text += " with the limits, " + ("never" if free != free else f"at t = {free:.4g}") \
                + " without them"
        lines.append(f"  within {REACH_TOLERANCE} of the target: {text}")
    lines += schedule_lines(trajectory, epsilon)
    if (limits or rates) and trajectory.mode == "pi" and time_varying(model):
        lag = schedule_lag(trajectory, trajectory.t_samples[0], epsilon)
        lines.append(f"  time-varying model: the controller's schedule lags the model's "
                     f"clock by {lag:.4g} at t = {trajectory.t[-1]:.4g} (the limits cannot "
                     "keep up with the reference there)")
    return lines


def time_varying(model) -> bool:
    t = model.time_symbol
    expressions = [model.objective.potential, *model.controller.feedforward,
                   *(e for column in model.plant.vector_fields for e in column)]
    return any(t in expr.free_symbols for expr in expressions)


def position_states(model):
    """(x index, y index, heading index or None) for drawing the robot, or None."""
    if model.presentation.plot is not None:
        (first, second), heading, _ = model.presentation.plot
        return first, second, heading
    if model.objective.obstacles is not None and len(model.objective.obstacles.coordinates) == 2:
        first, second = model.objective.obstacles.coordinates
        return first, second, None
    return None


def check_output_path(model_file: str, option: str, path: str, suffixes) -> None:
    """An output file's path, checked before anything runs: the right suffix, not a folder,
    in an existing folder that can be written."""

    def fail(message: str):
        return UsageError(message, file=model_file, field=option)

    if not path:
        raise fail("expected a file name, got ''")
    target = Path(path)
    if target.is_symlink():
        raise fail(f"{path} is a symbolic link; give the file itself (nothing is written "
                   "through a link)")
    if suffixes and target.suffix.lower() not in suffixes:
        raise fail(f"expected a file name ending in {' or '.join(suffixes)}, got {path!r}")
    if target.is_dir():
        raise fail(f"{path} is a folder; give a file name")
    if target.exists() and not target.is_file():  # a FIFO would block, a device be replaced
        raise fail(f"{path} is not a regular file (a pipe, socket or device); give a file "
                   "name")
    parent = target.parent
    if not parent.is_dir():
        raise fail(f"the folder {parent} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK) or (target.exists()
                                                     and not os.access(target, os.W_OK)):
        raise fail(f"{path} cannot be written (permissions)")


def scratch_path(path: str) -> str:
    """A new temporary file next to ``path``, under a name nobody can guess (renamed into
    place when complete)."""
    from ..scratch import scratch_file

    return str(scratch_file(Path(path)))


def add_robot_arguments(parser) -> None:
    """The options that bound a run: limits, rate limits, hold, smoothing."""
    parser.add_argument("--limit", action="append", default=[], metavar="NAME=U",
                        help="bound |u_NAME| (a control or an actuator) <= U by local time "
                             "scaling (repeatable; over the model's limits)")
    parser.add_argument("--rate-limit", action="append", default=[], metavar="NAME=A",
                        dest="rate_limit",
                        help="bound |du_NAME/dt| <= A (repeatable; over the model's)")
    parser.add_argument("--no-limits", action="store_true",
                        help="ignore the model's limits and rate limits")
    parser.add_argument("--hold", type=float, metavar="D",
                        help="zero the controls within D of the target (0: no hold)")
    smooth = parser.add_mutually_exclusive_group()
    smooth.add_argument("--smooth", action="store_true", default=None,
                        help="warp every interval: every control 0 at every sampling instant")
    smooth.add_argument("--no-smooth", action="store_false", dest="smooth",
                        help="no warp (controls may jump at sampling instants)")
    parser.add_argument("--sampling", choices=SAMPLING,
                        help="fixed: every interval eps long; adaptive: each interval's "
                             "length chosen among eps 2^k by the model's prediction of the "
                             "fastest descent of log P per second (default: the model's "
                             "controller.sampling, else fixed)")
    parser.add_argument("--max-epsilon", type=float, metavar="S", dest="max_epsilon",
                        help="adaptive sampling's longest interval in seconds (>= eps; "
                             "default: the model's, else 64 eps)")


def robot_options(args, model) -> dict:
    """The run's limits, rate limits, hold and smoothing: the model's (limits and rate
    limits dropped by --no-limits), each option over them; exit 2 naming the option."""
    rows = list(model.plant.controls) + [a.name for a in model.robot.actuators]
    limits, rates = ({}, {}) if args.no_limits else model.robot.bounds
    limits.update(_named_bounds(args, "--limit", args.limit, rows))
    rates.update(_named_bounds(args, "--rate-limit", args.rate_limit, rows))
    options = {"limits": limits, "rate_limits": rates}
    if args.hold is not None:
        if not (math.isfinite(args.hold) and args.hold >= 0):
            raise UsageError(f"expected a distance >= 0, got {args.hold:g}", file=args.model,
                             field="--hold")
        if args.hold > 0 and model.objective.target is None:
            raise UsageError("a hold needs the model's target: declare target",
                             file=args.model, field="--hold")
        options["hold"] = args.hold
    if args.smooth is not None:
        options["smooth"] = args.smooth
    if args.sampling is not None or args.max_epsilon is not None:
        options["sampling"] = _sampling(args, model)
    return options


def _sampling(args, model) -> dict:
    """--sampling and --max-epsilon over the model's controller.sampling."""
    robot = model.robot
    mode = args.sampling or robot.sampling
    longest = robot.max_epsilon if args.max_epsilon is None else args.max_epsilon
    if args.max_epsilon is not None:
        if not (math.isfinite(args.max_epsilon) and args.max_epsilon > 0):
            raise UsageError(f"expected a positive number of seconds, got {args.max_epsilon:g}",
                             file=args.model, field="--max-epsilon")
        if mode != "adaptive":
            raise UsageError("--max-epsilon is adaptive sampling's: add --sampling adaptive",
                             file=args.model, field="--max-epsilon")
    sampling = {"mode": mode}
    if longest is not None and mode == "adaptive":
        sampling["max_epsilon"] = longest
    return sampling


def _named_bounds(args, option: str, items: list, rows: list) -> dict:
    def fail(message: str):
        return UsageError(message, file=args.model, field=option)

    bounds = {}
    for item in items:
        name, equals, text = item.partition("=")
        if not equals or name not in rows:
            raise fail(f"expected NAME=VALUE with NAME one of {rows}, got {item!r}")
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not (math.isfinite(value) and value > 0):
            raise fail(f"expected a positive number for {name}, got {text!r}")
        if value < MIN_LIMIT:
            raise fail(f"a limit must be at least {MIN_LIMIT:g}, got {text!r}")
        bounds[name] = value
    return bounds
