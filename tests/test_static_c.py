"""The static C (gradflow_codegen/runtime/c/): compiled against each package's generated
<name>_model.h, linted, small enough to read, exporting only the typed API, and checking
every setting itself."""

from __future__ import annotations

import ctypes
import math
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from gradflow_codegen.codegen.render import STATIC_C
from gradflow_codegen.runtime.constants import (BADARG, MIN_EPSILON, MIN_LIMIT, OK,
                                                SETTING_FIELDS)
from gradflow_codegen.runtime.interface import CONTROLLER_API

from .conftest import ROOT, assert_close

GCC = shutil.which("gcc")
CPPCHECK = shutil.which("cppcheck")
STRICT = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic"]
UNICYCLE = ROOT / "models" / "unicycle_stabilize.yaml"
SOURCES = sorted(STATIC_C.glob("*.[ch]"))
FIELD = {name: code for code, (name, _) in enumerate(SETTING_FIELDS)}
API_NAMES = [function.name for function in CONTROLLER_API]
pytestmark = pytest.mark.skipif(GCC is None, reason="needs gcc")


def folder_of(package) -> Path:
    return Path(package.__file__).parent


def defined_symbols(obj: Path, dynamic: bool = False) -> set[str]:
    flags = ["-D"] if dynamic else []
    listing = subprocess.run(["nm", *flags, "--defined-only", "-g", str(obj)],
                             capture_output=True, text=True, check=True).stdout
    return {line.split()[-1] for line in listing.splitlines() if line.strip()}


#: The largest static C file and function, in lines (as tests/test_layers.py for Python).
MAX_FILE_LINES = 500
MAX_FUNCTION_LINES = 60


def c_functions(text: str) -> list[tuple[str, int]]:
    """(name, lines) of every function defined at the left margin of a C source (a public
    one is named GRADFLOW_PUBLIC)."""
    found, start, name = [], None, None
    lines = text.splitlines()
    for number, line in enumerate(lines):
        if start is None and line and line[0] not in " #/}*" and "(" in line \
                and "=" not in line.split("(")[0]:
            header, k = line, number
            while not header.rstrip().endswith(("{", ";", "}")) and k + 1 < len(lines):
                k += 1
                header += " " + lines[k].strip()
            if header.rstrip().endswith("{"):
                start, name = number, header.split("(")[0].split()[-1]
            elif header.rstrip().endswith("}") and "{" in header:
                found.append((header.split("(")[0].split()[-1], k - number + 1))
        elif start is not None and line.startswith("}"):
            found.append((name, number - start + 1))
            start = None
    return found


def test_the_function_finder_sees_every_public_function():
    names = [name for name, _ in c_functions((STATIC_C / "gradflow_controller.c").read_text())]
    assert "GRADFLOW_PUBLIC" in names and "sample_law" in names and "unwrap" in names
    assert len([n for n in names if n == "GRADFLOW_PUBLIC"]) == len(CONTROLLER_API)


@pytest.mark.parametrize("path", SOURCES, ids=[p.name for p in SOURCES])
def test_static_sources_are_small(path):
    text = path.read_text(encoding="utf-8")
    assert text.count("\n") <= MAX_FILE_LINES, f"{path.name} has {text.count(chr(10))} lines"
    long = [(name, size) for name, size in c_functions(text) if size > MAX_FUNCTION_LINES]
    assert not long, f"functions over {MAX_FUNCTION_LINES} lines: {long}"


@pytest.mark.parametrize("path", SOURCES, ids=[p.name for p in SOURCES])
def test_static_sources_name_no_model(path):
    """The static C is the same for every model: sizes and names come from <name>_model.h."""
    text = path.read_text(encoding="utf-8")
    assert "{{" not in text and "unicycle_" not in text and "#define sin" not in text


@pytest.mark.parametrize("model", ["unicycle_stabilize", "car_obstacles", "car_trailer_park"])
def test_the_controller_object_exports_only_its_typed_api(model, generated, tmp_path):
    package = generated(ROOT / "models" / f"{model}.yaml")
    for real in ("float", "double"):
        obj = tmp_path / f"{real}.o"
        build = subprocess.run([GCC, *STRICT, f"-DGRADFLOW_REAL={real}", "-O1", "-c",
                                str(folder_of(package) / f"{model}_controller.c"), "-o", str(obj)],
                               capture_output=True, text=True)
        assert build.returncode == 0, build.stderr
        assert defined_symbols(obj) == {f"{model}_{name}_{real}" for name in API_NAMES}


def test_the_library_exports_no_toolkit_and_no_casadi_helpers(generated):
    package = generated(UNICYCLE)
    library = next(folder_of(package).glob("lib*.so"))
    exported = defined_symbols(library, dynamic=True)
    assert {f"unicycle_stabilize_{name}_double" for name in API_NAMES} <= exported
    assert {"unicycle_stabilize_simulate", "unicycle_stabilize_F"} <= exported
    internal = ("freeze", "schedule", "sample_law", "time_law", "dithers", "holds", "copy",
                "sq", "solve_coefficients", "frozen_controls", "initial_phase")
    leaked = [s for s in exported if any(s.startswith(f"unicycle_stabilize_{name}")
                                         and not s.endswith("_double") for name in internal)]
    assert not leaked, leaked


LINKED_PROGRAM = r"""
#include <stdio.h>
#include "unicycle_stabilize_controller.h"
int step_%(real)s(double t, double* out);
int step_%(real)s(double t, double* out) {
  static unicycle_stabilize_controller c;
  static int ready = 0;
  const unicycle_stabilize_real p[] = UNICYCLE_STABILIZE_DEFAULT_PARAMETERS;
  const unicycle_stabilize_real x[UNICYCLE_STABILIZE_N] = {0.5, -0.25, 1};
  unicycle_stabilize_real u[UNICYCLE_STABILIZE_M];
  int k;
  if (!ready && unicycle_stabilize_controller_init(&c, p, UNICYCLE_STABILIZE_DEFAULT_GAMMA,
                                                   UNICYCLE_STABILIZE_DEFAULT_EPSILON, 0.0,
                                                   NULL)) return 1;
  ready = 1;
  if (unicycle_stabilize_controller_step(&c, x, t, u)) return 2;
  for (k = 0; k < UNICYCLE_STABILIZE_M; ++k) out[k] = (double)u[k];
  return 0;
}
"""
LINKED_MAIN = r"""
#include <stdio.h>
int step_float(double t, double* out);
int step_double(double t, double* out);
int main(void) {
  double a[2], b[2];
  if (step_float(0.03, a) || step_double(0.03, b)) return 3;
  printf("%.17g %.17g %.17g %.17g\n", a[0], a[1], b[0], b[1]);
  return 0;
}
"""


def test_a_float_and_a_double_controller_link_into_one_program(generated, tmp_path):
    package = generated(UNICYCLE)
    folder = folder_of(package)
    objects = []
    for real in ("float", "double"):
        caller = tmp_path / f"caller_{real}.c"
        caller.write_text(LINKED_PROGRAM % {"real": real})
        for source, name in ((caller, f"caller_{real}.o"),
                             (folder / "unicycle_stabilize_controller.c", f"controller_{real}.o")):
            build = subprocess.run([GCC, *STRICT, "-O2", f"-DGRADFLOW_REAL={real}", f"-I{folder}",
                                    "-c", str(source), "-o", str(tmp_path / name)],
                                   capture_output=True, text=True)
            assert build.returncode == 0, build.stderr
            objects.append(str(tmp_path / name))
    main = tmp_path / "main.c"
    main.write_text(LINKED_MAIN)
    program = tmp_path / "both"
    link = subprocess.run([GCC, *STRICT, str(main), *objects, "-o", str(program), "-lm"],
                          capture_output=True, text=True)
    assert link.returncode == 0, link.stderr
    run = subprocess.run([str(program)], capture_output=True, text=True, check=True)
    values = [float(v) for v in run.stdout.split()]
    expected = package.SampledController()([0.5, -0.25, 1], 0.03)
    assert_close(np.array(values[2:]), expected, 1e-12, "the double controller")
    assert_close(np.array(values[:2]), expected, 1e-4, "the float controller")


def c_settings(package, p, gamma, eps, t0, options=None) -> tuple[int, int, int]:
    """The C controller's verdict on these settings: (status, field, index)."""
    runtime = package._RUNTIME
    c = runtime.c
    where = np.zeros(2, dtype=np.intc)
    p = np.ascontiguousarray(p, dtype=np.float64)
    structure = None if options is None else options.structure(runtime.options_type)
    status = c["check_settings"](p=p, gamma=gamma, eps=eps, t0=t0, options=structure,
                                 where=where)
    state = ctypes.create_string_buffer(c["controller_size"]())
    refused = c["controller_init"](c=state, p=p, gamma=gamma, eps=eps, t0=t0,
                                   options=structure)
    assert refused == status  # init refuses exactly what check_settings refuses
    return status, int(where[0]), int(where[1])


def test_the_c_controller_refuses_what_python_refuses(generated):
    package = generated(UNICYCLE)
    p = list(package.PARAMETERS.values())
    assert c_settings(package, p, 1.0, 0.1, 0.0) == (OK, FIELD["none"], 0)
    assert c_settings(package, p, 1.0, 1e-300, 0.0) == (BADARG, FIELD["epsilon"], 0)
    assert c_settings(package, p, 1.0, MIN_EPSILON, 0.0)[0] == OK
    assert c_settings(package, p, 0.0, 0.1, 0.0) == (BADARG, FIELD["gamma"], 0)
    assert c_settings(package, p, -1.0, 0.1, 0.0) == (BADARG, FIELD["gamma"], 0)
    assert c_settings(package, p, math.inf, 0.1, 0.0) == (BADARG, FIELD["gamma"], 0)
    assert c_settings(package, p, 1.0, 0.1, math.nan) == (BADARG, FIELD["t0"], 0)
    bad = list(p)
    bad[1] = math.nan
    assert c_settings(package, bad, 1.0, 0.1, 0.0) == (BADARG, FIELD["parameters"], 1)
    runtime = package._RUNTIME
    options = runtime.options(package._runtime.options.Bounds(limits={"f2": 3.0}))
    assert c_settings(package, p, 1.0, 0.1, 0.0, options)[0] == OK
    tiny = type(options)(np.array([np.inf, 5e-324]), options.rate_limits, 0.0, False)
    assert c_settings(package, p, 1.0, 0.1, 0.0, tiny) == (BADARG, FIELD["limits"], 1)
    edge = type(options)(np.array([MIN_LIMIT, np.inf]), options.rate_limits, 0.0, False)
    assert c_settings(package, p, 1.0, 0.1, 0.0, edge)[0] == OK
    rates = type(options)(options.limits, np.array([np.nan, np.inf]), 0.0, False)
    assert c_settings(package, p, 1.0, 0.1, 0.0, rates) == (BADARG, FIELD["rate_limits"], 0)
    hold = type(options)(options.limits, options.rate_limits, -1.0, False)
    assert c_settings(package, p, 1.0, 0.1, 0.0, hold) == (BADARG, FIELD["hold"], 0)


@pytest.mark.slow
def test_the_static_c_passes_gcc_s_analyzer(generated, tmp_path):
    """gcc -fanalyzer over the translation units of the smallest model (the static C is
    the same for every model; CasADi's part is straight-line code): the loop's, which
    includes the controller's (in double: the float build is the same code, which cppcheck
    and the -Werror builds check in float), and the lane kernel's. Its uninitialized-value
    check is off: it follows CasADi's ``if (res[k] != 0)`` guards into paths where a result
    is never written, and the caller's own arrays (x, u) as if nobody filled them; every
    other check (leaks, NULL, out-of-bounds, double free ...) is on, warnings are errors."""
    package = generated(UNICYCLE)
    folder = folder_of(package)
    for source, flags in (("unicycle_stabilize.c", []),
                          ("unicycle_stabilize_lanes.c", ["-DGRADFLOW_MVEC"])):
        result = subprocess.run([GCC, *STRICT, "-fanalyzer",
                                 "-Wno-analyzer-use-of-uninitialized-value", *flags, "-c",
                                 str(folder / source),
                                 "-o", str(tmp_path / "analyzed.o")], capture_output=True, text=True)
        assert result.returncode == 0, result.stderr


@pytest.mark.skipif(CPPCHECK is None, reason="cppcheck is not installed (make test installs it "
                                             "where it may run apt)")
def test_the_static_c_passes_cppcheck(generated):
    package = generated(UNICYCLE)
    folder = folder_of(package)
    for source, real in (("unicycle_stabilize_controller.c", "float"), ("unicycle_stabilize.c",
                                                                       "double"),
                         ("unicycle_stabilize_lanes.c", "double")):
        result = subprocess.run([CPPCHECK, "--error-exitcode=1", "--std=c99", "--quiet",
                                 "--enable=warning,portability", "--inline-suppr",
                                 f"-DGRADFLOW_REAL={real}", "-D__GNUC__", "-D__x86_64__",
                                 "-DGRADFLOW_MVEC", f"-I{folder}",
                                 str(folder / source)], capture_output=True, text=True)
        assert result.returncode == 0, result.stdout + result.stderr
