"""The command line on every shipped model: generate, check, report, simulate and plot."""

from __future__ import annotations

import csv
import io
import re
import subprocess
import time
from pathlib import Path

import pytest
import sympy

from gradflow_codegen.cli import main

from .conftest import MODEL_IDS, MODELS, PYTHON, ROOT, clean_env


@pytest.mark.parametrize("path", MODELS, ids=MODEL_IDS)
def test_every_shipped_model_checks_reports_generates_simulates_and_plots(path, tmp_path,
                                                                          capsys, generated):
    # the session's package of this model, so that the command line reuses it (its own
    # generation and cache are tested in test_emit.py)
    outdir = Path(generated(path).__file__).parent.parent
    assert main(["check", str(path), "-o", str(outdir)]) == 0
    check = capsys.readouterr().out
    assert "rank condition: holds" in check and "basis" in check
    assert "feasibility along the nominal pi_eps run" in check and "max |u|" in check
    report = tmp_path / "report.md"
    assert main(["report", str(path), "-o", str(report)]) == 0
    text = report.read_text()
    assert "## Lie brackets" in text and "\\nabla_x P" in text and "$$ u_{" in text
    csv_path, png_path = tmp_path / "run.csv", tmp_path / "run.png"
    # a short horizon: this is the command line's smoke test; the claims are tested elsewhere
    assert main(["simulate", str(path), "-o", str(outdir), "--mode", "all",
                 "--t-final", "5", "--csv", str(csv_path), "--plot", str(png_path)]) == 0
    out = capsys.readouterr().out
    assert all(f"{mode}:" in out for mode in ("pi", "classical", "gradient"))
    with open(csv_path) as handle:
        rows = list(csv.reader(handle))
    assert rows[0][0] == "mode" and rows[0][-1] == "P"
    assert {row[0] for row in rows[1:]} == {"pi", "classical", "gradient"}
    assert png_path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png_path.stat().st_size > 20_000


def test_generate_prints_what_it_made(tmp_path, capsys):
    path = ROOT / "models" / "omnidirectional_robot.yaml"
    assert main([str(path), "-o", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "generated in" in out and "basis: S1 = ['forward', 'sideways', 'turn'], S2 = []" in out
    assert "libomnidirectional_robot-" in out and "compiled C library" in out
    assert main([str(path), "-o", str(tmp_path)]) == 0
    assert "unchanged, reused" in capsys.readouterr().out


def test_report_shows_the_paper_unicycle_formulas(capsys, derived):
    """The paper's [f1, f2] and F^-1 of the unicycle, compared as expressions, and shown in
    the report as the installed sympy prints them."""
    path = ROOT / "models" / "unicycle_stabilize.yaml"
    derivation = derived(path)
    x3 = sympy.Symbol("x3", real=True)
    bracket = sympy.Matrix([sympy.sin(x3), -sympy.cos(x3), 0])
    inverse = sympy.Matrix([[sympy.cos(x3), sympy.sin(x3), 0], [0, 0, 1],
                            [sympy.sin(x3), -sympy.cos(x3), 0]])
    assert sympy.simplify(derivation.brackets - bracket) == sympy.zeros(3, 1)
    assert sympy.simplify(derivation.F_inverse - inverse) == sympy.zeros(3, 3)
    assert main(["report", str(path)]) == 0
    out = capsys.readouterr().out
    assert f"[f1, f2] = {sympy.latex(derivation.brackets)}" in out
    assert f"\\mathcal F^{{-1}} = {sympy.latex(derivation.F_inverse)}" in out


def test_check_reports_a_chosen_basis_and_its_singular_set(capsys, derived):
    path = ROOT / "tests" / "models" / "singular_at_t1.yaml"
    determinant = derived(path).determinant
    t = sympy.Symbol("t", real=True)
    assert sympy.simplify(determinant - (t - 1) ** 2) == 0
    assert main(["check", str(path)]) == 0
    out = capsys.readouterr().out
    assert "basis (chosen by the tool)" in out
    assert f"singular set of F: where {sympy.sstr(determinant)} = 0" in out


def test_simulation_faults_exit_2(tmp_path, capsys):
    status = main(["simulate", str(ROOT / "tests" / "models" / "singular_at_t1.yaml"), "-o",
                   str(tmp_path)])
    err = capsys.readouterr().err
    assert status == 2 and "singular_at_t1.yaml" in err and "at t = 1" in err
    assert err.count("\n") == 1
    # the failed run removed the package it imported: its name is still the model's own
    from gradflow_codegen.frontend.model import load_model

    assert load_model(str(ROOT / "tests" / "models" / "singular_at_t1.yaml")).name == \
        "singular_at_t1"


def test_simulate_options_override_the_model(tmp_path, capsys):
    path = ROOT / "models" / "unicycle_stabilize.yaml"
    assert main(["simulate", str(path), "-o", str(tmp_path), "--t-final", "1", "--epsilon",
                 "0.05", "--gamma", "2"]) == 0
    assert "pi: 1001 points on [0, 1]" in capsys.readouterr().out
    assert main(["simulate", str(path), "-o", str(tmp_path), "--epsilon", "-1"]) == 2
    assert "epsilon must be positive" in capsys.readouterr().err


@pytest.mark.parametrize("argv, message", [
    ([], "the following arguments are required: model"),
    (["simulate"], "the following arguments are required: model"),
    (["simulate", "m.yaml", "--mode", "euler"], "invalid choice"),
    (["check", "missing.yaml"], "cannot read the model file"),
    (["simulte", "m.yaml"], "gradflow-gen: no command or model file 'simulte': did you mean "
                            "simulate?"),
    (["chek"], "did you mean check?"),
    (["check.yaml"], "check.yaml: cannot read the model file"),
    (["m.yaml", "--frobnicate"], "gradflow-gen: unrecognized arguments: --frobnicate (see "
                                 "gradflow-gen --help)"),
    (["simulate", "m.yaml", "--frobnicate"], "gradflow-gen: simulate: unrecognized arguments: "
                                             "--frobnicate (see gradflow-gen simulate --help)"),
])
def test_usage_errors_exit_2_with_one_line(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_console_script_runs(tmp_path):
    result = subprocess.run([PYTHON, "-m", "gradflow_codegen.cli", "check",
                             str(ROOT / "models" / "unicycle_stabilize.yaml")],
                            capture_output=True, text=True, env=clean_env(), cwd=tmp_path)
    assert result.returncode == 0 and "det F = 1" in result.stdout


@pytest.mark.parametrize("command", [[], ["check"], ["simulate"]])
def test_loading_has_a_wall_clock_budget(command, tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("GRADFLOW_LOAD_SECONDS", "0.000001")
    path = ROOT / "models" / "unicycle_track_kitty.yaml"
    assert main([*command, str(path), *(["-o", str(tmp_path)] if command != ["check"] else [])]) == 2
    err = capsys.readouterr().err
    assert "loading took longer than 1e-06 s" in err and "unicycle_track_kitty.yaml" in err
    assert not list(tmp_path.iterdir())


def test_the_package_exports_the_pipeline():
    import importlib

    import gradflow_codegen

    lazy = [(name, module) for module, names in gradflow_codegen._LAZY.items()
            for name in names]  # the lazily imported stages
    for name, module in lazy:
        staged = importlib.import_module(f"gradflow_codegen.{module}")
        assert getattr(gradflow_codegen, name) is getattr(staged, name)
    assert gradflow_codegen.load_model is importlib.import_module("gradflow_codegen.frontend.model").load_model
    assert {name for name, _ in lazy} <= set(gradflow_codegen.__all__)
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        gradflow_codegen.nothing  # noqa: B018
    from gradflow_codegen.derivation.derive import derive

    model = gradflow_codegen.load_model(str(ROOT / "models" / "unicycle_stabilize.yaml"))
    assert isinstance(derive(model), gradflow_codegen.Derivation)
    functions = gradflow_codegen.build_functions(derive(model))
    assert "step_pi" in functions.by_name


DIFFDRIVE = ROOT / "models" / "diffdrive.yaml"


@pytest.mark.parametrize("options, field, message", [
    (["--limit", "f9=1"], "--limit", "NAME=VALUE with NAME one of"),
    (["--rate-limit", "v=-1"], "--rate-limit", "expected a positive number"),
    (["--hold", "-1"], "--hold", "expected a distance"),
    (["--limit", "v=0"], "--limit", "positive number"),
    (["--limit", "v=-2"], "--limit", "positive number"),
    (["--limit", "v=nan"], "--limit", "positive number"),
    (["--limit", "v"], "--limit", "NAME=VALUE"),
    (["--slow-down", "0"], "--slow-down", "positive number"),
    (["--slow-down", "-1"], "--slow-down", "positive number"),
    (["--slow-down", "inf"], "--slow-down", "positive number"),
])
def test_bad_run_options_exit_2_and_write_nothing(options, field, message, tmp_path, capsys):
    out = tmp_path / "out"
    status = main(["simulate", str(DIFFDRIVE), "-o", str(out), *options])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1
    assert "diffdrive.yaml" in err[0] and field in err[0] and message in err[0], err[0]
    assert not out.exists()


def test_animate_needs_position_states(tmp_path, capsys):
    path = ROOT / "models" / "nonholonomic_integrator_3.yaml"
    status = main(["simulate", str(path), "-o", str(tmp_path / "out"), "--animate",
                   str(tmp_path / "a.gif")])
    assert status == 2 and "--animate" in capsys.readouterr().err
    assert not (tmp_path / "out").exists() and not (tmp_path / "a.gif").exists()


def test_limits_on_the_command_line_report_their_cost_in_time(tmp_path, capsys):
    path = ROOT / "models" / "unicycle_stabilize.yaml"
    text = path.read_text().replace("name: unicycle_stabilize", "name: unicycle_target")
    assert "\ntarget: [xs1, xs2, xs3]" in text  # (1, -1, pi) by default
    model = tmp_path / "unicycle_target.yaml"
    model.write_text(text)
    assert main(["simulate", str(model), "-o", str(tmp_path / "out"), "--t-final", "30",
                 "--limit", "f1=1", "--limit", "f2=3"]) == 0
    out = capsys.readouterr().out
    assert "f1: max |u| 1 (limit 1)" in out
    assert "with the limits" in out and "without them" in out
    assert "intervals stretched" in out and "longest open-loop interval" in out
    assert main(["simulate", str(model), "-o", str(tmp_path / "out"), "--t-final", "30"]) == 0
    assert "no actuator limits" in capsys.readouterr().out


def test_time_varying_models_say_how_far_the_schedule_lags(tmp_path, capsys):
    path = ROOT / "models" / "unicycle_track_kitty_feasible.yaml"
    assert main(["simulate", str(path), "-o", str(tmp_path / "out"), "--t-final", "6",
                 "--limit", "f1=0.3"]) == 0
    out = capsys.readouterr().out
    assert "the controller's schedule lags the model's clock by" in out


def test_slow_down_runs_the_same_path_with_smaller_controls(tmp_path, capsys):
    nominal, slowed = tmp_path / "nominal.csv", tmp_path / "slowed.csv"
    common = ["simulate", str(DIFFDRIVE), "-o", str(tmp_path / "out"), "--no-limits",
              "--t-final", "4"]
    assert main([*common, "--csv", str(nominal)]) == 0
    assert main([*common, "--slow-down", "2.5", "--csv", str(slowed)]) == 0
    capsys.readouterr()

    def table(path):
        with open(path) as handle:
            rows = list(csv.reader(handle))
        return [[float(v) for v in row[1:]] for row in rows[1:]]

    import numpy as np
    a, b = np.array(table(nominal)), np.array(table(slowed))
    assert a.shape == b.shape
    assert np.max(np.abs(b[:, 1:4] - a[:, 1:4])) <= 1e-12 * max(1, np.max(np.abs(a[:, 1:4])))
    assert np.max(np.abs(2.5 * b[:, 4:6] - a[:, 4:6])) <= 1e-12 * np.max(np.abs(a[:, 4:6]))
    assert np.max(np.abs(b[:, 0] - 2.5 * a[:, 0])) <= 1e-12 * 10


def test_animate_writes_a_gif_with_the_robot(tmp_path, capsys):
    gif = tmp_path / "robot.gif"
    assert main(["simulate", str(DIFFDRIVE), "-o", str(tmp_path / "out"), "--t-final", "3",
                 "--animate", str(gif)]) == 0
    assert f"wrote {gif}" in capsys.readouterr().out
    from PIL import Image

    with Image.open(gif) as image:
        assert image.format == "GIF" and image.n_frames > 50


def test_an_empty_outdir_is_refused(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main([str(ROOT / "models" / "unicycle_stabilize.yaml"), "-o", ""]) == 2
    assert "-o" in capsys.readouterr().err and not list(tmp_path.iterdir())


def test_a_closed_pipe_is_not_an_internal_error(tmp_path):
    model = ROOT / "models" / "unicycle_track_kitty_feasible.yaml"  # a report of > 64 KB
    command = (f"{PYTHON} -m gradflow_codegen.cli report {model} | true; "
               "exit ${PIPESTATUS[0]}")
    result = subprocess.run(["bash", "-c", command], capture_output=True, text=True,
                            env=clean_env(), cwd=ROOT)
    assert result.stderr == "" and result.returncode == 141, result.stderr


# -- figures and tables of unusual models (hostile round two) ----------------------------

ODD_MODELS = {
    "underscored": "states: [x_1, x_2]\nvector_fields: {f1: [1, 0], f2: [0, 1]}\n"
                   "potential: x_1**2 + x_2**2\nsimulation: {x0: [1, 1], t_final: 0.5}\n",
    "one_state": "states: [x]\nvector_fields: {f1: [1]}\npotential: x**2\n"
                 "simulation: {x0: [1], t_final: 0.5}\n",
    "line_obstacle": "states: [x, y]\nvector_fields: {f1: [1, 0], f2: [0, 1]}\n"
                     "obstacles: {coordinates: [x], disks: [{center: [3], radius: 0.5}]}\n"
                     "potential: x**2 + y**2\nsimulation: {x0: [1, 1], t_final: 0.5}\n",
    "clashing": "states: [P, mode, u_f1]\n"
                "vector_fields: {f1: [1, 0, 0], f2: [0, 1, 0], f3: [0, 0, 1]}\n"
                "potential: P**2 + mode**2 + u_f1**2\n"
                "simulation: {x0: [1, 1, 1], t_final: 0.5}\n",
}


@pytest.mark.parametrize("name", sorted(ODD_MODELS))
def test_unusual_models_plot_and_tabulate(name, tmp_path, capsys):
    path = tmp_path / f"{name}.yaml"
    path.write_text(f"name: odd_{name}\n" + ODD_MODELS[name])
    figure, table = tmp_path / "f.png", tmp_path / "t.csv"
    assert main(["simulate", str(path), "-o", str(tmp_path / "out"), "--plot", str(figure),
                 "--csv", str(table)]) == 0, capsys.readouterr().err
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    header = table.read_text().splitlines()[0].split(",")
    assert len(header) == len(set(header)), header
    if name == "clashing":
        assert header == ["_mode", "t", "P", "mode", "u_f1", "_u_f1", "u_f2", "u_f3", "_P"]


@pytest.mark.parametrize("plot, message", [
    ("x.txt", "ending in .png"), ("missing/x.png", "does not exist"),
    ("folder", "ending in .png"), ("folder.png", "is a folder"),
])
def test_bad_figure_paths_exit_2_before_anything_is_written(plot, message, tmp_path, capsys,
                                                            monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "folder").mkdir()
    (tmp_path / "folder.png").mkdir()
    model = ROOT / "models" / "unicycle_stabilize.yaml"
    assert main(["simulate", str(model), "-o", "out", "--csv", "t.csv", "--plot", plot]) == 2
    error = capsys.readouterr().err
    assert "unicycle_stabilize.yaml: --plot: " in error and message in error, error
    assert sorted(p.name for p in tmp_path.iterdir()) == ["folder", "folder.png"]


def test_the_report_escapes_the_description(tmp_path):
    text = (ROOT / "models" / "unicycle_stabilize.yaml").read_text()
    text = re.sub(r"description: >\n(  .*\n)+", "", text)  # drop its own description
    text = text.replace("name: unicycle_stabilize",
                        'name: escaped\ndescription: "$\\\\input{/etc/passwd}$ <script>x</script> '
                        '*bold* [link](http://x) | cell"')
    path = tmp_path / "escaped.yaml"
    path.write_text(text)
    assert main(["report", str(path), "-o", str(tmp_path / "r.md")]) == 0
    line = (tmp_path / "r.md").read_text().splitlines()[2]
    assert line == (r"\$\\input\{/etc/passwd\}\$ \<script\>x\</script\> \*bold\* "
                    r"\[link\](http://x) \| cell")


def test_check_derives_the_model_once_under_one_budget(tmp_path, capsys, monkeypatch):
    from gradflow_codegen.derivation import derive as stage

    calls = []
    real = stage.derive
    monkeypatch.setattr(stage, "derive", lambda model: calls.append(model) or real(model))
    assert main(["check", str(ROOT / "models" / "unicycle_stabilize.yaml"), "-o",
                 str(tmp_path)]) == 0
    assert len(calls) == 1 and "feasibility along the nominal" in capsys.readouterr().out


def test_check_refuses_a_nominal_run_the_package_refuses_with_exit_2(tmp_path, capsys):
    text = (ROOT / "models" / "unicycle_stabilize.yaml").read_text()
    path = tmp_path / "long.yaml"
    path.write_text(text.replace("t_final: 6,", "t_final: 2.0e+6,", 1))
    assert "t_final: 2.0e+6" in path.read_text()  # 10^9 RK4 steps: more than a run may take
    status = main(["check", str(path), "-o", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert status == 2, err
    assert "long.yaml: simulation: the nominal run is refused: " in err
    assert err.count("\n") == 1


@pytest.mark.parametrize("value", ["abc", "nan", "-1", "inf", "0"])
def test_a_bad_load_budget_is_an_error_naming_the_variable(value, capsys, monkeypatch):
    monkeypatch.setenv("GRADFLOW_LOAD_SECONDS", value)
    assert main(["check", str(ROOT / "models" / "unicycle_stabilize.yaml")]) == 2
    line = capsys.readouterr().err.strip()
    assert "GRADFLOW_LOAD_SECONDS: expected a positive number of seconds" in line, line


def test_report_refuses_an_empty_name_and_a_symlink(tmp_path, capsys):
    model = str(ROOT / "models" / "unicycle_stabilize.yaml")
    assert main(["report", model, "-o", ""]) == 2
    assert "-o: expected a file name" in capsys.readouterr().err
    victim = tmp_path / "victim.md"
    victim.write_text("keep me")
    (tmp_path / "link.md").symlink_to(victim)
    assert main(["report", model, "-o", str(tmp_path / "link.md")]) == 2
    assert "symbolic link" in capsys.readouterr().err
    assert victim.read_text() == "keep me"


def test_simulate_does_not_write_a_csv_through_a_symlink(tmp_path, capsys):
    victim = tmp_path / "victim.csv"
    victim.write_text("keep me")
    (tmp_path / "out.csv").symlink_to(victim)
    assert main(["simulate", str(ROOT / "models" / "unicycle_stabilize.yaml"), "-o",
                 str(tmp_path / "build"), "--csv", str(tmp_path / "out.csv")]) == 2
    assert "--csv: " in capsys.readouterr().err and victim.read_text() == "keep me"


def test_check_escapes_a_hostile_file_name(tmp_path, capsys):
    hostile = tmp_path / "evil\x1b[2Jname.yaml"
    hostile.write_text((ROOT / "models" / "unicycle_stabilize.yaml").read_text())
    assert main(["check", str(hostile), "-o", str(tmp_path / "out")]) == 0
    out = capsys.readouterr().out
    assert "\x1b" not in out and "evil\\x1b[2Jname.yaml" in out


@pytest.mark.parametrize("command", [["schema"], ["report", "models/unicycle_stabilize.yaml"]])
@pytest.mark.parametrize("stdout", ["> /dev/full", ">&-"])
def test_an_unwritable_standard_output_is_one_line_and_exit_2(command, stdout):
    if stdout == "> /dev/full" and not Path("/dev/full").exists():
        pytest.skip("no /dev/full here")
    line = " ".join([PYTHON, "-m", "gradflow_codegen.cli", *command, stdout])
    result = subprocess.run(["bash", "-c", line], capture_output=True, text=True, cwd=ROOT,
                            env=clean_env(), timeout=120)
    assert result.returncode == 2, result.stderr
    assert result.stderr.count("\n") == 1 and "gradflow-gen: stdout: " in result.stderr


@pytest.mark.parametrize("options, field, message", [
    (["--slow-down", "1e308"], "--slow-down", "steps is more than"),
    (["--epsilon", "1e-12"], "--epsilon", "epsilon must be at least 1e-09"),
    (["--gamma", "-1"], "--gamma", "gamma must be positive"),
    (["--t-final", "1e9"], "--t-final", "steps is more than"),
    (["--substeps", "2000000"], "--substeps", "more than 1000000"),
])
def test_simulate_refuses_a_run_before_generating_anything(tmp_path, capsys, options, field,
                                                           message):
    status = main(["simulate", str(ROOT / "models" / "unicycle_stabilize.yaml"), "-o",
                   str(tmp_path / "build"), *options])
    line = capsys.readouterr().err.strip()
    assert status == 2 and f": {field}: " in line and message in line, line
    assert not (tmp_path / "build").exists()


def test_check_refuses_a_nominal_run_simulate_would_refuse_before_writing(tmp_path, capsys):
    """A horizon of more RK4 steps than a run may take: check says so (exit 2, naming the
    simulation block) before it derives or writes anything, as simulate does."""
    model = tmp_path / "long.yaml"
    model.write_text((ROOT / "models" / "unicycle_stabilize.yaml").read_text().replace(
        "t_final: 6, substeps: 50", "t_final: 100000, substeps: 10000"))
    out = tmp_path / "out"
    assert main(["check", str(model), "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "simulation: the nominal run is refused" in err[0]
    assert not out.exists()


def test_a_failed_simulation_leaves_the_output_folder_as_it_was(tmp_path, capsys):
    """F turns singular at t = 1: exit 2 naming the simulation, and the package generated for
    the run is gone again (the folder did not exist before)."""
    model = tmp_path / "singular_cli.yaml"  # its own name: the suite imports the original
    model.write_text((ROOT / "tests" / "models" / "singular_at_t1.yaml").read_text().replace(
        "name: singular_at_t1", "name: singular_cli"))
    out = tmp_path / "out"
    assert main(["simulate", str(model), "-o", str(out)]) == 2
    assert "simulation failed (pi): F is singular" in capsys.readouterr().err
    assert not out.exists()
    out.mkdir()
    (out / "mine.txt").write_text("kept")
    assert main(["simulate", str(model), "-o", str(out)]) == 2
    assert sorted(p.name for p in out.iterdir()) == ["mine.txt"]


def test_a_failed_run_puts_back_the_package_it_replaced(tmp_path, capsys):
    """A working build of the model, then the same model edited so that F turns singular
    at t = 1: the failed run's package is replaced by the one that was there, file for file."""
    import hashlib

    model = tmp_path / "singular_back.yaml"
    text = (ROOT / "tests" / "models" / "singular_at_t1.yaml").read_text().replace(
        "name: singular_at_t1", "name: singular_back")
    model.write_text(text.replace("(t - 1)*cos(x3), (t - 1)*sin(x3)", "cos(x3), sin(x3)"))
    out = tmp_path / "out"
    assert main(["simulate", str(model), "-o", str(out)]) == 0

    def digests():
        return {path.relative_to(out): hashlib.sha256(path.read_bytes()).hexdigest()
                for path in sorted(out.rglob("*")) if path.is_file()}

    before = digests()
    model.write_text(text)  # now F is singular at t = 1: another build, a failed run
    assert main(["simulate", str(model), "-o", str(out)]) == 2
    assert "F is singular" in capsys.readouterr().err
    assert digests() == before
    assert not [p.name for p in out.iterdir() if ".kept-" in p.name]


class _Stream(io.StringIO):
    def __init__(self, terminal: bool):
        super().__init__()
        self.terminal = terminal

    def isatty(self) -> bool:
        return self.terminal


@pytest.mark.parametrize("terminal, asked, shown", [(False, None, False), (True, None, True),
                                                    (False, True, True)])
def test_progress_lines_go_to_a_terminal_or_when_asked(monkeypatch, terminal, asked, shown):
    """A slow stage says so on a terminal, or with --progress; on a pipe or a file (a test,
    a script, CI) stderr keeps its one line per error."""
    from gradflow_codegen import budget

    monkeypatch.setattr(budget, "PROGRESS_AFTER", 0.0)
    monkeypatch.setattr(budget, "PROGRESS", asked)
    stream = _Stream(terminal)
    with budget.derivation_budget("m.yaml", stream=stream):
        with budget.stage("a slow stage"):
            time.sleep(0.2)
    assert ("a slow stage: done in" in stream.getvalue()) == shown


def test_the_progress_option_is_read_by_every_command(tmp_path, capsys, monkeypatch):
    from gradflow_codegen import budget

    seen = []
    monkeypatch.setattr(budget, "derivation_budget", _recording(budget.derivation_budget, seen))
    path = ROOT / "models" / "unicycle_stabilize.yaml"
    assert main(["check", str(path), "-o", str(tmp_path), "--progress"]) == 0
    assert seen == [True]
    assert main(["check", str(path), "-o", str(tmp_path)]) == 0
    assert seen == [True, None]


def _recording(function, seen):
    def recorded(*args, **kwargs):
        from gradflow_codegen import budget

        seen.append(budget.PROGRESS)
        return function(*args, **kwargs)
    return recorded


@pytest.mark.parametrize("argv", [["--version"], ["simulate", "--version"],
                                  ["sweep", "--version"], ["schema", "--version"]])
def test_version_prints_the_tools_version(argv, capsys):
    from gradflow_codegen import __version__

    with pytest.raises(SystemExit) as exited:
        main(argv)
    assert exited.value.code == 0
    assert capsys.readouterr().out.strip() == f"gradflow-gen {__version__}"


@pytest.mark.parametrize("command", ["simulate", "check", "report", "sweep"])
def test_every_command_help_says_what_it_does_and_every_option_has_help(command, capsys):
    with pytest.raises(SystemExit):
        main([command, "--help"])
    text = capsys.readouterr().out
    assert f"gradflow-gen {command} MODEL.yaml" in text.split("options:")[0].replace("\n", " ")
    options = text.split("options:")[1]
    # every option line that names an option has words after it (its help)
    entries = re.split(r"\n  (?=-)", options)
    bare = [entry.split()[0] for entry in entries[1:] if len(entry.split("  ")) < 2
            and "\n" not in entry.strip()]
    assert not bare, bare


def test_a_value_that_starts_with_a_dash_is_shown_how_to_give(capsys):
    status = main(["sweep", str(ROOT / "models" / "unicycle_stabilize.yaml"), "--x0-box",
                   "-1,1"])
    error = capsys.readouterr().err
    assert status == 2 and "goes after '=': --x0-box=-1,1" in error
    assert main(["simulate", str(ROOT / "models" / "unicycle_stabilize.yaml"), "--csv"]) == 2
    assert "goes after" not in capsys.readouterr().err  # no value at all: no such hint
    assert main(["simulate", str(ROOT / "models" / "unicycle_stabilize.yaml"), "--csv",
                 "--plot", "x.png"]) == 2
    assert "goes after" not in capsys.readouterr().err  # the next option is not a value


@pytest.mark.parametrize("option, name", [("--plot", "f.png"), ("--animate", "f.gif")])
def test_a_figure_without_the_plots_extra_says_what_to_install(monkeypatch, capsys, tmp_path,
                                                               option, name):
    """A core install has no matplotlib: a figure is refused before anything is derived or
    written, in one line naming the option and the extra."""
    from gradflow_codegen import extras

    monkeypatch.setitem(extras.EXTRAS, "plots", ("matplotlib", "no_such_package_here"))
    model = ROOT / "models" / "unicycle_stabilize.yaml"
    status = main(["simulate", str(model), "-o", str(tmp_path / "out"), option,
                   str(tmp_path / name)])
    error = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(error) == 1, error
    assert f"{model}: {option}: a figure needs no_such_package_here: pip install " \
           "'gradflow-codegen[plots]'" in error[0]
    assert list(tmp_path.iterdir()) == []


def test_trajectory_plot_without_matplotlib_names_the_extra(generated):
    """Trajectory.plot() in an environment without matplotlib: one clear ModuleNotFoundError."""
    package = generated(ROOT / "models" / "unicycle_stabilize.yaml")
    code = ("import sys\n"
            "class Block:\n"
            "    def find_spec(self, name, path=None, target=None):\n"
            "        if name.split('.')[0] == 'matplotlib':\n"
            "            raise ModuleNotFoundError(f'No module named {name!r}', name=name)\n"
            "sys.meta_path.insert(0, Block())\n"
            f"sys.path.insert(0, {str(Path(package.__file__).parent.parent)!r})\n"
            f"import {package.NAME} as p\n"
            "run = p.simulate(t_final=0.5)\n"
            "try:\n"
            "    run.plot()\n"
            "except ModuleNotFoundError as error:\n"
            "    print(error)\n")
    result = subprocess.run([PYTHON, "-c", code], capture_output=True, text=True,
                            env=clean_env())
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == ("plot() needs matplotlib: pip install matplotlib (or "
                                     "'gradflow-codegen[plots]')")


def test_check_and_simulate_build_into_the_per_user_cache_unless_told(tmp_path, monkeypatch,
                                                                       capsys):
    """Without -o, check and simulate put the package where compile_model looks (nothing in
    the folder they run from) and say where it went; compile_model then reuses it."""
    import gradflow_codegen

    monkeypatch.setenv("GRADFLOW_CACHE", str(tmp_path / "cache"))
    monkeypatch.chdir(tmp_path)
    model = ROOT / "models" / "unicycle_stabilize.yaml"
    assert main(["check", str(model)]) == 0
    made = capsys.readouterr().out.strip().splitlines()[-1]
    assert main(["simulate", str(model), "--t-final", "1"]) == 0
    reused = capsys.readouterr().out.strip().splitlines()[-2]
    package = gradflow_codegen.compile_model(model)
    folder = Path(package.__file__).parent
    assert folder.is_relative_to(tmp_path / "cache")
    assert made == f"package: {folder} (generated)" and reused == f"package: {folder} (reused)"
    assert sorted(path.name for path in tmp_path.iterdir()) == ["cache"]
