"""The controller on an emulated Cortex-M4F (QEMU's mps2-an386, newlib with semihosting),
and a build an embedded engineer can trust: -Ofast, C++, a caller of the other real type,
the stricter warnings, the stack."""

from __future__ import annotations

import math
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from .conftest import ROOT
from .documented import assert_documented

GCC = shutil.which("gcc")
GXX = shutil.which("g++")
ARM = shutil.which("arm-none-eabi-gcc")
QEMU = shutil.which("qemu-system-arm")
BOOT = ROOT / "examples" / "firmware" / "mps2"
M4F = ["-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard",
       "-DGRADFLOW_REAL=float"]
STRICTER = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wdouble-promotion",
            "-Wfloat-conversion", "-Wfloat-equal", "-Wmissing-prototypes", "-Wshadow",
            "-Wcast-qual"]
UNICYCLE = ROOT / "models" / "unicycle_stabilize.yaml"
CAR = ROOT / "models" / "car_mujoco.yaml"
DIFFDRIVE = ROOT / "models" / "diffdrive.yaml"
TRAILER = ROOT / "models" / "car_trailer_park.yaml"
#: Largest stack a controller_step may use, bytes. The sampling instant's deepest path is
#: the schedule's dense bounds (and, under adaptive sampling, the prediction): 608-728
#: bytes for the robots of up to four states, 776 for the 5-state car with a trailer (360-624
#: before the dense bounds and adaptive sampling, when 512 was the budget).
STACK_LIMIT = 1024
STACK_LIMITS: dict = {}
needs_target = pytest.mark.skipif(
    ARM is None or QEMU is None,
    reason="the emulated Cortex-M4F needs gcc-arm-none-eabi, libnewlib-arm-none-eabi and "
           "qemu-system-arm (make test installs them where it may run apt as root)")


def folder_of(package) -> Path:
    return Path(package.__file__).parent


def firmware_builder():
    """examples/firmware/build.py, the program the suite runs on the target."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("firmware_build",
                                                  ROOT / "examples" / "firmware" / "build.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def run_on_target(path: Path, tmp_path: Path, rate: int, t_final: float,
                  printed: int) -> tuple[object, np.ndarray, np.ndarray, int]:
    """Build examples/firmware/plant_loop.c for the M4F, run it under QEMU: the package, the
    printed rows (t, x, u), the final state and the status."""
    builder = firmware_builder()
    elf, package = builder.build(str(path), tmp_path, rate, t_final, printed)
    lines = builder.run(elf).splitlines()
    rows = [line.split()[1:] for line in lines if line.startswith("r ")]
    final = next(line.split()[1:] for line in lines if line.startswith("f "))
    status = int(next(line.split()[1] for line in lines if line.startswith("s ")))
    return package, np.array(rows, dtype=float), np.array(final, dtype=float), status


@needs_target
@pytest.mark.parametrize("path, rate, t_final, printed, tolerance, agreement", [
    (UNICYCLE, 1000, 8.0, 3000, 0.05, 1e-5),   # reaches 0.05 of x* at about 1.5 s
    (CAR, 500, 50.0, 3000, 0.06, 1e-5),        # rate limits, smooth controls, a hold
    (DIFFDRIVE, 500, 45.0, 3000, 0.05, 1e-5),  # an actuator budget, smooth controls, a hold
    # degree 4: the fastest tone makes 27 turns per interval, float's 6e-8 of a turn costs
    # about 2 pi 27 6e-8 = 1e-5 of the amplitude
    (TRAILER, 5000, 3.0, 3000, 0.05, 3e-5),
], ids=["unicycle", "car", "diffdrive", "trailer"])
def test_the_float_controller_closes_the_loop_on_a_cortex_m4f(tmp_path, path, rate, t_final,
                                                              printed, tolerance, agreement):
    """The M4F's float controls against the host's double controller fed the same calls
    (relative to the largest |u|: ``agreement``), and the target's own closed loop converges."""
    package, rows, final, status = run_on_target(path, tmp_path, rate, t_final, printed)
    assert status == 0
    n, m = len(package.STATES), len(package.CONTROLS)
    host = package.SampledController()
    expected = np.array([host(row[1:1 + n], row[0]) for row in rows])
    scale = np.max(np.abs(expected))
    assert np.max(np.abs(rows[:, 1 + n:] - expected)) <= agreement * scale
    target = np.asarray(package.TARGET)
    difference = final - target
    for name in package.ANGLES:
        k = package.STATES.index(name)
        difference[k] = math.remainder(difference[k], 2 * math.pi)
    assert np.linalg.norm(difference[:2]) < tolerance, final


def build_driver(package, tmp_path: Path, flags: list[str], source: str, name: str,
                 compiler=GCC, controller_flags=None) -> subprocess.CompletedProcess:
    folder = folder_of(package)
    program = tmp_path / f"{name}.c"
    program.write_text(source)
    objects = tmp_path / f"{name}-controller.o"
    first = subprocess.run([GCC, *(controller_flags or flags), f"-I{folder}", "-c",
                            str(folder / f"{package.NAME}_controller.c"), "-o", str(objects)],
                           capture_output=True, text=True)
    assert first.returncode == 0, first.stderr
    return subprocess.run([compiler, *flags, f"-I{folder}", str(program), str(objects), "-o",
                           str(tmp_path / name), "-lm"], capture_output=True, text=True)


NAN_PROGRAM = """#include <math.h>
#include <stdio.h>
#include "unicycle_stabilize_controller.h"
int main(void) {
  static unicycle_stabilize_controller c;
  const unicycle_stabilize_real p[] = UNICYCLE_STABILIZE_DEFAULT_PARAMETERS;
  unicycle_stabilize_real x[3] = {0, 0, 0}, u[2];
  volatile double zero = 0.0;
  if (unicycle_stabilize_controller_init(&c, p, UNICYCLE_STABILIZE_DEFAULT_GAMMA,
                                         UNICYCLE_STABILIZE_DEFAULT_EPSILON, 0.0, NULL))
    return 10;
  x[1] = (unicycle_stabilize_real)(zero / zero);
  printf("%d\\n", unicycle_stabilize_controller_step(&c, x, 0.0, u));
  return 0;
}
"""


@pytest.mark.skipif(GCC is None, reason="needs gcc")
@pytest.mark.parametrize("real", ["float", "double"])
def test_nan_checks_survive_fast_math(generated, tmp_path, real):
    """-Ofast (-ffast-math) may drop isfinite(): the controller tests the bits instead, so a
    NaN state is still NONFINITE."""
    package = generated(UNICYCLE)
    flags = ["-Ofast", f"-DGRADFLOW_REAL={real}"]
    build = build_driver(package, tmp_path, flags, NAN_PROGRAM, f"nan-{real}")
    assert build.returncode == 0, build.stderr
    run = subprocess.run([str(tmp_path / f"nan-{real}")], capture_output=True, text=True)
    assert run.stdout.strip() == "2"  # UNICYCLE_STABILIZE_NONFINITE


@pytest.mark.skipif(GCC is None or GXX is None, reason="needs gcc and g++")
def test_cpp_firmware_links_and_a_caller_of_the_other_real_type_does_not(generated, tmp_path):
    package = generated(UNICYCLE)
    cpp = build_driver(package, tmp_path, ["-O2"], NAN_PROGRAM, "cpp", compiler=GXX,
                       controller_flags=["-O2", "-std=c99"])
    assert cpp.returncode == 0, cpp.stderr  # extern "C": C++ links against the C object
    mismatch = build_driver(package, tmp_path, ["-O2"], NAN_PROGRAM, "mismatch",
                            controller_flags=["-O2", "-DGRADFLOW_REAL=float"])
    assert mismatch.returncode != 0
    assert "unicycle_stabilize_controller_init_double" in mismatch.stderr


@pytest.mark.skipif(GCC is None, reason="needs gcc")
@pytest.mark.parametrize("path", [UNICYCLE, CAR, DIFFDRIVE, TRAILER], ids=lambda p: p.stem)
@pytest.mark.parametrize("real", ["float", "double"])
def test_the_controller_is_clean_under_the_stricter_warnings(generated, tmp_path, path, real):
    package = generated(path)
    build = subprocess.run([GCC, *STRICTER, f"-DGRADFLOW_REAL={real}", "-O2", "-c",
                            str(folder_of(package) / f"{package.NAME}_controller.c"), "-o",
                            str(tmp_path / "c.o")], capture_output=True, text=True)
    assert build.returncode == 0, build.stderr


def deepest_stack(callgraph: str, root: str) -> int:
    """The largest sum of static frames along a call path from ``root`` (gcc's
    -fcallgraph-info=su graph; library functions count 0)."""
    frames, calls = {}, {}
    for title, label in re.findall(r'node: \{ title: "([^"]+)" label: "([^"]*)"', callgraph):
        found = re.search(r"(\d+) bytes \((static|dynamic)", label)
        frames[title] = int(found.group(1)) if found else 0
    for source, target in re.findall(r'edge: \{ sourcename: "([^"]+)" targetname: "([^"]+)"',
                                     callgraph):
        calls.setdefault(source, []).append(target)

    def depth(node, seen):
        if node in seen:
            return 0
        return frames.get(node, 0) + max((depth(c, seen | {node}) for c in calls.get(node, [])),
                                         default=0)

    start = next(title for title in frames if title.endswith(root))
    return depth(start, frozenset())


@pytest.mark.skipif(ARM is None, reason="needs gcc-arm-none-eabi")
@pytest.mark.parametrize("path", [UNICYCLE, CAR, DIFFDRIVE, TRAILER], ids=lambda p: p.stem)
def test_a_controller_step_uses_less_than_1_kb_of_stack_on_the_m4f(generated, tmp_path, path):
    """The deepest call path of a controller step, sampling instants included."""
    package = generated(path)
    obj = tmp_path / "controller.o"
    build = subprocess.run([ARM, *M4F, "-O2", "-fcallgraph-info=su", "-c",
                            str(folder_of(package) / f"{package.NAME}_controller.c"), "-o",
                            str(obj)], capture_output=True, text=True, cwd=tmp_path)
    assert build.returncode == 0, build.stderr
    graph = (tmp_path / "controller.ci").read_text()
    used = deepest_stack(graph, f"{package.NAME}_controller_step_float")
    assert 0 < used < STACK_LIMITS.get(package.NAME, STACK_LIMIT), used
    assert_documented(f"stack.{package.NAME}", used, absolute=0)  # docs/firmware.md


KITTY = ROOT / "models" / "unicycle_track_kitty_feasible.yaml"


def uptime_controls(package, tmp_path: Path, real: str, uptime: float, tick0: int,
                    ticks: int = 2000) -> np.ndarray:
    """tests/c/uptime.c built for the host in this real type: the controls per tick."""
    folder = folder_of(package)
    x0 = "{" + ", ".join(repr(float(v)) for v in package.SIMULATION["x0"]) + "}"
    program = tmp_path / f"uptime-{real}-{uptime:g}-{tick0}"
    build = subprocess.run(
        [GCC, "-O2", "-std=c99", f"-DGRADFLOW_REAL={real}", f"-DMODEL={package.NAME}",
         f"-DUPPER={package.NAME.upper()}", f"-DHEADER=\"{package.NAME}_controller.h\"",
         f"-DUPTIME={uptime!r}", f"-DTICK0={tick0}u", f"-DTICKS={ticks}u", f"-DX0={x0}",
         f"-I{folder}", str(ROOT / "tests" / "c" / "uptime.c"),
         str(folder / f"{package.NAME}_controller.c"), "-o", str(program), "-lm"],
        capture_output=True, text=True)
    assert build.returncode == 0, build.stderr
    run = subprocess.run([str(program)], capture_output=True, text=True, check=True)
    return np.array([line.split()[1:] for line in run.stdout.splitlines()], dtype=float)


@pytest.mark.skipif(GCC is None, reason="needs gcc")
def test_the_tick_clock_is_wrap_safe_and_matches_the_double_clock(generated, tmp_path):
    """A 32-bit tick counter that wraps in the middle of the run changes nothing; the tick
    path in double equals step() fed t = k ms."""
    package = generated(UNICYCLE)
    before = uptime_controls(package, tmp_path, "double", 0.0, 0)
    wrapped = uptime_controls(package, tmp_path, "double", 0.0, 2 ** 32 - 700)
    assert np.array_equal(before, wrapped)
    controller = package.SampledController()
    expected = np.array([controller(package.SIMULATION["x0"], k / 1000) for k in range(2000)])
    assert np.max(np.abs(before - expected)) <= 1e-8 * np.max(np.abs(expected))  # %.9g


@pytest.mark.skipif(GCC is None, reason="needs gcc")
def test_a_time_varying_model_in_float_after_an_hour_of_uptime(generated, tmp_path):
    """The float tick path against the double one on the time-varying tracking model, from
    t0 = 1 h: the model time reaches the functions as the nearest float (the error grows like
    t 6e-8; benchmarks/RESULTS.md has 1 day and 30 days)."""
    package = generated(KITTY)
    single = uptime_controls(package, tmp_path, "float", 3600.0, 0)
    double = uptime_controls(package, tmp_path, "double", 3600.0, 0)
    assert np.max(np.abs(single - double)) <= 1e-3 * np.max(np.abs(double))


@needs_target
@pytest.mark.parametrize("name", ["stdout", "NAN"])
def test_a_model_named_like_a_c_macro_builds_and_runs(tmp_path, name):
    """stdout (stdio.h) and NAN (math.h) are macros: the firmware pastes the model's name
    into its API names without expanding it."""
    path = tmp_path / f"{name}.yaml"
    path.write_text(UNICYCLE.read_text().replace("name: unicycle_stabilize", f"name: {name}"))
    _, _, final, status = run_on_target(path, tmp_path, 500, 2.0, 0)
    assert status == 0 and np.all(np.isfinite(final))
