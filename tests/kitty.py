"""The kitty curve, from the script that writes its models (one source of the data)."""

from __future__ import annotations

import importlib.util

from .conftest import ROOT

_spec = importlib.util.spec_from_file_location("kitty_curve", ROOT / "models" / "kitty_curve.py")
kitty_curve = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(kitty_curve)


def xc(s):
    return kitty_curve.curve(s)[0]


def yc(s):
    return kitty_curve.curve(s)[1]
