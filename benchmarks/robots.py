"""Section 8 of benchmarks/RESULTS.md: what the real-robot features cost and buy.

    python benchmarks/robots.py            (make bench runs it after run.py)

Each timing is a ratio to a baseline measured in the same run (medians of interleaved
rounds): classical solutions with error-controlled sub-steps against the pi_eps run of the
same model; a stacked evaluation of P over 10,000 states against a per-row loop; one tick of
the MuJoCo example (controller call and physics) against the physics step alone. And two
results that are not timings: the reach times with limits (local stretch against one global
slow-down) and the classical solutions' accuracy against DOP853.
"""

from __future__ import annotations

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

from gradflow_codegen.codegen.pipeline import generate, import_package  # noqa: E402

ROUNDS = 7


def interleaved(functions: dict, rounds: int = ROUNDS) -> dict:
    """Median seconds per call of each function, the functions taking turns each round."""
    times: dict = {name: [] for name in functions}
    for _ in range(rounds):
        for name, function in functions.items():
            start = time.perf_counter()
            function()
            times[name].append(time.perf_counter() - start)
    return {name: statistics.median(values) for name, values in times.items()}


def classical_accuracy(package, path: Path) -> float:
    """Largest error of the classical run at its sampling instants against DOP853."""
    from scipy.integrate import solve_ivp

    sys.path.insert(0, str(ROOT / "tests"))
    from reference import Reference

    from gradflow_codegen.derivation.derive import derive
    from gradflow_codegen.frontend.model import load_model

    model = load_model(str(path))
    reference = Reference(derive(model))
    trajectory = package.simulate(mode="classical")
    samples = trajectory.t[::model.simulation.substeps]

    def rhs(t, y):
        a = reference.coefficients(y, t, model.controller.gamma)
        return reference.fields(y, t) @ reference.law(a, t, model.controller.epsilon)

    exact = solve_ivp(rhs, (model.simulation.t0, samples[-1]),
                      np.asarray(model.simulation.x0, dtype=float), method="DOP853",
                      rtol=1e-11, atol=1e-13, t_eval=samples).y.T
    return float(np.max(np.abs(trajectory.x[::model.simulation.substeps] - exact)))


def reach_table(robots: dict) -> list[str]:
    """Reach times (0.05 of the target) under speed limits, speed and rate limits (jumps
    left), and both with the warp, against one global slow-down C meeting the same limits
    (C = max(max|u| / U, sqrt(max|du/dt| / A)) over the unlimited run, rates inside the
    intervals: the jumps at sampling instants cannot be met by any slow-down)."""
    from gradflow_codegen.analysis.feasibility import reach_time

    lines = ["| robot | speed limits | + rate limits (jumps left) | + rate limits, smooth | "
             "smooth, adaptive sampling | one global slow-down (C) | smooth / rates only |",
             "|---|---|---|---|---|---|---|"]
    for name, (package, limits, rates) in robots.items():
        horizon = 400.0
        fixed = {"sampling": "fixed"}  # every interval eps long, but in the adaptive column
        runs = {"speed": dict(limits=limits, rate_limits={}, smooth=False, **fixed),
                "rates": dict(limits=limits, rate_limits=rates, smooth=False, **fixed),
                "smooth": dict(limits=limits, rate_limits=rates, smooth=True, **fixed),
                "adaptive": dict(limits=limits, rate_limits=rates, smooth=True,
                                 sampling="adaptive")}
        done = {key: package.simulate(t_final=horizon, hold=0, **kw) for key, kw in runs.items()}
        reached = {key: reach_time(package, run) for key, run in done.items()}
        free = package.simulate(t_final=horizon / 10, limits={}, rate_limits={}, smooth=False,
                                hold=0, **fixed)
        substeps = package.SIMULATION["substeps"]
        inside = (np.arange(1, len(free.t)) % substeps) != 0
        slopes = np.abs(np.diff(free.u, axis=0))[inside] / np.diff(free.t)[inside, None]
        U = np.array([limits[c] for c in package.CONTROLS])
        A = np.array([rates[c] for c in package.CONTROLS])
        slow = float(max(1.0, np.max(np.max(np.abs(free.u), axis=0) / U),
                         np.sqrt(np.max(np.max(slopes, axis=0) / A))))
        slowed = package.simulate(slow_down=slow, hold=0, limits={}, rate_limits={}, **fixed,
                                  smooth=False, t_final=horizon * slow / 10)
        done["global"] = slowed

        def jump(key):  # the largest jump at a sampling instant, as a share of the limit
            return float(np.max(np.abs(done[key].jumps()) / U))

        lines.append(f"| {name} | {reached['speed']:.1f} s (jumps {jump('speed'):.2f} U) | "
                     f"{reached['rates']:.1f} s (jumps {jump('rates'):.2f} U) | "
                     f"{reached['smooth']:.1f} s (no jump) | {reached['adaptive']:.1f} s | "
                     f"{reach_time(package, slowed):.1f} s (C = {slow:.0f}; jumps "
                     f"{jump('global'):.2f} U) | {reached['smooth'] / reached['rates']:.2f} |")
    lines += ["", "A jump at a sampling instant is an unbounded rate: only the smooth column meets "
              "the rate limits everywhere. "
              "The prototype before it (unicycle): 14.7, 28.2 and 63.5 s, smooth / rates only "
              "2.25 with the sine warp; the car's estimate 17, 18.5 and 39 s. Here each interval "
              "takes the ramp of its warp that needs the least stretch, the stretch comes from "
              "tight bounds (a dense evaluation with a proven margin: the binding row reaches "
              "about 0.97 of its bound) and adaptive sampling chooses each interval's length "
              "(docs/method.md).", ""]
    return lines


def main() -> None:
    out = Path(tempfile.mkdtemp(prefix="gradflow-robots-"))
    lines = ["## 8. Real robots: limits, classical accuracy, stacks, degree 3, the MuJoCo loop", ""]
    unicycle_path = ROOT / "models" / "unicycle_stabilize.yaml"
    unicycle = import_package(generate(str(unicycle_path), out / "a")[1].path)

    medians = interleaved({
        "pi": lambda: unicycle.simulate(mode="pi", keep="final"),
        "classical": lambda: unicycle.simulate(mode="classical", keep="final")})
    error = classical_accuracy(unicycle, unicycle_path)
    lines += ["| unicycle, 3,000 steps | median | ratio |", "|---|---|---|",
              f"| pi_eps (fused RK4) | {medians['pi'] * 1e3:.2f} ms | 1 |",
              f"| classical (Dormand-Prince 5(4) sub-steps under error control) | "
              f"{medians['classical'] * 1e3:.2f} ms | {medians['classical'] / medians['pi']:.1f} |",
              "", f"Classical accuracy against DOP853 (rtol 1e-11) at the sampling instants: "
              f"{error:.2g} (fixed RK4 steps gave 1.4e-5 before).", ""]

    states = np.random.default_rng(1).standard_normal((10_000, 3))
    times = np.linspace(0, 5, 10_000)
    medians = interleaved({
        "rows": lambda: [unicycle.potential(x, t) for x, t in zip(states, times)],
        "stack": lambda: unicycle.potential(states, times)})
    lines += [f"P at 10,000 states: a per-row loop {medians['rows'] * 1e3:.1f} ms, one stacked "
              f"call (CasADi map) {medians['stack'] * 1e3:.2f} ms: "
              f"{medians['rows'] / medians['stack']:.0f} x faster.", ""]

    car_mujoco = import_package(generate(str(ROOT / "models" / "car_mujoco.yaml"),
                                         out / "m")[1].path)
    car_bounds = (tuple(car_mujoco.LIMITS.values()), tuple(car_mujoco.RATE_LIMITS.values()))
    lines += reach_table({
        "unicycle (eps 0.1, U = (1, 3), A = (2, 10))":
            (unicycle, {"f1": 1.0, "f2": 3.0}, {"f1": 2.0, "f2": 10.0}),
        f"car, L = 0.4, 0.2 m sideways (eps 0.1, U = {car_bounds[0]}, A = {car_bounds[1]})":
            (car_mujoco, car_mujoco.LIMITS, car_mujoco.RATE_LIMITS)})

    car = import_package(generate(str(ROOT / "models" / "car_stabilize.yaml"), out / "c")[1].path)
    settings = dict(t_final=10.0, substeps=100, epsilon=0.1, keep="final")
    medians = interleaved({"unicycle": lambda: unicycle.simulate(**settings),
                           "car": lambda: car.simulate(**settings)})
    per_state = (medians["car"] / 4) / (medians["unicycle"] / 3)
    generation = {}
    for name in ("unicycle_stabilize", "car_stabilize"):
        times = []
        for round_ in range(3):
            start = time.perf_counter()
            subprocess.run([sys.executable, "-m", "gradflow_codegen.cli",
                            str(ROOT / "models" / f"{name}.yaml"), "-o",
                            str(out / f"cold-{name}-{round_}")], check=True,
                           capture_output=True)
            times.append(time.perf_counter() - start)
        generation[name] = statistics.median(times)
    lines += [f"Degree 3: one car pi_eps run (10,000 RK4 steps) {medians['car'] * 1e3:.2f} ms "
              f"against the unicycle's {medians['unicycle'] * 1e3:.2f} ms: "
              f"{per_state:.2f} x per state (target <= 2). Cold generation "
              f"{generation['car_stabilize']:.2f} s against {generation['unicycle_stabilize']:.2f} s: "
              f"{generation['car_stabilize'] / generation['unicycle_stabilize']:.2f} x (target < 2).",
              ""]

    try:
        import mujoco
    except ImportError:
        lines += ["MuJoCo is not installed: the plant's timing is skipped.", ""]
    else:
        import importlib.util

        spec = importlib.util.spec_from_file_location("drive", ROOT / "examples" / "diffdrive" / "drive.py")
        drive = importlib.util.module_from_spec(spec)
        sys.modules["drive"] = drive
        spec.loader.exec_module(drive)
        diffdrive = import_package(generate(str(ROOT / "models" / "diffdrive.yaml"), out / "b")[1].path)
        model = mujoco.MjModel.from_xml_path(str(drive.MJCF))
        data = mujoco.MjData(model)
        controller = diffdrive.SampledController()
        wheels = diffdrive.actuator_matrix()
        ticks = 2_000
        state = {"k": 0}

        def with_controller():
            for _ in range(ticks):
                u = controller(drive.measure(data), state["k"] / drive.RATE)
                data.ctrl[:] = wheels @ u
                mujoco.mj_step(model, data, nstep=2)
                state["k"] += 1

        def physics_only():
            for _ in range(ticks):
                mujoco.mj_step(model, data, nstep=2)

        medians = interleaved({"physics": physics_only, "loop": with_controller}, rounds=5)
        lines += [f"The MuJoCo example at 500 Hz: one tick (measure, controller, wheel rates, "
                  f"two 1 ms physics steps) costs {medians['loop'] / ticks * 1e6:.0f} us, "
                  f"{medians['loop'] / medians['physics']:.1f} x the physics alone "
                  f"({medians['physics'] / ticks * 1e6:.0f} us); a 40 s run is "
                  f"{medians['loop'] / ticks * 20_000:.2f} s.", ""]
    print(replace_section("robots", "\n".join(lines)))


if __name__ == "__main__":
    main()
