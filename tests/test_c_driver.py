"""The generated C on its own: strict compilation, and a C driver that reproduces Python."""

from __future__ import annotations

import ctypes
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from gradflow_codegen.codegen.files import c_sources
from gradflow_codegen.runtime.library import bind_library

from .conftest import MODELS, ROOT, assert_close

UNICYCLE = ROOT / "models" / "unicycle_stabilize.yaml"
GCC = shutil.which("gcc") or shutil.which("cc")
pytestmark = pytest.mark.skipif(GCC is None, reason="needs a C compiler")
STRICT = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic"]


#: The build options' other branches, compiled for one model of each kind (degree 2 with
#: one and with three brackets, degree 3, fully actuated, with obstacles): the branches do
#: not depend on the model's expressions, only on its sizes.
OPTION_MODELS = ("unicycle_stabilize", "nonholonomic_integrator_3", "car_stabilize",
                 "omnidirectional_robot", "unicycle_moving_obstacles")
CASES = [(path, []) for path in MODELS] + [
    (path, ["-DGRADFLOW_DIRECT_DITHERS", "-DGRADFLOW_NO_THREADS", "-DGRADFLOW_MVEC"])
    for path in MODELS
    if path.stem in OPTION_MODELS]


@pytest.mark.parametrize("path, options", CASES,
                         ids=[f"{path.stem}-{'default' if not options else 'direct-no-threads'}"
                              for path, options in CASES])
def test_generated_c_compiles_strictly_alone(path, options, generated, tmp_path):
    package = generated(path)
    folder = Path(package.__file__).parent
    # (<name>.c includes the controller in double; its float build is test_controller's)
    for source in c_sources(package.NAME):
        result = subprocess.run([GCC, *STRICT, *options, "-c", str(folder / source),
                                 "-o", str(tmp_path / "alone.o")], capture_output=True, text=True)
        assert result.returncode == 0, result.stderr


def test_tabulated_dithers_equal_the_direct_formula(generated, tmp_path):
    """The loop's dither table (built once per run) against a build that evaluates the
    formula at every stage, for t0 != 0 and a horizon where t_j drifts in floating point."""
    package = generated(ROOT / "models" / "nonholonomic_integrator_3.yaml")
    folder = Path(package.__file__).parent
    library = tmp_path / "direct.so"
    build = subprocess.run([GCC, "-O2", "-fPIC", "-shared", "-std=c99", "-pthread",
                            "-DGRADFLOW_DIRECT_DITHERS",
                            *(str(folder / source) for source in c_sources(package.NAME)),
                            "-o", str(library), "-lm"], capture_output=True, text=True)
    assert build.returncode == 0, build.stderr
    direct = bind_library(ctypes.CDLL(str(library)), package.NAME)
    x0 = np.array([1, -1, 0.5, 0.5, -0.5, 1.0])
    t0, intervals, substeps, eps = 12.345, 40, 30, 0.1
    rows = intervals * substeps + 1
    t, x, u, fault = np.empty(rows), np.empty((rows, 6)), np.empty((rows, 3)), np.empty(7)
    p = np.zeros(1)  # no parameters: the padding entry
    status = direct["simulate"](x0=x0, t0=t0, intervals=intervals, substeps=substeps, eps=eps,
                                gamma=1.0, p=p, options=None, mode=0, keep=0, t_out=t,
                                x_out=x, u_out=u, t_samples=None, stretch=None, u_end=None,
                                used=None, fault=fault)
    assert status == 0
    tabulated = package.simulate(x0, t0, t0 + intervals * eps, epsilon=eps, substeps=substeps)
    assert np.array_equal(tabulated.t, t)
    assert_close(tabulated.u, u, 1e-10, "controls")
    assert_close(tabulated.x, x, 1e-10, "states")


def test_c_driver_reproduces_the_python_package(generated, tmp_path, rng):
    package = generated(UNICYCLE)
    folder = Path(package.__file__).parent
    driver = tmp_path / "driver"
    build = subprocess.run([GCC, *STRICT, "-O2", "-pthread", f"-I{folder}",
                            str(ROOT / "tests" / "c" / "driver.c"),
                            *(str(folder / source) for source in c_sources(package.NAME)),
                            "-o", str(driver), "-lm"],
                           capture_output=True, text=True)
    assert build.returncode == 0, build.stderr
    points = [(rng.standard_normal(3), float(rng.uniform(0, 5))) for _ in range(20)]
    x0, t0, intervals, substeps, eps, gamma = [0.1, -0.2, 0.3], 0.25, 30, 40, 0.1, 1.3
    stdin = f"{len(points)}\n" + "".join(" ".join(repr(float(v)) for v in (*x, t)) + "\n"
                                          for x, t in points)
    stdin += " ".join(map(repr, [*x0, t0, intervals, substeps, eps, gamma])) + "\n"
    run = subprocess.run([str(driver)], input=stdin, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    lines = [line.split() for line in run.stdout.splitlines()]
    a = np.array([[float(v) for v in line[1:]] for line in lines if line[0] == "a"])
    for (x, t), row in zip(points, a):
        assert_close(row, package.coefficients(x, t), 1e-13, "coefficients")
    x = np.array([[float(v) for v in line[1:]] for line in lines if line[0] == "x"])
    trajectory = package.simulate(x0, t0, t0 + intervals * eps, epsilon=eps, gamma=gamma,
                                  substeps=substeps, keep="samples")
    assert np.array_equal(x[:, 0], trajectory.t)
    assert np.array_equal(x[:, 1:], trajectory.x)
    u = np.array([[float(v) for v in line[1:]] for line in lines if line[0] == "u"])
    assert u.shape == (intervals, 2)
    assert_close(u, trajectory.u[:-1], 1e-9, "controller vs recorded controls")
