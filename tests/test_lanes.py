"""The batch's lane kernel: the pi_eps step over GRADFLOW_LANES members at once, printed from
the CasADi step (codegen/lanes.py), with glibc's vector sin and cos where the machine has them
(runtime/c/gradflow_lanes.c)."""

from __future__ import annotations

import ctypes
import shutil
import subprocess
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from gradflow_codegen.codegen import lanes
from gradflow_codegen.codegen.compiler import vector_math_flags
from gradflow_codegen.runtime.constants import LANES

from .conftest import ROOT

GCC = shutil.which("gcc") or shutil.which("cc")
STATIC_C = ROOT / "gradflow_codegen" / "runtime" / "c"
UNICYCLE = ROOT / "models" / "unicycle_stabilize.yaml"
OVERFLOW = ROOT / "tests" / "models" / "overflow.yaml"


def _every_operation():
    """An SX function using every operation the printer knows, on two inputs."""
    x, y = ca.SX.sym("x"), ca.SX.sym("y")
    outputs = [x + y, x - y, x * y, x / y, -x, 2 * x, x ** 2, 1 / x, ca.fabs(x), ca.sqrt(y),
               ca.floor(x), ca.ceil(x), ca.sign(x), ca.sin(x), ca.cos(x), ca.tan(x),
               ca.exp(x), ca.log(y), ca.asin(x / 4), ca.acos(x / 4), ca.atan(x), ca.sinh(x),
               ca.cosh(x), ca.tanh(x), ca.asinh(x), ca.acosh(y + 1), ca.atanh(x / 4),
               ca.erf(x), ca.expm1(x), ca.log1p(y), x < y, x <= y, x == y, x != y,
               ca.logic_and(x > 0, y > 0), ca.logic_or(x > 0, y > 2), ca.logic_not(x > 0),
               ca.if_else(x < 0, y, 2.5), x ** y, x ** 3, ca.atan2(x, y), ca.fmin(x, y),
               ca.fmax(x, y), ca.fmod(y, 0.7), ca.hypot(x, y), ca.copysign(y, x),
               x + 1e300 * 1e10]
    return ca.Function("every", [x, y], [ca.vertcat(*outputs)])


def _compile_kernel(tmp_path: Path, function, flags=()) -> ctypes.CDLL:
    """The printed kernel of ``function`` as a shared library (exported under test_*)."""
    statements = lanes.lane_statements(function)
    source = tmp_path / "kernel.c"
    source.write_text(
        f"#define GRADFLOW_LANES {LANES}\n#define GRADFLOW_LANES_NONE 0\n"
        "#define GRADFLOW_LANES_LIBM 1\n#define GRADFLOW_LANES_AVX2 2\n"
        "#define GRADFLOW_LANES_AVX512 3\n#define GRADFLOW_MODEL(f) test_##f\n"
        '#include "gradflow_lanes.c"\n'
        "void test_kernel(const double* const* arg, double* const* res,\n"
        "                 double (*w)[GRADFLOW_LANES]);\n"
        + lanes.kernel_definition("test_kernel", function.n_in(), function.n_out(),
                                  statements))
    library = tmp_path / "kernel.so"
    build = subprocess.run([GCC, "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic",
                            "-O2", "-fPIC", "-shared", f"-I{STATIC_C}", *flags, str(source),
                            "-o", str(library), "-lm"], capture_output=True, text=True)
    assert build.returncode == 0, build.stderr
    return ctypes.CDLL(str(library))


def _run_kernel(library, function, inputs: list[np.ndarray]) -> np.ndarray:
    arrays = [np.ascontiguousarray(a, dtype=np.float64).T.copy() for a in inputs]
    out = np.empty((function.nnz_out(0), LANES))
    arg = (ctypes.c_void_p * len(arrays))(*[a.ctypes.data for a in arrays])
    res = (ctypes.c_void_p * 1)(out.ctypes.data)
    work = np.empty((function.sz_w() + 1, LANES))
    library.test_kernel(arg, res, ctypes.c_void_p(work.ctypes.data))
    return out.T


@pytest.mark.skipif(GCC is None, reason="needs a C compiler")
def test_every_printed_operation_computes_what_casadi_computes(tmp_path):
    """With libm lane by lane, each lane is CasADi's own evaluation bit for bit (NaN where
    CasADi's is NaN), including comparisons, if_else and infinity."""
    function = _every_operation()
    library = _compile_kernel(tmp_path, function)
    assert library.test_lane_mode(-1) == 1  # libm: no GRADFLOW_MVEC in this build
    rng = np.random.default_rng(5)
    x = np.concatenate([rng.uniform(-3, 3, LANES - 2), [0.0, -0.0]])
    y = np.concatenate([rng.uniform(0.1, 3, LANES - 2), [0.0, 1.0]])
    got = _run_kernel(library, function, [x[:, None], y[:, None]])
    expected = np.array([np.array(function(a, b)).ravel() for a, b in zip(x, y)])
    assert np.array_equal(got, expected, equal_nan=True)


@pytest.mark.skipif(GCC is None or not vector_math_flags(GCC)[0],
                    reason="needs glibc's libmvec")
def test_vector_math_is_within_4_ulp(tmp_path):
    function = _every_operation()
    library = _compile_kernel(tmp_path, function, ("-DGRADFLOW_MVEC", "-lmvec"))
    rng = np.random.default_rng(6)
    x, y = rng.uniform(-3, 3, LANES), rng.uniform(0.1, 3, LANES)
    expected = np.array([np.array(function(a, b)).ravel() for a, b in zip(x, y)])
    got = _run_kernel(library, function, [x[:, None], y[:, None]])
    assert np.allclose(got, expected, rtol=4 * np.finfo(float).eps, atol=1e-300, equal_nan=True)


def test_an_operation_without_a_lane_form_leaves_the_step_to_casadi():
    x = ca.SX.sym("x")
    with pytest.raises(lanes.LanesUnsupported, match="no lane form"):
        lanes.lane_statements(ca.Function("f", [x], [ca.erfinv(x)]))
    source = lanes.lanes_source("m", ca.Function("f", [x], [ca.erfinv(x)]))
    assert "No lane kernel" in source and "step_pi_lanes" not in source


def _agree(package, X0, t_final, **settings):
    """Each member of the batch against the single run: (largest relative difference,
    whether every state and control is the same double)."""
    batch = package.simulate_batch(X0, t_final=t_final, failures="keep", **settings)
    worst, identical = 0.0, True
    for member, x0 in enumerate(X0):
        if batch.status[member]:
            with pytest.raises(package.SimulationError):
                package.simulate(x0, t_final=t_final, **settings)
            assert np.all(np.isnan(batch.x[member, -1]))
            continue
        single = package.simulate(x0, t_final=t_final, **settings)
        rows = len(single.t)
        scale = max(1.0, float(np.abs(single.x).max()))
        worst = max(worst, float(np.abs(batch.x[member, :rows] - single.x).max()) / scale)
        identical &= bool(np.array_equal(batch.x[member, :rows], single.x)
                          and np.array_equal(batch.u[member, :rows], single.u))
    return worst, identical, batch


@pytest.mark.parametrize("model, settings", [
    ("unicycle_stabilize", {}),
    ("unicycle_stabilize", {"limits": {"f1": 1.0, "f2": 3.0}, "sampling": "adaptive"}),
    ("unicycle_stabilize", {"limits": {"f1": 1.0, "f2": 3.0},
                            "rate_limits": {"f1": 5.0, "f2": 20.0}}),
    ("unicycle_track_kitty_feasible", {}),
    ("car_trailer_park", {}),
], ids=["plain", "adaptive", "smooth", "feedforward", "degree4"])
def test_batches_agree_with_single_runs(generated, rng, model, settings):
    """libm lanes compute the single runs bit for bit; the vector lanes agree to 1e-12
    (relative to the state's size), with every member's own schedule (limits stretch each
    interval differently, adaptive sampling picks each its own lengths, smoothing warps)."""
    package = generated(ROOT / "models" / f"{model}.yaml")
    n = len(package.STATES)
    X0 = np.array(package.SIMULATION["x0"]) + 0.3 * rng.standard_normal((LANES + 3, n))
    t_final = package.SIMULATION["t0"] + 2.0
    try:
        assert package.lane_math("libm") == "libm"
        _, identical, _ = _agree(package, X0, t_final, **settings)
        assert identical
        best = package.lane_math("best")
        worst, _, _ = _agree(package, X0, t_final, **settings)
        assert worst <= 1e-12, (best, worst)
    finally:
        package.lane_math("best")


def test_members_that_fail_leave_their_lanes_and_the_rest_run_on(generated):
    """Members that overflow at the first step and mid-run sit in one group with good ones:
    the good ones are their single runs, the failed ones NaN after their failure."""
    package = generated(OVERFLOW)
    X0 = np.array([[8.0, 0, 0], [0.5, 0.1, 0], [9.0, 1, 1], [0.2, -0.3, 0.1]] * 3)
    try:
        package.lane_math("libm")
        _, identical, batch = _agree(package, X0, 0.5)
        assert identical and list(batch.status != 0) == [True, False, True, False] * 3
    finally:
        package.lane_math("best")


def test_lane_intervals_record_account_and_fail_as_members_stepped_one_by_one(generated,
                                                                            tmp_path, rng):
    """A disk sweeps over the robots, which collide one after another, at different steps
    of an interval: the whole intervals run in the lanes (the states, controls and efforts
    stay there from one step to the next), and the libm lanes give what stepping member by
    member gives, bit for bit: every kept row, each failure and its time, the efforts."""
    from .test_safety import RUN_OVER

    model = tmp_path / "run_over.yaml"
    model.write_text(RUN_OVER)
    package = generated(model)
    X0 = rng.uniform(-1.5, 1.5, (LANES + 3, 3)) - np.array([1.5, 0, 0])
    try:
        for keep in ("all", "samples", "final"):
            runs = {}
            for math in ("libm", "none"):
                assert package.lane_math(math) == math
                runs[math] = package.simulate_batch(X0, keep=keep, failures="keep")
            lanes, members = runs["libm"], runs["none"]
            assert np.all(lanes.status != 0) and len(set(lanes.failure_time)) >= 3
            for name in ("x", "u", "status", "failure_time", "max_abs_u", "control_energy"):
                np.testing.assert_array_equal(getattr(lanes, name), getattr(members, name),
                                              err_msg=f"{name}, keep={keep}")
    finally:
        package.lane_math("best")


def test_the_machine_runs_the_vector_lanes_it_has(generated):
    """The unicycle's step has a lane kernel; with libmvec linked, an x86-64 CPU with AVX2
    runs glibc's vector functions (this machine's choice is printed by make bench)."""
    package = generated(UNICYCLE)
    kind = package.lane_math()
    assert kind != "none"
    cpu = Path("/proc/cpuinfo").read_text() if Path("/proc/cpuinfo").exists() else ""
    if GCC and vector_math_flags(GCC)[0] and " avx2" in cpu:
        assert kind in ("avx2", "avx512")
    assert package.lane_math("none") == "none"
    assert package.lane_math() == "none"
    assert package.lane_math("best") == kind
    with pytest.raises(package.ArgumentError, match="choice must be"):
        package.lane_math("fast")


def test_a_compiler_without_libmvec_builds_libm_lanes(tmp_path):
    """What the compiler reports decides the flags: no libmvec.so found (the compiler echoes
    the bare name, as gcc does), no vector math; a found one, -DGRADFLOW_MVEC and -lmvec."""
    vector_math_flags.cache_clear()
    missing = tmp_path / "nomvec-cc"
    missing.write_text("#!/bin/sh\necho libmvec.so\n")
    missing.chmod(0o755)
    assert vector_math_flags(str(missing)) == ((), ())
    library = tmp_path / "libmvec.so"
    library.write_bytes(b"")
    present = tmp_path / "mvec-cc"
    present.write_text(f"#!/bin/sh\necho {library}\n")
    present.chmod(0o755)
    import platform
    expected = (("-DGRADFLOW_MVEC",), ("-lmvec",)) \
        if platform.machine() in ("x86_64", "AMD64") else ((), ())
    assert vector_math_flags(str(present)) == expected
