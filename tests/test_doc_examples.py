"""The documentation runs as written: every ```python block of the pages (docs/*.md and the
README), each in a fresh interpreter, and every command of every ```console block, each from
a folder that has the shipped models (and, where a block reads build/, the package `make
demo` builds). A console block's lines after a command are its stated output: they must
appear in what the command prints, in order (``...`` stands for lines left out)."""

from __future__ import annotations

import re
import shlex
import subprocess
from pathlib import Path

import pytest

from .conftest import PYTHON, ROOT, clean_env

PAGES = sorted((ROOT / "docs").glob("*.md")) + [ROOT / "README.md"]
#: Console commands the suite does not run itself: the set-up that CI performs (make demo
#: and make test are what it runs; pip install is what they do).
SET_UP = re.compile(r"make (demo|test)|pip install [.'\[\]a-z]+")


def blocks(page: Path, kind: str) -> list[str]:
    return re.findall(rf"^```{kind}\n(.*?)^```", page.read_text(), flags=re.S | re.M)


def commands(block: str) -> list[tuple[str, list[str]]]:
    """(command, its stated output lines) of a console block."""
    found: list[tuple[str, list[str]]] = []
    for line in block.splitlines():
        if line.startswith("$ "):
            found.append((line[2:].split("  #")[0].strip(), []))
        elif found and line.strip():
            found[-1][1].append(line.rstrip())
    return found


def _name(page: Path) -> str:
    return page.relative_to(ROOT).as_posix()


PYTHON_CASES = [(page, index, code) for page in PAGES
                for index, code in enumerate(blocks(page, "python"))]
def _console_cases() -> list:
    """(pages, command, every page's stated lines) per distinct command: a command that
    several pages show runs once, against what each of them says it prints."""
    cases: dict = {}
    for page in PAGES:
        for block in blocks(page, "console"):
            for command, stated in commands(block):
                if not SET_UP.fullmatch(command):
                    words = tuple(shlex.split(command))
                    key = (words[0].removeprefix(".venv/bin/"), *words[1:])
                    cases.setdefault(key, (command, []))[1].append((page, stated))
    return list(cases.values())


CONSOLE_CASES = _console_cases()


def test_the_pages_have_examples_and_every_command_is_run_or_set_up():
    assert {_name(page) for page, _, _ in PYTHON_CASES} >= {
        "docs/python.md", "docs/studies.md", "docs/getting-started.md", "README.md"}
    assert len(CONSOLE_CASES) >= 4 and sum(len(pages) for _, pages in CONSOLE_CASES) >= 9
    for page in PAGES:
        for block in blocks(page, "console"):
            for command, _ in commands(block):
                assert SET_UP.fullmatch(command) or "gradflow-gen" in command, command


@pytest.fixture(scope="module")
def cache(tmp_path_factory) -> Path:
    """One package cache for the page's examples (as one user's would be): each model is
    generated once, the other examples reuse it."""
    return tmp_path_factory.mktemp("doc-cache")


def _folder(tmp_path: Path, cache: Path, needs_build: bool) -> dict:
    """tmp_path with the shipped models (and build/ when asked): the environment to run in."""
    (tmp_path / "models").symlink_to(ROOT / "models")
    env = {**clean_env(), "GRADFLOW_CACHE": str(cache), "MPLBACKEND": "Agg"}
    if needs_build:  # the package `make demo` writes to build/
        made = subprocess.run([PYTHON, "-m", "gradflow_codegen.cli",
                               "models/unicycle_stabilize.yaml", "-o", "build"],
                              capture_output=True, text=True, cwd=tmp_path, env=env)
        assert made.returncode == 0, made.stderr
    return env


@pytest.mark.parametrize("page, index, code", PYTHON_CASES,
                         ids=[f"{_name(page)}-{index}" for page, index, _ in PYTHON_CASES])
def test_a_documented_example_runs(page, index, code, tmp_path, cache):
    env = _folder(tmp_path, cache, "build" in code)
    result = subprocess.run([PYTHON, "-c", code], capture_output=True, text=True,
                            cwd=tmp_path, env=env, timeout=300)
    assert result.returncode == 0, f"{_name(page)} block {index}:\n{code}\n{result.stderr}"


@pytest.mark.parametrize("command, pages", CONSOLE_CASES,
                         ids=[" ".join(shlex.split(command)[1:2]) for command, _ in CONSOLE_CASES])
def test_a_documented_command_runs_and_prints_what_the_pages_say(command, pages, tmp_path,
                                                                 cache):
    words = shlex.split(command)
    assert words[0].removeprefix(".venv/bin/") == "gradflow-gen", command
    env = _folder(tmp_path, cache, False)
    result = subprocess.run([PYTHON, "-m", "gradflow_codegen.cli", *words[1:]],
                            capture_output=True, text=True, cwd=tmp_path, env=env, timeout=300)
    assert result.returncode == 0, f"{command}\n{result.stderr}"
    printed = [line.rstrip() for line in result.stdout.splitlines()]
    for page, stated in pages:
        at = 0
        for line in stated:
            if line.strip() == "...":
                continue
            following = printed[at:]
            assert line in following, f"{_name(page)}: {command}: {line!r} not printed " \
                                      f"(after line {at}):\n{result.stdout}"
            at += following.index(line) + 1
