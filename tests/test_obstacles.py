"""Cluttered maps, moving obstacles and large models (the clutter issue): the barrier
potential's success rate, collision checks along every RK4 step, linear code size, check's
warnings, the derivation budget and the obstacle block's bad inputs."""

from __future__ import annotations

import math
import os
import resource
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from gradflow_codegen.errors import ModelError
from gradflow_codegen.frontend.model import load_model
from gradflow_codegen.frontend.schema import MAX_DISKS
from gradflow_codegen.maps import (free_starts, map_parameters, random_disks,
                                           unicycle_map_model)

from .conftest import ROOT
from .documented import assert_documented

MODELS = ROOT / "models"

WORKSPACE = 10.0


def _write(tmp_path, name: str, text: str):
    path = tmp_path / f"{name}.yaml"
    path.write_text(text)
    return path


def _collision_free(obstacles, trajectory, params=None) -> float:
    """The smallest signed distance to any obstacle (or the workspace's edge) over every
    stored RK4 step of the run, each at its own time."""
    coordinates = trajectory.x[..., list(obstacles.coordinates)]
    return float(np.min(obstacles.distances(coordinates, trajectory.t, params)))


def test_cluttered_maps_are_crossed_by_the_barrier_potential(generated, tmp_path):
    """5 seeded maps of 50 disks covering at most 15 % of a radius-10 workspace, 20 free
    starts each: at least 90 % of the pi_eps runs end within 0.05 of the target at t = 200
    with no collision at any RK4 step (measured: 100 of 100, clearance >= 0.09)."""
    maps = [random_disks(seed, 50, WORKSPACE) for seed in range(5)]
    for disks in maps:
        assert sum(r * r for _, r in disks) / WORKSPACE ** 2 <= 0.15
    path = _write(tmp_path, "clutter50", unicycle_map_model(
        "clutter50", maps[0], WORKSPACE, parameterized=True))
    package, obstacles = generated(path), load_model(str(path)).objective.obstacles
    reached = total = 0
    smallest = math.inf
    for seed, disks in enumerate(maps):
        if seed == 1:  # the first map is the gallery's figure (docs/figures.py)
            assert_documented("gallery.clutter.first_reached", reached, absolute=0)
            assert_documented("gallery.clutter.first_clearance", smallest, relative=0.04)
        params = map_parameters(disks)
        starts = free_starts(100 + seed, disks, 20, WORKSPACE)
        batch = package.simulate_batch(starts, params=params)
        for run in range(len(starts)):
            x = batch.x[run]
            clearance = float(np.min(obstacles.distances(x[:, :2], 0.0, params)))
            heading = np.angle(np.exp(1j * x[-1, 2]))
            final = math.hypot(x[-1, 0], x[-1, 1], heading)
            reached += final < 0.05 and clearance > 0
            total += 1
            smallest = min(smallest, clearance)
    print(f"cluttered maps: {reached} of {total} reached, smallest clearance {smallest:.3f}")
    assert reached >= 0.9 * total, (reached, total)
    assert_documented("gallery.clutter.reached", reached, absolute=0)


def test_a_moving_obstacle_is_avoided_and_the_target_reached(generated):
    path = MODELS / "unicycle_moving_obstacles.yaml"
    package, model = generated(path), load_model(str(path))
    assert model.objective.obstacles.moving
    for mode in ("pi", "gradient"):
        trajectory = package.simulate(mode=mode)
        clearance = _collision_free(model.objective.obstacles, trajectory)
        assert clearance > 0.1, mode
        assert_documented(f"gallery.moving.{mode}.clearance", clearance, relative=0.02)
        distance = np.linalg.norm(trajectory.x - package.target(trajectory.t), axis=1)
        assert distance[-1] < 0.05, (mode, distance[-1])
        if mode == "pi":
            assert_documented("gallery.moving.pi.final", distance[-1], relative=0.05)
    # the crossing disk does come close: the robot had to give way (without it the path
    # would stay on x2 = 0)
    assert np.max(np.abs(package.simulate().x[:, 1])) > 0.3


def test_a_moving_target_is_the_package_target_at_each_time(generated, tmp_path):
    text = (MODELS / "unicycle_stabilize.yaml").read_text()
    text = text.replace("target: [xs1, xs2, xs3]", "target: [cos(0.1*t), sin(0.1*t), 0]")
    path = _write(tmp_path, "moving_target", text)
    package = generated(path)
    times = np.array([0.0, 1.0, 2.5])
    expected = np.column_stack([np.cos(0.1 * times), np.sin(0.1 * times), 0 * times])
    assert np.allclose(package.target(times), expected, atol=1e-15)
    assert package.TARGET == [1.0, 0.0, 0.0]
    assert np.allclose(package.target(2.5), expected[-1])
    assert package._SPEC.moving_target


def test_a_still_target_is_evaluated_once_for_every_time(generated):
    """A target that does not depend on time (it may on the parameters) is the same row at
    every time, and is computed once, not through a CasADi map of the trajectory's length."""
    package = generated(MODELS / "unicycle_stabilize.yaml")
    assert not package._SPEC.moving_target
    times = np.linspace(0.0, 6.0, 200_001)
    moved = package.target(times, {"xs1": 2.0})
    assert moved.shape == (len(times), 3)
    assert np.array_equal(moved, np.tile(package.target(0.0, {"xs1": 2.0}), (len(times), 1)))
    assert moved[0, 0] == 2.0


def test_generated_code_grows_linearly_with_the_number_of_disks():
    """C size of the functions for 10 and 40 disks: fitted exponent <= 1.15 (it was about 2
    when sympy differentiated the product of the obstacle functions)."""
    from gradflow_codegen.codegen.functions import build_functions
    from gradflow_codegen.codegen.render import render_sources
    from gradflow_codegen.derivation.derive import derive
    from gradflow_codegen.frontend.model import build_model
    from gradflow_codegen.frontend.yamlsafe import parse_document

    sizes = {}
    for count in (10, 40):
        for kind in ("barrier", "navigation"):
            text = unicycle_map_model(f"m{count}", random_disks(count, count, 30.0), 30.0,
                                      potential=kind)
            derivation = derive(build_model(parse_document(text, f"m{count}.yaml")))
            sources = render_sources(derivation, build_functions(derivation), "key")
            sizes[count, kind] = sum(len(content) for name, content in sources.items()
                                     if name.endswith(".c"))
    for kind in ("barrier", "navigation"):
        exponent = math.log(sizes[40, kind] / sizes[10, kind]) / math.log(4)
        assert exponent <= 1.15, (kind, sizes, exponent)


def test_a_unit_is_as_large_as_the_package_code_it_includes(tmp_path, generated):
    """The -O1 rule for large C (big maps) weighs each translation unit with the package's
    files it includes: <name>.c is a few lines that include the controller, which holds
    the model's functions (compiled at -O3 by its own size, 1,000 disks took 1.15 GB)."""
    from gradflow_codegen.codegen.compiler import LARGE_SOURCE_BYTES, unit_bytes

    (tmp_path / "model.c").write_text('#include <math.h>\n#include "controller.c"\n')
    (tmp_path / "controller.c").write_text('#include "model.c"\n' + "x" * LARGE_SOURCE_BYTES)
    assert unit_bytes(tmp_path, "model.c") > LARGE_SOURCE_BYTES  # (each file once)
    package = generated(MODELS / "unicycle_obstacles.yaml")
    folder = Path(package.__file__).parent
    wrapper = unit_bytes(folder, "unicycle_obstacles.c")
    assert wrapper > sum((folder / name).stat().st_size for name in
                         ("unicycle_obstacles_controller.c", "gradflow_loop.c"))


def test_check_warns_of_a_flat_potential_and_of_sampled_jumps(tmp_path, capsys):
    from gradflow_codegen.cli import main

    def _check(path, tmp_path) -> str:
        assert main(["check", str(path), "-o", str(tmp_path / "build")]) == 0
        return capsys.readouterr().out

    disks = random_disks(0, 15, WORKSPACE)
    flat = _write(tmp_path, "nav15", unicycle_map_model(
        "nav15", disks, WORKSPACE, potential="navigation", x0=(8, 3, 0), t_final=20))
    jumpy = _write(tmp_path, "jump15", unicycle_map_model(
        "jump15", disks, WORKSPACE, x0=(8, 3, 0), gamma=1.0, epsilon=0.1, t_final=20))
    calm = _write(tmp_path, "calm15", unicycle_map_model(
        "calm15", disks, WORKSPACE, x0=(8, 3, 0), t_final=50))
    assert "the potential is flat here" in _check(flat, tmp_path)
    assert "exceeds the clearance" in _check(jumpy, tmp_path)
    report = _check(calm, tmp_path)
    assert "potential is flat" not in report and "exceeds the clearance" not in report
    assert "within 0.05 of the target: at t" in report


# -- bad input ---------------------------------------------------------------------------

def _unicycle_with(tmp_path, obstacles: str, simulation="{x0: [0, 0, 0], t_final: 5}",
                   potential="{barrier: {target: [2, 0, 0]}}"):
    text = (f"name: bad\nstates: [x1, x2, x3]\nparameters: {{k: 1}}\nvector_fields:\n"
            f"  f1: [cos(x3), sin(x3), 0]\n  f2: [0, 0, 1]\nobstacles:\n"
            f"  coordinates: [x1, x2]\n{obstacles}potential: {potential}\n"
            f"simulation: {simulation}\n")
    return _write(tmp_path, "bad", text)


@pytest.mark.parametrize("disks, field, message", [
    ("[{center: [0.1, 0], radius: 0.5}]", r"simulation\.x0",
     r"x0 is inside the obstacle obstacles\.disks\[0\]"),
    ("[{center: [1, 1], radius: 1 - t}, {center: [3, 3], radius: k - 2}]",
     r"obstacles\.disks\[1\]\.radius", "radius is -1 at t0"),
    ("[{center: [1, x2], radius: 0.5}]", r"obstacles\.disks\[0\]\.center\[1\]",
     "not on the states"),
    ("[{center: [1, {y: t}], radius: 0.5}]", r"obstacles\.disks\[0\]\.center\[1\]",
     "expected an expression"),
    ("[{center: [1, cos(t)], radius: [1]}]", r"obstacles\.disks\[0\]\.radius",
     "expected an expression"),
    (f"[{', '.join(['{center: [5, 5], radius: 0.1}'] * (MAX_DISKS + 1))}]",
     r"obstacles\.disks", f"{MAX_DISKS + 1} disks; the limit is {MAX_DISKS}"),
])
def test_bad_obstacles_are_refused_naming_the_field(tmp_path, disks, field, message):
    path = _unicycle_with(tmp_path, f"  disks: {disks}\n")
    with pytest.raises(ModelError) as caught:
        load_model(str(path))
    assert caught.value.field is not None and __import__("re").fullmatch(field,
                                                                          caught.value.field)
    assert __import__("re").search(message, caught.value.message), caught.value.message


def test_x0_outside_the_workspace_is_refused(tmp_path):
    path = _unicycle_with(tmp_path, "  workspace: {center: [0, 0], radius: 1}\n",
                          simulation="{x0: [2, 0, 0], t_final: 5}",
                          potential="{barrier: {target: [0.5, 0, 0]}}")
    with pytest.raises(ModelError, match="outside the workspace obstacles.workspace"):
        load_model(str(path))


def test_an_obstacle_over_the_target_or_next_to_x0_is_a_warning(tmp_path):
    path = _unicycle_with(tmp_path, "  disks: [{center: [2, 0.1], radius: 0.5}, "
                                    "{center: [0, 0.52], radius: 0.5}]\n")
    model = load_model(str(path))
    assert len(model.warnings) == 2
    warnings = "\n".join(model.warnings)
    assert "the target is inside the obstacle obstacles.disks[0]" in warnings
    assert "x0 is within 0.05 of the boundary of obstacles.disks[1]" in warnings
    result = subprocess.run([sys.executable, "-m", "gradflow_codegen.cli", str(path), "-o",
                             str(tmp_path / "out")], capture_output=True, text=True,
                            timeout=300)
    assert result.returncode == 0, result.stderr
    assert "warning" in result.stderr and "obstacles.disks[0]" in result.stderr


# -- the derivation budget ----------------------------------------------------------------

#: The issue's 433-byte model: sympy.simplify(det F) runs for more than ten minutes.
SLOW_DETERMINANT = """\
name: slow_determinant
states: [x1, x2, x3]
vector_fields:
  f1: [cos(x3 + x1*x2) + x2**3, sin(x3 - x2)*exp(x1), x1*x2 + tanh(x3)]
  f2: [x2*sin(x1), x1 + cos(x2*x3), 1 + x1**2]
potential: x1**2 + x2**2 + x3**2
basis: {fields: [f1, f2], brackets: [[f1, f2]]}
simulation: {x0: [0.1, 0.2, 0.3], t_final: 1}
"""


def test_the_derivation_budget_stops_a_costly_stage_with_its_name(tmp_path):
    path = _write(tmp_path, "slow_determinant", SLOW_DETERMINANT)
    # 8 s: the stages before det F take about 0.5 s here (det F's progress line comes 2 s
    # into it), room for a machine 10 times slower or busier (the budget is wall-clock by
    # design; the simplify it stops runs for more than ten minutes)
    env = {**os.environ, "GRADFLOW_DERIVE_SECONDS": "8"}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    result = subprocess.run([sys.executable, "-m", "gradflow_codegen.cli", str(path), "-o",
                             str(tmp_path / "out"), "--progress"], capture_output=True,
                            text=True, env=env, timeout=120, cwd=ROOT)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 2, result.stderr
    # the progress line after 2 s, asked for (stderr is a pipe here; on a busy machine an
    # earlier stage may print one too)
    assert any(line.endswith("det F and F^-1 ...") for line in lines[:-1]), lines
    assert "derivation: det F and F^-1 ran out of the derivation budget of 8 s" in lines[-1]
    assert "GRADFLOW_DERIVE_SECONDS" in lines[-1]
    assert not (tmp_path / "out").exists()
    assert after.ru_utime - before.ru_utime < 20  # CPU time: stopped at its budget


def test_a_bad_budget_setting_is_a_usage_error(tmp_path):
    path = _write(tmp_path, "slow_determinant", SLOW_DETERMINANT)
    result = subprocess.run([sys.executable, "-m", "gradflow_codegen.cli", str(path), "-o",
                             str(tmp_path / "out")], capture_output=True, text=True,
                            env={**os.environ, "GRADFLOW_DERIVE_SECONDS": "soon"}, timeout=120)
    assert result.returncode == 2
    assert "GRADFLOW_DERIVE_SECONDS: expected a positive number of seconds" in result.stderr
