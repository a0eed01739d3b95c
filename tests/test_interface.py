"""The Python <-> C interface from one table (gradflow_codegen/runtime/interface.py): the
headers print its prototypes, the C compiler holds the definitions to them, and Python
binds the library from it by keyword, so that a missing, unknown, swapped or mistyped
argument cannot reach C."""

from __future__ import annotations

import ctypes
import importlib
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from gradflow_codegen.runtime.interface import (CONTROLLER_API, LOOP_API, OPTIONS_FIELDS,
                                                _pointee)

from .conftest import ROOT

GCC = shutil.which("gcc")
UNICYCLE = ROOT / "models" / "unicycle_stabilize.yaml"
DIFFDRIVE = ROOT / "models" / "diffdrive.yaml"


def test_keyword_calls_refuse_a_missing_unknown_or_positional_argument(generated):
    c = generated(UNICYCLE)._RUNTIME.c
    x, p, a = np.array([1.0, 1.0, 0.0]), np.zeros(3), np.empty(3)
    assert c["coefficients_checked"](x=x, t=0.0, p=p, gamma=1.0, a=a) == 0
    with pytest.raises(TypeError, match=r"missing arguments \['gamma'\]"):
        c["coefficients_checked"](x=x, t=0.0, p=p, a=a)
    with pytest.raises(TypeError, match=r"unknown arguments \['g'\]"):
        c["coefficients_checked"](x=x, t=0.0, p=p, g=1.0, a=a)
    with pytest.raises(TypeError):
        c["coefficients_checked"](x, 0.0, p, 1.0, a)  # positional: the order is not trusted


def test_an_addressed_plan_names_every_free_argument_once(generated):
    """A planned call on one block of memory (simulate's hot path) names its free arguments
    once, when it is made: a missing or unknown name is refused there, and the call then
    puts each pointer (the block's address plus its offset) where its name is in C."""
    c = generated(UNICYCLE)._RUNTIME.c
    x, p = np.array([1.0, 1.0, 0.0]), np.zeros(3)
    plan = c["coefficients_checked"].plan(t=0.0, p=p, gamma=2.0)
    for offsets, message in (({"x": 0}, r"got \['x'\]"), ({"x": 0, "a": 24, "g": 48}, "'g'")):
        with pytest.raises(TypeError, match=message):
            plan.addressed(**offsets)
    forward, backward = plan.addressed(x=0, a=24), plan.addressed(a=0, x=24)
    one, other = np.concatenate([x, np.empty(3)]), np.concatenate([np.empty(3), x])
    assert forward(one.ctypes.data) == 0 and backward(other.ctypes.data) == 0
    expected = np.empty(3)
    assert c["coefficients_checked"](x=x, t=0.0, p=p, gamma=2.0, a=expected) == 0
    assert np.array_equal(one[3:], expected) and np.array_equal(other[:3], expected)


def test_an_argument_of_the_wrong_type_cannot_pass(generated):
    package = generated(UNICYCLE)
    runtime = package._RUNTIME
    Pinned = importlib.import_module(f"{package.__name__}._runtime.interface").Pinned
    c = runtime.c
    x, p, a = np.array([1.0, 1.0, 0.0]), np.zeros(3), np.empty(3)
    where = np.zeros(2, dtype=np.intc)
    with pytest.raises(TypeError, match="a must be a contiguous float64 array, got int32"):
        c["coefficients_checked"](x=x, t=0.0, p=p, gamma=1.0, a=where)
    with pytest.raises(TypeError, match="a must be a contiguous float64 array, got int32"):
        c["coefficients_checked"](x=x, t=0.0, p=p, gamma=1.0, a=Pinned(where))
    pinned = Pinned(np.empty(3))
    assert c["coefficients_checked"](x=Pinned(x), t=0.0, p=p, gamma=1.0, a=pinned) == 0
    assert np.all(np.isfinite(pinned.array))
    with pytest.raises(TypeError, match="x must be a contiguous float64 array, got list"):
        c["coefficients_checked"](x=[1.0, 1.0, 0.0], t=0.0, p=p, gamma=1.0, a=a)
    with pytest.raises(TypeError, match="got a non-contiguous float64 array"):
        c["coefficients_checked"](x=np.zeros(6)[::2], t=0.0, p=p, gamma=1.0, a=a)
    with pytest.raises(TypeError, match="where must be a contiguous int32 array"):
        c["check_settings"](p=p, gamma=1.0, eps=0.1, t0=0.0, options=None, where=a[:2])
    state = ctypes.create_string_buffer(c["controller_size"]())
    options = runtime.options().structure(runtime.options_type)
    with pytest.raises(TypeError, match="options must be an options structure"):
        c["controller_init"](c=state, p=p, gamma=1.0, eps=0.1, t0=0.0, options=state)
    with pytest.raises(TypeError, match="c must be a controller's buffer"):
        c["controller_init"](c=options, p=p, gamma=1.0, eps=0.1, t0=0.0, options=options)
    with pytest.raises(ctypes.ArgumentError):
        c["controller_init"](c=state, p=p, gamma="1", eps=0.1, t0=0.0, options=options)


def _c_type(ctype: str, prefix: str) -> str:
    return ctype.format(p=prefix)


@pytest.mark.skipif(GCC is None, reason="needs gcc")
@pytest.mark.parametrize("model", [UNICYCLE, DIFFDRIVE], ids=["unicycle", "diffdrive"])
def test_the_headers_declare_the_table_and_the_struct_has_its_layout(generated, model,
                                                                     tmp_path):
    """A C file that takes each API function's address as a pointer of the table's type
    (an error under -Werror when the header says otherwise) and asserts the options'
    size and offsets ctypes uses."""
    package = generated(model)
    prefix, folder = package.NAME, Path(package.__file__).parent
    runtime = package._RUNTIME
    lines = [f'#include "{prefix}_controller.h"', f'#include "{prefix}.h"',
             "#include <stddef.h>"]
    for i, function in enumerate(CONTROLLER_API + LOOP_API):
        arguments = ", ".join(_c_type(ctype, prefix) for ctype, _ in function.arguments)
        lines.append(f"{_c_type(function.returns, prefix)} (*const check_{i})"
                     f"({arguments or 'void'}) = {prefix}_{function.name};")
    layout = runtime.options_type
    lines.append(f"_Static_assert(sizeof({prefix}_options) == {ctypes.sizeof(layout)}, "
                 '"options size");')
    for _, name, _, _ in OPTIONS_FIELDS:
        offset = getattr(layout, name).offset
        lines.append(f"_Static_assert(offsetof({prefix}_options, {name}) == {offset}, "
                     f'"{name} offset");')
    source = tmp_path / "check.c"
    source.write_text("\n".join(lines) + "\n")
    build = subprocess.run([GCC, "-std=c11", "-Wall", "-Werror", "-c", str(source), "-I",
                            str(folder), "-o", str(tmp_path / "check.o")],
                           capture_output=True, text=True)
    assert build.returncode == 0, build.stderr


@pytest.mark.skipif(GCC is None, reason="needs gcc")
def test_a_header_that_disagrees_with_the_table_fails_that_check(tmp_path):
    """The check above can fail: a declaration with two arguments swapped is refused."""
    header = tmp_path / "api.h"
    header.write_text("int f(double* out, int capacity);\n")
    source = tmp_path / "check.c"
    source.write_text('#include "api.h"\nint (*const check)(int, double*) = f;\n')
    build = subprocess.run([GCC, "-std=c11", "-Wall", "-Werror", "-c", str(source), "-I",
                            str(tmp_path), "-o", str(tmp_path / "check.o")],
                           capture_output=True, text=True)
    assert build.returncode != 0


def test_every_pointer_argument_has_a_way_to_be_passed():
    """Arrays by dtype, the options and the controller by their ctypes objects."""
    pointees = {_pointee(ctype) for function in CONTROLLER_API + LOOP_API
                for ctype, _ in function.arguments} - {None}
    assert pointees == {"double", "{p}_real", "int", "long", "{p}_options", "{p}_controller"}


def test_python_asks_the_c_controller_about_every_setting(generated, monkeypatch):
    """simulate, simulate_batch, SampledController, control and control_law all take their
    verdict from the C check_settings (one implementation), and word its refusal."""
    package = generated(UNICYCLE)
    runtime = package._RUNTIME
    asked = []
    check = runtime.c["check_settings"]

    def recorded(**arguments):
        asked.append(arguments["eps"])
        return check(**arguments)

    monkeypatch.setitem(runtime.c, "check_settings", recorded)
    for call in (lambda eps: package.simulate(epsilon=eps, t_final=0.2),
                 lambda eps: package.simulate_batch(np.ones((2, 3)), epsilon=eps, t_final=0.2),
                 lambda eps: package.SampledController(epsilon=eps),
                 lambda eps: package.control([1.0, 1.0, 0.0], epsilon=eps),
                 lambda eps: package.control_law(np.ones(3), 0.0, 0.0, epsilon=eps)):
        asked.clear()
        runtime.settings_cache.clear()  # (a run's checked settings are kept for its next call)
        call(0.1)
        assert asked == [0.1]
        with pytest.raises(package.ArgumentError, match="epsilon must be at least 1e-09"):
            call(1e-10)
        assert asked[-1] == 1e-10


def test_the_kept_rows_of_the_checks_before_a_package_are_the_c_loop_s(generated):
    """kept_rows (the command line's and the study planner's checks, made before any C
    exists) and <name>_rows (what every run asks) give one answer."""
    from gradflow_codegen.runtime.constants import KEEP
    from gradflow_codegen.runtime.simulation import kept_rows

    c = generated(UNICYCLE)._RUNTIME.c
    for intervals in (0, 1, 7, 10 ** 6):
        for substeps in (1, 50, 999):
            for code, keep in enumerate(KEEP):
                assert kept_rows(intervals, substeps, keep) == c["rows"](
                    intervals=intervals, substeps=substeps, keep=code)
