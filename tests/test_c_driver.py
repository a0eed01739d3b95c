"""The generated C on its own: strict compilation, and a C driver that reproduces Python."""

from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest

from .conftest import ROOT, assert_close

UNICYCLE = ROOT / "models" / "unicycle_stabilize.yaml"
GCC = shutil.which("gcc") or shutil.which("cc")
pytestmark = pytest.mark.skipif(GCC is None, reason="needs a C compiler")
STRICT = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic"]


def test_generated_c_compiles_strictly_alone(generated, tmp_path):
    package = generated(UNICYCLE)
    folder = generated.outdir / package.NAME
    result = subprocess.run([GCC, *STRICT, "-c", str(folder / f"{package.NAME}.c"),
                             "-o", str(tmp_path / "alone.o")], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr


def test_c_driver_reproduces_the_python_package(generated, tmp_path, rng):
    package = generated(UNICYCLE)
    folder = generated.outdir / package.NAME
    driver = tmp_path / "driver"
    build = subprocess.run([GCC, *STRICT, "-O2", "-pthread", f"-I{folder}",
                            str(ROOT / "tests" / "c" / "driver.c"),
                            str(folder / f"{package.NAME}.c"), "-o", str(driver), "-lm"],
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
