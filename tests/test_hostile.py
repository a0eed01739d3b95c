"""Hostile model files (tests/hostile/): each is refused cleanly by a real process.

Every file runs in its own process (forked from the test, so that 85 files do not pay 85
interpreter start-ups; a few also run as a fresh ``python -m gradflow_codegen.cli``).
For every file: exit status 2, one line on stderr naming the file and the field, no
traceback, bounded CPU time (the child's own, so a busy machine cannot fail it) and memory, nothing written (the working folder stays empty,
an existing package in the output folder stays byte-identical), and the MARKER file that a
successful payload would create never appears. Each file states what it must give in its
first two lines (``# expect-field:`` and ``# expect:``); a few cases too large to commit are
written by :func:`generated_cases`.
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from gradflow_codegen.codegen.pipeline import generate

from .conftest import PYTHON, ROOT, clean_env

HOSTILE = ROOT / "tests" / "hostile"
#: CPU seconds (user + system) one refusal may take: the slowest file takes about 1 s,
#: most of it importing sympy; an unbounded payload would take minutes.
MAX_CPU_SECONDS = 5.0
MAX_RSS_MB = 600  # the interpreter with sympy, casadi and numpy loaded is about 150 MB
VALID = """name: hostile
states: [x1, x2, x3]
vector_fields:
  f1: [cos(x3), sin(x3), 0]
  f2: [0, 0, 1]
potential: x1**2 + x2**2 + x3**2
"""


def expectations(text: str) -> tuple[str, str]:
    field = re.search(r"^# expect-field: (.*)$", text, re.M).group(1)
    message = re.search(r"^# expect: (.*)$", text, re.M).group(1)
    return field, message


def generated_cases(folder: Path) -> list[Path]:
    """Cases written at test time: too large to keep in the repository."""
    cases = {
        "huge-expression": (VALID.replace("potential: x1**2 + x2**2 + x3**2",
                                          "potential: " + "+".join(["x1"] * 500_000)),
                            r"potential", "characters long"),
        "deep-parentheses": (VALID.replace("potential: x1**2 + x2**2 + x3**2",
                                           "potential: " + "(" * 20_000 + "x1" + ")" * 20_000),
                             r"potential", "characters long|nested"),
        "thousands-of-states": (VALID.replace("states: [x1, x2, x3]", "states: [" + ", ".join(
            f"s{i}" for i in range(5000)) + "]"), r"states", "the limit is 64"),
        "huge-file": (VALID + "description: >\n" + ("  " + "x" * 78 + "\n") * 40_000,
                      r"huge-file\.yaml", "larger than"),
    }
    paths = []
    for name, (text, field, message) in cases.items():
        path = folder / f"{name}.yaml"
        path.write_text(f"# expect-field: {field}\n# expect: {message}\n{text}")
        paths.append(path)
    return paths


def snapshot(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def run_measured(command: list[str], cwd: Path) -> tuple[int, str, str, float, float]:
    """Run a child to its end: (exit status, stdout, stderr, CPU seconds, peak memory MB)."""
    with open(cwd / ".." / f"{cwd.name}.out", "w+b") as out, \
            open(cwd / ".." / f"{cwd.name}.err", "w+b") as err:
        process = subprocess.Popen(command, cwd=cwd, env=clean_env(), stdout=out, stderr=err)
        _, status, usage = os.wait4(process.pid, 0)
        process.returncode = os.waitstatus_to_exitcode(status)
        out.seek(0)
        err.seek(0)
        return (process.returncode, out.read().decode(errors="replace"),
                err.read().decode(errors="replace"), usage.ru_utime + usage.ru_stime,
                usage.ru_maxrss / 1024)


def run_forked(argv: list[str], cwd: Path) -> tuple[int, str, str, float, float]:
    """Run the command line in a child forked from this process (its modules already
    imported): (exit status, stdout, stderr, the child's CPU seconds, peak memory MB). Each
    file still gets a process of its own, without paying the interpreter's start-up."""
    with open(cwd / ".." / f"{cwd.name}.out", "w+b") as out, \
            open(cwd / ".." / f"{cwd.name}.err", "w+b") as err:
        sys.stdout.flush()
        sys.stderr.flush()
        pid = os.fork()
        if pid == 0:  # the child: never returns into pytest
            code = 1
            try:
                os.chdir(cwd)
                os.dup2(out.fileno(), 1)
                os.dup2(err.fileno(), 2)
                sys.stdout = open(1, "w", closefd=False)
                sys.stderr = open(2, "w", closefd=False)
                from gradflow_codegen.cli import main

                code = main(argv)
                sys.stdout.flush()
                sys.stderr.flush()
            finally:
                os._exit(code)
        _, status, usage = os.wait4(pid, 0)
        out.seek(0)
        err.seek(0)
        return (os.waitstatus_to_exitcode(status), out.read().decode(errors="replace"),
                err.read().decode(errors="replace"), usage.ru_utime + usage.ru_stime,
                usage.ru_maxrss / 1024)


#: Files that also run as a fresh ``python -m gradflow_codegen.cli`` (the whole entry path).
FRESH = ("exec-eval", "exec-yaml-apply", "name-shadows-PIL", "resource-alias-bomb",
         "text-nul-description")


def test_every_hostile_file_is_refused_cleanly(tmp_path):
    import gradflow_codegen.cli  # noqa: F401 (imported before forking)

    outdir = tmp_path / "out"
    outdir.mkdir()
    valid = tmp_path / "valid.yaml"
    valid.write_text(VALID)
    generate(str(valid), outdir)  # an existing package the hostile runs must not touch
    before = snapshot(outdir)
    files = sorted(HOSTILE.glob("*.yaml")) + generated_cases(tmp_path)
    assert all((HOSTILE / f"{name}.yaml").exists() for name in FRESH)

    def check(path: Path, fresh: bool):
        workdir = tmp_path / ("fresh" if fresh else "work") / path.stem
        workdir.mkdir(parents=True)
        arguments = [str(path), "-o", str(outdir)]
        if fresh:
            measured = run_measured([PYTHON, "-m", "gradflow_codegen.cli", *arguments],
                                    workdir)
        else:
            measured = run_forked(arguments, workdir)
        status, stdout, stderr, seconds, _ = measured
        return path, status, stdout, stderr, seconds, workdir

    results = [check(path, False) for path in files]
    results += [check(HOSTILE / f"{name}.yaml", True) for name in FRESH]
    failures, slowest = [], 0.0
    for path, status, stdout, stderr, seconds, workdir in results:
        field, message = expectations(path.read_text(errors="replace")[:400])
        lines = stderr.strip().splitlines()
        problems = []
        if status != 2:
            problems.append(f"exit {status}")
        if len(lines) != 1 or "Traceback" in stderr:
            problems.append(f"stderr is not one line: {stderr[:300]!r}")
        elif path.name not in lines[0] or not re.search(field, lines[0]) \
                or not re.search(message, lines[0]):
            problems.append(f"message {lines[0]!r} does not match {field!r} / {message!r}")
        if any(not (c.isprintable() or c == "\n") for c in stderr):
            problems.append(f"stderr holds control characters: {stderr[:200]!r}")
        if stdout:
            problems.append(f"stdout {stdout[:100]!r}")
        if list(workdir.iterdir()):
            problems.append(f"wrote {[p.name for p in workdir.iterdir()]}")
        if seconds > MAX_CPU_SECONDS:
            problems.append(f"took {seconds:.2f} s of CPU time")
        slowest = max(slowest, seconds)
        if problems:
            failures.append(f"{path.name}: {'; '.join(problems)}")
    assert not failures, "\n".join(failures)
    assert snapshot(outdir) == before
    assert not list(tmp_path.rglob("MARKER")) and not Path("MARKER").exists()
    print(f"{len(files)} hostile files, slowest {slowest:.2f} s of CPU time")


@pytest.mark.parametrize("name", ["huge-expression", "exec-yaml-apply", "resource-alias-bomb",
                                  "thousands-of-states"])
def test_hostile_files_use_bounded_memory(name, tmp_path):
    path = HOSTILE / f"{name}.yaml"
    if not path.exists():
        path = next(p for p in generated_cases(tmp_path) if p.stem == name)
    workdir = tmp_path / "work"
    workdir.mkdir()
    status, _, _, _, megabytes = run_measured(
        [PYTHON, "-m", "gradflow_codegen.cli", "check", str(path)], workdir)
    assert status == 2
    assert megabytes < MAX_RSS_MB, f"{megabytes:.0f} MB"


def test_make_passes_the_model_to_the_shell_as_a_name(tmp_path):
    """make firmware MODEL='m;touch PWNED;#.yaml' must not run touch: the recipe quotes the
    name (it reaches the shell through the environment)."""
    if shutil.which("make") is None:
        pytest.skip("no make")
    hostile = "m;touch PWNED;#.yaml"
    result = subprocess.run(["make", "-n", "firmware", f"MODEL={hostile}",
                             f"STAMP={tmp_path / 'stamp'}"], capture_output=True, text=True,
                            cwd=ROOT, timeout=60)
    recipe = [line for line in result.stdout.splitlines() if "firmware/build.py" in line]
    assert recipe and all("touch" not in line for line in recipe), result.stdout
    assert all('"$GRADFLOW_FIRMWARE_MODEL"' in line for line in recipe), recipe


@pytest.mark.parametrize("value", ["inf", "nan", "[20]", "2.5", "True"])
def test_a_run_refuses_substeps_that_are_not_whole_numbers(generated, value):
    import ast
    import math

    package = generated(ROOT / "models" / "unicycle_stabilize.yaml")
    substeps = {"inf": math.inf, "nan": math.nan}.get(value) or ast.literal_eval(value)
    with pytest.raises(package.ArgumentError, match="substeps must be a whole number"):
        package.simulate(substeps=substeps, t_final=1.0)


def test_kept_final_runs_still_count_their_schedules(generated):
    """keep="final" keeps one row, but every member's schedule (sampling instants,
    stretches) is one entry per interval: 5,000 members of 10^5 intervals is refused."""
    import numpy as np

    package = generated(ROOT / "models" / "unicycle_stabilize.yaml")
    with pytest.raises(package.ArgumentError, match="GiB"):
        package.simulate_batch(np.zeros((5000, 3)), keep="final", substeps=20, t_final=1e4)


def test_a_fifo_as_an_output_file_is_refused_without_blocking(tmp_path, capsys):
    from gradflow_codegen.cli import main

    fifo = tmp_path / "out.csv"
    os.mkfifo(fifo)
    for argv in (["simulate", str(ROOT / "models" / "unicycle_stabilize.yaml"), "-o",
                  str(tmp_path / "build"), "--csv", str(fifo)],
                 ["report", str(ROOT / "models" / "unicycle_stabilize.yaml"), "-o", str(fifo)]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert "not a regular file" in err and err.count("\n") == 1
    assert not (tmp_path / "build").exists()


def test_a_link_planted_at_the_old_predictable_scratch_name_is_not_written(tmp_path):
    """A study's files (summary.md, study.json) are written through a scratch file under a
    name nobody can guess, created exclusively, then renamed: a link planted at the old
    name .<file>.tmp-<pid> is left alone, and the file gets a plain file's permissions."""
    from gradflow_codegen.studies.outputs import _replace

    victim = tmp_path / "victim.txt"
    victim.write_text("keep me\n")
    target = tmp_path / "summary.md"
    (tmp_path / f".{target.name}.tmp-{os.getpid()}").symlink_to(victim)
    _replace(target, b"the summary\n")
    assert victim.read_text() == "keep me\n"
    assert target.read_bytes() == b"the summary\n" and not target.is_symlink()
    assert target.stat().st_mode & 0o777 == 0o666 & ~_umask()
    leftovers = [p.name for p in tmp_path.iterdir() if p.name.startswith(".summary.md.tmp-")]
    assert leftovers == [f".{target.name}.tmp-{os.getpid()}"]  # only the planted link


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def test_a_budget_of_more_than_a_year_is_a_usage_error(tmp_path):
    result = subprocess.run([PYTHON, "-m", "gradflow_codegen.cli",
                             str(ROOT / "models" / "unicycle_stabilize.yaml"), "-o",
                             str(tmp_path / "out")], capture_output=True, text=True, cwd=ROOT,
                            env={**clean_env(), "GRADFLOW_DERIVE_SECONDS": "1e10"}, timeout=120)
    assert result.returncode == 2, result.stderr
    assert "GRADFLOW_DERIVE_SECONDS: expected at most" in result.stderr
    assert result.stderr.count("\n") == 1
    assert not (tmp_path / "out").exists()


def test_a_compiler_that_runs_too_long_is_killed_with_its_children(tmp_path):
    """A compiler driver past GRADFLOW_COMPILE_SECONDS is killed with its whole process
    group: the child it started (as gcc starts cc1) does not run on."""
    import time

    marker = tmp_path / "child.pid"
    compiler = tmp_path / "slowcc"
    compiler.write_text("#!/bin/sh\n"
                        'case "$1" in --version) echo "slowcc 1"; exit 0;; esac\n'
                        f'sleep 300 & echo $! >> "{marker}"\n'
                        "sleep 300\n")
    compiler.chmod(0o755)
    env = {**clean_env(), "CC": str(compiler), "GRADFLOW_COMPILE_SECONDS": "3"}
    result = subprocess.run([PYTHON, "-m", "gradflow_codegen.cli",
                             str(ROOT / "models" / "unicycle_stabilize.yaml"), "-o",
                             str(tmp_path / "out")], capture_output=True, text=True, cwd=ROOT,
                            env=env, timeout=120)
    assert result.returncode == 2, result.stderr
    assert "ran longer than 3 s" in result.stderr
    assert not (tmp_path / "out").exists()  # the folder this run created is gone again
    children = [int(line) for line in marker.read_text().split()]
    assert children
    time.sleep(0.5)
    assert not [pid for pid in children if _running(pid)]


def _running(pid: int) -> bool:
    """Whether the process runs (a zombie, killed but not yet reaped by an init that does
    not reap, does not)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state not in ("Z", "X")


@pytest.mark.parametrize("call", [
    lambda maps: maps.free_starts(0, [], 1, workspace_radius=0.4),
    lambda maps: maps.unicycle_map_model("tiny", [], workspace_radius=0.4),
    lambda maps: maps.free_starts(0, [((0.0, 0.0), 9.9)], 1, workspace_radius=10.0),
])
def test_maps_without_free_room_are_refused_instead_of_searched_forever(call):
    import time

    from gradflow_codegen import maps

    start = time.process_time()
    with pytest.raises(ValueError, match="workspace"):
        call(maps)
    assert time.process_time() - start < 30  # CPU time, bounded


def test_complex_states_are_refused_not_truncated(generated):
    import numpy as np

    package = generated(ROOT / "models" / "unicycle_stabilize.yaml")
    for call in (lambda: package.simulate(x0=[1 + 1j, 0, 0], t_final=0.5),
                 lambda: package.potential(np.array([1j, 0, 0])),
                 lambda: package.SampledController()([1, 0, 1j], 0.0),
                 lambda: package.simulate_batch(np.zeros((2, 3), dtype=complex), t_final=0.5)):
        with pytest.raises(package.ArgumentError, match="complex"):
            call()


DIFFDRIVE = ROOT / "models" / "diffdrive.yaml"


def test_a_run_refused_before_its_first_step_reports_no_garbage(generated):
    """A wheel radius of 0 makes the actuator matrix infinite: the run is refused before
    its first step, and neither the error nor a batch's failure_time shows the memory the
    loop never wrote."""
    import numpy as np

    package = generated(DIFFDRIVE)
    with pytest.raises(package.SimulationError, match="before the first step") as caught:
        package.simulate(params={"r": 0.0}, t_final=1.0)
    assert np.isnan(caught.value.time)
    batch = package.simulate_batch(np.zeros((3, 3)), params={"r": 0.0}, t_final=1.0,
                                   failures="keep")
    assert np.all(batch.status != 0) and np.all(np.isnan(batch.failure_time))


def test_to_pandas_keeps_every_column_when_names_collide():
    import numpy as np

    from gradflow_codegen.runtime.trajectory import Trajectory

    run = Trajectory(np.arange(3.0), np.zeros((3, 2)), np.ones((3, 1)), "pi")
    run.states, run.controls = ("t", "u_v"), ("v",)
    frame = run.to_pandas()
    assert list(frame.columns) == ["t", "x_t", "x_u_v", "u_v"]
    assert frame.columns.is_unique and np.all(frame["u_v"] == 1)
    run.states = ("x", "y")
    assert list(run.to_pandas().columns) == ["t", "x", "y", "u_v"]


@pytest.mark.parametrize("parameter, swept, message", [
    ("gamma", "gamma=0.5,1", "names both the controller's gamma and a parameter"),
    ("seed", "seed=0.5,1.5", "would share its column with the study table's own"),
    ("status", "status=1,2", "would share its column"),
])
def test_a_swept_name_that_is_ambiguous_is_refused(tmp_path, capsys, parameter, swept,
                                                   message):
    from gradflow_codegen.cli import main

    text = (ROOT / "models" / "unicycle_stabilize.yaml").read_text()
    text = text.replace("parameters: {xs1: 1, xs2: -1, xs3: pi}",
                        f"parameters: {{xs1: 1, xs2: -1, xs3: pi, {parameter}: 1}}")
    model = tmp_path / "ambiguous.yaml"
    model.write_text(text)
    status = main(["sweep", str(model), "--set", swept, "-o", str(tmp_path / "study"),
                   "--build", str(tmp_path / "build")])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1, err
    assert "--set" in err[0] and message in err[0], err[0]
    assert not (tmp_path / "study").exists() and not (tmp_path / "build").exists()


def test_sweep_names_build_when_its_package_folder_cannot_be_used(tmp_path, capsys):
    from gradflow_codegen.cli import main

    build = tmp_path / "a-file"
    build.write_text("not a folder\n")
    status = main(["sweep", str(ROOT / "models" / "unicycle_stabilize.yaml"), "--set",
                   "gamma=1", "-o", str(tmp_path / "study"), "--build", str(build)])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1, err
    assert "--build" in err[0] and "-o" not in err[0].split("--build")[0][-6:], err[0]
    assert build.read_text() == "not a folder\n"


def test_a_swept_range_that_spans_the_doubles_is_exact_and_silent():
    import warnings

    from gradflow_codegen.studies.grid import parse_values

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # numpy's overflow warning used to come first
        assert parse_values("-1e308:1e308:3") == (-1e308, 0.0, 1e308)
    assert parse_values("0:1:5") == (0.0, 0.25, 0.5, 0.75, 1.0)


def test_a_control_character_in_the_study_folder_never_reaches_the_terminal(tmp_path, capsys):
    from gradflow_codegen.cli import main

    outdir = tmp_path / "st\x1b[31mudy\x07"
    arguments = ["sweep", str(ROOT / "models" / "unicycle_stabilize.yaml"), "--set",
                 "gamma=1", "-o", str(outdir), "--build", str(tmp_path / "build"), "--quiet"]
    assert main(arguments) == 0
    damaged = sorted((outdir / "chunks").glob("*.parquet"))[0]
    damaged.write_bytes(b"not parquet")
    capsys.readouterr()
    assert main(arguments) == 0
    err = capsys.readouterr().err
    assert "ignored 1 chunk file" in err
    assert not any(c in err for c in "\x1b\x07"), err


def test_an_integer_too_large_for_a_double_in_the_x0_file_is_a_usage_error(tmp_path, capsys):
    from gradflow_codegen.cli import main

    states = tmp_path / "x0.csv"
    states.write_text("x1,x2,x3\n1" + "0" * 400 + ",0,0\n")
    status = main(["sweep", str(ROOT / "models" / "unicycle_stabilize.yaml"), "--x0-file",
                   str(states), "-o", str(tmp_path / "study"), "--build",
                   str(tmp_path / "build")])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1 and "--x0-file" in err[0], err


def test_a_failed_run_removes_only_what_it_made_in_the_output_folder(tmp_path):
    """A run that created OUTDIR and then failed removed all of OUTDIR, with a package
    another run had installed there meanwhile; now only its own package, and OUTDIR only
    when nothing else is left in it."""
    from gradflow_codegen.cli.common import removed_on_failure
    from gradflow_codegen.errors import UsageError

    out = tmp_path / "out"
    with pytest.raises(UsageError):
        with removed_on_failure(out, "mine"):
            (out / "mine").mkdir(parents=True)
            (out / "theirs").mkdir()  # another run's package, installed meanwhile
            (out / "theirs" / "model.sha256").write_text("x\n")
            raise UsageError("the run failed")
    assert not (out / "mine").exists() and (out / "theirs" / "model.sha256").exists()
    alone = tmp_path / "alone"
    with pytest.raises(UsageError):
        with removed_on_failure(alone, "mine"):
            (alone / "mine").mkdir(parents=True)
            raise UsageError("the run failed")
    assert not alone.exists()


def test_a_chunk_folder_removed_mid_run_names_the_output_folder(tmp_path):
    """Writing a chunk into a folder that went away is -o's error, not stdout's."""
    import pyarrow as pa

    from gradflow_codegen.errors import UsageError
    from gradflow_codegen.studies.sweep import _write_chunk

    with pytest.raises(UsageError, match="removed while the study ran") as caught:
        _write_chunk(pa.table({"run": [0]}), "0" * 32, tmp_path / "gone" / "chunks")
    assert caught.value.field == "-o"


def test_the_nearest_disk_of_many_samples_is_computed_in_blocks(monkeypatch):
    """Obstacles.nearest is the row minimum of distances() however the rows are blocked,
    and no block holds more than NEAREST_BLOCK_VALUES distances."""
    import numpy as np

    from gradflow_codegen import load_model_text
    from gradflow_codegen.frontend import obstacles as module
    from gradflow_codegen.maps import random_disks, unicycle_map_model

    model = load_model_text(unicycle_map_model("blocks", random_disks(3, 40)))
    obstacles = model.objective.obstacles
    positions = np.random.default_rng(0).uniform(-9, 9, (1000, 2))
    whole = np.min(obstacles.distances(positions), axis=1)
    sizes = []
    distances = type(obstacles).distances

    def recorded(self, rows, *args, **kwargs):
        values = distances(self, rows, *args, **kwargs)
        sizes.append(values.size)
        return values

    monkeypatch.setattr(module, "NEAREST_BLOCK_VALUES", 2_000)
    monkeypatch.setattr(type(obstacles), "distances", recorded)
    assert np.array_equal(obstacles.nearest(positions), whole)
    assert len(sizes) > 1 and max(sizes) <= 2_000


def test_the_cache_is_private_under_a_permissive_umask(tmp_path, monkeypatch):
    """Under umask 002 (group-writable files by default) the cache root, a model's folder
    and the source index are still 0700."""
    import os
    import stat

    from gradflow_codegen import load_model
    from gradflow_codegen.codegen.pipeline import _remember_source, cached_outdir

    monkeypatch.setenv("GRADFLOW_CACHE", str(tmp_path / "cache"))
    old = os.umask(0o002)
    try:
        model = load_model(str(ROOT / "models" / "unicycle_stabilize.yaml"))
        folder = cached_outdir(model)
        _remember_source(b"bytes", model)
    finally:
        os.umask(old)
    for entry in (tmp_path / "cache", folder, tmp_path / "cache" / "sources"):
        assert stat.S_IMODE(entry.stat().st_mode) == 0o700, entry


def test_a_failed_study_output_closes_its_parquet_writer(tmp_path, capfd):
    """A table stream that fails after the first chunk leaves no open writer behind: its
    finalizer prints nothing after the one-line error (it used to print a traceback)."""
    import gc

    import numpy as np
    import pandas as pd

    from gradflow_codegen import load_model
    from gradflow_codegen.errors import UsageError
    from gradflow_codegen.studies.grid import plan
    from gradflow_codegen.studies.outputs import prepare_outdir, write_outputs

    model = load_model(str(ROOT / "models" / "unicycle_stabilize.yaml"))
    study = plan(model, {"gamma": [1.0, 2.0]}, np.array([model.simulation.x0]), substeps=50)
    outdir = tmp_path / "study"
    prepare_outdir(study, outdir)

    def tables():
        yield pd.DataFrame({"run": [0], "gamma": [1.0], "status": ["ok"], "final_distance": [0.0],
                            "time_to_tolerance": [1.0], "min_clearance": [np.nan],
                            "control_energy": [1.0]})
        raise UsageError("a chunk changed", field="-o")

    with pytest.raises(UsageError):
        write_outputs(study, outdir, tables())
    gc.collect()
    assert "Exception ignored" not in capfd.readouterr().err
    assert not (outdir / "sweep.parquet").exists()
