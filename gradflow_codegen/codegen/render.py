"""Rendering a package's files (pure: nothing is written): CasADi's C, the loop and the
controller from the templates, the package's ``__init__``, the runtime copied whole, the
serialized functions and the normalized model."""

from __future__ import annotations

import json
import math
import os
import re
import tempfile
from pathlib import Path

import casadi
import jinja2

from ..derivation.derive import Derivation
from ..runtime import constants, interface
from ..runtime.spec import SPEC_FILE, ControllerSpec
from ..version import __version__
from . import lanes
from .files import (BUILD_KEY_FILE, HASH_FILE, MODEL_FILE, PACKAGE, RUNTIME_FOLDER, STATIC_C,
                    template_folder)
from .functions import (CONTROLLER_FUNCTIONS, FUNCTION_NAMES, LIBRARY_FUNCTIONS, PYTHON_FUNCTIONS,
                        Functions)
from .spec import controller_spec

def template_environment() -> jinja2.Environment:
    """Jinja2 over the packaged templates, strict about undefined values."""
    folder = template_folder()
    environment = jinja2.Environment(
        loader=jinja2.FunctionLoader(lambda name: (folder / name).read_text(encoding="utf-8")),
        undefined=jinja2.StrictUndefined, keep_trailing_newline=True, autoescape=False)
    environment.filters["pyrepr"] = repr
    environment.filters["c_double"] = c_double
    return environment


def c_double(value: float) -> str:
    """A C literal of the double ``value``, exact (Python's repr round-trips)."""
    text = repr(float(value))
    return text if any(sign in text for sign in ".en") else text + ".0"


def c_literal(value) -> str:
    """A C literal: ints as ints (array sizes, codes), floats exactly."""
    return str(value) if isinstance(value, int) else c_double(value)


def render_sources(derivation: Derivation, functions: Functions, key: str) -> dict[str, bytes]:
    """Every source file of the package, by name (pure: nothing is written)."""
    spec = controller_spec(derivation, key)
    model, name = derivation.model, spec.name
    library_functions = [short for short in FUNCTION_NAMES if short in LIBRARY_FUNCTIONS]
    casadi_c = _casadi_code(name, [functions[short] for short in library_functions])
    controller_c = _casadi_code(f"{name}_controller",
                                [functions[short] for short in CONTROLLER_FUNCTIONS])
    environment = template_environment()
    values = _c_values(spec, functions)
    init = environment.get_template("package_init.py.j2").render(
        spec=spec, description=_docstring_safe(spec.description))
    normalized = {"tool": f"gradflow-codegen {__version__}", "hash": model.hash,
                  "basis": spec.basis, "model": json.loads(model.normalized)}

    def render(template: str, **extra) -> bytes:
        return environment.get_template(template).render(values, **extra).encode()

    files = {
        "__init__.py": init.encode(),
        SPEC_FILE: spec.to_json().encode(),
        **runtime_sources(),
        **static_c_sources(),
        f"{name}_model.h": render("model.h.j2"),
        f"{name}_controller.h": render("controller.h.j2"),
        f"{name}_controller.c": render("controller.c.j2",
                                       casadi=_internal_casadi_code(controller_c)),
        f"{name}_casadi.c": _quiet_casadi_warnings(casadi_c).encode(),
        f"{name}_lanes.c": lanes.lanes_source(name, functions["step_pi"]).encode(),
        f"{name}.h": render("loop.h.j2"),
        f"{name}.c": render("library.c.j2"),
        MODEL_FILE: (json.dumps(normalized, indent=2, sort_keys=False) + "\n").encode(),
        HASH_FILE: (model.hash + "\n").encode(),
        BUILD_KEY_FILE: (key + "\n").encode(),
    }
    files.update(_serialized(functions))
    return files


def _casadi_code(file_stem: str, functions: list) -> str:
    """CasADi's generated C of these functions (their names are their own; the file stem
    prefixes CasADi's internal symbols)."""
    with tempfile.TemporaryDirectory(prefix="gradflow-casadi-") as scratch:
        generator = casadi.CodeGenerator(f"{file_stem}.c", {"with_header": False})
        for function in functions:
            generator.add(function)
        generator.generate(scratch + os.sep)
        return Path(scratch, f"{file_stem}.c").read_text()


def _serialized(functions: Functions) -> dict[str, bytes]:
    """The functions Python calls, serialized (for a package without a compiled library)."""
    with tempfile.TemporaryDirectory(prefix="gradflow-casadi-") as scratch:
        serialized = {}
        for short in PYTHON_FUNCTIONS:
            path = Path(scratch, f"{short}.casadi")
            functions[short].save(str(path))
            serialized[f"functions/{short}.casadi"] = path.read_bytes()
        return serialized


def _work_sizes(functions: list, prefix: str = "") -> dict:
    """The work array sizes CasADi's functions need (one padding entry: no empty arrays)."""
    return {f"{prefix}sz_arg": max(f.sz_arg() for f in functions),
            f"{prefix}sz_res": max(f.sz_res() for f in functions),
            f"{prefix}sz_iw": max(f.sz_iw() for f in functions) + 1,
            f"{prefix}sz_w": max(f.sz_w() for f in functions) + 1}


def _c_values(spec: ControllerSpec, functions: Functions) -> dict:
    """The values the C templates fill in: the spec's sizes, basis and defaults as C
    literals, CasADi's work array sizes, the runtime's shared numbers."""
    rows = spec.rows
    tone = constants.fastest_tone(spec.degrees, spec.kappa)  # periods per interval
    return {
        "prefix": spec.name, "PREFIX": spec.name.upper(),
        "n": spec.n, "m": spec.m, "nb": len(spec.brackets), "n_params": len(spec.parameters),
        "states": list(spec.states), "controls": list(spec.controls),
        "parameter_names": list(spec.parameters), "actuator_names": list(spec.actuators),
        "n_actuators": len(spec.actuators), "nr": len(rows),
        "n_obstacles": spec.obstacles, "n_positions": len(spec.positions),
        "positions": list(spec.positions), "moving_obstacles": spec.moving_obstacles,
        "default_limits": [_c_bound(spec.limits.get(row)) for row in rows],
        "default_rate_limits": [_c_bound(spec.rate_limits.get(row)) for row in rows],
        "default_hold": c_double(spec.hold or 0.0),
        "default_smooth": constants.SMOOTH_AUTO if spec.smooth is None else int(spec.smooth),
        "samplings": constants.SAMPLING, "default_sampling": spec.sampling,
        "default_max_epsilon": c_double(spec.max_epsilon or 0.0),
        "default_doublings": constants.DEFAULT_DOUBLINGS,
        "predict_steps": spec.simulation["substeps"],
        "fastest_tone": max(1, tone),
        "bound_cells": constants.bound_cells(tone),
        "ramps": [c_double(value) for value in constants.RAMPS],
        "default_gamma": c_double(spec.gamma), "default_epsilon": c_double(spec.epsilon),
        "default_parameters": [c_double(value) for value in spec.parameters.values()],
        "api_functions": [function.name for function in interface.CONTROLLER_API],
        "options_fields": interface.options_declaration(spec.name, len(rows)),
        "prototype": lambda function: interface.prototype(spec.name, function),
        "s1": list(spec.fields), "kappa": list(spec.kappa),
        "first": [first for first, _ in spec.brackets],
        "second": [second for _, second in spec.brackets],
        "signs": list(spec.signs), "degrees": list(spec.degrees),
        **_second_waveforms(spec.degrees),
        "has_feedforward": spec.feedforward,
        "has_lanes": lanes.has_kernel(functions["step_pi"]),
        "lanes": constants.LANES, "lane_kinds": [k.upper() for k in constants.LANE_KINDS],
        "lanes_sz_w": functions["step_pi"].sz_w() + 1,
        "angles": list(spec.angle_indices), "angle_names": list(spec.angles),
        **_work_sizes([functions[short] for short in LIBRARY_FUNCTIONS]),
        **_work_sizes([functions[short] for short in CONTROLLER_FUNCTIONS], "controller_"),
        "constants": [(name, c_literal(value)) for name, value in constants.C_CONSTANTS],
        "min_limit": f"{constants.MIN_LIMIT:g}", "min_epsilon": f"{constants.MIN_EPSILON:g}",
        "sample_tolerance": f"{constants.SAMPLE_TOLERANCE:g}",
        "singular_tol": f"{constants.SINGULAR_TOL:g}",
        "status_codes": constants.STATUS_CODES, "fields": constants.SETTING_FIELDS,
        "modes": constants.MODES, "keeps": constants.KEEP,
        "tableau": {"c": [c_double(v) for v in constants.DP_C],
                    "a": [c_double(v) for row in constants.DP_A for v in row],
                    "b": [c_double(v) for v in constants.DP_B],
                    "e": [c_double(v) for v in constants.DP_E]},
    }


def _second_waveforms(degrees) -> dict:
    """Per bracket entry, its second dither waveform (constants.SECOND_WAVEFORMS) for the
    C: sine or cosine, its number of terms and per term the angle factor (harmonic times
    2 pi, radians per turn) and the weight, padded to the most terms this model's degrees
    have; and its bounds: peak, rate (units of W), swing of its integral (units of 1 / W)."""
    waveforms = [constants.SECOND_WAVEFORMS[d] for d in degrees]
    terms = max((len(pairs) for _, pairs in waveforms), default=1)
    padded = [list(pairs) + [(0, 0)] * (terms - len(pairs)) for _, pairs in waveforms]

    def bound(degree, weight):
        return c_double(sum(abs(c) * weight(h) for h, c in constants.SECOND_WAVEFORMS[degree][1]))

    return {"wave_terms": terms, "wave_kind": [int(kind == "sin") for kind, _ in waveforms],
            "wave_count": [len(pairs) for _, pairs in waveforms],
            "wave_angle": [[c_double(h * (2.0 * math.pi)) for h, _ in row] for row in padded],
            "wave_weight": [[c_double(c) for _, c in row] for row in padded],
            "second_peak": [bound(d, lambda h: 1) for d in degrees],
            "second_rate": [bound(d, lambda h: h) for d in degrees],
            "second_reach": [bound(d, lambda h: 1 / h) for d in degrees]}


def _c_bound(value: float | None) -> str:
    """A bound as a C literal (INFINITY for none)."""
    return "INFINITY" if value is None else c_double(value)


def runtime_sources() -> dict[str, bytes]:
    """gradflow_codegen/runtime/*.py, the package's ``_runtime/``."""
    folder = PACKAGE / "runtime"
    return {f"{RUNTIME_FOLDER}/{path.name}": path.read_bytes()
            for path in sorted(folder.glob("*.py"))}


def static_c_sources() -> dict[str, bytes]:
    """gradflow_codegen/runtime/c/: the law and the loops, the same for every model, beside
    the generated C that includes them."""
    return {path.name: path.read_bytes() for path in sorted(STATIC_C.iterdir())
            if path.suffix in (".c", ".h")}


#: What CasADi's generated code trips in strict builds (and our code does not): parameters a
#: function may not use, its exported functions without prototypes, double literals in
#: float builds, internal functions the law does not call. Silenced only around CasADi's
#: part.
_CASADI_WARNINGS = ("-Wunused-parameter", "-Wmissing-prototypes", "-Wfloat-conversion",
                    "-Wdouble-promotion", "-Wfloat-equal", "-Wshadow", "-Wcast-qual",
                    "-Wunused-function")
#: The pragmas that push the diagnostic state and silence them (popped after CasADi's code).
_QUIET = ("#if defined(__GNUC__)\n#pragma GCC diagnostic push\n"
          + "".join(f'#pragma GCC diagnostic ignored "{flag}"\n' for flag in _CASADI_WARNINGS)
          + "#endif\n")
_LOUD = "#if defined(__GNUC__)\n#pragma GCC diagnostic pop\n#endif\n"


def _quiet_casadi_warnings(casadi_c: str) -> str:
    """CasADi's code between pragmas that silence :data:`_CASADI_WARNINGS`, so that
    -Wall -Wextra -Werror builds (and the stricter float checks) of the whole file stay
    clean; the code after it is warning-free on its own. Its functions keep default
    visibility (Python binds them by name), its helpers are hidden."""
    return ("#if defined(__GNUC__)\n#define GCC_HASCLASSVISIBILITY 1\n#endif\n" + _QUIET
            + casadi_c + "\n" + _LOUD)


#: libm's double functions CasADi's code may call: the float build calls their ``f``
#: forms (``sinf``), so that a float controller never computes in double.
_MATH_FUNCTIONS = ("acos", "acosh", "asin", "asinh", "atan", "atan2", "atanh", "cbrt", "ceil",
                   "copysign", "cos", "cosh", "erf", "erfc", "exp", "exp2", "expm1", "fabs",
                   "floor", "fmax", "fmin", "fmod", "hypot", "log", "log10", "log1p", "log2",
                   "pow", "remainder", "round", "sin", "sinh", "sqrt", "tan", "tanh", "trunc")
_MATH_CALL = re.compile(r"\b(" + "|".join(_MATH_FUNCTIONS) + r")\(")
#: CasADi's helper functions (casadi_copy, casadi_sq ...) are defined without a linkage
#: keyword; its functions carry CASADI_SYMBOL_EXPORT.
_CASADI_HELPER = re.compile(r"^((?:void|int|casadi_real|casadi_int) casadi_\w+\()", re.M)


def _internal_casadi_code(casadi_c: str) -> str:
    """The controller's CasADi code made internal to its translation unit (every function
    static, ``casadi_int`` an int, ``casadi_real`` the controller's real type), once with
    libm's float functions for float builds and once as CasADi printed it for double
    builds, between the warning pragmas of :func:`_quiet_casadi_warnings`."""
    code = _CASADI_HELPER.sub(r"static \1", casadi_c)
    single = _MATH_CALL.sub(lambda call: call.group(1) + "f(", code)
    return ("/* CasADi's code of the functions the law calls, internal to this file. */\n"
            "#define casadi_real real_t\n#define casadi_int int\n"
            "#define CASADI_SYMBOL_EXPORT static\n" + _QUIET
            + "#if GRADFLOW_REAL_KIND == 1\n" + single + "#else\n" + code + "#endif\n"
            + _LOUD + "#undef casadi_real\n#undef casadi_int\n#undef CASADI_SYMBOL_EXPORT\n")


def _docstring_safe(text: str) -> str:
    return text.strip().replace("\\", "\\\\").replace('"""', "'''")
