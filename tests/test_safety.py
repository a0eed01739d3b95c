"""Obstacles, round three (docs/method.md, obstacles): navigation functions in log space,
the normalized flow, safe sampling and runs that stop where they enter an obstacle."""

from __future__ import annotations

import numpy as np
import pytest

from gradflow_codegen.maps import narrow_gap_map, unicycle_map_model
from gradflow_codegen.runtime.constants import COLLISION, OK

from .conftest import ROOT

THROUGH = ROOT / "tests" / "models" / "unicycle_through_disk.yaml"


def test_a_run_that_enters_an_obstacle_stops_and_says_which(generated):
    package = generated(THROUGH)
    for mode in ("gradient", "classical"):
        with pytest.raises(package.SimulationError,
                           match=r"entered obstacle 1 \(obstacles.disks\[1\]\) at t = ") as error:
            package.simulate(mode=mode)
        assert error.value.obstacle == 2 and 0 < error.value.time < 20  # the workspace is 0
        distance = np.hypot(error.value.state[0], error.value.state[1] - 0.05)
        assert abs(distance - 0.5) < 0.05  # the last good state is at the disk's edge
    batch = package.simulate_batch(np.array([[2.0, 0, 0], [2.0, 3.0, 0]]), mode="gradient",
                                   failures="keep")
    assert batch.status.tolist() == [COLLISION, OK]
    assert np.isfinite(batch.failure_time[0]) and np.isnan(batch.failure_time[1])


def test_safe_sampling_stops_short_of_an_obstacle_the_potential_ignores(generated):
    """pi_eps under a potential that drives straight into a disk: every interval's reach is
    kept within half the clearance, so the run crawls up to the disk and never enters."""
    package = generated(THROUGH)
    run = package.simulate(mode="pi")
    distance = np.hypot(run.x[:, 0], run.x[:, 1] - 0.05) - 0.5
    assert distance.min() > 0 and distance[-1] < 0.05


RUN_OVER = """name: run_over
states: [x1, x2, x3]
vector_fields:
  f1: [cos(x3), sin(x3), 0]
  f2: [0, 0, 1]
obstacles:
  coordinates: [x1, x2]
  disks: [{center: [3 - t, 0], radius: 0.5}]
potential: x1**2 + x2**2 + x3**2
target: [0, 0, 0]
basis: {fields: [f1, f2], brackets: [[f1, f2]]}
controller: {gamma: 1.0, epsilon: 0.1}
simulation: {x0: [0, 0, 0], t0: 0, t_final: 5, substeps: 20}
"""


def test_check_reports_the_nominal_runs_collision(tmp_path, capsys):
    """A disk that sweeps over a robot resting at its target: the nominal run stops there,
    and check says so (sampling cannot outrun a moving obstacle)."""
    from gradflow_codegen.cli import main

    model = tmp_path / "run_over.yaml"
    model.write_text(RUN_OVER)
    assert main(["check", str(model), "-o", str(tmp_path / "out")]) == 0
    out = capsys.readouterr().out
    assert "the run fails: entered obstacle 0 (obstacles.disks[0]) at t = 2.5" in out, out


def test_safe_sampling_on_a_narrow_gap_map_with_the_barrier(generated, tmp_path):
    """The barrier potential on a narrow-gap map: no pi_eps run enters an obstacle, and
    every target its gradient flow reaches, pi_eps reaches too."""
    scene = narrow_gap_map(2, starts=20)
    path = tmp_path / "gaps2.yaml"
    path.write_text(unicycle_map_model("gaps2", scene.disks, scene.workspace_radius,
                                       target=scene.target, x0=scene.starts[0]))
    package = generated(path)
    reached = {}
    for mode in ("pi", "gradient"):
        batch = package.simulate_batch(scene.starts, mode=mode, keep="final",
                                       failures="keep", controls=False)
        assert np.all(batch.status == OK), batch.status
        final = np.linalg.norm(batch.x[:, -1, :2] - np.array(scene.target[:2]), axis=1)
        reached[mode] = final < 0.1
    assert not np.any(reached["gradient"] & ~reached["pi"])
    assert reached["pi"].mean() >= 0.8


def navigation_scene(seed: int, K, flow: str = "normalized", gamma: float = 0.3):
    scene = narrow_gap_map(seed, starts=10)
    text = unicycle_map_model(f"nav{seed}", scene.disks, scene.workspace_radius,
                              potential="navigation", target=scene.target, x0=scene.starts[0],
                              gamma=gamma, epsilon=0.05, t_final=200, K=K, flow=flow)
    return scene, text


@pytest.mark.slow
def test_navigation_in_log_space_with_the_normalized_flow_reaches_every_target(generated,
                                                                             tmp_path):
    """A 50-disk narrow-gap map (gaps down to 0.3, the target anywhere free), K: auto: the
    normalized flow and pi_eps reach the target from every start, with no collision."""
    scene, text = navigation_scene(seed=3, K="auto")
    path = tmp_path / "nav3.yaml"
    path.write_text(text)
    package = generated(path)
    for mode in ("pi", "gradient"):
        batch = package.simulate_batch(scene.starts, mode=mode, keep="final", failures="keep",
                                       controls=False)
        assert np.all(batch.status == OK), batch.status
        final = np.linalg.norm(batch.x[:, -1, :2] - np.array(scene.target[:2]), axis=1)
        assert np.all(final < 0.1), (mode, final)


def test_a_navigation_function_of_hundreds_of_disks_is_finite(generated, tmp_path):
    """The product of 300 obstacle functions overflows (from about 150 disks the old
    navigation function was NaN at x0); in log space value and gradient stay finite. (1,000
    disks, the scale `make bench` times in benchmarks/obstacles.py, cost 40 s of the suite's
    time for the same claim.)"""
    from gradflow_codegen.maps import random_disks

    disks = random_disks(5, 300, 33.0, gap=0.3, max_cover=0.1)
    assert len(disks) == 300
    path = tmp_path / "nav300.yaml"
    path.write_text(unicycle_map_model("nav300", disks, 33.0, potential="navigation",
                                       K="auto", flow="normalized", gamma=0.3,
                                       t_final=2.0, substeps=8))
    package = generated(path)
    x0 = package.SIMULATION["x0"]
    assert np.isfinite(package.potential(x0)) and np.all(np.isfinite(package.gradient(x0)))
    run = package.simulate(keep="final")
    assert np.all(np.isfinite(run.x))
    moved = np.linalg.norm(run.x[-1, :2] - np.asarray(x0[:2]))
    assert moved > 0.1  # the normalized flow moves at speed gamma: 2 s at 0.3


def test_the_normalized_flow_moves_at_speed_gamma(generated, tmp_path):
    scene, text = navigation_scene(seed=4, K=20)
    path = tmp_path / "nav4.yaml"
    path.write_text(text)
    package = generated(path)
    run = package.simulate(scene.starts[1], mode="gradient", t_final=2.0)
    speed = np.linalg.norm(np.diff(run.x, axis=0), axis=1) / np.diff(run.t)
    assert np.allclose(speed, 0.3, rtol=1e-6)  # far from the target: gamma exactly


@pytest.mark.parametrize("text, field", [
    ("controller: {flow: sideways}", "controller.flow"),
    ("controller: {rho: 0.2}", "controller.rho"),
])
def test_bad_flows_are_refused(tmp_path, capsys, text, field):
    from gradflow_codegen.cli import main

    source = (ROOT / "models" / "unicycle_stabilize.yaml").read_text().replace(
        "controller: {gamma: 1.0, epsilon: 0.1}\n", "")
    model = tmp_path / "flow.yaml"
    model.write_text(source + text + "\n")
    assert main(["check", str(model), "-o", str(tmp_path / "out")]) == 2
    assert field in capsys.readouterr().err
