"""Section 10 of benchmarks/RESULTS.md: what a study costs over the runs it makes.

    python benchmarks/sweep.py              (make bench runs it)

1. The local engine against raw ``simulate_batch`` calls over the same grid points and
   initial states (``keep="samples"``, no controls: the cheapest call that makes the same
   runs): the metrics, the chunk files and the bookkeeping must cost under 10 %.
2. A 2-worker ``LocalCluster`` (``--scheduler local:2``) against the local engine on 200,000
   unicycle runs: Dask's task overhead, with chunks of 2,000 runs (about 0.15 s of work
   each, so that a task's ~2 ms of scheduling is ~1 %).
Ratios of medians of interleaved rounds measured in this run.
"""

from __future__ import annotations

import itertools
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))

from sections import replace_section  # noqa: E402

from gradflow_codegen.codegen.pipeline import generate_model, import_package  # noqa: E402
from gradflow_codegen.frontend.model import load_model  # noqa: E402
from gradflow_codegen.studies import engines, outputs  # noqa: E402
from gradflow_codegen.studies import sweep as studies  # noqa: E402
from gradflow_codegen.studies.grid import plan  # noqa: E402

MODEL = ROOT / "models" / "unicycle_stabilize.yaml"
#: Targets of the studies issue.
THROUGHPUT, CLUSTER = 0.9, 1.3


def run_study(study, package_path, engine) -> float:
    with tempfile.TemporaryDirectory() as scratch:
        outdir = Path(scratch)
        outputs.prepare_outdir(study, outdir)
        start = time.perf_counter()
        studies.execute(study, package_path, outdir, progress=False, engine_object=engine)
        return time.perf_counter() - start


def raw(package, study) -> float:
    start = time.perf_counter()
    for point in itertools.product(*study.grid.values()):
        settings = dict(zip(study.grid, point))
        package.simulate_batch(study.x0, keep="samples", controls=False, **settings)
    return time.perf_counter() - start


def main() -> None:
    model = load_model(str(MODEL))
    with tempfile.TemporaryDirectory() as build:
        package_path = str(generate_model(model, build).path)
        package = import_package(package_path)
        x0 = np.random.default_rng(0).uniform(-1, 1, (2000, 3))
        grid = {"epsilon": [0.05, 0.1, 0.2], "gamma": [0.5, 1.0, 2.0]}
        study = plan(model, grid, x0, chunk=2000)
        local = engines.LocalEngine()
        rounds = [(raw(package, study), run_study(study, package_path, local))
                  for _ in range(7)]
        raw_time = statistics.median(r for r, _ in rounds)
        sweep_time = statistics.median(s for _, s in rounds)
        throughput = raw_time / sweep_time

        big = plan(model, {"epsilon": list(np.linspace(0.05, 0.25, 10)),
                                   "gamma": list(np.linspace(0.5, 2.0, 10))},
                           np.random.default_rng(1).uniform(-1, 1, (2000, 3)), chunk=2000)
        cluster = engines.DaskEngine("local:2")
        try:
            run_study(plan(model, {"gamma": [1.0]}, x0[:10]), package_path, cluster)
            pairs = [(run_study(big, package_path, local), run_study(big, package_path, cluster))
                     for _ in range(3)]  # interleaved: a busy spell hits both alike
        finally:
            cluster.close()
        local_big = statistics.median(a for a, _ in pairs)
        dask_big = statistics.median(b for _, b in pairs)
    body = ["## 10. Studies: the sweep's engines", "",
            "`benchmarks/sweep.py`, unicycle_stabilize, t_final = "
            f"{model.simulation.t_final:g}, 50 "
            "substeps; medians of 7 (row 1) and 3 (row 2) interleaved rounds.", "",
            "| what | baseline | ratio |", "|---|---|---|",
            f"| local sweep, {study.runs:,} runs, against raw simulate_batch over the same "
            f"runs | {raw_time:.2f} s | throughput {throughput:.2f} × |",
            f"| 2-worker LocalCluster, {big.runs:,} runs, against the local engine | "
            f"{local_big:.1f} s | time {dask_big / local_big:.2f} × |", "",
            "| target | measured | met |", "|---|---|---|",
            f"| local throughput >= {THROUGHPUT} × raw simulate_batch | {throughput:.2f} × | "
            f"{throughput >= THROUGHPUT} |",
            f"| 200,000 runs on a 2-worker LocalCluster within {CLUSTER} × local | "
            f"{dask_big / local_big:.2f} × | {dask_big / local_big <= CLUSTER} |"]
    print(replace_section("sweep", "\n".join(body) + "\n"))


if __name__ == "__main__":
    main()
