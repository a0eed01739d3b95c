"""`gradflow-gen report`: the derived formulas as Markdown with LaTeX (like paper section 5)."""

from __future__ import annotations

import sympy

from ..derivation.derive import EPSILON, GAMMA, PHASE, Derivation
from .check import dither_lines


def _latex(expr: sympy.Basic) -> str:
    """LaTeX with the gain and the small parameter shown as gamma and varepsilon."""
    symbols = {GAMMA: sympy.Symbol("gamma"), EPSILON: sympy.Symbol("varepsilon")}
    return sympy.latex(expr.subs(symbols))


def _markdown_text(text: str) -> str:
    """Plain text for Markdown with LaTeX: every character that Markdown, HTML or the math
    renderer would interpret ($ \\ ` * _ { } [ ] < > # | ~) escaped."""
    escaped = "".join("\\" + c if c in "\\`*_{}[]<>#|~$" else c for c in text)
    return escaped.replace("&", "&amp;")


def report(model) -> str:
    """What ``gradflow-gen report`` writes: the model's brackets, F, F^-1 (when small),
    grad P, the coefficients a and the controls u as Markdown with LaTeX.

    Parameters
    ----------
    model : Model, str or PathLike
        A model, or a model file's path.

    Returns
    -------
    str
        Markdown (in a notebook: ``IPython.display.Markdown(report(model))``).

    Raises
    ------
    ModelError
        A bad model.
    """
    from ..derivation.derive import derive
    from ..frontend.model import as_model

    return report_markdown(derive(as_model(model)))


def report_markdown(derivation: Derivation) -> str:
    """Brackets, F, F^-1 (when small), grad P, a and u as Markdown."""
    model, basis = derivation.model, derivation.basis
    names = basis.names(model.plant.controls)
    labels = [entry.label(model.plant.controls) for entry in basis.brackets]
    a_labels = ([f"a_{{{name}}}" for name in names["fields"]]
                + ["a_{" + label.replace("[", "").replace("]", "").replace(", ", "") + "}"
                   for label in labels])
    out = [f"# {model.name}", ""]
    if model.presentation.description:
        out += [_markdown_text(model.presentation.description.strip()), ""]
    out += [f"States $x = ({', '.join(model.plant.states)})$, time ${model.plant.time}$, "
            f"inputs ${', '.join(model.plant.controls)}$.", ""]
    out += ["## Vector fields", ""]
    for k, name in enumerate(model.plant.controls):
        out.append(f"$$ {name}(x, {model.plant.time}) = {_latex(derivation.fields[:, k])} $$")
    out += ["", "## Lie brackets $[f, g] = \\frac{\\partial g}{\\partial x} f - "
            "\\frac{\\partial f}{\\partial x} g$", ""]
    if not basis.brackets:
        out.append("Fully actuated: no brackets are needed.")
    for column, label in enumerate(labels):
        out.append(f"$$ {label} = {_latex(derivation.brackets[:, column])} $$")
    out += ["", f"## Basis ({'chosen by the tool' if basis.chosen else 'from the model'})", "",
            f"$S_1 = \\{{{', '.join(names['fields'])}\\}}$, "
            f"brackets $\\{{{', '.join(labels)}\\}}$ (degree {basis.degree}), "
            f"$\\kappa = ({', '.join(map(str, basis.kappa))})$.", "",
            f"$$ \\mathcal F(x, {model.plant.time}) = {_latex(derivation.F)} $$", ""]
    if basis.brackets:
        for line in dither_lines(derivation):
            out += [_markdown_text(line[0].upper() + line[1:] + "."), ""]
    if derivation.determinant is not None:
        out.append(f"$$ \\det \\mathcal F = {_latex(derivation.determinant)} $$")
    if derivation.F_inverse is not None:
        out.append(f"$$ \\mathcal F^{{-1}} = {_latex(derivation.F_inverse)} $$")
    else:
        out.append("$\\mathcal F^{-1}$ is not formed symbolically: the generated code solves "
                   "$\\mathcal F a = -\\gamma \\nabla_x P$ numerically.")
    out += ["", "## Potential and gradient", ""]
    if derivation.gradient is not None:
        out += [f"$$ P(x, {model.plant.time}) = {_latex(model.objective.potential)} $$",
                f"$$ \\nabla_x P = {_latex(derivation.gradient)} $$", ""]
    else:
        out += [_potential_summary(model), ""]
    out += ["## Coefficients $a = -\\gamma \\mathcal F^{-1} \\nabla_x P$", ""]
    if derivation.coefficients is not None:
        for label, value in zip(a_labels, derivation.coefficients):
            out.append(f"$$ {label} = {_latex(value)} $$")
    else:
        out.append("Solved numerically at each sampling instant.")
    out += ["", "## Controls", "",
            "With $a$ frozen at the sampling instants $t_j$ for $\\pi_\\varepsilon$-solutions "
            "($\\tau = t - t_j$), or evaluated at $(x(t), t)$ for classical solutions "
            "($\\tau = t$):", ""]
    symbols = dict(zip(derivation.a, [sympy.Symbol(label) for label in a_labels]))
    symbols[PHASE] = sympy.Symbol("tau")
    for name, value in zip(model.plant.controls, derivation.control_law):
        out.append(f"$$ u_{{{name}}} = {_latex(value.subs(symbols))} $$")
    return "\n".join(out) + "\n"


def _potential_summary(model) -> str:
    """What a potential too large to print is (an obstacle map, say)."""
    obstacles = model.objective.obstacles
    what = "" if obstacles is None else (
        f" over {len(obstacles.disks)} disk obstacles"
        + (" (moving)" if obstacles.moving else "")
        + (" in a disk workspace" if obstacles.workspace is not None else ""))
    return (f"$P$ is too large to print{what}: its gradient is derived exactly by "
            "algorithmic differentiation in the generated code (reverse mode, linear in the "
            "size of $P$).")
