"""Time budgets and progress lines for the long stages of a generation.

A valid but enormous model must not run for minutes silently. The command line runs the
derivation (basis search, brackets, F, its inverse, the translation to CasADi, the C code)
inside :func:`derivation_budget`; each stage is marked with :func:`stage`. A stage that
takes longer than :data:`PROGRESS_AFTER` seconds gets a progress line on stderr when stderr
is a terminal or progress lines were asked for (``--progress``: :data:`PROGRESS`), never
mixed into the one line of an error otherwise; and when
the budget ($GRADFLOW_DERIVE_SECONDS, default :data:`DERIVE_SECONDS`) runs out the stage is
interrupted with :class:`~.errors.BudgetExceeded` naming it (exit 2). The C compiler has
its own limit (:func:`compile_seconds`). Outside a budget (the Python API), :func:`stage`
only marks the stage.
"""

from __future__ import annotations

import contextlib
import math
import os
import signal
import sys
import threading
import time

from .errors import BudgetExceeded, ModelError, UsageError

#: Default budget of the derivation, in seconds (shipped models need under 10 s; the
#: 1,000-disk map about 30 s: benchmarks/RESULTS.md).
DERIVE_SECONDS = 120.0
#: Default limit of one compiler run, in seconds ($GRADFLOW_COMPILE_SECONDS overrides).
COMPILE_SECONDS = 300.0
#: A stage that runs longer than this gets a progress line.
PROGRESS_AFTER = 2.0
#: Whether stages print progress lines: None for "when stderr is a terminal" (the command
#: line's ``--progress`` sets True).
PROGRESS: bool | None = None

_active: "_Budget | None" = None


class _Budget:
    def __init__(self, file: str, seconds: float, stream) -> None:
        self.file, self.seconds, self.stream = file, seconds, stream
        self.progress = PROGRESS if PROGRESS is not None else _is_terminal(stream)
        self.stage = "the derivation"
        self.deadline = time.monotonic() + seconds

    def say(self, text: str) -> None:
        print(f"gradflow-gen: {self.file}: {text}", file=self.stream, flush=True)


#: The longest budget an environment variable may set: a year (the timers take seconds as
#: a C time_t and a double; 1e10 s overflowed them).
MAX_SECONDS = 365 * 86400.0


def seconds_from_environment(variable: str, default: float) -> float:
    """A positive number of seconds, at most :data:`MAX_SECONDS`, from an environment
    variable (a usage error if bad)."""
    text = os.environ.get(variable)
    if text is None:
        return default
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (value > 0 and math.isfinite(value)):
        raise UsageError(f"expected a positive number of seconds, got {text!r}", field=variable)
    if value > MAX_SECONDS:
        raise UsageError(f"expected at most {MAX_SECONDS:g} seconds (a year), got {text!r}",
                         field=variable)
    return value


@contextlib.contextmanager
def alarm(seconds: float, error):
    """Run the body under a wall-clock limit: BudgetExceeded(error()) when it runs out
    (main thread only: a timer signal). ``error`` makes the ModelError when it fires."""
    def expired(signum, frame):
        raise BudgetExceeded(error())

    previous = signal.signal(signal.SIGALRM, expired)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


@contextlib.contextmanager
def derivation_budget(file: str, stream=None):
    """Run the body under the derivation budget, naming the stage that ran out."""
    global _active
    seconds = seconds_from_environment("GRADFLOW_DERIVE_SECONDS", DERIVE_SECONDS)
    budget = _Budget(file, seconds, stream or sys.stderr)

    def error():
        return ModelError(
            f"{budget.stage} ran out of the derivation budget of {seconds:g} s (the model is "
            "too large or its expressions too costly; set GRADFLOW_DERIVE_SECONDS to allow "
            "more)", file=file, field="derivation")

    previous, _active = _active, budget
    try:
        with alarm(seconds, error):
            yield budget
    finally:
        _active = previous


@contextlib.contextmanager
def stage(name: str):
    """Mark a stage of the derivation: named in the budget's message, and given a progress
    line when it takes longer than :data:`PROGRESS_AFTER` seconds."""
    budget = _active
    if budget is None:
        yield
        return
    outer, budget.stage = budget.stage, name
    start = time.monotonic()
    timer = threading.Timer(PROGRESS_AFTER, budget.say, (f"{name} ...",))
    timer.daemon = True
    if budget.progress:
        timer.start()
    try:
        yield
    finally:
        timer.cancel()
        elapsed = time.monotonic() - start
        if budget.progress and elapsed > PROGRESS_AFTER:
            budget.say(f"{name}: done in {elapsed:.1f} s")
        budget.stage = outer


def _is_terminal(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # no isatty, or a closed stream
        return False


def compile_seconds() -> float:
    """How long one compiler run may take: the limit, or what is left of the budget."""
    limit = seconds_from_environment("GRADFLOW_COMPILE_SECONDS", COMPILE_SECONDS)
    if _active is not None:
        limit = min(limit, max(_active.deadline - time.monotonic(), 0.1))
    return limit
