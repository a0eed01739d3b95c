"""Batches and final-state runs against their peers, in CPU time (RESULTS.md section 15).

    python benchmarks/batches.py            (make bench runs it)

The unicycle pi_eps run of run.py (x* = (1, -1, pi), eps = 0.1, T = 10, 50 RK4 substeps:
5,000 RK4 steps), final states only, 2,000 runs:

- simulate_batch on one thread with each lane math (glibc's vector functions, libm lane by
  lane, one member at a time), and on every core;
- the serial loop of run.py's hand-written numba RK4 (the baseline), and its prange loop;
- JAX (jit + lax.scan, float64; jax.vmap for the batch) and diffrax (the RK4 tableau on
  StepTo's grid, per interval) when the bench extra installed them.

CPU time (time.process_time: every thread of the process) is what a busy machine does not
inflate; each figure is the median of rounds interleaved across the implementations. The
floor: what the step's 4 sin/cos pairs alone cost in the lane math (glibc's vector
functions where the machine has them), for 8 members at a time.
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(HERE))

import baselines  # noqa: E402
from sections import replace_section  # noqa: E402

from gradflow_codegen.codegen.compiler import find_compiler, vector_math_flags  # noqa: E402
from gradflow_codegen.codegen.pipeline import generate, import_package  # noqa: E402

UNICYCLE = ROOT / "models" / "unicycle_stabilize.yaml"
RUN = dict(t0=0.0, t_final=10.0, eps=0.1, gamma=1.0, substeps=50)
MEMBERS = 2000
ROUNDS = 5


def cpu(function) -> float:
    start = time.process_time()
    function()
    return time.process_time() - start


def numba_final():
    """The numba reference's final-state run, its batch as a user would write it (a prange
    loop of the scalar run), compiled once, and its serial loop."""
    import numba

    simulate = baselines.numba_pi_rk4_final()

    @numba.njit(parallel=True, cache=False)
    def many(X0, t0, intervals, substeps, eps, gamma, target):
        out = np.empty_like(X0)
        for b in numba.prange(X0.shape[0]):
            out[b] = simulate(X0[b], t0, intervals, substeps, eps, gamma, target)
        return out

    intervals = int(round((RUN["t_final"] - RUN["t0"]) / RUN["eps"]))

    def serial(X0):
        return np.array([simulate(x0, RUN["t0"], intervals, RUN["substeps"], RUN["eps"],
                                  RUN["gamma"], baselines.TARGET) for x0 in X0])

    def parallel(X0):
        return many(X0, RUN["t0"], intervals, RUN["substeps"], RUN["eps"], RUN["gamma"],
                    baselines.TARGET)

    parallel(np.zeros((2, 3)))
    return simulate, serial, parallel


def main() -> None:
    out = HERE / "out" / "batches"
    out.parent.mkdir(exist_ok=True)  # (run alone, before run.py made it)
    _, result = generate(str(UNICYCLE), out)
    package = import_package(result.path)
    X0 = np.random.default_rng(0).normal(size=(MEMBERS, 3))
    settings = dict(t_final=RUN["t_final"], epsilon=RUN["eps"], gamma=RUN["gamma"],
                    substeps=RUN["substeps"], keep="final", controls=False)
    best = package.lane_math("best")

    def ours(kind, threads):
        def run():
            package.lane_math(kind)
            return package.simulate_batch(X0, RUN["t0"], threads=threads, **settings).x[:, 0]
        return run

    simulate, serial, parallel = numba_final()
    rows = {f"`simulate_batch(threads=1)`, {best} lanes": ours("best", 1),
            "`simulate_batch(threads=1)`, libm lanes": ours("libm", 1),
            "`simulate_batch(threads=1)`, one member at a time": ours("none", 1),
            f"`simulate_batch()`, {best} lanes, {os.cpu_count()} threads": ours("best", None),
            "numba serial loop (baseline)": lambda: serial(X0),
            f"numba prange, {os.cpu_count()} threads": lambda: parallel(X0)}
    jax_rows = baselines.jax_pi_rk4(RUN)
    if jax_rows is not None:
        single_jax, vmapped = jax_rows
        rows["JAX jit + vmap (float64)"] = lambda: vmapped(X0)
    finals = {label: function() for label, function in rows.items()}
    package.lane_math("best")
    reference = finals["numba serial loop (baseline)"]
    times = {label: [] for label in rows}
    for _ in range(ROUNDS):
        for label, function in rows.items():
            times[label].append(cpu(function))
    package.lane_math("best")
    base = statistics.median(times["numba serial loop (baseline)"])
    floor = vector_floor(package)
    lines = [f"## 15. Final states of {MEMBERS:,} runs, CPU time (5,000 RK4 steps each)", "",
             f"CPU time of the process (every thread), median of {ROUNDS} interleaved rounds; "
             f"load average {os.getloadavg()[0]:.2f} when the section ran. The floor: the "
             f"step's 4 sin/cos pairs in the lane math alone ({best}), {floor * 1e3:.0f} ms "
             "for the batch.", "",
             "| implementation | CPU s (median) | speed-up over serial numba | × floor | "
             "max |x - x_numba| |", "|---|---|---|---|---|"]
    for label in rows:
        median = statistics.median(times[label])
        lines.append(f"| {label} | {median:.3f} | {base / median:.2f} | "
                     f"{median / floor:.1f} | {np.max(np.abs(finals[label] - reference)):.1e} |")
    one = statistics.median(times[f"`simulate_batch(threads=1)`, {best} lanes"])
    every = statistics.median(times[f"`simulate_batch()`, {best} lanes, {os.cpu_count()} threads"])
    lines += ["", "| target | measured | met |", "|---|---|---|",
              f"| one thread ≥ 5 × faster than serial numba | {base / one:.2f} × | "
              f"{base / one >= 5} |"]
    if jax_rows is not None:
        jax = statistics.median(times["JAX jit + vmap (float64)"])
        lines.append(f"| all cores ≥ 3 × faster than jax.vmap | {jax / every:.2f} × | "
                     f"{jax / every >= 3} |")
    else:
        lines.append("| all cores ≥ 3 × faster than jax.vmap | JAX not installed (pip install "
                     "'.[bench]') | - |")
    lines += [""] + single_lines(package, simulate, jax_rows[0] if jax_rows else None)
    lines += [""] + wrapper_lines(package)
    lines += [""] + start_lines()
    figure({label: statistics.median(values) for label, values in times.items()}, floor)
    lines += ["", "Figure: docs/figures/batches.png."]
    print(replace_section("batches", "\n".join(lines) + "\n\n"))


def figure(medians: dict, floor: float) -> None:
    """docs/figures/batches.png: each implementation's CPU time, with the floor marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = [label.replace("`", "") for label in medians]
    fig, ax = plt.subplots(figsize=(8, 3.6))
    ax.barh(labels, list(medians.values()), color=["C0" if "simulate_batch" in label
                                                    else "C7" for label in labels])
    ax.axvline(floor, color="C3", linestyle="--", label="floor: the sin/cos alone")
    ax.invert_yaxis()
    ax.set_xlabel(f"CPU seconds for {MEMBERS:,} unicycle runs (5,000 RK4 steps each)")
    ax.legend(loc="upper right")
    fig.tight_layout()
    fig.savefig(ROOT / "docs" / "figures" / "batches.png", dpi=90)
    plt.close(fig)


def one_core_rounds(rows: dict, calls: int, rounds: int = 15) -> dict:
    """CPU seconds per call of each row's function, pinned to one core, over interleaved
    rounds of ``calls`` calls: {label: [seconds per call, one per round]}."""
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {0})
    times = {label: [] for label in rows}
    for _ in range(rounds):
        for label, function in rows.items():
            times[label].append(cpu(lambda: [function() for _ in range(calls)]) / calls)
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, set(range(os.cpu_count() or 1)))
    return times


def single_lines(package, simulate, jax_single) -> list[str]:
    """One final-state run (pinned to one core, CPU time, interleaved rounds of 50 calls):
    simulate(keep="final", controls=False) against numba's (``simulate``, compiled), JAX's
    and diffrax's."""
    intervals = int(round((RUN["t_final"] - RUN["t0"]) / RUN["eps"]))
    x0 = np.zeros(3)
    rows = {"`simulate(keep=\"final\", controls=False)`": lambda: package.simulate(
                x0, RUN["t0"], RUN["t_final"], epsilon=RUN["eps"], gamma=RUN["gamma"],
                substeps=RUN["substeps"], keep="final", controls=False),
            "numba (baseline)": lambda: simulate(x0, RUN["t0"], intervals, RUN["substeps"],
                                                 RUN["eps"], RUN["gamma"], baselines.TARGET)}
    if jax_single is not None:
        rows["JAX jit + lax.scan (float64)"] = lambda: jax_single(x0)
    diffrax_single = baselines.diffrax_pi_rk4(RUN)
    if diffrax_single is not None:
        rows["diffrax (RK4 tableau, StepTo, float64)"] = lambda: diffrax_single(x0)
    times = one_core_rounds(rows, 50)
    base = statistics.median(times["numba (baseline)"])
    lines = ["| one final-state run (one core, CPU) | µs (median) | × numba |", "|---|---|---|"]
    for label, values in times.items():
        lines.append(f"| {label} | {statistics.median(values) * 1e6:.0f} | "
                     f"{statistics.median(values) / base:.2f} |")
    ours = statistics.median(times[next(iter(rows))]) / base
    lines.append(f"| target: ≤ 0.6 × numba | {ours:.2f} × | {ours <= 0.6} |")
    return lines


def wrapper_lines(package) -> list[str]:
    """simulate()'s fixed cost: a one-interval final-state run (50 RK4 steps) against the
    same C call made directly with its arguments prepared (CPU time, one core, interleaved
    rounds of 2,000 calls): what the Python around the C loop adds per call."""
    from gradflow_codegen.runtime import simulation

    runtime = package._RUNTIME
    x0 = np.array([0.1, 0.2, 0.3])
    run = simulation.settings(runtime, t0=None, t_final=RUN["eps"], epsilon=RUN["eps"],
                              gamma=None, substeps=None, mode="pi", keep="final", params=None,
                              bounds=simulation.NO_BOUNDS, slow_down=None)
    memory, address = run.block.fresh(x0)  # (kept alive: the C call writes into it)
    plan = runtime.c["simulate"].plan(t0=run.t0, intervals=run.intervals,
                                      substeps=run.substeps, eps=run.epsilon,
                                      gamma=run.gamma, p=run.p, options=run.structure,
                                      mode=0, keep=2)
    offsets = run.block.offsets(controls=False)
    values = list(plan._template)
    for index, name in plan._slots:
        values[index] = 0 if offsets[name] is None else address + offsets[name]
    c = plan._c
    rows = {"C call alone (baseline)": lambda: c(*values),
            "`simulate(x0, t_final=eps, keep=\"final\", controls=False)`": lambda:
                package.simulate(x0, t_final=RUN["eps"], epsilon=RUN["eps"], keep="final",
                                 controls=False)}
    times = one_core_rounds(rows, 2000)
    base, full = (statistics.median(values) * 1e6 for values in times.values())
    return ["| simulate()'s fixed cost (one core, CPU) | µs (median) |", "|---|---|",
            f"| the C call alone, one interval (baseline) | {base:.1f} |",
            f"| `simulate()` of the same run | {full:.1f} |",
            f"| fixed cost: the Python around the C loop (target ≤ 10 µs) | {full - base:.1f} "
            f"({full / base:.2f} × the call; met: {full - base <= 10}) |"]


def start_lines() -> list[str]:
    """A fresh process's cache-hit compile_model and first run against importing the
    package directly (wall time of whole processes, interleaved rounds)."""
    cache = HERE / "out" / "start-cache"
    env = {**os.environ, "GRADFLOW_CACHE": str(cache)}
    hit = (f"import gradflow_codegen as g; g.compile_model({str(UNICYCLE)!r})"
           ".simulate(keep='final')")
    subprocess.run([sys.executable, "-c", hit], check=True, env=env)  # build it once
    folder = next(cache.glob("*/unicycle_stabilize"))
    direct = (f"import sys; sys.path.insert(0, {str(folder.parent)!r}); "
              "import unicycle_stabilize as m; m.simulate(keep='final')")
    times = {"direct": [], "hit": []}
    for _ in range(7):
        for label, script in (("direct", direct), ("hit", hit)):
            start = time.perf_counter()
            subprocess.run([sys.executable, "-c", script], check=True, env=env)
            times[label].append(time.perf_counter() - start)
    ratio = statistics.median(times["hit"]) / statistics.median(times["direct"])
    return ["| start of a fresh process (wall, median of 7) | s |", "|---|---|",
            f"| import the generated package, first run (baseline) | "
            f"{statistics.median(times['direct']):.3f} |",
            f"| `compile_model` cache hit, first run | {statistics.median(times['hit']):.3f} "
            f"({ratio:.2f} ×; target ≤ 1.3 ×: {ratio <= 1.3}) |"]


def vector_floor(package) -> float:
    """CPU seconds of the batch's sin and cos alone: one 8-lane sin and one 8-lane cos per
    RK4 stage and lane group (the unicycle's step has 4 of each), timed in C through the
    package's own lane math (benchmarks/lane_floor.c)."""
    folder = Path(package.__file__).parent
    program = HERE / "out" / "lane_floor"
    vector = vector_math_flags(find_compiler())
    subprocess.run([find_compiler(), "-O2", "-march=native", "-std=c99", f"-I{folder}",
                    *vector[0],
                    str(HERE / "lane_floor.c"), "-o", str(program), *vector[1], "-lm"],
                   check=True)
    seconds = subprocess.run([str(program)], check=True, capture_output=True,
                             text=True).stdout.split()[1]  # (kind, seconds, checksum)
    groups = -(-MEMBERS // 8)
    return float(seconds) * groups * 5000 * 4


if __name__ == "__main__":
    main()
