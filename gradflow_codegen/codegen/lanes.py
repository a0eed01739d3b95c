"""The pi_eps step over a group of batch members at once: ``<name>_lanes.c``.

CasADi's C steps one member per call, and most of a step's time is the scalar ``sin`` and
``cos`` of the vector fields (libm's ``__sincos_fma``). This module prints the same step
(the ``step_pi`` SX function, instruction by instruction, in CasADi's order) over
GRADFLOW_LANES members at once, member-innermost: value k of lane l is at
``[k * GRADFLOW_LANES + l]``. Arithmetic is a loop over the lanes that the compiler turns
into SIMD instructions; the transcendental functions go through the lane math table of
runtime/c/gradflow_lanes.c, which calls glibc's vector functions (libmvec) where the
machine has them and libm lane by lane elsewhere. With libm the lanes compute bit for bit
what CasADi's C computes; with libmvec sin, cos, tan, exp and log are within 4 ulp.

A step with an operation this printer does not know gets no lane kernel
(:class:`LanesUnsupported`): its batches step member by member, as single runs do.
"""

from __future__ import annotations

import math

import casadi as ca

class LanesUnsupported(Exception):
    """The step uses an operation without a lane form."""


def _literal(value: float) -> str:
    """A C literal of the double ``value``, exact (repr round-trips), HUGE_VAL and NAN
    (math.h) for the values without digits."""
    if math.isnan(value):
        return "NAN"
    if math.isinf(value):
        return "HUGE_VAL" if value > 0 else "-HUGE_VAL"
    text = repr(float(value))
    return text if any(sign in text for sign in ".e") else text + ".0"


def _operators() -> tuple[dict, dict, dict]:
    unary = {ca.OP_NEG: "-{0}", ca.OP_TWICE: "2. * {0}", ca.OP_SQ: "{0} * {0}",
             ca.OP_INV: "1. / {0}", ca.OP_FABS: "fabs({0})", ca.OP_SQRT: "sqrt({0})",
             ca.OP_FLOOR: "floor({0})", ca.OP_CEIL: "ceil({0})", ca.OP_NOT: "!{0}",
             ca.OP_ASSIGN: "{0}", ca.OP_SIGN: "({0} < 0. ? -1. : {0} > 0. ? 1. : {0})",
             ca.OP_ASIN: "asin({0})", ca.OP_ACOS: "acos({0})", ca.OP_ATAN: "atan({0})",
             ca.OP_SINH: "sinh({0})", ca.OP_COSH: "cosh({0})", ca.OP_TANH: "tanh({0})",
             ca.OP_ASINH: "asinh({0})", ca.OP_ACOSH: "acosh({0})", ca.OP_ATANH: "atanh({0})",
             ca.OP_ERF: "erf({0})", ca.OP_EXPM1: "expm1({0})", ca.OP_LOG1P: "log1p({0})"}
    binary = {ca.OP_ADD: "{0} + {1}", ca.OP_SUB: "{0} - {1}", ca.OP_MUL: "{0} * {1}",
              ca.OP_DIV: "{0} / {1}", ca.OP_LT: "{0} < {1}", ca.OP_LE: "{0} <= {1}",
              ca.OP_EQ: "{0} == {1}", ca.OP_NE: "{0} != {1}", ca.OP_AND: "{0} && {1}",
              ca.OP_OR: "{0} || {1}", ca.OP_IF_ELSE_ZERO: "{0} ? {1} : 0.",
              ca.OP_POW: "pow({0}, {1})", ca.OP_CONSTPOW: "pow({0}, {1})",
              ca.OP_ATAN2: "atan2({0}, {1})", ca.OP_FMIN: "fmin({0}, {1})",
              ca.OP_FMAX: "fmax({0}, {1})", ca.OP_FMOD: "fmod({0}, {1})",
              ca.OP_HYPOT: "hypot({0}, {1})", ca.OP_COPYSIGN: "copysign({0}, {1})"}
    vector = {ca.OP_SIN: "sin", ca.OP_COS: "cos", ca.OP_TAN: "tan", ca.OP_EXP: "exp",
              ca.OP_LOG: "log"}
    return unary, binary, vector


def lane_statements(function: ca.Function) -> list[str]:
    """The C statements of ``function`` over the lanes, one per instruction: ``w`` is the
    work array (sz_w rows of GRADFLOW_LANES), ``in<i>``/``out<j>`` the lane-major inputs
    and outputs, ``math`` the lane math table."""
    if not function.is_a("SXFunction"):
        raise LanesUnsupported(f"{function.name()} is not a straight-line (SX) function")
    unary, binary, vector = _operators()
    lanes = "for (l = 0; l < GRADFLOW_LANES; ++l) "
    statements = []
    for k in range(function.n_instructions()):
        op, out = function.instruction_id(k), function.instruction_output(k)
        operands = function.instruction_input(k)
        if op == ca.OP_INPUT:
            statements.append(f"{lanes}w[{out[0]}][l] = in{operands[0]}"
                              f"[{operands[1]} * GRADFLOW_LANES + l];")
        elif op == ca.OP_OUTPUT:
            statements.append(f"{lanes}out{out[0]}[{out[1]} * GRADFLOW_LANES + l] = "
                              f"w[{operands[0]}][l];")
        elif op == ca.OP_CONST:
            statements.append(f"{lanes}w[{out[0]}][l] = "
                              f"{_literal(function.instruction_constant(k))};")
        elif op in vector:
            statements.append(f"math->{vector[op]}(w[{out[0]}], w[{operands[0]}]);")
        elif op in unary:
            statements.append(f"{lanes}w[{out[0]}][l] = "
                              + unary[op].format(f"w[{operands[0]}][l]") + ";")
        elif op in binary:
            statements.append(f"{lanes}w[{out[0]}][l] = " + binary[op].format(
                *(f"w[{i}][l]" for i in operands)) + ";")
        else:
            raise LanesUnsupported(f"{function.name()}: CasADi operation {op} has no lane "
                                   "form")
    return statements


def has_kernel(function: ca.Function) -> bool:
    """Whether the step has a lane kernel."""
    try:
        lane_statements(function)
    except LanesUnsupported:
        return False
    return True


def lanes_source(prefix: str, function: ca.Function) -> str:
    """``<prefix>_lanes.c``: the step over the lanes and the lane math table (the static
    runtime/c/gradflow_lanes.c), or a file that says there is no kernel."""
    head = ("/* ----------------------------------------------------------------------------"
            "--------\n"
            f" * gradflow-codegen: {prefix}'s pi_eps step over GRADFLOW_LANES batch members "
            "at once,\n * printed from the CasADi step's instructions (codegen/lanes.py). "
            "Member-innermost:\n * value k of lane l is at [k * GRADFLOW_LANES + l].\n"
            " * ----------------------------------------------------------------------------"
            "------ */\n"
            f'#include "{prefix}_model.h"\n')
    try:
        statements = lane_statements(function)
    except LanesUnsupported as reason:
        head += '#include "gradflow_lanes.h"\n\n'
        return head + (f"/* No lane kernel: {reason}. Batches step member by member. */\n"
                       "int GRADFLOW_MODEL(lane_mode)(int request) {\n"
                       "  (void)request;\n  return GRADFLOW_LANES_NONE;\n}\n")
    return head + '#include "gradflow_lanes.c"\n\n' + kernel_definition(
        "GRADFLOW_MODEL(step_pi_lanes)", function.n_in(), function.n_out(), statements,
        "GRADFLOW_LANE_CLONES\n")


def kernel_definition(name: str, inputs: int, outputs: int, statements: list[str],
                      attributes: str = "") -> str:
    """The C function ``name(arg, res, w)`` (``attributes`` before it) that runs
    ``statements`` (lane_statements) over the lanes, through a static function of its inputs,
    outputs and work as restrict parameters: distinct arrays, so the compiler keeps values
    in registers across stores and checks no overlap at run time."""
    body = "\n".join(f"  {statement}" for statement in statements)
    used = [(f"const double* restrict in{i}", f"arg[{i}]") for i in range(inputs)
            if f"in{i}[" in body]
    used += [(f"double* restrict out{i}", f"res[{i}]") for i in range(outputs)
             if f"out{i}[" in body]
    used += [("double (*restrict w)[GRADFLOW_LANES]", "w"),
             ("const lane_math_t* math", "lane_math()")]
    inner = "lanes_body"
    indent = " " * (len(name) + 6)
    return (f"static GRADFLOW_LANE_INLINE void {inner}("
            + ",\n    ".join(parameter for parameter, _ in used) + ") {\n  int l;\n"
            + ("" if "math->" in body else "  (void)math;  /* no transcendental function */\n")
            + f"{body}\n}}\n\n{attributes}"
            f"void {name}(const double* const* arg, double* const* res,\n"
            f"{indent}double (*w)[GRADFLOW_LANES]) {{\n"
            f"  {inner}(" + ", ".join(argument for _, argument in used) + ");\n}\n")
