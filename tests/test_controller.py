"""The controller as its own translation unit (<name>_controller.c): dependency-free,
re-entrant, in double and float, host-compiled and cross-compiled for Cortex-M."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from .conftest import MODEL_IDS, MODELS, ROOT, assert_close
from .documented import assert_documented

GCC = shutil.which("gcc") or shutil.which("cc")
ARM = shutil.which("arm-none-eabi-gcc")
STRICT = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic"]
FLOAT = ["-DGRADFLOW_REAL=float"]
#: The cross builds of the issue: single-precision FPU with float, double FPU with double.
CROSS = {
    "cortex-m4-float": ["-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard",
                        *FLOAT],
    "cortex-m7-double": ["-mcpu=cortex-m7", "-mthumb", "-mfpu=fpv5-d16", "-mfloat-abi=hard"],
}
#: What the controller may take from the C library: <math.h> (double and float) and
#: <string.h>'s memcpy/memset (and, on ARM, the compiler's own arithmetic helpers).
LIBM = {"sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh", "exp",
        "log", "sqrt", "cbrt", "fabs", "pow", "fmin", "fmax", "floor", "fmod"}
LIBM |= {"sincos"}  # gcc merges sin(x) and cos(x) into glibc's sincos
ALLOWED = LIBM | {name + "f" for name in LIBM} | {"memcpy", "memset"}
FORBIDDEN = ("malloc", "calloc", "realloc", "free", "pthread_", "printf", "puts", "fopen",
             "fwrite", "abort", "exit")
pytestmark = pytest.mark.skipif(GCC is None, reason="needs a C compiler")


def controller_source(package) -> Path:
    return Path(package.__file__).parent / f"{package.NAME}_controller.c"


def undefined_symbols(nm: str, obj: Path) -> set[str]:
    result = subprocess.run([nm, "-u", str(obj)], capture_output=True, text=True, check=True)
    return {line.split()[-1] for line in result.stdout.splitlines() if line.strip()}


@pytest.mark.parametrize("path", MODELS, ids=MODEL_IDS)
@pytest.mark.parametrize("real", ["double", "float"])
def test_the_controller_compiles_alone_and_needs_only_libm(path, real, generated, tmp_path):
    package = generated(path)
    obj = tmp_path / "controller.o"
    build = subprocess.run([GCC, *STRICT, *(FLOAT if real == "float" else []), "-O1", "-c",
                            str(controller_source(package)), "-o", str(obj)],
                           capture_output=True, text=True)
    assert build.returncode == 0, build.stderr
    used = undefined_symbols("nm", obj)
    assert not [s for s in used if s.startswith(FORBIDDEN)], used
    assert used <= ALLOWED, used - ALLOWED


def test_an_unknown_real_type_is_refused_by_the_compiler(generated, tmp_path):
    package = generated(ROOT / "models" / "unicycle_stabilize.yaml")
    build = subprocess.run([GCC, *STRICT, "-DGRADFLOW_REAL=int", "-c",
                            str(controller_source(package)), "-o", str(tmp_path / "c.o")],
                           capture_output=True, text=True)
    assert build.returncode != 0 and "GRADFLOW_REAL must be float or double" in build.stderr


def run_driver(package, tmp_path: Path, real: str, times, states, gamma=1.0) -> dict:
    """Build tests/c/controller_driver.c against the package's controller alone (no
    -lpthread) and step it: {"u": (K, m), "a": (K, n), "b": (K, m)}."""
    folder = Path(package.__file__).parent
    driver = tmp_path / f"driver-{real}"
    build = subprocess.run([GCC, *STRICT, *(FLOAT if real == "float" else []), "-O2",
                            f"-DMODEL={package.NAME}",
                            f"-DHEADER=\"{package.NAME}_controller.h\"", f"-I{folder}",
                            str(ROOT / "tests" / "c" / "controller_driver.c"),
                            str(controller_source(package)), "-o", str(driver), "-lm"],
                           capture_output=True, text=True)
    assert build.returncode == 0, build.stderr
    parameters = list(package.PARAMETERS.values())
    lines = [f"{len(parameters)} " + " ".join(map(repr, parameters)),
             f"{gamma!r} {package.EPSILON!r} 0.0 {len(package.CONTROLS)} {len(times)}"]
    lines += [" ".join(map(repr, [float(t), *map(float, x)])) for t, x in zip(times, states)]
    run = subprocess.run([str(driver)], input="\n".join(lines) + "\n", capture_output=True,
                         text=True)
    assert run.returncode == 0, run.stderr
    rows: dict = {"u": [], "a": [], "b": []}
    for line in run.stdout.splitlines():
        tag, *values = line.split()
        rows[tag].append([float(v) for v in values])
    return {tag: np.array(values) for tag, values in rows.items()}


def measured(package, duration: float = 1.0, tick: float = 0.002):
    """A controller's inputs: 2 ms ticks along the package's own pi_eps run."""
    trajectory = package.simulate(t_final=duration, substeps=50)
    times = np.arange(0.0, duration, tick)
    states = np.array([np.interp(times, trajectory.t, column) for column in trajectory.x.T]).T
    return times, states


@pytest.mark.parametrize("model", ["unicycle_stabilize", "nonholonomic_integrator_3"])
def test_double_and_float_controllers_against_the_package(model, generated, tmp_path):
    package = generated(ROOT / "models" / f"{model}.yaml")
    times, states = measured(package)
    double = run_driver(package, tmp_path, "double", times, states)
    single = run_driver(package, tmp_path, "float", times, states)
    reference, mirrored = package.SampledController(), package.SampledController()
    expected = np.array([reference(x, t) for t, x in zip(times, states)])
    assert_close(double["u"], expected, 1e-12, "the C controller against the package's")
    # Two controllers side by side: B saw -x and must equal a controller fed only -x.
    assert_close(double["b"], [mirrored(-x, t) for t, x in zip(times, states)], 1e-12, "B")
    # float against double: the coefficients, and the controls per pi_eps interval measured
    # against that interval's amplitude.
    coefficients = np.max(np.abs(single["a"] - double["a"])) / np.max(np.abs(double["a"]))
    interval = np.floor(times / package.EPSILON + 1e-9).astype(int)
    worst = max(np.max(np.abs(single["u"][interval == j] - double["u"][interval == j]))
                / np.max(np.abs(double["u"][interval == j])) for j in np.unique(interval))
    print(f"{model}: float vs double, coefficients {coefficients:.2g} relative, controls "
          f"{worst:.2g} of the interval's amplitude")
    assert coefficients <= 1e-4
    assert worst <= 1e-4
    assert_documented(f"float.{model}.coefficients", coefficients, relative=0.35)  # (1 digit)
    assert_documented(f"float.{model}.controls", worst, relative=0.35)


def cross_compiler() -> str:
    """arm-none-eabi-gcc; `make test` installs it where the machine lets it (root + apt)."""
    if ARM is None and os.geteuid() == 0 and shutil.which("apt-get"):
        pytest.fail("arm-none-eabi-gcc is missing although this machine could install it: "
                    "run `make cross-compiler` (make test does)")
    if ARM is None:
        pytest.skip("arm-none-eabi-gcc is missing and this user cannot install it")
    return ARM


@pytest.mark.parametrize("path", MODELS, ids=MODEL_IDS)
@pytest.mark.parametrize("target", sorted(CROSS))
def test_the_controller_cross_compiles_for_cortex_m(path, target, generated, tmp_path):
    arm = cross_compiler()
    package = generated(path)
    obj = tmp_path / "controller.o"
    build = subprocess.run([arm, *CROSS[target], *STRICT, "-O1", "-c",
                            str(controller_source(package)), "-o", str(obj)],
                           capture_output=True, text=True)
    assert build.returncode == 0, build.stderr
    used = undefined_symbols("arm-none-eabi-nm", obj)
    assert not [s for s in used if s.startswith(FORBIDDEN)], used
    assert used <= ALLOWED | {s for s in used if s.startswith("__aeabi_")}, used


@pytest.mark.parametrize("compiler", ["host", "cortex-m4-float"])
def test_the_firmware_example_builds(compiler, generated, tmp_path):
    package = generated(ROOT / "models" / "unicycle_stabilize.yaml")
    folder = Path(package.__file__).parent
    sources = [str(ROOT / "examples" / "firmware" / "main.c"), str(controller_source(package))]
    if compiler == "host":
        command = [GCC, *STRICT, *FLOAT, "-O2", f"-I{folder}", *sources, "-o",
                   str(tmp_path / "firmware"), "-lm"]
    else:
        command = [cross_compiler(), *CROSS[compiler], *STRICT, "-O2", f"-I{folder}",
                   *sources, "-specs=nosys.specs", "-o", str(tmp_path / "firmware.elf"), "-lm"]
    build = subprocess.run(command, capture_output=True, text=True)
    assert build.returncode == 0, build.stderr
    if compiler == "host":  # the loop runs its 2,000 ticks against the stub pose
        assert subprocess.run([str(tmp_path / "firmware")]).returncode == 0
