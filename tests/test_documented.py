"""Every number the docs state about a run comes from a run: a number after ``<!-- measured:
key -->`` is asserted by the test whose run produces it (a test names its key), and a timing
after ``<!-- results:key -->`` is the committed `make bench` run's (benchmarks/RESULTS.md).
See tests/documented.py."""

from __future__ import annotations

import ast
import importlib.util
import re

from .conftest import ROOT
from .documented import MARKER, stated

#: Where each ``results:`` key's number is in benchmarks/RESULTS.md: its section's marker
#: ("": the sections run.py writes, before the others) and a pattern whose first group is the
#: number.
#: Section 14's tasks and the columns of its rows: the time to park, the median compute per
#: tick, the largest.
PARKING_TASKS = {"unicycle": r"unicycle \(0,0,0\) -> \(1,-1,pi\)",
                 "sideways": "unicycle 0.3 m sideways", "truck": r"truck \+ trailer 0.3 m sideways"}
PARKED = r"\| {task} \| {who} \| ([\d.]+) \|"
TICK = r"\| {task} \| {who} \|(?: [^|]+ \|){{4}} ([\d.e+]+) /"
TICK_MAX = r"\| {task} \| {who} \|(?: [^|]+ \|){{4}} [\d.e+]+ / ([\d.e+]+) \|"

RESULTS = {
    "batches.one_thread": ("batches", r"one thread ≥ 5 × faster than serial numba \| ([\d.]+) ×"),
    "batches.against_jax": ("batches", r"all cores ≥ 3 × faster than jax.vmap \| ([\d.]+) ×"),
    "batches.single_run": ("batches", r"target: ≤ 0.6 × numba \| ([\d.]+) ×"),
    "batches.jax_single": ("batches", r"\| JAX jit \+ lax.scan \(float64\) \| [\d.]+ \| ([\d.]+) \|"),
    "batches.diffrax_single": ("batches", r"\| diffrax [^|]*\| [\d.]+ \| ([\d.]+) \|"),
    "batches.start": ("batches", r"cache hit, first run \| [\d.]+ \(([\d.]+) ×"),
    "batches.floor": ("batches", r"`simulate_batch\(threads=1\)`, (?!libm|one)\w+ lanes \| "
                                 r"[\d.]+ \| [\d.]+ \| ([\d.]+) \|"),
    "batches.wrapper": ("batches", r"fixed cost: the Python around the C loop \(target ≤ 10 µs\)"
                                   r" \| ([\d.]+)"),
    "run.single_all": ("", r"\| gradflow-codegen `simulate\(mode=\"pi\"\)` \| [^|]+ \| ([\d.]+) \|"),
    "run.sympy": ("", r"DOP853 per interval, `f\(x\) @ u` \| [^|]+ \| [\d.]+ \| ([\d.]+) \|"),
    "run.sympy_tuned": ("", r"DOP853 per interval, tuned rhs \| [^|]+ \| [\d.]+ \| ([\d.]+) \|"),
    "run.cold": ("", r"\| cold generation \(derive, CasADi C, gcc -O3\), all cores \| [^|]+ \| ([\d.]+) \|"),
    "run.cold_one": ("", r"\| cold generation, one core [^|]*\| [^|]+ \| ([\d.]+) \|"),
    "run.hit": ("", r"\| unchanged model \(cache hit, one core\) \| [^|]+ \| ([\d.]+) \|"),
    "run.n15": ("", r"\| 5 \| 15 \| ([\d.]+) \|"),
    "run.growth": ("", r"Fitted growth of the cost per step: n\^([\d.]+)"),
    "run.formula": ("", r"dithers from the formula at every stage \| [^|]+ \| ([\d.]+) \|"),
    "run.O0": ("", r"\| -O0 \| [^|]+ \| ([\d.]+) \|"),
    "run.O2": ("", r"\| -O2 \| [^|]+ \| ([\d.]+) \|"),
    "run.cse_off": ("", r"CasADi CSE off \| [^|]+ \| ([\d.]+) \|"),
    "robots.car_per_state": ("robots", r"([\d.]+) x per state \(target <= 2\)"),
    "robots.car_generation": ("robots", r"Cold generation [\d.]+ s against [\d.]+ s: ([\d.]+) x"),
    "degree4.generation": ("degree4", r"cold generation [^|]*\| [^|]+ \| [^|]+ \| ([\d.]+) \|"),
    "degree4.per_step": ("degree4", r"one pi_eps run, 10,000 RK4 steps \| [^|]+ \| [^|]+ \| ([\d.]+) \("),
    "degree4.per_state": ("degree4", r"one pi_eps run, 10,000 RK4 steps [^(]+\(([\d.]+) per state"),
    "degree4.per_second": ("degree4", r"10 s at the default substeps [^|]*\| [^|]+ \| [^|]+ \| ([\d.]+) \|"),
    **{f"obstacles.{kind}_{disks}": ("obstacles", rf"\| {kind} \| {disks} \| [\d.]+ × \(([\d.]+) s\)")
       for kind in ("navigation", "barrier") for disks in (200, 1000)},
    **{f"obstacles.{kind}_memory": ("obstacles", rf"\| {kind} \| 1000 \| [^|]+\| (\d+) MB")
       for kind in ("navigation", "barrier")},
    "obstacles.size_navigation": ("obstacles", r"C size exponent <= 1.15 \| N\^([\d.]+)"),
    "obstacles.size_barrier": ("obstacles", r"C size exponent <= 1.15 \| N\^[\d.]+ \| N\^([\d.]+)"),
    "obstacles.run_navigation": ("obstacles", r"per-run cost exponent [^|]*\| N\^([\d.]+)"),
    "obstacles.run_barrier": ("obstacles", r"per-run cost exponent [^|]*\| N\^[\d.]+ \| N\^([\d.]+)"),
    "sweep.local": ("sweep", r"throughput ([\d.]+) ×"),
    "sweep.cluster": ("sweep", r"time ([\d.]+) ×"),
    **{f"robots.{robot}_{column}": ("robots", rf"\| {robot}[ ,(][^|]*\|{skip}[^|]*?([\d.]+) {unit}")
       for robot in ("unicycle", "car") for column, skip, unit in (
           ("speed", "", "s"), ("speed_jump", "", "U"), ("rates", "[^|]*\\|", "s"),
           ("rates_jump", "[^|]*\\|", "U"), ("smooth", "(?:[^|]*\\|){2}", "s"),
           ("adaptive", "(?:[^|]*\\|){3}", "s"))},
    "robots.classical_error": ("robots", r"at the sampling instants: ([\d.e-]+) \(fixed"),
    "robots.classical_cost": ("robots", r"\| classical [^|]*\| [\d.]+ ms \| ([\d.]+) \|"),
    "robots.stacks": ("robots", r"\(CasADi map\) [\d.]+ ms: ([\d.]+) x faster"),
    "parking.car_ratio": ("parking", r"car 0.2 m sideways: adaptive / fixed ([\d.]+)"),
    "parking.unicycle_ratio": ("parking", r"\(1,-1,pi\): adaptive / fixed ([\d.]+)"),
    **{f"parking.{key}": ("parking", column.format(task=PARKING_TASKS[task], who=who))
       for key, column, task, who in (
           ("nmpc_unicycle", PARKED, "unicycle", "NMPC"),
           ("nmpc_sideways", PARKED, "sideways", "NMPC"),
           ("adaptive_unicycle", PARKED, "unicycle", "ours, adaptive"),
           ("adaptive_sideways", PARKED, "sideways", "ours, adaptive"),
           ("nmpc_truck", PARKED, "truck", "NMPC"),
           ("adaptive_truck", PARKED, "truck", "ours, adaptive"),
           ("polar_unicycle", PARKED, "unicycle", "polar law"),
           ("polar_sideways", PARKED, "sideways", "polar law"),
           ("nmpc_tick_unicycle", TICK, "unicycle", "NMPC"),
           ("nmpc_tick_truck", TICK, "truck", "NMPC"),
           ("ours_tick", TICK, "unicycle", "ours, fixed"),
           ("adaptive_tick_max", TICK_MAX, "truck", "ours, adaptive"))},
    "narrow.barrier_pi": ("narrow_gaps", r"\| barrier, gradient flow \| (\d+) / 100"),
    "narrow.barrier_flow": ("narrow_gaps", r"\| barrier, gradient flow \| [^|]+\| \d+ \| (\d+) / 100"),
    "narrow.navigation_pi": ("narrow_gaps", r"\| navigation [^|]*\| (\d+) / 100"),
    "narrow.navigation_flow": ("narrow_gaps", r"\| navigation [^|]*\| [^|]+\| \d+ \| (\d+) / 100"),
}


def _section(results: str, section: str) -> str:
    """A script's section of RESULTS.md between its markers ("": run.py's, before them)."""
    if not section:
        return results[:results.index("<!-- ")]
    return results[results.index(f"<!-- {section}:begin -->"):results.index(f"<!-- {section}:end -->")]


def test_the_docs_state_the_committed_benchmark_run():
    """A timing the docs state is the last `make bench`'s (within the page's rounding): a new
    run that changes it fails here until the pages say so."""
    results = (ROOT / "benchmarks" / "RESULTS.md").read_text(encoding="utf-8")
    assert set(stated("results")) <= set(RESULTS), sorted(set(stated("results")) - set(RESULTS))
    for key, places in stated("results").items():
        section, pattern = RESULTS[key]
        block = _section(results, section)
        found = re.search(pattern, block)
        assert found, (key, pattern)
        measured = float(found.group(1))
        for page, number in places:
            assert abs(number - measured) <= 0.01 * measured + 0.05, (page, key, number, measured)


def _named_keys() -> tuple[set[str], list[re.Pattern]]:
    """The keys the tests pass to ``assert_documented``: its first argument as a string, an
    f-string (f"gallery.kink.{mode}" -> gallery\\.kink\\.[^.]+, each value one segment of
    the key), or a variable (then every string of the function that makes the call)."""
    constants, patterns = set(), []
    for path in sorted((ROOT / "tests").glob("test_*.py")):
        for function in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if not isinstance(function, ast.FunctionDef):
                continue
            for call in ast.walk(function):
                if not (isinstance(call, ast.Call) and call.args
                        and getattr(call.func, "id", None) == "assert_documented"):
                    continue
                key = call.args[0]
                if isinstance(key, ast.JoinedStr):
                    patterns.append(re.compile("".join(
                        re.escape(part.value) if isinstance(part, ast.Constant) else r"[^.]+"
                        for part in key.values)))
                elif isinstance(key, ast.Constant):
                    constants.add(key.value)
                else:
                    constants |= {node.value for node in ast.walk(function)
                                  if isinstance(node, ast.Constant) and isinstance(node.value, str)}
    return constants, patterns


def test_every_measured_number_is_asserted_by_a_test():
    constants, patterns = _named_keys()
    unnamed = [key for key in stated("measured") if key not in constants
               and not any(pattern.fullmatch(key) for pattern in patterns)]
    assert not unnamed, f"no test asserts these measured numbers: {unnamed}"
    assert len(stated("measured")) > 60  # the gallery, the method page, the guide, robots


def test_every_number_the_gallery_measured_follows_its_marker():
    """A gallery page's "measured" line states only marked numbers; settings and tested
    bounds are formulas ($t = 8$, $P < 10^{-12}$)."""
    spec = importlib.util.spec_from_file_location("gallery_claims", ROOT / "docs" / "figures.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    for name, (_, measured) in module.CLAIMS.items():
        bare = re.sub(r"\$[^$]*\$", "", MARKER.sub("", measured))
        assert not re.search(r"(?<![\w.])\d", bare), (name, bare)  # (RK4 is a name)


def test_no_marker_starts_a_line():
    """A line that starts with an HTML comment is an HTML block in Markdown: the rest of the
    line would not be typeset (its formulas stay raw), so a marker follows a word."""
    for page in (*sorted((ROOT / "docs").glob("*.md")), ROOT / "README.md"):
        for number, line in enumerate(page.read_text(encoding="utf-8").splitlines(), 1):
            assert not re.match(r"\s*<!-- (measured|results):", line), f"{page.name}:{number}"
