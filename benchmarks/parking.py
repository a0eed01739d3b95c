"""Section 14 of benchmarks/RESULTS.md: parking under real limits against what a robotics
engineer would use instead, and benchmarks/parking.png (the paths).

    python benchmarks/parking.py            (make bench runs it)

The same kinematic tasks, the same speed limits U and rate limits A for every controller:

- ours, fixed and adaptive sampling: the generated package's pi_eps law with the limits,
  rate limits and warp (smooth controls), simulated by ``simulate`` (the kinematic model,
  RK4 at the package's substeps); compute per tick is the ``SampledController`` (the C the
  firmware links) called at 500 Hz along that run, through Python;
- a nonlinear MPC written with CasADi's Opti and IPOPT: 10 Hz, a horizon of 3 s (unicycle)
  or 6 s (car, truck), multiple shooting with one RK4 step per 0.1 s, the box |u| <= U and
  |u_k - u_(k-1)| <= A 0.1 (the applied control included), cost sum |x - x*|^2 (angles as
  2 - 2 cos) + 0.01 |u|^2 plus 10 times the terminal error, warm-started from the shifted
  previous solution; the plant is the same kinematic model integrated with RK4 at 1 ms under
  each held control;
- the Astolfi/Aicardi polar law for the unicycle (k_rho = 1, k_alpha = 3, k_beta = -1.5 in
  the goal frame, driving backwards when the goal is behind), clipped to U and rate-limited
  to A at 100 Hz.

Reported: the simulated time until within 5 cm and 0.05 rad (every heading) of the target,
the path length of the (first) position, max |u|/U and max |du/dt|/A (differences between
consecutive controls, sampling instants included), and the compute per control tick
(median, max; Python calls, the CPU time of this machine).
"""

from __future__ import annotations

import math
import statistics
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))

from sections import replace_section  # noqa: E402

from gradflow_codegen.analysis import feasibility  # noqa: E402
from gradflow_codegen.codegen.pipeline import generate, import_package  # noqa: E402

FIGURE = HERE / "parking.png"
#: Within this of the target position (m) and of every heading (rad): parked.
PARKED = (0.05, 0.05)
#: The longest run of any controller (simulated seconds; the NMPC's, which solves an NLP
#: per 0.1 s, is cut at NMPC_HORIZON).
HORIZON = 200.0
NMPC_HORIZON = 60.0
#: |phi| <= this in the NMPC of the cars (rad; the knuckles' range in car.xml).
STEERING_LOCK = 0.6
CONTROLLER_RATE = 500  # Hz, our controller's tick when its compute is timed


@dataclass(frozen=True)
class Task:
    name: str
    model: str                 # the package that has the kinematics (and our law)
    x0: tuple
    params: dict | None        # the target, as the model's parameters
    limits: dict
    rate_limits: dict
    horizon: float = 3.0       # the NMPC's horizon, s
    headings: tuple = (2,)     # the states PARKED holds to 0.05 rad


@dataclass
class Result:
    time: float                # to PARKED
    path: float                # m
    speed: float               # max |u| / U
    rate: float                # max |du/dt| / A
    tick: tuple                # compute per tick: median, max (ms)
    t: np.ndarray
    x: np.ndarray


def tasks() -> list[Task]:
    car = import_package(generate(str(ROOT / "models" / "car_mujoco.yaml"), ROOT / "build" /
                                  "parking")[1].path)
    truck = import_package(generate(str(ROOT / "models" / "truck_trailer.yaml"), ROOT /
                                    "build" / "parking")[1].path)
    unicycle = {"limits": {"f1": 1.0, "f2": 3.0}, "rate_limits": {"f1": 2.0, "f2": 10.0}}
    return [
        Task("unicycle (0,0,0) -> (1,-1,pi)", "unicycle_stabilize", (0, 0, 0), None,
             **unicycle),
        Task("unicycle 0.3 m sideways", "unicycle_stabilize", (0, 0.3, 0),
             {"xs1": 0, "xs2": 0, "xs3": 0}, **unicycle),
        Task("car 0.2 m sideways", "car_mujoco", (0, 0, 0, 0), None, car.LIMITS,
             car.RATE_LIMITS, horizon=6.0),
        Task("truck + trailer 0.3 m sideways", "truck_trailer", (0, 0, 0, 0, 0), None,
             truck.LIMITS, truck.RATE_LIMITS, horizon=6.0, headings=(2, 4)),
    ]


def package_of(name: str):
    return import_package(generate(str(ROOT / "models" / f"{name}.yaml"), ROOT / "build" /
                                   "parking")[1].path)


def target_of(package, params) -> np.ndarray:
    return np.asarray(package.target(0.0, params=params), dtype=float).ravel()


def angle_indices(package) -> list[int]:
    """The states the model declares periodic (its cost wraps them)."""
    return [package.STATES.index(name) for name in package.ANGLES]


def parked_time(t, x, target, headings) -> float:
    return feasibility.parked_time(t, x, target, headings, *PARKED)


def summary(t, x, u, task, package, target, ticks) -> Result:
    U = np.array([task.limits[c] for c in package.CONTROLS])
    A = np.array([task.rate_limits[c] for c in package.CONTROLS])
    done = parked_time(t, x, target, list(task.headings))
    keep = t <= (done if math.isfinite(done) else t[-1]) + 1e-9
    rates = np.abs(np.diff(u[keep], axis=0)) / np.diff(t[keep])[:, None]
    return Result(done, float(np.sum(np.hypot(*np.diff(x[keep, :2], axis=0).T))),
                  float(np.max(np.abs(u[keep]) / U)), float(np.max(rates / A)),
                  (statistics.median(ticks) * 1e3, max(ticks) * 1e3), t, x)


def ours(task: Task, sampling: str) -> Result:
    package = package_of(task.model)
    target = target_of(package, task.params)
    settings = {"limits": task.limits, "rate_limits": task.rate_limits, "smooth": True,
                "hold": 0, "sampling": sampling, "params": task.params}
    run = package.simulate(task.x0, 0.0, HORIZON, **settings)
    done = parked_time(run.t, run.x, target, list(task.headings))
    # the controller's compute per tick, at 500 Hz along the run, to the parking time
    controller = package.SampledController(task.params, limits=task.limits,
                                           rate_limits=task.rate_limits, smooth=True, hold=0,
                                           sampling=sampling)
    end = min(done if math.isfinite(done) else HORIZON, 60.0)
    times = np.arange(0.0, end, 1.0 / CONTROLLER_RATE)
    states = np.array([np.interp(times, run.t, run.x[:, k])
                       for k in range(len(package.STATES))]).T
    ticks = []
    for t, x in zip(times, states):
        start = time.perf_counter()
        controller(x, t)
        ticks.append(time.perf_counter() - start)
    return summary(run.t, run.x, run.u, task, package, target, ticks)


def rk4(f, x, u, h):
    k1 = f(x, u)
    k2 = f(x + h / 2 * k1, u)
    k3 = f(x + h / 2 * k2, u)
    k4 = f(x + h * k3, u)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def plant_field(package, params):
    """f(x) u of the model at these parameters, in numpy (the kinematic plant)."""
    p = np.array([dict(package.PARAMETERS, **(params or {}))[k] for k in package.PARAMETERS])

    def field(x, u):
        return np.asarray(package.vector_fields(x, 0.0, params=dict(zip(package.PARAMETERS, p))),
                          dtype=float) @ u
    return field


def nmpc(task: Task) -> Result:
    """The CasADi Opti + IPOPT NMPC of the module docstring, in closed loop."""
    import casadi as ca

    package = package_of(task.model)
    n, m = len(package.STATES), len(package.CONTROLS)
    target = target_of(package, task.params)
    angles = sorted(set(angle_indices(package)) | set(task.headings))
    U = np.array([task.limits[c] for c in package.CONTROLS])
    A = np.array([task.rate_limits[c] for c in package.CONTROLS])
    dt, N = 0.1, int(round(task.horizon / 0.1))
    # the model's vector fields as the package serialized them (differentiable CasADi)
    fields = ca.Function.load(str(Path(package.__file__).parent / "functions" /
                                  "vector_fields.casadi"))
    p_values = [dict(package.PARAMETERS, **(task.params or {}))[k] for k in package.PARAMETERS]

    def f(x, u):
        return ca.mtimes(fields(x, 0.0, ca.DM(p_values)), u)

    opti = ca.Opti()
    X, Uv = opti.variable(n, N + 1), opti.variable(m, N)
    x_now, u_before = opti.parameter(n), opti.parameter(m)

    def error(x):  # the squared distance to the target, angles as 2 - 2 cos
        return sum((x[k] - target[k]) ** 2 if k not in angles else
                   2 - 2 * ca.cos(x[k] - target[k]) for k in range(n))

    cost = 0
    opti.subject_to(X[:, 0] == x_now)
    for k in range(N):
        x, u = X[:, k], Uv[:, k]
        k1 = f(x, u); k2 = f(x + dt / 2 * k1, u); k3 = f(x + dt / 2 * k2, u)
        k4 = f(x + dt * k3, u)
        opti.subject_to(X[:, k + 1] == x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4))
        opti.subject_to(opti.bounded(-U, u, U))
        if "phi" in package.STATES:  # the steering lock of the MuJoCo cars
            opti.subject_to(opti.bounded(-STEERING_LOCK, X[package.STATES.index("phi"), k + 1],
                                         STEERING_LOCK))
        previous = u_before if k == 0 else Uv[:, k - 1]
        opti.subject_to(opti.bounded(-A * dt, u - previous, A * dt))
        cost += error(X[:, k + 1]) + 1e-3 * ca.sumsqr(u)
    cost += 100 * error(X[:, N])
    opti.minimize(cost)
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "max_iter": 200,
                                                 "sb": "yes"})
    field = plant_field(package, task.params)
    x, u_applied = np.array(task.x0, dtype=float), np.zeros(m)
    times, states, controls, ticks = [0.0], [x.copy()], [u_applied.copy()], []
    # a first guess off the saddle at rest (zero controls are stationary for a sideways
    # goal): a forward-backward wiggle with steering, its states integrated (feasible)
    phase = np.linspace(0, 2 * np.pi, N, endpoint=False)
    guess_u = 0.5 * U[:, None] * np.vstack([np.sin(phase), *(np.cos(phase),) * (m - 1)])
    guess_x = np.empty((n, N + 1))
    guess_x[:, 0] = x
    for k in range(N):
        guess_x[:, k + 1] = rk4(field, guess_x[:, k], guess_u[:, k], dt)
    t = 0.0
    while t < NMPC_HORIZON:
        opti.set_value(x_now, x)
        opti.set_value(u_before, u_applied)
        opti.set_initial(X, guess_x)
        opti.set_initial(Uv, guess_u)
        start = time.perf_counter()
        try:
            solution = opti.solve()
            plan_x, plan_u = solution.value(X), solution.value(Uv)
        except RuntimeError:  # not converged: take the iterate IPOPT ended with
            plan_x, plan_u = opti.debug.value(X), opti.debug.value(Uv)
        ticks.append(time.perf_counter() - start)
        plan_u = np.reshape(plan_u, (m, N))
        u_applied = np.clip(plan_u[:, 0], u_applied - A * dt, u_applied + A * dt)
        u_applied = np.clip(u_applied, -U, U)
        for _ in range(100):  # the plant: RK4 at 1 ms under the held control
            x = rk4(field, x, u_applied, dt / 100)
        t += dt
        times.append(t)
        states.append(x.copy())
        controls.append(u_applied.copy())
        guess_x = np.hstack([np.reshape(plan_x, (n, N + 1))[:, 1:],
                             np.reshape(plan_x, (n, N + 1))[:, -1:]])
        guess_u = np.hstack([plan_u[:, 1:], plan_u[:, -1:]])
        if parked_time(np.array(times[-1:]), np.array(states[-1:]), target,
                       list(task.headings)) < math.inf:
            break
    return summary(np.array(times), np.array(states), np.array(controls), task, package,
                   target, ticks)


def polar(task: Task) -> Result:
    """The Astolfi/Aicardi polar law for the unicycle, clipped and rate-limited at 100 Hz."""
    package = package_of(task.model)
    target = target_of(package, task.params)
    U = np.array([task.limits[c] for c in package.CONTROLS])
    A = np.array([task.rate_limits[c] for c in package.CONTROLS])
    field = plant_field(package, task.params)
    k_rho, k_alpha, k_beta, dt = 1.0, 3.0, -1.5, 0.01
    x, u = np.array(task.x0, dtype=float), np.zeros(2)
    times, states, controls, ticks = [0.0], [x.copy()], [u.copy()], []
    t = 0.0
    while t < HORIZON:
        start = time.perf_counter()
        c, s = math.cos(target[2]), math.sin(target[2])  # the goal frame
        dx, dy = x[0] - target[0], x[1] - target[1]
        gx, gy, heading = c * dx + s * dy, -s * dx + c * dy, x[2] - target[2]
        rho = math.hypot(gx, gy)
        alpha = math.remainder(math.atan2(-gy, -gx) - heading, 2 * math.pi)
        direction = 1.0
        if abs(alpha) > math.pi / 2:  # the goal is behind: drive backwards
            direction, alpha = -1.0, math.remainder(alpha + math.pi, 2 * math.pi)
        beta = math.remainder(-heading - alpha, 2 * math.pi)
        wanted = np.array([direction * k_rho * rho, k_alpha * alpha + k_beta * beta])
        u = np.clip(np.clip(wanted, u - A * dt, u + A * dt), -U, U)
        ticks.append(time.perf_counter() - start)
        for _ in range(10):
            x = rk4(field, x, u, dt / 10)
        t += dt
        times.append(t)
        states.append(x.copy())
        controls.append(u.copy())
        if parked_time(np.array(times[-1:]), np.array(states[-1:]), target, [2]) < math.inf:
            break
    return summary(np.array(times), np.array(states), np.array(controls), task, package,
                   target, ticks)


def figure(results: dict, all_tasks: list[Task]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(all_tasks), figsize=(4.2 * len(all_tasks), 4))
    styles = {"ours, fixed": ("0.6", 2.0), "ours, adaptive": ("tab:red", 1.0),
              "NMPC": ("tab:blue", 1.0), "polar law": ("tab:green", 1.0)}
    for ax, task in zip(axes, all_tasks):
        for (name, who), result in results.items():
            if name != task.name:
                continue
            color, width = styles[who]
            ax.plot(result.x[:, 0], result.x[:, 1], color=color, linewidth=width,
                    label=f"{who}: {result.time:.3g} s")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_title(task.name, fontsize=9)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    fig.savefig(FIGURE, dpi=90)
    plt.close(fig)


def row(task: str, who: str, result: Result) -> str:
    parked = f"{result.time:.3g}" if math.isfinite(result.time) else f"> {result.t[-1]:.3g}"
    return (f"| {task} | {who} | {parked} | {result.path:.3g} | {result.speed:.2f} | "
            f"{result.rate:.2f} | {result.tick[0]:.3g} / {result.tick[1]:.3g} |")


def main() -> None:
    all_tasks = tasks()
    results = {}
    for task in all_tasks:
        results[task.name, "ours, fixed"] = ours(task, "fixed")
        results[task.name, "ours, adaptive"] = ours(task, "adaptive")
        results[task.name, "NMPC"] = nmpc(task)
        if task.model == "unicycle_stabilize":
            results[task.name, "polar law"] = polar(task)
        for (name, who), result in results.items():
            if name == task.name:
                print(row(name, who, result), flush=True)
    figure(results, all_tasks)
    lines = [
        "## 14. Parking under limits: ours against an NMPC and the polar law",
        "",
        "The kinematic tasks with the same speed limits U and rate limits A for every "
        "controller (benchmarks/parking.py: the NMPC is CasADi Opti + IPOPT at 10 Hz, "
        "multiple shooting, horizon 3 s for the unicycle and 6 s for the car and the truck, "
        "box and rate constraints, warm-started; the polar law is Astolfi/Aicardi's at "
        "100 Hz, clipped and rate-limited; ours is the generated package with smooth "
        "controls). Parked: within 5 cm and 0.05 rad of the target (every heading); "
        "|du/dt| includes the sampling instants; compute per tick is the Python call "
        "(median / max, ms). Paths: benchmarks/parking.png.",
        "",
        "| task | controller | parked after s | path m | max \\|u\\|/U | max \\|du/dt\\|/A | "
        "compute per tick ms |",
        "|---|---|---|---|---|---|---|",
    ]
    for (name, who), result in results.items():
        lines.append(row(name, who, result))
    ratios = []
    for task in all_tasks:
        ours_time = results[task.name, "ours, adaptive"].time
        theirs = results[task.name, "NMPC"].time
        fixed = results[task.name, "ours, fixed"].time
        against = f"adaptive / NMPC {ours_time / theirs:.2f}" if math.isfinite(theirs) \
            else "the NMPC did not park (a local minimum of its cost)"
        ratios.append(f"{task.name}: adaptive / fixed {ours_time / fixed:.2f}, {against}")
    lines += ["", "Time to park, ratios: " + "; ".join(ratios) + ".", ""]
    print(replace_section("parking", "\n".join(lines) + "\n"))


if __name__ == "__main__":
    main()
