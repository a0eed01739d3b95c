"""Pages of the site generated from the code at build time (into docs/_generated/, not
committed): the model-file reference from the schema's field table, the command-line
reference from the argparse parsers, the gallery from docs/figures.py's list, and the
example notebook (executed by myst-nb during the build)."""

from __future__ import annotations

import argparse
import functools
import json
import re
from pathlib import Path

DOCS = Path(__file__).resolve().parent.parent
ROOT = DOCS.parent
OUT = DOCS / "_generated"


def _type(spec: dict) -> str:
    if "$ref" in spec:
        name = spec["$ref"].rsplit("/", 1)[-1]
        return f"{'an' if name[0] in 'aeiou' else 'a'} {name} mapping"
    if "oneOf" in spec:
        kinds = [_type(option) for option in spec["oneOf"]]
        if all(kind == "array" for kind in kinds):
            return "nested list: " + spec.get("description", "")
        return " or ".join(kinds)
    if "enum" in spec:
        return "one of " + ", ".join(f"`{value}`" for value in spec["enum"])
    kind = spec.get("type", "any")
    kind = " or ".join(kind) if isinstance(kind, list) else kind
    if kind == "array" and isinstance(spec.get("items"), dict):
        return f"list of {_type(spec['items'])}"
    if kind == "object" and isinstance(spec.get("additionalProperties"), dict):
        return "mapping of names to " + _type(spec["additionalProperties"])
    return kind


def _cell(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _examples(section_of: dict) -> dict:
    """(section, key) -> the first value a shipped model gives it, as YAML flow text, and
    the model's file: the reference's examples are real files' lines, not written twice."""
    import yaml

    found: dict = {}

    def visit(section: str, mapping: dict, model: str) -> None:
        for key, value in mapping.items():
            found.setdefault((section, key), (value, model))
            child, kind = section_of.get((section, key), (None, None))
            items = {"mapping": [value], "list": value}.get(kind)
            if kind == "values" and isinstance(value, dict):
                items = list(value.values())
            for item in items if isinstance(items, list) else []:
                if isinstance(item, dict):
                    visit(child, item, model)

    for path in sorted((ROOT / "models").glob("*.yaml")):
        visit("model file (top level)", yaml.safe_load(path.read_text()), path.name)
    return {key: (yaml.safe_dump(value, default_flow_style=True, width=10**6,
                                 sort_keys=False).strip().removesuffix("...").strip(), model)
            for key, (value, model) in found.items()}


def _sections_of(sections: dict) -> dict:
    """(section, key) -> (the section its value is, how: the mapping itself, a list of
    them, or a mapping of names to them), from the schema's $refs."""
    section_of = {}
    for name, section in sections.items():
        for key, spec in section.get("properties", {}).items():
            for kind, candidate in (("mapping", spec), ("list", spec.get("items")),
                                    ("values", spec.get("additionalProperties"))):
                if isinstance(candidate, dict) and "$ref" in candidate:
                    section_of[(name, key)] = (candidate["$ref"].rsplit("/", 1)[-1], kind)
    return section_of


def model_file_reference() -> str:
    from gradflow_codegen.frontend import schema

    document = schema.model_schema()
    sections = {"model file (top level)": document, **document.get("$defs", {})}
    lines = ["# Model file reference", "",
             "Generated from the loader's own field table "
             "(`gradflow_codegen/frontend/schema.py`): the keys below are exactly the keys "
             "the loader accepts; unknown keys are an error. The loader checks more than a "
             "schema can say (declared names, expressions, shapes against n and m, ranges): "
             "see [the method](../method.md#the-model-file). `gradflow-gen schema` prints the "
             "same table as a JSON Schema for editors.", ""]
    examples = _examples(_sections_of(sections))
    for name, section in sections.items():
        properties = section.get("properties", {})
        if not properties:
            continue
        required = set(section.get("required", ()))
        lines += [f"## {name}", "", section.get("description", ""), "",
                  "| key | type | required | description | example (a shipped model) |",
                  "|---|---|---|---|---|"]
        for key, spec in properties.items():
            description = spec.get("description", "")
            if "default" in spec:
                description += f" (default `{json.dumps(spec['default'])}`)"
            example = examples.get((name, key))
            shown = "" if example is None or len(example[0]) > 120 else \
                f"`{_cell(example[0])}` ({example[1]})"
            lines.append(f"| `{key}` | {_cell(_type(spec))} | {'yes' if key in required else ''} "
                         f"| {_cell(description)} | {shown} |")
        lines.append("")
    return "\n".join(lines) + "\n"


def cli_reference() -> str:
    from gradflow_codegen.cli import COMMANDS, _parser

    lines = ["# Command-line reference", "",
             "Generated from the command's own argparse parsers. Every command exits 0 on "
             "success, 2 for a bad model or bad usage (one line on stderr naming the file and "
             "the field), 1 for an internal error.", ""]
    for command in (None, *COMMANDS):
        parser = _parser(command)
        parser.formatter_class = functools.partial(argparse.HelpFormatter, width=90)
        lines += [f"## `{parser.prog}`", "", "```text", parser.format_help().rstrip(), "```", ""]
    return "\n".join(lines) + "\n"


#: Thumbnails of the gallery: the figures scaled by this (a 1,320 px figure: 330 px).
THUMBNAIL_SCALE = 0.25


def _gallery_entries() -> list[dict]:
    """What docs/figures.py draws, in its order: name, title, claim, measured, model file."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("figures", DOCS / "figures.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    titles = {**{example[0]: example[-1] for example in module.EXAMPLES},
              **module.VARIANT_TITLES}
    entries = []
    for name, (claim, measured) in module.CLAIMS.items():
        if not (DOCS / "figures" / f"{name}.png").exists():
            continue
        model = next((ROOT / "models" / f"{stem}.yaml" for stem in (name, name.split("_eps")[0])
                      if (ROOT / "models" / f"{stem}.yaml").exists()), None)
        entries.append({"name": name, "title": titles.get(name, name), "claim": claim,
                        "measured": measured, "model": model})
    return entries


def _thumbnail(name: str) -> str:
    """OUT/gallery/thumbs/<name>-thumb.png, made from the figure when missing or older."""
    from matplotlib import image

    figure = DOCS / "figures" / f"{name}.png"
    thumb = OUT / "gallery" / "thumbs" / f"{name}-thumb.png"
    if not thumb.exists() or thumb.stat().st_mtime < figure.stat().st_mtime:
        thumb.parent.mkdir(parents=True, exist_ok=True)
        image.thumbnail(str(figure), str(thumb), scale=THUMBNAIL_SCALE)
    return f"gallery/thumbs/{name}-thumb.png"


def gallery(entries: list[dict]) -> str:
    """The gallery's index: a grid of thumbnails, each opening its figure's page."""
    lines = ["# Gallery", "",
             "Every figure is drawn by `make figures` (`docs/figures.py`) from the model file "
             "on its page; the suite checks each claim (`tests/test_examples.py`). "
             "Classical solutions blue, $\\pi_\\varepsilon$-solutions green, gradient flow red, "
             "references and bounds dark blue. Open a figure for its claim, what was "
             "measured and the model file.", "", "::::{container} gallery-grid", ""]
    for entry in entries:
        lines += [":::{container} gallery-item", "",
                  f"[![{entry['title']}]({_thumbnail(entry['name'])})](gallery/{entry['name']}.md)",
                  "", f"[{entry['title']}](gallery/{entry['name']}.md)", "", ":::", ""]
    lines += ["::::", "", "```{toctree}", ":hidden:", "",
              *(f"gallery/{entry['name']}" for entry in entries), "```", ""]
    return "\n".join(lines)


#: What the alt text of a figure writes for the LaTeX of its title and claim.
_PLAIN_TEX = {r"\varepsilon": "ε", r"\varphi": "φ", r"\gamma": "γ", r"\kappa": "κ",
              r"\pi": "π", r"\le": "≤", r"\|": "‖", r"\,": " ", r"\max": "max",
              r"\bigl": "", r"\bigr": "", r"\cdot": "·", "^*": "*"}


def plain(text: str) -> str:
    """``text`` without markup, for alt text: code spans and formulas as plain characters
    (``$\\varepsilon = 0.1$`` -> ``ε = 0.1``)."""
    text = re.sub(r"\\mathrm\{(\w+)\}", r"\1", text.replace("`", ""))
    for tex, character in _PLAIN_TEX.items():
        text = text.replace(tex, character)
    return re.sub(r"\\[a-zA-Z]+", "", text).replace("$", "").replace("{", "").replace("}", "")


def gallery_page(entry: dict) -> str:
    """One figure at full size, its claim, what was measured and its model file."""
    name, model = entry["name"], entry["model"]
    lines = [f"# {entry['title']}", "", "```{figure} ../../figures/" + f"{name}.png",
             f":alt: {plain(entry['title'])}: {plain(entry['claim'])}",
             "", f"`{name}`", "```", "", f"**Claim**: {entry['claim']}", "",
             f"**Measured**: {entry['measured']}", ""]
    if model is not None:
        lines += [f"The model file, `models/{model.name}` "
                  f"({{download}}`download <../../../models/{model.name}>`):", "",
                  ":::{container} gallery-model", "",
                  f"```{{literalinclude}} ../../../models/{model.name}", ":language: yaml",
                  "```", "", ":::", ""]
    return "\n".join(lines)


#: The C example of the controller page (compiled by tests/test_docs.py against the shipped
#: unicycle's controller, warnings as errors).
CONTROLLER_EXAMPLE = """\
#include "unicycle_stabilize_controller.h"

/* the robot's own: read the state, send the controls */
extern int read_state(double* t, unicycle_stabilize_real x[UNICYCLE_STABILIZE_N]);
extern void send_controls(const unicycle_stabilize_real u[UNICYCLE_STABILIZE_M]);

int run(void)
{
    static unicycle_stabilize_controller c;  /* all its state: no allocation */
    const unicycle_stabilize_real p[UNICYCLE_STABILIZE_NP] = UNICYCLE_STABILIZE_DEFAULT_PARAMETERS;
    unicycle_stabilize_real x[UNICYCLE_STABILIZE_N], u[UNICYCLE_STABILIZE_M];
    double t;
    int status = unicycle_stabilize_controller_init(&c, p, UNICYCLE_STABILIZE_DEFAULT_GAMMA,
                                                    UNICYCLE_STABILIZE_DEFAULT_EPSILON, 0.0,
                                                    NULL);  /* NULL: the model's limits */
    while (status == UNICYCLE_STABILIZE_OK && read_state(&t, x)) {
        status = unicycle_stabilize_controller_step(&c, x, t, u);
        if (status == UNICYCLE_STABILIZE_OK)
            send_controls(u);
    }
    return status;  /* UNICYCLE_STABILIZE_SINGULAR, _NONFINITE or _BADARG: see the table */
}
"""


def _header_comments(header: str) -> dict[str, str]:
    """Each exported function's comment in the header (the comment just above it, or above
    the function it is declared with), by function name without the model prefix."""
    import re

    comments, last = {}, ""
    for comment, name in re.findall(r"(/\*(?:(?!\*/).)*\*/\s*)?GRADFLOW_EXPORT [^(]*?\b"
                                    r"unicycle_stabilize_(\w+)\(", header, flags=re.S):
        if comment:
            last = " ".join(line.strip(" */") for line in comment.strip().splitlines())
        comments[name] = last if comment or name.startswith("controller_tick") else ""
    return comments


def _generic(text: str) -> str:
    return text.replace("UNICYCLE_STABILIZE", "<NAME>").replace("unicycle_stabilize", "<name>")


def controller_api() -> str:
    """The C controller: how to use it, its API table from the generator's function table
    (with the header's comments), the options and the status codes; the header itself is a
    download."""
    import re
    import shutil
    import tempfile

    from gradflow_codegen.codegen.pipeline import generate
    from gradflow_codegen.runtime.interface import CONTROLLER_API, OPTIONS_FIELDS

    with tempfile.TemporaryDirectory() as scratch:
        _, result = generate(str(ROOT / "models" / "unicycle_stabilize.yaml"), scratch)
        source = result.path / "unicycle_stabilize_controller.h"
        header = source.read_text()
        OUT.mkdir(exist_ok=True)
        if not (OUT / source.name).exists() or (OUT / source.name).read_text() != header:
            shutil.copyfile(source, OUT / source.name)
    comments = _header_comments(header)
    lines = [
        "# The C controller", "",
        "Every package holds `<name>_controller.c` and `<name>_controller.h`: the "
        "$\\pi_\\varepsilon$ law for a robot's own loop or firmware. C99, no allocation, no "
        "threads, no stdio; all state is in one struct, so it is re-entrant (one controller "
        "per thread). Build it with `-DGRADFLOW_REAL=float` for single-precision targets "
        "(the clock stays double); the symbols carry the real type (`..._float`, "
        "`..._double`), so a caller built for the other type does not link. See "
        "[the firmware page](../firmware.md) for a build on a Cortex-M4F.", "",
        "Below, `<name>` is the model's name and `<NAME>` the same in capitals; the "
        "examples use the shipped unicycle, whose header is "
        f"{{download}}`unicycle_stabilize_controller.h <{source.name}>`.", "",
        "## A loop", "",
        "Initialize once with the model's defaults (or your own limits in a "
        "`<name>_options`), then call `step` with each measured state; it samples the "
        "coefficients at each sampling instant and returns the controls in between:", "",
        "```c", CONTROLLER_EXAMPLE.rstrip(), "```", "",
        "A timer-driven target calls `controller_set_tick` once and `controller_tick` with "
        "its tick counter instead of `step`: no double arithmetic per call.", "",
        "## Functions", "", "| function | what it does |", "|---|---|"]
    for function in CONTROLLER_API:
        arguments = ", ".join(f"{_generic(ctype.format(p='unicycle_stabilize'))} {name}"
                              for ctype, name in function.arguments) or "void"
        signature = (f"{_generic(function.returns.format(p='unicycle_stabilize'))} "
                     f"<name>_{function.name}({arguments})")
        what = _generic(comments.get(function.name, "")) or \
            "sizeof(<name>_controller), for a target that places the struct itself"
        lines.append(f"| `{_cell(signature)}` | {_cell(what)} |")
    lines += ["", "## Options", "",
              "`<name>_options_default` fills in the model file's own; `INFINITY` means no "
              "bound. Rows are the controls, then the declared actuators (`<NAME>_NR` in all).",
              "", "| field | type | meaning |", "|---|---|---|"]
    for ctype, name, length, meaning in OPTIONS_FIELDS:
        shown = _generic(ctype.format(p="unicycle_stabilize"))
        shown += "[<NAME>_NR]" if length == "rows" else ""
        lines.append(f"| `{name}` | `{shown}` | "
                     f"{_cell(meaning.replace('{P}', '<NAME>'))} |")
    lines += ["", "## Status codes", "", "| code | value | meaning |", "|---|---|---|"]
    for code, value, meaning in re.findall(
            r"#define UNICYCLE_STABILIZE_([A-Z]+) (\d+)  /\* (.*?) \*/", header):
        if code in {"OK", "SINGULAR", "NONFINITE", "NOMEM", "BADARG", "COLLISION"}:
            lines.append(f"| `<NAME>_{code}` | {value} | {_cell(meaning)} |")
    lines += ["", "Sizes and indices are macros and enums: `<NAME>_N`, `<NAME>_M`, `<NAME>_NP`, "
              "`<NAME>_STATE_<state>`, `<NAME>_CONTROL_<control>`, "
              "`<NAME>_PARAMETER_<parameter>`, and the model file's defaults "
              "`<NAME>_DEFAULT_GAMMA`, `_EPSILON`, `_PARAMETERS` (exactly `<NAME>_NP` "
              "initializers), `_LIMITS`, `_RATE_LIMITS`, `_HOLD`, `_SMOOTH`, `_SAMPLING`.", ""]
    return "\n".join(lines)


PAGES = {"model-file.md": model_file_reference, "cli.md": cli_reference,
         "controller-api.md": controller_api}


def write_pages(app=None) -> None:
    OUT.mkdir(exist_ok=True)
    notebook = (ROOT / "examples" / "notebook.ipynb").read_bytes()
    if not (OUT / "notebook.ipynb").exists() or (OUT / "notebook.ipynb").read_bytes() != notebook:
        (OUT / "notebook.ipynb").write_bytes(notebook)
    pages = {name: make() for name, make in PAGES.items()}
    entries = _gallery_entries()  # docs/figures.py read once: the index and its pages
    pages["gallery.md"] = gallery(entries)
    pages.update({f"gallery/{entry['name']}.md": gallery_page(entry) for entry in entries})
    for name, text in pages.items():
        path = OUT / name
        path.parent.mkdir(exist_ok=True)
        if not path.exists() or path.read_text() != text:
            path.write_text(text)


def setup(app):
    app.connect("builder-inited", write_pages)
    return {"parallel_read_safe": True}
