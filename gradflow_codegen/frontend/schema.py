"""The field table of the model file: what every mapping may hold, for the loader and for
editors (``gradflow-gen schema`` prints it as a JSON Schema, draft 2020-12).

The loader takes its allowed and required keys from :data:`SECTIONS` (one table, so the
schema cannot drift from what is accepted); the loader still checks much more than the
schema can say (declared names, expressions, shapes against n and m, ranges).
"""

from __future__ import annotations

import json

from ..runtime.constants import MAX_SUBSTEPS

DRAFT = "https://json-schema.org/draft/2020-12/schema"
SCHEMA_ID = "https://gradflow-codegen.invalid/model.schema.json"

_NAME = {"type": "string", "pattern": "^[A-Za-z][A-Za-z0-9_]*$",
         "description": "an identifier (not starting with _, not a Python keyword)"}
_EXPRESSION = {"type": ["string", "number"],
               "description": "an expression of the model language (numbers, declared names, "
                              "+ - * / **, pi, E, sin ... max, wrap, where)"}
_NUMBER = {"type": ["number", "string"], "description": "a number or a constant expression"}
_POSITIVE = {**_NUMBER, "description": "a positive number or constant expression"}
_NAMES = {"type": "array", "items": _NAME}
_EXPRESSIONS = {"type": "array", "items": _EXPRESSION}
#: The most disks an obstacles block may hold (the generation targets: 1,000 disks in under
#: a minute, benchmarks/RESULTS.md).
MAX_DISKS = 1000
_NUMBERS = {"type": "array", "items": _NUMBER}
_PAIR = {"type": "array", "prefixItems": [_NAME, _NAME], "items": False, "minItems": 2}
_TRIPLE = {"type": "array", "prefixItems": [_NAME, _PAIR], "items": False, "minItems": 2}
_BRACKET = {"oneOf": [_PAIR, _TRIPLE, {"type": "array", "prefixItems": [_NAME, _TRIPLE],
                                       "items": False, "minItems": 2}],
            "description": "[f_j1, f_j2] (degree 2), [f_i, [f_i, f_j]] (degree 3) or "
                           "[f_i, [f_i, [f_i, f_j]]] (degree 4)"}


def _mapping(properties: dict, required: tuple = (), description: str = "") -> dict:
    section = {"type": "object", "properties": properties, "additionalProperties": False}
    if required:
        section["required"] = list(required)
    if description:
        section["description"] = description
    return section


def _ref(name: str) -> dict:
    return {"$ref": f"#/$defs/{name}"}


#: Every mapping of a model file: its keys (JSON Schema fragments) and required keys.
SECTIONS: dict[str, dict] = {
    "model": _mapping({
        "name": {**_NAME, "description": "names the generated package"},
        "description": {"type": "string"},
        "states": {**_NAMES, "minItems": 1},
        "time": {**_NAME, "description": "the time's name", "default": "t"},
        "parameters": {"type": "object", "additionalProperties": _NUMBER,
                       "description": "run-time inputs with their default values"},
        "definitions": {"type": "object", "additionalProperties": _EXPRESSION,
                        "description": "ordered: each may use the ones before it"},
        "vector_fields": {"type": "object", "minProperties": 1,
                          "additionalProperties": {"type": "array", "items": _EXPRESSION},
                          "description": "control name -> its field, one entry per state"},
        "potential": {"oneOf": [_EXPRESSION, _ref("potential_kind")]},
        "basis": {**_ref("basis"), "description": "S1 and the brackets; chosen by the tool "
                                                  "when absent"},
        "controller": _ref("controller"),
        "simulation": _ref("simulation"),
        "obstacles": _ref("obstacles"),
        "angles": {**_NAMES, "description": "2 pi-periodic states"},
        "target": {**_EXPRESSIONS, "description": "x*, one expression (in time and the "
                                                   "parameters) per state"},
        "plot": _ref("plot"),
        "actuators": {"type": "object", "additionalProperties": _ref("actuator"),
                      "minProperties": 1,
                      "description": "what the motors see, y = M u (linear in the controls), "
                                     "each with its own limits"},
        "units": _ref("units"),
    }, required=("name", "states", "vector_fields", "potential"),
        description="a gradflow-codegen model file (docs/method.md, the model file)"),
    "basis": _mapping({
        "fields": {**_NAMES, "description": "S1: the fields used as they are"},
        "brackets": {"type": "array", "items": _BRACKET,
                     "description": "the bracket entries, in F's column order"},
        "kappa": {"type": "array", "items": {"type": "integer", "minimum": 1,
                                             "maximum": 10000},
                  "description": "one distinct frequency number per bracket entry, checked by "
                                 "the frequency screen (default: the screen's choice)"},
    }, required=("fields", "brackets")),
    "controller": _mapping({
        "gamma": {**_POSITIVE, "description": "the gradient flow's gain", "default": 1},
        "epsilon": {**_POSITIVE, "description": "the sampling interval and the dithers' "
                                                "period", "default": 0.1},
        "feedforward": {"type": "array", "items": _EXPRESSION,
                        "description": "one expression in time per control, added to u "
                                       "(default: zeros)"},
        "limits": {"type": "object", "additionalProperties": _POSITIVE,
                   "description": "control name -> U, |u| <= U by local time scaling"},
        "rate_limits": {"type": "object", "additionalProperties": _POSITIVE,
                        "description": "control name -> A, |du/dt| <= A by local time "
                                       "scaling"},
        "smooth": {"type": "boolean", "description": "warp each interval so that every "
                                                     "control is 0 at every sampling instant "
                                                     "(default: on when rates are limited)"},
        "hold": {**_POSITIVE, "description": "zero controls within this distance of the "
                                             "target (resume beyond twice it); needs target"},
        "sampling": {"oneOf": [
            {"enum": ["fixed", "adaptive"]},
            {"type": "object", "properties": {
                "mode": {"enum": ["fixed", "adaptive"]},
                "max_epsilon": {**_POSITIVE, "description": "the longest nominal interval "
                                                             "(>= epsilon; default 64 epsilon)"}},
             "required": ["mode"], "additionalProperties": False}],
            "description": "fixed: every interval epsilon long (default); adaptive: each "
                           "interval's length chosen among epsilon 2^k by the model's "
                           "prediction of the fastest descent of log P per second"},
        "flow": {"enum": ["gradient", "normalized"],
                 "description": "the reference flow: -gamma grad P (default), or the "
                                "normalized -gamma min(1, d/rho) grad log P / |grad log P|"},
        "rho": {**_POSITIVE, "description": "the normalized flow slows within rho of the "
                                            "target (default 0.5)"},
    }),
    "actuator": _mapping({
        "value": {**_EXPRESSION, "description": "linear in the controls, coefficients "
                                                "constant or parameters"},
        "limit": _POSITIVE,
        "rate_limit": _POSITIVE,
    }, required=("value",)),
    "units": _mapping({
        "states": {"type": "object", "additionalProperties": {"type": "string"},
                   "description": "state name -> its unit (e.g. m, rad)"},
        "controls": {"type": "object", "additionalProperties": {"type": "string"},
                     "description": "control or actuator name -> its unit (e.g. m/s, "
                                    "rad/s)"},
    }),
    "simulation": _mapping({
        "x0": {**_NUMBERS, "description": "the initial state (default: zeros)"},
        "t0": {**_NUMBER, "description": "the start time", "default": 0},
        "t_final": {**_NUMBER, "description": "the end time (default: t0 + 10)"},
        "substeps": {"type": "integer", "minimum": 1, "maximum": MAX_SUBSTEPS,
                     "description": "fixed RK4 steps per interval (default: 50, or 16 per "
                                    "period of the fastest dither tone when that is more)"},
    }),
    "plot": _mapping({
        "position": {**_NAMES, "minItems": 2, "maxItems": 2},
        "heading": _NAME,
        "trailers": {"type": "array", "items": _mapping({"heading": _NAME,
                                                          "hitch": _POSITIVE},
                                                         required=("heading", "hitch"))},
    }, required=("position",)),
    "obstacles": _mapping({
        "coordinates": {**_NAMES, "minItems": 1},
        "workspace": _ref("disk"),
        "disks": {"type": "array", "items": _ref("disk"), "maxItems": MAX_DISKS},
    }, required=("coordinates",)),
    "disk": _mapping({"center": {**_EXPRESSIONS, "description": "expressions in time and "
                                                               "the parameters"},
                      "radius": {**_EXPRESSION, "description": "positive at t0; may depend on "
                                                               "time and the parameters"}},
                     required=("center", "radius")),
    "potential_kind": {"type": "object", "minProperties": 1, "maxProperties": 1,
                       "additionalProperties": False,
                       "properties": {kind: _ref(f"{kind}_parameters")
                                      for kind in ("navigation", "artificial", "barrier")}},
    "navigation_parameters": _mapping({"target": _EXPRESSIONS,
                                       "K": {"oneOf": [_POSITIVE, {"const": "auto"}],
                                             "description": "a whole number, or auto"}},
                                      required=("target", "K"),
                                      description="the paper's navigation function"),
    "artificial_parameters": _mapping({"target": _EXPRESSIONS, "K": _POSITIVE},
                                      required=("target", "K"),
                                      description="P = |x - x*|^2 (1 + K / phi)"),
    "barrier_parameters": _mapping({"target": _EXPRESSIONS,
                                    "weight": {**_POSITIVE, "description": "w (default 0.05)"},
                                    "range": {**_POSITIVE, "description": "s0 (default 0.3)"}},
                                   required=("target",),
                                   description="P = |x - x*|^2 (1 + w sum_i b(s_i)), a "
                                               "short-range barrier for cluttered maps"),
}


def keys(section: str) -> set[str]:
    """The keys a mapping of the model file may hold (what the loader allows)."""
    return set(SECTIONS[section]["properties"])


def required(section: str) -> tuple[str, ...]:
    return tuple(SECTIONS[section].get("required", ()))


def model_schema() -> dict:
    """The JSON Schema of a model file."""
    return {"$schema": DRAFT, "$id": SCHEMA_ID, "title": "gradflow-codegen model file",
            **{key: value for key, value in SECTIONS["model"].items()},
            "$defs": {name: section for name, section in SECTIONS.items() if name != "model"}}


def schema_text() -> str:
    return json.dumps(model_schema(), indent=2) + "\n"
