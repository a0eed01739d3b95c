"""The benchmarks of gradflow-codegen, each against a baseline measured in the same run.

    python benchmarks/run.py            (or: make bench)  ->  benchmarks/RESULTS.md

1. One unicycle pi_eps run (x* = (1, -1, pi), gamma = 1, eps = 0.1, T = 10, 50 RK4 substeps
   per interval: 5,000 RK4 steps), the whole call from Python, results included, against a
   hand-written numba RK4 of the same scheme, CasADi mapaccum (virtual machine and JIT),
   CasADi cvodes per interval and sympy + lambdify + scipy DOP853 per interval.
2. 2,000 such runs: simulate_batch on all cores against a serial loop of the numba reference.
3. Generation latency: cold `gradflow-gen` and a cache hit against a bare
   `python -c "import sympy, casadi, numpy"`.
4. Scaling over the nonholonomic-integrator family m = 2..6 (n = m(m+1)/2).
5. What each optimisation of the compiled loop buys (same generated C, other builds).

Timings are min / median / max over repeated runs; ratios use the medians. Single-threaded
sections run pinned to one core, and section 1 interleaves its implementations round by
round, so that every row sees the same machine.
"""

from __future__ import annotations

import ctypes
import datetime
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(HERE))

import baselines  # noqa: E402

from gradflow_codegen.codegen.files import c_sources  # noqa: E402
from gradflow_codegen.codegen.pipeline import generate, import_package  # noqa: E402
from gradflow_codegen.runtime.library import bind_library  # noqa: E402

OUT = HERE / "out"
UNICYCLE = ROOT / "models" / "unicycle_stabilize.yaml"
RUN = dict(x0=np.zeros(3), t0=0.0, t_final=10.0, eps=0.1, gamma=1.0, substeps=50)


def timed(function, repeat: int) -> list[float]:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return times


def spread(times: list[float], unit: float = 1e-3) -> str:
    return (f"{min(times) / unit:.3g} / {statistics.median(times) / unit:.3g} / "
            f"{max(times) / unit:.3g}")


def machine() -> str:
    cpu = platform.processor() or "?"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import casadi
    import numba
    import scipy
    import sympy
    return (f"{cpu}, {os.cpu_count()} cores, {platform.system()} {platform.release()}; "
            f"Python {platform.python_version()}, numpy {np.__version__}, sympy "
            f"{sympy.__version__}, casadi {casadi.__version__}, scipy {scipy.__version__}, "
            f"numba {numba.__version__}, {subprocess.run(['gcc', '--version'], capture_output=True, text=True).stdout.splitlines()[0]}")


def single_run(package, lines: list[str]) -> dict:
    args = (RUN["x0"], RUN["t0"], RUN["t_final"], RUN["eps"], RUN["gamma"], RUN["substeps"])

    def ours():
        return package.simulate(RUN["x0"], RUN["t0"], RUN["t_final"], mode="pi",
                                epsilon=RUN["eps"], gamma=RUN["gamma"],
                                substeps=RUN["substeps"])

    reference = ours().x
    samples = reference[::RUN["substeps"]]
    numba_run = baselines.numba_pi_rk4()
    mapaccum = baselines.casadi_mapaccum(package, RUN["substeps"])
    cvodes = baselines.casadi_cvodes_per_interval(package)
    by_hand = baselines.sympy_solve_ivp(matrix_form=True)
    by_hand_tuned = baselines.sympy_solve_ivp(matrix_form=False)
    mapaccum(*args)
    mapaccum(*args, jit=True)
    rows = [
        ("gradflow-codegen `simulate(mode=\"pi\")`", ours, 100, lambda: reference),
        ("numba scalar RK4, hand-written (baseline)", lambda: numba_run(*args), 100,
         lambda: numba_run(*args)[1]),
        ("CasADi `mapaccum`, virtual machine", lambda: mapaccum(*args), 20,
         lambda: mapaccum(*args)[1]),
        ("CasADi `mapaccum`, JIT-compiled (-O3)", lambda: mapaccum(*args, jit=True), 40,
         lambda: mapaccum(*args, jit=True)[1]),
        ("CasADi cvodes per interval", lambda: cvodes(*args), 1, lambda: cvodes(*args)[1]),
        ("sympy + lambdify + DOP853 per interval, `f(x) @ u`", lambda: by_hand(*args), 1,
         lambda: by_hand(*args)[1]),
        ("sympy + lambdify + DOP853 per interval, tuned rhs", lambda: by_hand_tuned(*args), 1,
         lambda: by_hand_tuned(*args)[1]),
    ]
    # Interleaved rounds: every implementation is timed once per round (fast ones as the mean
    # of `repeat` calls), so that all of them see the same machine conditions.
    times = {label: [] for label, *_ in rows}
    for _ in range(7):
        for label, function, repeat, _ in rows:
            times[label].append(sum(timed(function, repeat)) / repeat)
    results = {}
    for label, function, repeat, states in rows:
        x = states()  # every implementation returns the state at every step, x0 first
        results[label] = (times[label], np.max(np.abs(x[::RUN["substeps"]] - samples)))
    base = statistics.median(results["numba scalar RK4, hand-written (baseline)"][0])
    slow = statistics.median(results["sympy + lambdify + DOP853 per interval, `f(x) @ u`"][0])
    lines += ["## 1. One pi_eps run (5,000 RK4 steps)", "",
              "| implementation | time ms (min / median / max) | × numba | speed-up of ours | "
              "max |x - x_ours| at t_j |", "|---|---|---|---|---|"]
    ours_median = statistics.median(results[rows[0][0]][0])
    for label, (times, agreement) in results.items():
        median = statistics.median(times)
        lines.append(f"| {label} | {spread(times)} | {median / base:.2f} | "
                     f"{median / ours_median:.3g} | {agreement:.1e} |")
    lines.append("")
    return {"ours_vs_numba": ours_median / base, "sympy_vs_ours": slow / ours_median,
            "tuned_vs_ours": statistics.median(results[rows[-1][0]][0]) / ours_median,
            "numba_run": numba_run}


def batch(package, numba_run, lines: list[str]) -> dict:
    rng = np.random.default_rng(0)
    X0 = rng.normal(size=(2000, 3))
    args = (RUN["t0"], RUN["t_final"], RUN["eps"], RUN["gamma"], RUN["substeps"])

    def serial():
        return [numba_run(x0, *args)[1] for x0 in X0]

    def ours(threads):
        return package.simulate_batch(X0, RUN["t0"], RUN["t_final"], epsilon=RUN["eps"],
                                      gamma=RUN["gamma"], substeps=RUN["substeps"],
                                      threads=threads, controls=False)

    check = ours(None)
    agreement = max(np.max(np.abs(check.x[b] - numba_run(X0[b], *args)[1])) for b in range(0, 2000, 97))
    serial_times = timed(serial, 7)
    one = timed(lambda: ours(1), 7)
    every = timed(lambda: ours(None), 7)
    base = statistics.median(serial_times)
    lines += [f"## 2. 2,000 runs ({os.cpu_count()} cores; whole trajectories kept, controls dropped)", "",
              "| implementation | time s (min / median / max) | speed-up over the serial numba loop |",
              "|---|---|---|",
              f"| serial loop of the numba reference (baseline) | {spread(serial_times, 1)} | 1 |",
              f"| `simulate_batch(threads=1)` | {spread(one, 1)} | {base / statistics.median(one):.2f} |",
              f"| `simulate_batch()` (all cores) | {spread(every, 1)} | {base / statistics.median(every):.2f} |",
              "", f"Largest difference from the numba runs: {agreement:.1e}.", ""]
    return {"batch": base / statistics.median(every)}


def latency(lines: list[str]) -> dict:
    python = sys.executable
    script = shutil.which("gradflow-gen", path=str(Path(python).parent)) or "gradflow-gen"
    bare = timed(lambda: subprocess.run([python, "-c", "import sympy, casadi, numpy"], check=True), 7)

    def cold_runs() -> list[float]:
        cold = []
        for _ in range(5):
            folder = tempfile.mkdtemp(dir=OUT)
            start = time.perf_counter()
            subprocess.run([script, str(UNICYCLE), "-o", folder], check=True,
                           capture_output=True)
            cold.append(time.perf_counter() - start)
        return cold

    cold_one = cold_runs()  # this section runs pinned to one core: the C files one by one
    pinned(None)  # all cores: the C files compile side by side, as they do for a user
    cold = cold_runs()
    pinned({0})
    folder = tempfile.mkdtemp(dir=OUT)
    subprocess.run([script, str(UNICYCLE), "-o", folder], check=True, capture_output=True)
    hit = timed(lambda: subprocess.run([script, str(UNICYCLE), "-o", folder], check=True,
                                       capture_output=True), 7)
    base = statistics.median(bare)
    lines += ["## 3. Generation latency (`gradflow-gen models/unicycle_stabilize.yaml`)", "",
              "| what | time s (min / median / max) | × bare import |", "|---|---|---|",
              f"| `python -c \"import sympy, casadi, numpy\"` (baseline, one core) | {spread(bare, 1)} | 1 |",
              f"| cold generation (derive, CasADi C, gcc -O3), all cores | {spread(cold, 1)} | {statistics.median(cold) / base:.2f} |",
              f"| cold generation, one core (the three C files one after another) | {spread(cold_one, 1)} | {statistics.median(cold_one) / base:.2f} |",
              f"| unchanged model (cache hit, one core) | {spread(hit, 1)} | {statistics.median(hit) / base:.2f} |", ""]
    return {"cold": statistics.median(cold) / base, "hit": statistics.median(hit) / base}


def integrator_model(m: int) -> str:
    pairs = [(i, j) for i in range(1, m + 1) for j in range(i + 1, m + 1)]
    states = [f"x{i}" for i in range(1, m + 1)] + [f"x{i}_{j}" for i, j in pairs]
    fields = {}
    for k in range(1, m + 1):
        column = [("1" if i == k else "0") for i in range(1, m + 1)]
        for i, j in pairs:
            column.append(f"x{i}/2" if j == k else (f"-x{j}/2" if i == k else "0"))
        fields[f"f{k}"] = column
    lines = [f"name: nonholonomic_integrator_m{m}", f"states: [{', '.join(states)}]",
             "vector_fields:"]
    lines += [f"  {name}: [{', '.join(column)}]" for name, column in fields.items()]
    lines += [f"potential: {' + '.join(f'{s}**2' for s in states)}",
              "basis:", f"  fields: [{', '.join(fields)}]",
              f"  brackets: [{', '.join(f'[f{i}, f{j}]' for i, j in pairs)}]",
              f"  kappa: [{', '.join(str(k) for k in range(1, len(pairs) + 1))}]",
              "controller: {gamma: 1.0, epsilon: 0.1}",
              # one step size for the whole family: 8 kappa_max for the largest (m = 6)
              f"simulation: {{x0: [{', '.join(['0.5'] * len(states))}], t0: 0, t_final: 2, "
              "substeps: 120}"]
    return "\n".join(lines) + "\n"


def scaling(lines: list[str]) -> dict:
    python = sys.executable
    script = shutil.which("gradflow-gen", path=str(Path(python).parent)) or "gradflow-gen"
    table, per_step = [], {}
    for m in range(2, 7):
        n = m * (m + 1) // 2
        path = OUT / f"nonholonomic_integrator_m{m}.yaml"
        path.write_text(integrator_model(m))
        folder = tempfile.mkdtemp(dir=OUT)
        start = time.perf_counter()
        subprocess.run([script, str(path), "-o", folder], check=True, capture_output=True)
        seconds = time.perf_counter() - start
        package = import_package(Path(folder) / f"nonholonomic_integrator_m{m}")
        substeps = package.SIMULATION["substeps"]
        steps = int(round(2 / 0.1)) * substeps
        times = timed(lambda: package.simulate(keep="final"), 20)
        per_step[n] = statistics.median(times) / steps
        table.append((m, n, seconds, times, steps))
    lines += ["## 4. Scaling: nonholonomic integrators, all m(m-1)/2 pairs as brackets", "",
              "| m | n | generation s | time per RK4 step µs (median) | × n = 3 | (n/3)^3 |",
              "|---|---|---|---|---|---|"]
    for m, n, seconds, times, steps in table:
        lines.append(f"| {m} | {n} | {seconds:.2f} | {per_step[n] * 1e6:.3g} | "
                     f"{per_step[n] / per_step[3]:.3g} | {(n / 3) ** 3:.3g} |")
    ns = np.array(sorted(per_step))
    slope = np.polyfit(np.log(ns), np.log([per_step[n] for n in ns]), 1)[0]
    lines += ["", f"Fitted growth of the cost per step: n^{slope:.2f} (the target is at most n^3).", ""]
    return {"n15_generation": next(s for m, n, s, _, _ in table if n == 15), "slope": slope}


def optimisations(package_path: Path, lines: list[str]) -> None:
    """The same generated C under other builds, called through ctypes with keep=final."""
    name = package_path.name
    source = package_path / c_sources(name)[0]  # CasADi's code of the loop's functions
    x0, p, fault = np.zeros(3), np.array([1.0, -1.0, np.pi, 0.0]), np.empty(4)
    t, x, u = np.empty(1), np.empty((1, 3)), np.empty((1, 2))

    def loaded(library: Path):
        function = bind_library(ctypes.CDLL(str(library)), name)["simulate"]
        return lambda: function(x0=x0, t0=0.0, intervals=100, substeps=50, eps=0.1, gamma=1.0,
                                p=p, options=None, mode=0, keep=2, t_out=t, x_out=x,
                                u_out=u, t_samples=None, stretch=None, u_end=None,
                                used=None, fault=fault)

    def build(flags: list[str], path: Path, c_source: Path = source) -> Path:
        # the lane kernel (libm lanes here: the section times single runs) and the loops
        others = [package_path / unit for unit in c_sources(name)[1:]]
        subprocess.run(["gcc", *flags, "-fPIC", "-shared", "-std=c99", "-pthread",
                        f"-I{package_path}", str(c_source), *map(str, others), "-o",
                        str(path), "-lm"], check=True)
        return path

    variants = [("as generated: -O3, dither table, CSE", ["-O3"], source)]
    variants += [("-O2", ["-O2"], source), ("-O0", ["-O0"], source),
                 ("-O3, dithers from the formula at every stage", ["-O3", "-DGRADFLOW_DIRECT_DITHERS"], source)]
    # CSE off: the same model generated with CasADi's common-subexpression pass disabled.
    from gradflow_codegen.codegen.functions import build_functions
    from gradflow_codegen.codegen.render import render_sources
    from gradflow_codegen.derivation.derive import derive
    from gradflow_codegen.frontend.model import load_model
    derivation = derive(load_model(str(UNICYCLE)))
    plain = OUT / "no_cse"
    plain.mkdir(exist_ok=True)
    stem = c_sources(name)[0]
    (plain / stem).write_bytes(render_sources(derivation, build_functions(derivation, cse=False), "key")[stem])
    variants.append(("-O3, CasADi CSE off", ["-O3"], plain / stem))
    calls = [(label, loaded(build(flags, OUT / f"variant{index}.so", c_source)))
             for index, (label, flags, c_source) in enumerate(variants)]
    samples = {label: [] for label, _ in calls}
    for _ in range(15):  # interleaved rounds, as in section 1
        for label, call in calls:
            samples[label].append(sum(timed(call, 20)) / 20)
    results = list(samples.items())
    base = statistics.median(results[0][1])
    lines += ["## 5. What the loop's optimisations buy (unicycle, 5,000 steps, C only, final state)", "",
              "| build | time µs (min / median / max) | × as generated |", "|---|---|---|"]
    for label, times in results:
        lines.append(f"| {label} | {spread(times, 1e-6)} | {statistics.median(times) / base:.2f} |")
    lines += ["", "Every build computes a and sign(a) once per interval (the pi_eps definition) "
              "and each RK4 step as one straight-line CasADi function (`step_pi`); there is no "
              "allocation or Python call inside the loop.", ""]


def pinned(cpus: set[int] | None):
    """Run on one core (single-threaded sections: every implementation on the same core, as
    the cores of a virtual machine need not be equally fast), or on all of them again."""
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, cpus or set(range(os.cpu_count() or 1)))


def main() -> None:
    shutil.rmtree(OUT, ignore_errors=True)  # scratch space of the previous run
    OUT.mkdir()
    _, result = generate(str(UNICYCLE), OUT / "package")
    package = import_package(result.path)
    lines = ["# Benchmarks", "", f"Run by `make bench` on {datetime.date.today()}: {machine()}.",
             "", "Each time is min / median / max over repeated runs; ratios are of medians, "
             "measured side by side in this run.", ""]
    pinned({0})
    single = single_run(package, lines)
    pinned(None)
    many = batch(package, single["numba_run"], lines)
    pinned({0})
    generation = latency(lines)
    growth = scaling(lines)
    optimisations(result.path, lines)
    pinned(None)
    lines += ["## Targets", "",
              "| target | measured | met |", "|---|---|---|",
              f"| one run ≤ 1.0 × numba | {single['ours_vs_numba']:.2f} × | {single['ours_vs_numba'] <= 1.0} |",
              f"| one run ≥ 500 × faster than sympy + solve_ivp (`f(x) @ u`) | {single['sympy_vs_ours']:.0f} × (tuned rhs: {single['tuned_vs_ours']:.0f} ×) | {single['sympy_vs_ours'] >= 500} |",
              f"| 2,000 runs ≥ 1.7 × faster than serial numba | {many['batch']:.2f} × | {many['batch'] >= 1.7} |",
              f"| cold generation ≤ 6 × bare import (all cores) | {generation['cold']:.2f} × | {generation['cold'] <= 6} |",
              f"| cache hit ≤ 2 × bare import | {generation['hit']:.2f} × | {generation['hit'] <= 2} |",
              f"| n = 15 generates in < 10 s | {growth['n15_generation']:.2f} s | {growth['n15_generation'] < 10} |",
              f"| cost per step grows no faster than n^3 | n^{growth['slope']:.2f} | {growth['slope'] <= 3} |", ""]
    kept = _owned_by_others(HERE / "RESULTS.md")
    (HERE / "RESULTS.md").write_text("\n".join(lines) + ("\n" + kept if kept else ""))
    print("\n".join(lines))


def _owned_by_others(path: Path) -> str:
    """The sections of RESULTS.md that other scripts own (between their ``<!-- name:begin
    -->`` and ``<!-- name:end -->`` markers, benchmarks/sections.py), kept as they are when
    this script rewrites its own: a run of this script alone does not erase them."""
    if not path.exists():
        return ""
    text = path.read_text()
    first = text.find("<!-- ")
    while first != -1 and not text[first:].split("\n", 1)[0].endswith(":begin -->"):
        first = text.find("<!-- ", first + 1)
    return text[first:] if first != -1 else ""


if __name__ == "__main__":
    main()
