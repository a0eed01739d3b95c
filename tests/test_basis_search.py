"""The basis search is polynomial: a greedy rank-increasing choice comes before any
combinatorial one (it ran out of a 20 s budget on a 12-state, 8-input system)."""

from __future__ import annotations

import time

import pytest
import sympy

from gradflow_codegen.derivation.basis import resolve_basis
from gradflow_codegen.frontend.basis_entries import Bracket
from gradflow_codegen.frontend.model import load_model


def wide_model(m: int, extra: int) -> str:
    """n = m + extra states; f_k = e_k, and the `extra` fields before f_m also move x_(m+j)
    with x_m, so that exactly the brackets [f_k, f_m] of those fields span the rest."""
    n = m + extra
    states = [f"x{i}" for i in range(1, n + 1)]
    lines = [f"name: wide{n}", f"states: [{', '.join(states)}]", "vector_fields:"]
    for k in range(1, m + 1):
        components = ["0"] * n
        components[k - 1] = "1"
        j = k - (m - extra - 1)
        if 1 <= j <= extra:
            components[m + j - 1] = f"x{m}"
        lines.append(f"  f{k}: [{', '.join(components)}]")
    lines.append("potential: " + " + ".join(f"{s}**2" for s in states))
    lines.append(f"simulation: {{x0: [{', '.join(['0.5'] * n)}], t_final: 1}}")
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("m, extra, seconds", [(8, 4, 2.0), (13, 7, 10.0)])
def test_a_wide_system_finds_its_brackets_quickly(tmp_path, m, extra, seconds):
    path = tmp_path / f"wide{m + extra}.yaml"
    path.write_text(wide_model(m, extra))
    model = load_model(str(path))
    x = sympy.Matrix(model.state_symbols)
    fields = sympy.Matrix.hstack(*[sympy.Matrix(column) for column in model.plant.vector_fields])
    start = time.process_time()  # CPU time: a busy machine does not fail it
    basis, _ = resolve_basis(model, fields, x)
    spent = time.process_time() - start
    assert spent < seconds, spent
    assert basis.fields == tuple(range(m))
    expected = {Bracket((k, m - 1)) for k in range(m - extra - 1, m - 1)}
    assert set(basis.brackets) == expected and basis.score > 0
