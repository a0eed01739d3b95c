"""The documentation's Python examples run as written: every ```python block of the pages
that show the API, each in a fresh interpreter, from a folder that has the shipped models
and the package `make demo` builds."""

from __future__ import annotations

import re
import subprocess

import pytest

from .conftest import PYTHON, ROOT, clean_env

PAGES = ("python.md", "studies.md", "getting-started.md")


def blocks(page: str) -> list[str]:
    return re.findall(r"^```python\n(.*?)^```", (ROOT / "docs" / page).read_text(),
                      flags=re.S | re.M)


CASES = [(page, index, code) for page in PAGES for index, code in enumerate(blocks(page))]


def test_the_pages_have_examples():
    assert {page for page, _, _ in CASES} == set(PAGES)


@pytest.mark.parametrize("page, index, code", CASES,
                         ids=[f"{page}-{index}" for page, index, _ in CASES])
def test_a_documented_example_runs(page, index, code, tmp_path):
    (tmp_path / "models").symlink_to(ROOT / "models")
    env = {**clean_env(), "GRADFLOW_CACHE": str(tmp_path / "cache"), "MPLBACKEND": "Agg"}
    if "build" in code:  # the package `make demo` writes to build/
        made = subprocess.run([PYTHON, "-m", "gradflow_codegen.cli",
                               "models/unicycle_stabilize.yaml", "-o", "build"],
                              capture_output=True, text=True, cwd=tmp_path, env=env)
        assert made.returncode == 0, made.stderr
    result = subprocess.run([PYTHON, "-c", code], capture_output=True, text=True,
                            cwd=tmp_path, env=env, timeout=300)
    assert result.returncode == 0, f"docs/{page} block {index}:\n{code}\n{result.stderr}"
