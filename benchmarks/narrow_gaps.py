"""Section 11 of benchmarks/RESULTS.md: pass rates on the seeded narrow-gap maps.

    python benchmarks/narrow_gaps.py [MAPS]     (make bench runs it with 5 maps)

``gradflow_codegen.maps.narrow_gap_map``: 50 disks covering at most 15 % of a radius-10
workspace, gaps down to 0.3, a target anywhere free, 20 free starts per map. Two potentials,
each as the model file says it: the short-range barrier (the gradient flow, eps 0.05,
gamma 0.1) and the navigation function in log space with ``K: auto`` and the normalized
flow (eps 0.05, gamma 0.3). For each, the pi_eps runs (with safe sampling) and the exact
reference flow (mode gradient), to t = 200: how many reach the target (within 0.1 of it,
positions), how many enter an obstacle, and how many pi_eps runs miss a target their
reference flow reaches.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))

from sections import replace_section  # noqa: E402

from gradflow_codegen.codegen.pipeline import generate, import_package  # noqa: E402
from gradflow_codegen.maps import narrow_gap_map, unicycle_map_model  # noqa: E402
from gradflow_codegen.runtime.constants import COLLISION, OK  # noqa: E402

#: The two potentials as their model files say them: (potential, flow, K, gamma).
SETTINGS = {"barrier, gradient flow": ("barrier", "gradient", 5, 0.1),
            "navigation (log space, K: auto), normalized flow": ("navigation", "normalized",
                                                                 "auto", 0.3)}
T_FINAL = 200.0
REACHED = 0.1


def outcomes(package, scene) -> dict:
    """Per mode: reached (bool per start) and collided (bool per start)."""
    result = {}
    for mode in ("pi", "gradient"):
        batch = package.simulate_batch(scene.starts, mode=mode, keep="final",
                                       failures="keep", controls=False)
        final = np.linalg.norm(batch.x[:, -1, :2] - np.asarray(scene.target[:2]), axis=1)
        result[mode] = ((final < REACHED) & (batch.status == OK), batch.status == COLLISION)
    return result


def main(maps: int = 5) -> None:
    rows = []
    with tempfile.TemporaryDirectory() as scratch:
        for label, (potential, flow, K, gamma) in SETTINGS.items():
            totals = {"pi": [0, 0], "gradient": [0, 0]}
            misses, runs, started = 0, 0, time.perf_counter()
            for seed in range(maps):
                scene = narrow_gap_map(seed)
                name = f"gaps{seed}_{potential}"
                path = Path(scratch, f"{name}.yaml")
                path.write_text(unicycle_map_model(
                    name, scene.disks, scene.workspace_radius, potential=potential,
                    target=scene.target, x0=scene.starts[0], gamma=gamma, epsilon=0.05,
                    t_final=T_FINAL, K=K, flow=flow))
                package = import_package(generate(str(path), Path(scratch, "out"))[1].path)
                result = outcomes(package, scene)
                for mode, (reached, collided) in result.items():
                    totals[mode][0] += int(reached.sum())
                    totals[mode][1] += int(collided.sum())
                misses += int(np.sum(result["gradient"][0] & ~result["pi"][0]))
                runs += len(scene.starts)
            rows.append(f"| {label} | {totals['pi'][0]} / {runs} | {totals['pi'][1]} | "
                        f"{totals['gradient'][0]} / {runs} | {totals['gradient'][1]} | "
                        f"{misses} | {time.perf_counter() - started:.0f} s |")
            print(rows[-1], flush=True)
    body = ["## 11. Narrow-gap maps: pass rates of both potentials", "",
            f"`benchmarks/narrow_gaps.py`: {maps} seeded maps of "
            "`gradflow_codegen.maps.narrow_gap_map` (50 disks, at most 15 % cover, gaps down "
            "to 0.3, a target anywhere free), 20 free starts each, to t = 200; reached means "
            "within 0.1 of the target. pi_eps runs with safe sampling (each interval's reach "
            "toward every obstacle within half its distance); a run that enters an obstacle "
            "stops with the status `collision`.", "",
            "| potential and flow | pi_eps reached | pi_eps collisions | reference flow "
            "reached | flow collisions | pi_eps misses where the flow reaches | time |",
            "|---|---|---|---|---|---|---|", *rows, ""]
    print(replace_section("narrow_gaps", "\n".join(body)))


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 5)
