"""Pages of the site generated from the code at build time (into docs/_generated/, not
committed): the model-file reference from the schema's field table, the command-line
reference from the argparse parsers, the gallery from docs/figures.py's list, and the
example notebook (executed by myst-nb during the build)."""

from __future__ import annotations

import argparse
import functools
import json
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


def gallery() -> str:
    import importlib.util

    spec = importlib.util.spec_from_file_location("figures", DOCS / "figures.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    titles = {example[0]: example[-1] for example in module.EXAMPLES}
    lines = ["# Gallery", "",
             "Every figure is drawn by `make figures` (`docs/figures.py`) from the model file "
             "shown under it; the suite checks each claim (`tests/test_examples.py`). "
             "Classical solutions blue, pi_eps-solutions green, gradient flow red, references "
             "and bounds dark blue.", ""]
    for name, (claim, measured) in module.CLAIMS.items():
        figure = DOCS / "figures" / f"{name}.png"
        if not figure.exists():
            continue
        model = next((ROOT / "models" / f"{stem}.yaml" for stem in (name, name.split("_eps")[0])
                      if (ROOT / "models" / f"{stem}.yaml").exists()), None)
        lines += [f"## {name}", "", titles.get(name, ""), "", f"![{name}](../figures/{name}.png)",
                  "", f"**Claim**: {claim}", "", f"**Measured**: {measured}", ""]
        if model is not None:
            lines += [f"```{{literalinclude}} ../../models/{model.name}", ":language: yaml",
                      "```", ""]
    return "\n".join(lines) + "\n"


def controller_api() -> str:
    """The C controller's header, as the generator writes it for the shipped unicycle."""
    import tempfile

    from gradflow_codegen.codegen.pipeline import generate

    with tempfile.TemporaryDirectory() as scratch:
        _, result = generate(str(ROOT / "models" / "unicycle_stabilize.yaml"), scratch)
        header = (result.path / "unicycle_stabilize_controller.h").read_text()
    return "\n".join([
        "# The C controller", "",
        "Every package holds `<name>_controller.c` and `<name>_controller.h`: the pi_eps law "
        "for a robot's own loop or firmware (C99, no allocation, `-DGRADFLOW_REAL=float` for "
        "single-precision targets; see [the firmware page](../firmware.md)). Below, the header "
        "the generator writes for `models/unicycle_stabilize.yaml`, as it is: every function, "
        "the options, the status codes and the sizes, each with its comment.", "",
        "```c", header.rstrip(), "```", ""])


PAGES = {"model-file.md": model_file_reference, "cli.md": cli_reference,
         "gallery.md": gallery, "controller-api.md": controller_api}


def write_pages(app=None) -> None:
    OUT.mkdir(exist_ok=True)
    notebook = (ROOT / "examples" / "notebook.ipynb").read_bytes()
    if not (OUT / "notebook.ipynb").exists() or (OUT / "notebook.ipynb").read_bytes() != notebook:
        (OUT / "notebook.ipynb").write_bytes(notebook)
    for name, make in PAGES.items():
        text = make()
        path = OUT / name
        if not path.exists() or path.read_text() != text:
            path.write_text(text)


def setup(app):
    app.connect("builder-inited", write_pages)
    return {"parallel_read_safe": True}
