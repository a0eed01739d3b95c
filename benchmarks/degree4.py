"""Section 13 of benchmarks/RESULTS.md: what degree 4 costs, the car with a trailer against
the car (degree 3) measured in the same run.

    python benchmarks/degree4.py            (make bench runs it)

Ratios of medians: a cold generation (a fresh process: parse, derive, screen, CasADi, C
compile); one pi_eps run of the same number of RK4 steps (per step and per state); the
nominal run at each model's default substeps (the trailer's fastest tone needs 512 steps per
interval, the car's 96: per simulated second); the frequency screen of each basis and the
trailer's default search, each in a fresh process so that no cache helps.
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))

from robots import interleaved  # noqa: E402
from sections import replace_section  # noqa: E402

from gradflow_codegen.codegen.pipeline import generate, import_package  # noqa: E402
from gradflow_codegen.runtime.constants import fastest_tone  # noqa: E402

CAR, TRAILER = "car_stabilize", "car_trailer_park"
SCREEN = """
import ast, sys, time
from gradflow_codegen.derivation.frequencies import default_frequencies
from gradflow_codegen.derivation.screen import screen
from gradflow_codegen.frontend.basis_entries import Bracket
entries = tuple(Bracket(fields) for fields in ast.literal_eval(sys.argv[1]))
start = time.perf_counter()
kappa = default_frequencies(entries)
search = time.perf_counter() - start
start = time.perf_counter()
screen(entries, kappa, cached=False)
print(search, time.perf_counter() - start, kappa)
"""


def degree(entry) -> int:
    """The degree of a bracket entry as a package's BASIS names it (nested lists)."""
    return 1 + (degree(entry[1]) if isinstance(entry[1], list) else 1)


def cold_generation(name: str, out: Path, rounds: int = 3) -> float:
    times = []
    for round_ in range(rounds):
        start = time.perf_counter()
        subprocess.run([sys.executable, "-m", "gradflow_codegen.cli",
                        str(ROOT / "models" / f"{name}.yaml"), "-o",
                        str(out / f"cold-{name}-{round_}")], check=True, capture_output=True)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def screen_times(entries: str, rounds: int = 3) -> tuple[float, float, str]:
    """(default search, one screen) seconds, medians over fresh processes, and the kappa."""
    results = [subprocess.run([sys.executable, "-c", SCREEN, entries], check=True,
                              capture_output=True, text=True, cwd=ROOT).stdout.split(maxsplit=2)
               for _ in range(rounds)]
    return (statistics.median(float(r[0]) for r in results),
            statistics.median(float(r[1]) for r in results), results[0][2].strip())


def main() -> None:
    out = Path(tempfile.mkdtemp(prefix="gradflow-degree4-"))
    car = import_package(generate(str(ROOT / "models" / f"{CAR}.yaml"), out / "c")[1].path)
    trailer = import_package(generate(str(ROOT / "models" / f"{TRAILER}.yaml"),
                                      out / "t")[1].path)
    same = dict(t_final=10.0, substeps=100, epsilon=0.1, keep="final")
    fixed = interleaved({"car": lambda: car.simulate(**same),
                         "trailer": lambda: trailer.simulate(**same)})
    nominal = interleaved({"car": lambda: car.simulate(t_final=10.0, keep="final"),
                           "trailer": lambda: trailer.simulate(t_final=10.0, keep="final")})
    generation = {name: cold_generation(name, out) for name in (CAR, TRAILER)}
    car_screen = screen_times("[(0, 1), (0, 0, 1)]")
    trailer_screen = screen_times("[(0, 1), (0, 0, 1), (0, 0, 0, 1)]")
    steps = {"car": car.SIMULATION["substeps"], "trailer": trailer.SIMULATION["substeps"]}
    tones = {name: fastest_tone([degree(entry) for entry in package.BASIS["brackets"]],
                                package.BASIS["kappa"])
             for name, package in (("car", car), ("trailer", trailer))}
    per_step = fixed["trailer"] / fixed["car"]
    lines = [
        "## 13. Degree 4: the car with a trailer against the car", "",
        "| | car (degree 3) | car with a trailer (degree 4) | ratio |", "|---|---|---|---|",
        f"| cold generation (`gradflow-gen MODEL.yaml`) | {generation[CAR]:.2f} s | "
        f"{generation[TRAILER]:.2f} s | {generation[TRAILER] / generation[CAR]:.2f} |",
        f"| one pi_eps run, 10,000 RK4 steps | {fixed['car'] * 1e3:.2f} ms | "
        f"{fixed['trailer'] * 1e3:.2f} ms | {per_step:.2f} ({per_step * 4 / 5:.2f} per state) |",
        f"| 10 s at the default substeps ({steps['car']} and {steps['trailer']} per interval) | "
        f"{nominal['car'] * 1e3:.2f} ms | {nominal['trailer'] * 1e3:.2f} ms | "
        f"{nominal['trailer'] / nominal['car']:.2f} |",
        f"| the frequency screen of the default family | {car_screen[1] * 1e3:.0f} ms | "
        f"{trailer_screen[1] * 1e3:.0f} ms | {trailer_screen[1] / car_screen[1]:.0f} |",
        f"| the default search (kappa {car_screen[2]} and {trailer_screen[2]}) | "
        f"{car_screen[0] * 1e3:.0f} ms | {trailer_screen[0] * 1e3:.0f} ms | "
        f"{trailer_screen[0] / car_screen[0]:.0f} |", "",
        f"The trailer's fastest dither tone makes {tones['trailer']} periods per interval (the "
        f"car's {tones['car']}): at 16 RK4 steps per period its default is {steps['trailer']} "
        f"substeps, where the car's model gives {steps['car']}. "
        f"The default search is {100 * trailer_screen[0] / generation[TRAILER]:.0f} % of the "
        "trailer's cold generation.", ""]
    print(replace_section("degree4", "\n".join(lines) + "\n"))


if __name__ == "__main__":
    main()
