"""Regenerate the README's gallery: one figure per example of the paper's section 5.

    python docs/figures.py docs/figures          (or: make figures)

Each figure: the state components against time and the (x1, x2) plane, classical solution
blue, pi_eps-solution green, gradient flow red, the reference curve or the decay bound dark
blue, obstacles as grey disks. Prints one line per figure with what was measured.
"""

from __future__ import annotations

import importlib.util
import shutil
import sys
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
#: Where the figures' packages and scratch models are built.
BUILD = ROOT / "build" / "figures"
sys.path.insert(0, str(ROOT))

from gradflow_codegen.codegen.pipeline import generate, import_package  # noqa: E402
from gradflow_codegen.viz.plot import Curves, plot  # noqa: E402

_spec = importlib.util.spec_from_file_location("kitty_curve", ROOT / "models" / "kitty_curve.py")
kitty_curve = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(kitty_curve)


def _shown(path: Path) -> str:
    """A path as the printed lines show it: from the repository when it is inside."""
    return str(path.relative_to(ROOT)) if path.is_relative_to(ROOT) else str(path)


def kitty_reference(t, feasible):
    s = 0.1 * t
    x, y = kitty_curve.curve(s)
    heading = np.zeros_like(t)
    if feasible:
        dx, dy = np.gradient(x, t), np.gradient(y, t)
        heading = np.unwrap(np.arctan2(dy, dx))
    return np.stack([0.01 * x, 0.01 * y, heading], axis=1)


EXAMPLES = [
    # name, modes, reference x*(t) or None, target for a decay bound, bound, title
    ("unicycle_stabilize", ("classical", "pi", "gradient"), None, [1, -1, np.pi],
     lambda t, d0: d0 * np.exp(-2 * (t - 0.1)), r"$\|x^0 - x^*\| e^{-2\gamma(t - \varepsilon)}$",
     r"Exponential stabilization, $P = \|x - x^*\|^2$ (paper Fig. 1)"),
    ("unicycle_polynomial", ("classical", "pi", "gradient"), None, [0.5, -0.5, np.pi / 2],
     lambda t, d0: (d0 ** -2 + 8 * (t - 0.1)) ** -0.5,
     r"$(\|x^0 - x^*\|^{-2} + 8\gamma(t - \varepsilon))^{-1/2}$",
     r"Polynomial stabilization, $P = \|x - x^*\|^4$ (paper Fig. 2)"),
    ("unicycle_track_kitty", ("classical", "pi"), lambda t: kitty_reference(t, False), None,
     None, None, r"Non-feasible kitty curve, $\varepsilon = 0.25$ (paper Fig. 4)"),
    ("unicycle_track_kitty_feasible", ("classical", "pi"), lambda t: kitty_reference(t, True),
     None, None, None, r"Feasible kitty curve with feedforward, $\varepsilon = 0.25$ (paper Fig. 5)"),
    ("unicycle_track_kink", ("classical", "pi"),
     lambda t: np.stack([t, 0.5 * np.abs(t - 10), 0 * t], axis=1), None, None, None,
     r"Lipschitz, non-smooth $x^*(t) = (t, 0.5|t - 10|, 0)$ (paper Fig. 6)"),
    ("unicycle_track_parabola", ("classical", "pi"),
     lambda t: np.stack([t, 0.1 * t ** 2, 0 * t], axis=1), None, None, None,
     r"Non-Lipschitz $x^*(t) = (t, 0.1 t^2, 0)$: the error grows (paper Fig. 7)"),
    ("unicycle_obstacles", ("classical", "pi", "gradient"), None, None, None, None,
     r"Obstacles, navigation function $K = 5$, $\varepsilon = 0.25$ (paper Fig. 8)"),
    ("nonholonomic_integrator_3", ("classical", "pi", "gradient"), None, None, None, None,
     r"Three-input nonholonomic integrator, $n = 6$, $\kappa = 1, 2, 3$"),
    ("omnidirectional_robot", ("classical", "pi", "gradient"), None, None, None, None,
     "Fully actuated robot: no brackets, no dithers"),
    ("unicycle_varying_gains", ("classical", "pi", "gradient"), None, None, None, None,
     "Time-varying vector fields"),
    ("car_stabilize", ("classical", "pi", "gradient"), None, None, None, None,
     r"Kinematic car, degree 3: $[f_\mathrm{drive}, [f_\mathrm{drive}, f_\mathrm{steer}]]$"),
    ("car_parallel_park", ("classical", "pi", "gradient"), None, None, None, None,
     r"Parallel parking, degree 3: $0.5\,L$ sideways, same heading"),
    ("chained_form_4", ("classical", "pi", "gradient"), None, None, None, None,
     r"Chained form, $n = 4$, degree 3"),
    ("car_trailer_park", ("pi", "gradient"), None, None, None, None,
     r"Car with a trailer parked 0.5 sideways, degree 4: $[f_\mathrm{drive}, [f_\mathrm{drive}, [f_\mathrm{drive}, f_\mathrm{steer}]]]$"),
    ("chained_form_5", ("classical", "pi", "gradient"), None, None, None, None,
     r"Chained form, $n = 5$, degree 4, $\kappa = (1, 16, 3)$"),
    ("car_obstacles", ("classical", "pi", "gradient"), None, None, None, None,
     r"Car among the paper's seven disks, degree 3, steering kept in $|\varphi| < 1$"),
    ("unicycle_moving_obstacles", ("classical", "pi", "gradient"), None, None, None, None,
     "Moving obstacles, barrier potential (disks drawn where the robot was)"),
]


#: The titles of figures drawn from another example's model at other settings.
VARIANT_TITLES = {"unicycle_obstacles_eps0.1":
                  r"Obstacles, navigation function $K = 5$, $\varepsilon = 0.1$ (paper Fig. 9)",
                  "clutter50": "A cluttered map: 50 disks, barrier potential"}

#: What each gallery figure shows: (the claim, what the suite measured), as the docs
#: gallery prints them beside the figure and its model file. Every number of "what the
#: suite measured" follows a ``<!-- measured:key -->`` marker, which the test whose run
#: produces it asserts (tests/documented.py); settings and tested bounds are formulas.
CLAIMS = {
    'unicycle_stabilize': (r'$|x_\pi(t) - x^*| \le |x_0 - x^*|\, e^{-2\gamma (t - \varepsilon)}$',
        r'holds at every sampling instant on $[\varepsilon, 6]$; the $\pi_\varepsilon$-solutions approach the gradient flow as $\varepsilon$ halves from $0.2$ to $0.025$ with observed orders <!-- measured:gallery.stabilize.order1 -->1.05, <!-- measured:gallery.stabilize.order2 -->0.86, <!-- measured:gallery.stabilize.order3 -->0.76'),
    'unicycle_polynomial': (r'$|x_\pi(t) - x^*| \le \bigl(|x_0 - x^*|^{-2} + 8\gamma (t - \varepsilon)\bigr)^{-1/2}$',
        r'holds at every sampling instant on $[\varepsilon, 10]$'),
    'unicycle_track_kitty': ('a non-feasible curve is tracked with oscillations',
        r'the $\pi_\varepsilon$-solution keeps within <!-- measured:gallery.kitty.error -->0.55 of the curve over the last three quarters of the horizon'),
    'unicycle_track_kitty_feasible': ('a feasible curve with feedforward is tracked with much smaller oscillations',
        r'within <!-- measured:gallery.kitty_feasible.error -->0.067 ($\pi_\varepsilon$): <!-- measured:gallery.kitty_feasible.smaller -->8.2 times closer'),
    'unicycle_track_kink': ('Lipschitz, unbounded, non-smooth curves can be tracked',
        r'the largest error for $t \ge 5$, through the kink at $t = 10$: <!-- measured:gallery.kink.pi -->0.79 ($\pi_\varepsilon$), <!-- measured:gallery.kink.classical -->1.23 (classical)'),
    'unicycle_track_parabola': ('without the Lipschitz property the error grows',
        r'the largest error per $5$ s window grows in every window, <!-- measured:gallery.parabola.pi -->2.6 ($\pi_\varepsilon$) and <!-- measured:gallery.parabola.classical -->2.0 (classical) times from the first ($t \in [5, 10)$) to the last ($t \in [25, 30)$)'),
    'unicycle_obstacles': (r'the navigation function ($K = 5$) avoids the obstacles and reaches $x^*$',
        r'smallest clearance $\min_i \varphi_i$ along every RK4 step <!-- measured:gallery.obstacles.pi.clearance -->0.32 ($\pi_\varepsilon$), <!-- measured:gallery.obstacles.classical.clearance -->0.26 (classical); distance to $x^*$ at $t = 100$: <!-- measured:gallery.obstacles.pi.final -->1.0e-5 ($\pi_\varepsilon$), <!-- measured:gallery.obstacles.classical.final -->3.3e-3 (classical)'),
    'unicycle_obstacles_eps0.1': (r'the same with $\varepsilon = 0.1$',
        r'$\min_i \varphi_i$ <!-- measured:gallery.obstacles_eps0.1.pi.clearance -->0.39 ($\pi_\varepsilon$), <!-- measured:gallery.obstacles_eps0.1.classical.clearance -->0.34 (classical); distance to $x^*$ at $t = 100$: <!-- measured:gallery.obstacles_eps0.1.pi.final -->1.2e-5 ($\pi_\varepsilon$), <!-- measured:gallery.obstacles_eps0.1.classical.final -->3.3e-3 (classical)'),
    'nonholonomic_integrator_3': (r'beyond the unicycle: $n = 6$, three brackets, $\kappa = 1, 2, 3$',
        r'$P$ falls from <!-- measured:gallery.integrator3.start -->3.75 to $P < 10^{-12}$ ($\pi_\varepsilon$, tested) by $t = 8$'),
    'omnidirectional_robot': ('fully actuated: no dithers',
        r'the classical solution is the gradient flow (within $10^{-9}$, tested); the $\pi_\varepsilon$-solution, its slow part frozen over each interval, stays within <!-- measured:gallery.omnidirectional.pi -->0.084 of it'),
    'unicycle_varying_gains': ('time-varying vector fields (section 3)',
        r'$P$ falls to <!-- measured:gallery.varying_gains.pi -->2.9e-11 ($\pi_\varepsilon$) by $t = 8$'),
    'car_stabilize': ('beyond the paper: the kinematic car needs `[drive, [drive, steer]]` (degree 3)',
        r'$|x - x^*| < 10^{-3}$ at every sampling instant from $t =$ <!-- measured:gallery.car.below -->3.3 on; the $\pi_\varepsilon$-solutions approach the gradient flow with orders <!-- measured:gallery.car.order1 -->0.86, <!-- measured:gallery.car.order2 -->0.82, <!-- measured:gallery.car.order3 -->0.58 as $\varepsilon$ halves from $0.1$ to $0.0125$'),
    'car_parallel_park': (r'$0.5\,L$ sideways, same heading: only the brackets move the car sideways',
        r'ends within $10^{-12}$ of the spot at $t = 15$, its heading and steering within $0.02$ rad (tested)'),
    'chained_form_4': (r'the chained form, $n = 4$',
        r'$|x| =$ <!-- measured:gallery.chained4.final -->5.3e-6 at $t = 12$; errors to the flow <!-- measured:gallery.chained4.error1 -->0.085, <!-- measured:gallery.chained4.error2 -->0.053, <!-- measured:gallery.chained4.error3 -->0.035, <!-- measured:gallery.chained4.error4 -->0.023 as $\varepsilon$ halves from $0.1$ to $0.0125$'),
    'car_trailer_park': ('a car pulling a trailer (drawn behind it), parked 0.5 sideways: degree 4, `[drive, [drive, [drive, steer]]]`, kappa (1, 16, 3)',
        r'<!-- measured:gallery.trailer.settled -->6.0e-5 from the target at $t = 4$; orders <!-- measured:gallery.trailer.order1 -->0.99, <!-- measured:gallery.trailer.order2 -->0.81, <!-- measured:gallery.trailer.order3 -->0.71 towards the gradient flow as $\varepsilon$ halves from $0.2$ to $0.025$'),
    'chained_form_5': (r'the chained form, $n = 5$, degree 4',
        r'$|x| =$ <!-- measured:gallery.chained5.final -->6.0e-6 at $t = 12$; orders <!-- measured:gallery.chained5.order1 -->0.79, <!-- measured:gallery.chained5.order2 -->0.65, <!-- measured:gallery.chained5.order3 -->0.58 towards the flow as $\varepsilon$ halves from $0.2$ to $0.025$; the classical solution ends <!-- measured:gallery.chained5.classical -->1.2 from the target'),
    'car_obstacles': (r'the car among the seven disks, steering kept by a barrier $w \varphi^2 / (\varphi_{\max}^2 - \varphi^2)$',
        r'$\min_i \varphi_i$ <!-- measured:gallery.car_obstacles.clearance -->0.33 along every RK4 step, $\max |\varphi|$ <!-- measured:gallery.car_obstacles.steering -->0.095 ($\varphi_{\max} = 1$), final distance <!-- measured:gallery.car_obstacles.final -->1.24e-5 at $t = 100$'),
    'unicycle_moving_obstacles': ("moving obstacles (the paper's remark in 3.5): a disk swings across the path, another sways by the target; barrier potential",
        r'the smallest distance to a disk along every RK4 step, each disk where it was then: <!-- measured:gallery.moving.pi.clearance -->0.167 ($\pi_\varepsilon$), <!-- measured:gallery.moving.gradient.clearance -->0.31 (gradient flow); final distance <!-- measured:gallery.moving.pi.final -->3.5e-5 ($\pi_\varepsilon$); the moving disks are drawn where the robot was'),
    'clutter50': ('a cluttered map (15 % covered) with the barrier potential',
        r'<!-- measured:gallery.clutter.first_reached -->20 of the $20$ $\pi_\varepsilon$ runs drawn reach $x^*$ without collision (smallest clearance <!-- measured:gallery.clutter.first_clearance -->0.15); over the five maps of the test, <!-- measured:gallery.clutter.reached -->100 of $100$'),
}

def figure(outdir: Path, name, modes, reference, target, bound, bound_label, title,
           epsilon=None, suffix=""):
    model, result = generate(str(ROOT / "models" / f"{name}.yaml"), BUILD)
    package = import_package(result.path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        trajectories = {mode: package.simulate(mode=mode, epsilon=epsilon) for mode in modes}
    obstacles = model.objective.obstacles
    curves = Curves(title=title, states=model.plant.states, trajectories=trajectories,
                    obstacles=obstacles)
    if model.presentation.plot is not None:
        curves.plane, curves.heading, curves.trailers = model.presentation.plot
    line = f"{name}{suffix}:"
    if reference is not None:
        t = trajectories["pi"].t
        curves.reference = (t, reference(t))
        curves.distance = {mode: np.linalg.norm(tr.x[:, :2] - reference(tr.t)[:, :2], axis=1)
                           for mode, tr in trajectories.items()}
        late = t >= 0.25 * t[-1]
        line += "".join(f" max |p - p*| over the last 3/4: {mode} {d[late].max():.3g};"
                        for mode, d in curves.distance.items())
    elif target is not None:
        curves.distance = {mode: np.linalg.norm(tr.x - target, axis=1)
                           for mode, tr in trajectories.items()}
        t = trajectories["pi"].t
        on = t >= 0.1
        d0 = np.linalg.norm(np.asarray(model.simulation.x0) - target)
        curves.bound = (t[on], bound(t[on], d0), bound_label)
        substeps = trajectories["pi"].substeps
        samples, ts = trajectories["pi"].x[::substeps] - target, t[::substeps]
        ok = np.all(np.linalg.norm(samples, axis=1)[ts >= 0.1] <= bound(ts[ts >= 0.1], d0))
        line += f" pi_eps under the bound at every sampling instant: {ok};"
    else:
        curves.potentials = {mode: package.potential(tr.x, tr.t)
                             for mode, tr in trajectories.items()}
    if obstacles is not None:
        target = package.TARGET or [-2, 1, 0]
        for mode, tr in trajectories.items():
            clearance = obstacles.clearances(tr.x[:, list(obstacles.coordinates)], tr.t)
            line += f" {mode}: min phi_i {clearance.min():.3g}, final |x - x*| " \
                    f"{np.linalg.norm(tr.x[-1] - target):.2g};"
    elif package.TARGET is not None or name.startswith("chained_form"):
        target = np.asarray(package.TARGET or np.zeros(model.n))
        for mode, tr in trajectories.items():
            line += f" {mode}: final |x - x*| {np.linalg.norm(tr.x[-1] - target):.2g};"
    path = outdir / f"{name}{suffix}.png"
    plot(curves, str(path))
    print(line.rstrip(";"), "->", _shown(path))


def clutter_figure(outdir: Path, seed: int = 0, starts: int = 20) -> None:
    """Twenty pi_eps runs across a random map of 50 disks with the barrier potential."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.patches as patches
    import matplotlib.pyplot as plt

    from gradflow_codegen.maps import free_starts, random_disks, unicycle_map_model

    disks = random_disks(seed, 50, 10.0)
    path = BUILD / "clutter50.yaml"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(unicycle_map_model("clutter50", disks, 10.0))
    model, result = generate(str(path), BUILD)
    package = import_package(result.path)
    batch = package.simulate_batch(free_starts(100 + seed, disks, starts, 10.0))
    figure_, axes = plt.subplots(figsize=(7, 7))
    axes.add_patch(patches.Circle((0, 0), 10.0, fill=False, edgecolor="black"))
    for center, radius in disks:
        axes.add_patch(patches.Circle(center, radius, facecolor="0.75", edgecolor="0.35"))
    reached = 0
    for x in batch.x:
        axes.plot(x[:, 0], x[:, 1], color="tab:green", linewidth=0.8)
        axes.plot(x[0, 0], x[0, 1], "o", color="black", markersize=3)
        reached += np.hypot(x[-1, 0], x[-1, 1]) < 0.05
    clearance = min(float(np.min(model.objective.obstacles.distances(x[:, :2]))) for x in batch.x)
    axes.plot(0, 0, "*", color="tab:red", markersize=12)
    axes.set_aspect("equal")
    axes.set_xlim(-10.5, 10.5)
    axes.set_ylim(-10.5, 10.5)
    axes.set_title(f"50 disks, barrier potential: {reached} of {starts} "
                   rf"$\pi_\varepsilon$ runs reach $x^*$" "\n"
                   rf"($\varepsilon = {model.controller.epsilon:g}$, $\gamma = {model.controller.gamma:g}$, "
                   "no collision)")
    figure_.tight_layout()
    target = outdir / "clutter50.png"
    figure_.savefig(target, dpi=100)
    plt.close(figure_)
    print(f"clutter50: {reached} of {starts} reached, smallest clearance {clearance:.3g} ->",
          _shown(target))


def narrow_gap_figure(outdir: Path, seed: int = 1) -> None:
    """One narrow-gap map (gaps down to 0.3), both potentials: the barrier's gradient flow
    and the navigation function in log space with the normalized flow, 20 pi_eps runs each."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.patches as patches
    import matplotlib.pyplot as plt

    from gradflow_codegen.maps import narrow_gap_map, unicycle_map_model
    from gradflow_codegen.runtime.constants import COLLISION

    scene = narrow_gap_map(seed)
    settings = (("barrier", "gradient", 5, 0.1, "barrier potential, gradient flow"),
                ("navigation", "normalized", "auto", 0.3,
                 "navigation function (log space, K: auto), normalized flow"))
    figure_, panels = plt.subplots(1, 2, figsize=(13, 6.5))
    for axes, (potential, flow, K, gamma, label) in zip(panels, settings):
        path = BUILD / f"gaps_{potential}.yaml"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(unicycle_map_model(f"gaps_{potential}", scene.disks, 10.0,
                                           potential=potential, target=scene.target,
                                           x0=scene.starts[0], gamma=gamma, epsilon=0.05,
                                           t_final=200, K=K, flow=flow))
        package = import_package(generate(str(path), BUILD)[1].path)
        batch = package.simulate_batch(scene.starts, keep="samples", failures="keep")
        axes.add_patch(patches.Circle((0, 0), 10.0, fill=False, edgecolor="black"))
        for center, radius in scene.disks:
            axes.add_patch(patches.Circle(center, radius, facecolor="0.75", edgecolor="0.35"))
        reached = 0
        for x in batch.x:
            x = x[np.all(np.isfinite(x), axis=1)]
            axes.plot(x[:, 0], x[:, 1], color="tab:green", linewidth=0.7)
            axes.plot(x[0, 0], x[0, 1], "o", color="black", markersize=3)
            reached += np.hypot(*(x[-1, :2] - np.array(scene.target[:2]))) < 0.1
        collisions = int(np.sum(batch.status == COLLISION))
        axes.plot(*scene.target[:2], "*", color="tab:red", markersize=12)
        axes.set_aspect("equal")
        axes.set_xlim(-10.5, 10.5)
        axes.set_ylim(-10.5, 10.5)
        axes.set_title(f"{label}\n{reached} of {len(scene.starts)} "
                       rf"$\pi_\varepsilon$ runs reach $x^*$, {collisions} collisions "
                       rf"($\gamma = {gamma:g}$)", fontsize=10)
    figure_.suptitle(r"50 disks with gaps down to 0.3, safe sampling ($\varepsilon = 0.05$)")
    figure_.tight_layout(rect=(0, 0, 1, 0.95))
    target = outdir / "narrow_gaps.png"
    figure_.savefig(target, dpi=90)
    plt.close(figure_)
    print("narrow_gaps ->", _shown(target))


def mujoco_figures(folder: Path) -> None:
    """The MuJoCo robots of examples/ (the car parking, the differential drive, the truck
    with a trailer), each drawn by its own driver."""
    for name in ("car", "diffdrive", "truck_trailer"):
        spec = importlib.util.spec_from_file_location(f"{name}_example",
                                                      ROOT / "examples" / name / "drive.py")
        module = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = module  # its dataclass looks itself up there
        spec.loader.exec_module(module)
        scratch = ROOT / "build" / f"{name}_example"
        module.main(["-o", str(scratch)])
        shutil.copy(scratch / f"{name}_mujoco.png", folder / f"{name}_mujoco.png")


def main(outdir: str, only: list[str] | None = None) -> None:
    folder = Path(outdir).resolve()
    folder.mkdir(parents=True, exist_ok=True)
    BUILD.mkdir(parents=True, exist_ok=True)
    for example in EXAMPLES:
        if not only or example[0] in only:
            figure(folder, *example)
    if not only or "clutter50" in only:
        clutter_figure(folder)
    if not only or "mujoco" in only:
        mujoco_figures(folder)
    if not only or "narrow_gaps" in only:
        narrow_gap_figure(folder)
    if only:
        return
    obstacles = next(example for example in EXAMPLES if example[0] == "unicycle_obstacles")
    figure(folder, *obstacles[:-1], VARIANT_TITLES["unicycle_obstacles_eps0.1"], epsilon=0.1,
           suffix="_eps0.1")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "docs/figures", sys.argv[2:])
