"""Section 9 of benchmarks/RESULTS.md: generation and run cost against the map's size.

    python benchmarks/obstacles.py          (make bench runs it)

The issue's scenario: the unicycle among N random disks (radius 0.2-0.5, gaps >= 0.6, in a
workspace sized so that they cover about 5 %), the navigation function with K = 5 and the
barrier potential. Each generation runs in a fresh process (``gradflow-gen MODEL -o DIR``)
so that its peak memory is its own: the largest resident set of the tool and of the
compiler it started. Timings are ratios to the 10-disk model of the same kind in this run;
the exponents are least-squares fits of log(cost) on log(N).
"""

from __future__ import annotations

import math
import resource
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

from sections import replace_section  # noqa: E402

from gradflow_codegen.codegen.pipeline import import_package  # noqa: E402
from gradflow_codegen.maps import (free_starts, random_disks,  # noqa: E402
                                           unicycle_map_model)

SIZES = (10, 50, 200, 1000)
KINDS = ("navigation", "barrier")
#: Targets of the clutter issue.
SECONDS_200, SECONDS_1000, PEAK_MB, EXPONENT = 10.0, 60.0, 1024.0, 1.15


def workspace_radius(count: int) -> float:
    """A workspace in which ``count`` disks of mean radius 0.35 cover about 5 %."""
    return max(10.0, math.sqrt(count * 0.35 ** 2 / 0.05))


def generate(path: Path, outdir: Path) -> tuple[float, float]:
    """Wall seconds and peak resident MB (tool or compiler) of one cold generation."""
    script = ("import resource, subprocess, sys, time; start = time.perf_counter(); "
              "code = subprocess.call([sys.executable, '-m', 'gradflow_codegen.cli', "
              f"{str(path)!r}, '-o', {str(outdir)!r}], stdout=subprocess.DEVNULL); "
              "print(time.perf_counter() - start, "
              "resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss); sys.exit(code)")
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                            check=True, cwd=ROOT)
    seconds, peak_kb = result.stdout.split()
    return float(seconds), float(peak_kb) / 1024


def run_cost(package, count: int) -> float:
    """Median seconds of one 5,000-step pi_eps run (100 intervals of 50 substeps); NaN when
    the potential overflows at x0 (the navigation function's product of N + 1 obstacle
    functions does on large maps: one reason for the barrier)."""
    x0 = free_starts(1, random_disks(count, count, workspace_radius(count)), 1,
                     workspace_radius(count))[0]
    times = []
    for _ in range(7):
        start = time.perf_counter()
        try:
            package.simulate(x0, t_final=100 * package.EPSILON, substeps=50)
        except package.SimulationError:
            return math.nan
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def exponent(sizes, values) -> float:
    """The fitted exponent over the finite values (NaN with fewer than two)."""
    finite = [(size, value) for size, value in zip(sizes, values) if np.isfinite(value)]
    if len(finite) < 2:
        return math.nan
    return float(np.polyfit(*np.log(np.array(finite)).T, 1)[0])


def main() -> None:
    rows, fits = [], {}
    with tempfile.TemporaryDirectory() as scratch:
        scratch = Path(scratch)
        for kind in KINDS:
            measured = {}
            for count in SIZES:
                radius = workspace_radius(count)
                name = f"map_{kind}_{count}"
                path = scratch / f"{name}.yaml"
                path.write_text(unicycle_map_model(
                    name, random_disks(count, count, radius, radii=(0.2, 0.5)), radius,
                    potential=kind))
                seconds, peak = generate(path, scratch / "out")
                folder = scratch / "out" / name
                c_bytes = sum(f.stat().st_size for f in folder.glob("*.c"))
                step = run_cost(import_package(folder), count)
                measured[count] = (seconds, peak, c_bytes, step)
                print(f"{kind} {count}: {seconds:.1f} s, {peak:.0f} MB, {c_bytes / 1e6:.2f} MB "
                      f"of C, {step * 1e3:.2f} ms per run", flush=True)
            base = measured[SIZES[0]]
            for count in SIZES:
                seconds, peak, c_bytes, step = measured[count]
                run = f"{step / base[3]:.2f} ×" if np.isfinite(step) else "P overflows at x0"
                rows.append(f"| {kind} | {count} | {seconds / base[0]:.2f} × ({seconds:.1f} s) "
                            f"| {peak:.0f} MB | {c_bytes / base[2]:.1f} × "
                            f"({c_bytes / 1e6:.2f} MB) | {run} |")
            fits[kind] = (exponent(SIZES, [measured[c][2] for c in SIZES]),
                          exponent(SIZES, [measured[c][3] for c in SIZES]),
                          measured[200][0], measured[1000][0],
                          max(measured[c][1] for c in SIZES))
    body = ["## 9. Cluttered maps: generation and run cost against the number of disks", "",
            "The unicycle among N random disks (`benchmarks/obstacles.py`): cold "
            "`gradflow-gen` in a fresh process (its peak memory includes the compiler's), "
            "the C files' size and one 5,000-step pi_eps run, as ratios to the 10-disk map "
            "of the same kind measured in the same run.", "",
            "| potential | disks | generation | peak memory | C size | one run |",
            "|---|---|---|---|---|---|", *rows, "",
            "| target | navigation | barrier | met |", "|---|---|---|---|"]
    checks = [
        ("200 disks generate in < 10 s", lambda f: f"{f[2]:.1f} s", lambda f: f[2] < SECONDS_200),
        ("1,000 disks generate in < 60 s", lambda f: f"{f[3]:.1f} s",
         lambda f: f[3] < SECONDS_1000),
        ("peak memory < 1 GB", lambda f: f"{f[4]:.0f} MB", lambda f: f[4] < PEAK_MB),
        ("C size exponent <= 1.15", lambda f: f"N^{f[0]:.2f}", lambda f: f[0] <= EXPONENT),
        ("per-run cost exponent <= 1.15 (finite runs)", lambda f: f"N^{f[1]:.2f}",
         lambda f: not f[1] > EXPONENT),
    ]
    for label, shown, met in checks:
        body.append(f"| {label} | {shown(fits['navigation'])} | {shown(fits['barrier'])} | "
                    f"{met(fits['navigation']) and met(fits['barrier'])} |")
    print(replace_section("obstacles", "\n".join(body) + "\n"))


if __name__ == "__main__":
    main()
