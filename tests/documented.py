"""The numbers the docs state about a run, each written after a marker: ``<!-- measured:key
-->0.55`` in docs/*.md and README.md, or in docs/figures.py's gallery claims (which the
gallery pages print; the comment does not show). The test whose run produces a number
asserts it with :func:`assert_documented`, so that no page states a number no run in the
suite produced: tests/test_documented.py holds every marker to a test that names its key,
and every number of the gallery's "measured" lines to a marker.

Timings are not asserted by the suite (a busy machine must not fail it): the pages state
them after ``<!-- results:key -->``, from the committed `make bench` run in
benchmarks/RESULTS.md, and tests/test_documented.py holds them to it."""

from __future__ import annotations

import functools
import re

from .conftest import ROOT

#: Where the docs state numbers about runs.
PAGES = (*sorted((ROOT / "docs").glob("*.md")), ROOT / "README.md", ROOT / "docs" / "figures.py")
#: A marker and the number it marks (1,000 and 6e-5 too; a sentence's full stop is not part
#: of it).
NUMBER = r"[-+]?[0-9][0-9,]*(?:\.[0-9]+)?(?:e[-+]?[0-9]+)?"
MARKER = re.compile(rf"<!-- (measured|results):([\w.]+) -->\s*({NUMBER})")


@functools.cache
def stated(kind: str = "measured") -> dict[str, tuple[tuple[str, float], ...]]:
    """{key: ((page, number), ...)} of every ``<!-- kind:key -->`` marker of the docs (a
    number two pages state, or one page twice, has one key)."""
    found: dict[str, list] = {}
    for page in PAGES:
        for marker, key, number in MARKER.findall(page.read_text(encoding="utf-8")):
            if marker == kind:
                found.setdefault(key, []).append((page.name, float(number.replace(",", ""))))
    return {key: tuple(places) for key, places in found.items()}


def assert_documented(key: str, measured: float, relative: float = 0.05,
                      absolute: float = 0.0) -> None:
    """The docs state, after ``<!-- measured:key -->``, the number this run measured, within
    ``relative`` of it (or ``absolute``: for a number printed with one digit), wherever
    they state it."""
    assert key in stated(), f"no page states measured:{key}"
    for page, number in stated()[key]:
        assert abs(number - measured) <= max(relative * abs(measured), absolute), \
            f"{page} states {key} = {number:g}; this run measured {measured:.4g}"
