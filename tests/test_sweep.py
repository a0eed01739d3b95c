"""Studies: `gradflow-gen sweep` and `gradflow_codegen.sweep()`, the local engine and a real
Dask scheduler with two workers on 127.0.0.1, resuming, and the bad inputs."""

from __future__ import annotations

import math
import os
import signal
import socket
import subprocess
import re
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from gradflow_codegen.errors import UsageError
from gradflow_codegen.frontend.model import load_model
from gradflow_codegen.studies.grid import box_states, parse_values, plan
from gradflow_codegen.studies.metrics import columns
from gradflow_codegen.studies.sweep import sweep

from .conftest import ROOT

MODELS = ROOT / "models"
UNICYCLE = MODELS / "unicycle_stabilize.yaml"
GRID = {"epsilon": [0.1, 0.2], "gamma": [0.5, 1.0]}


def _states(count=24, seed=3):
    return np.random.default_rng(seed).uniform(-1, 1, (count, 3))


@pytest.fixture
def build(generated):
    """build(model) -> the folder holding the session's package of that model (the sweeps
    reuse it instead of compiling their own)."""
    def folder(path=UNICYCLE):
        return Path(generated(path).__file__).parent.parent
    return folder


def test_one_row_per_run_with_the_named_columns_and_metrics(build, tmp_path, generated):
    x0 = _states()
    table = sweep(UNICYCLE, GRID, x0, outdir=tmp_path / "study", build=build())
    package = generated(UNICYCLE)
    assert len(table) == 4 * len(x0)
    assert list(table.columns) == ["epsilon", "gamma", "x0_x1", "x0_x2", "x0_x3", "seed", "run",
                                   *columns(package)]
    assert (table["status"] == "ok").all()
    # every row is the run it names: final distance against a plain simulate() of its inputs
    for row in table.sample(5, random_state=0).itertuples():
        start = [row.x0_x1, row.x0_x2, row.x0_x3]
        run = package.simulate(start, epsilon=row.epsilon, gamma=row.gamma)
        distance = np.linalg.norm(run.x[-1] - package.TARGET)
        assert math.isclose(row.final_distance, distance, rel_tol=1e-12, abs_tol=1e-15)
        assert math.isclose(row.max_abs_u_f1, np.max(np.abs(run.u[:-1, 0])), rel_tol=1e-12)
        h = row.epsilon / package.SIMULATION["substeps"]
        energy = np.sum(run.u[:-1] ** 2) * h
        assert math.isclose(row.control_energy, energy, rel_tol=1e-9)
        assert row.intervals == len(run.t_samples) - 1
    assert np.isnan(table["min_clearance"]).all()  # no obstacles in this model
    for name in ("sweep.parquet", "sweep.csv", "summary.md", "heatmap_epsilon_gamma.png"):
        assert (tmp_path / "study" / name).stat().st_size > 0
    assert pd.read_parquet(tmp_path / "study" / "sweep.parquet").equals(table)
    assert "| 0.1 | 0.5 | 100% |" in (tmp_path / "study" / "summary.md").read_text()
    report = (tmp_path / "study" / "report.html").read_text()
    settings = report[report.index("<h2>Settings</h2>"):report.index("<h2>Runs by status")]
    for name, value in (("swept: epsilon", "0.1, 0.2"), ("swept: gamma", "0.5, 1"),
                        ("initial states", str(len(x0))), ("mode", "pi"), ("seed", "0"),
                        ("RK4 steps per interval", str(package.SIMULATION["substeps"]))):
        assert f"<tr><th>{name}</th><td class=\"setting\">{value}</td></tr>" in settings, name


def test_noise_and_plant_mismatch_change_the_runs_reproducibly(build):
    x0 = _states(6)
    clean = sweep(UNICYCLE, {"gamma": [1.0]}, x0, build=build())
    noisy = sweep(UNICYCLE, {"gamma": [1.0]}, x0, build=build(), noise=0.05, seed=7)
    again = sweep(UNICYCLE, {"gamma": [1.0]}, x0, build=build(), noise=0.05, seed=7)
    other = sweep(UNICYCLE, {"gamma": [1.0]}, x0, build=build(), noise=0.05, seed=8)
    assert noisy.equals(again)
    assert not np.allclose(noisy["final_distance"], clean["final_distance"])
    assert not np.allclose(noisy["final_distance"], other["final_distance"])
    # the car model's fields depend on its wheelbase: a plant with another one drifts
    car = MODELS / "car_stabilize.yaml"
    parameter = next(iter(load_model(str(car)).plant.parameters))[0]
    nominal = sweep(car, {"gamma": [1.0]}, build=build(car))
    mismatch = sweep(car, {"gamma": [1.0]}, build=build(car),
                     plant={parameter: 1.3 * dict(
                         load_model(str(car)).plant.parameters)[parameter]})
    assert nominal["final_distance"][0] != mismatch["final_distance"][0]


def test_limited_runs_end_on_their_own_clocks(build, generated):
    """Under limits each member needs its own number of intervals (NaN-padded after)."""
    x0 = _states(8)
    table = sweep(UNICYCLE, {"gamma": [1.0, 2.0]}, x0, build=build(), limits={"f1": 0.5})
    assert (table["status"] == "ok").all() and table["final_distance"].notna().all()
    assert (table["max_abs_u_f1"] <= 0.5 + 1e-12).all()
    package = generated(UNICYCLE)
    row = table.iloc[3]
    run = package.simulate([row.x0_x1, row.x0_x2, row.x0_x3], gamma=row.gamma,
                           limits={"f1": 0.5})
    assert row.intervals == len(run.stretch)
    assert math.isclose(row.final_distance, np.linalg.norm(run.x[-1] - package.TARGET),
                        rel_tol=1e-12)


def test_obstacle_models_report_clearance_and_collisions(build):
    table = sweep(MODELS / "unicycle_obstacles.yaml", {"epsilon": [0.1, 0.25]},
                  build=build(MODELS / "unicycle_obstacles.yaml"))
    assert (table["status"] == "ok").all() and (table["min_clearance"] > 0).all()
    through = ROOT / "tests" / "models" / "unicycle_through_disk.yaml"
    crossing = sweep(through, {"epsilon": [0.1]}, mode="gradient", build=build(through))
    assert crossing["status"][0] == "collision"
    assert math.isfinite(crossing["failure_time"][0])


def test_an_interrupted_study_resumes_without_recomputing(build, tmp_path, monkeypatch):
    from gradflow_codegen.studies import engines, outputs
    from gradflow_codegen.studies import sweep as studies

    outdir, x0 = tmp_path / "study", _states(40)
    model = load_model(str(UNICYCLE))
    study = plan(model, GRID, x0, chunk=10)
    package = str(__import__("gradflow_codegen.codegen.pipeline", fromlist=["x"]).generate_model(
        model, build()).path)
    outputs.prepare_outdir(study, outdir)
    calls = []
    real = engines.simulate_chunk

    def interrupted(*args, **kwargs):  # Ctrl-C during the sixth chunk's runs
        if len(calls) == 5:
            raise KeyboardInterrupt
        calls.append(args[2].key)
        return real(*args, **kwargs)

    monkeypatch.setattr(engines, "simulate_chunk", interrupted)
    with pytest.raises(KeyboardInterrupt):
        studies.execute(study, package, outdir, progress=False)
    written = sorted((outdir / "chunks").glob("*.parquet"))
    assert len(written) == 5
    # a chunk as versions before 2026-12-25 wrote them (through pandas: large strings)
    pd.read_parquet(written[0]).to_parquet(written[0], index=False)
    monkeypatch.setattr(engines, "simulate_chunk", real)
    table, computed = studies.execute(study, package, outdir, progress=False)
    assert computed == len(study.chunks) - 5 and len(table) == 160
    fresh = sweep(UNICYCLE, GRID, x0, build=build(), chunk=10)
    assert table.equals(fresh)


# -- a real scheduler and two real workers --------------------------------------------------

def _free_port() -> int:
    with socket.socket() as handle:
        handle.bind(("127.0.0.1", 0))
        return handle.getsockname()[1]


def _start(command, tmp_path, name):
    with open(tmp_path / f"{name}.log", "w") as log:  # the child keeps its own copy
        return subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT, cwd=tmp_path,
                                start_new_session=True)


@pytest.fixture
def cluster(tmp_path):
    """`dask scheduler` and two `dask worker` processes on 127.0.0.1."""
    dask = str(Path(sys.executable).parent / "dask")
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    processes = [_start([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port),
                         "--no-dashboard"], tmp_path, "scheduler")]
    from distributed import Client

    deadline = time.monotonic() + 120  # a wait for start-up, not a speed claim
    workers = []
    for k in range(2):
        workers.append(_start([dask, "worker", address, "--nthreads", "1", "--nworkers", "1",
                               "--no-dashboard", "--name", f"w{k}"], tmp_path, f"worker{k}"))
    processes += workers
    client = None
    try:
        while time.monotonic() < deadline:
            try:
                client = Client(address, timeout=5)
                if len(client.scheduler_info()["workers"]) == 2:
                    break
                client.close()
                client = None
            except OSError:
                pass
            time.sleep(0.5)
        assert client is not None, "the cluster did not come up"
        client.close()
        yield address, workers
    finally:
        for process in processes:
            if process.poll() is None:
                os.killpg(process.pid, signal.SIGTERM)
        for process in processes:
            try:
                process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(process.pid, signal.SIGKILL)


def test_a_dask_cluster_gives_the_local_result_bit_for_bit_even_when_a_worker_dies(
        build, cluster, tmp_path):
    address, workers = cluster
    x0 = _states(60)
    grid = {"epsilon": [0.05, 0.1, 0.2], "gamma": [0.5, 1.0]}
    local = sweep(UNICYCLE, grid, x0, build=build(), noise=0.02, seed=5, chunk=10)
    from gradflow_codegen.studies import engines, outputs

    model = load_model(str(UNICYCLE))
    study = plan(model, grid, x0, noise=0.02, seed=5, chunk=10)
    package = str(__import__("gradflow_codegen.codegen.pipeline", fromlist=["x"]).generate_model(
        model, build()).path)
    outdir = tmp_path / "distributed"
    outputs.prepare_outdir(study, outdir)
    runner = engines.DaskEngine(address)
    killed = False
    try:
        stream = runner.run(package, engines.worker_spec(study), study.chunks)
        rows = []
        for chunk, table in stream:
            rows.append(table.to_pandas())
            if not killed and len(rows) == 3:  # mid-sweep: one worker dies hard
                os.killpg(workers[0].pid, signal.SIGKILL)
                killed = True
    finally:
        runner.close()
    distributed = pd.concat(rows).sort_values("run", kind="stable").reset_index(drop=True)
    assert killed and len(distributed) == len(local) == 6 * 60
    pd.testing.assert_frame_equal(distributed, local, check_exact=True)


def test_the_command_line_on_a_local_cluster_and_resuming(build, tmp_path):
    command = [sys.executable, "-m", "gradflow_codegen.cli", "sweep", str(UNICYCLE),
               "--set", "epsilon=0.1:0.2:2", "--set", "gamma=0.5,1", "--x0-box=-1,1",
               "--samples", "20", "--seed", "4", "--chunk", "10", "--build", str(build()),
               "-o", str(tmp_path / "study"), "--quiet"]
    first = subprocess.run(command + ["--scheduler", "local:2"], capture_output=True,
                           text=True, timeout=240)
    assert first.returncode == 0, first.stderr
    assert "80 runs (8 chunks run now, 0 reused)" in first.stdout
    again = subprocess.run(command, capture_output=True, text=True, timeout=240)
    assert again.returncode == 0, again.stderr
    assert "(0 chunks run now, 8 reused)" in again.stdout
    table = pd.read_parquet(tmp_path / "study" / "sweep.parquet")
    expected = box_states(load_model(str(UNICYCLE)), ["-1,1"], 20, 4)
    assert np.array_equal(table[["x0_x1", "x0_x2", "x0_x3"]].to_numpy()[:20], expected)


# -- bad input ----------------------------------------------------------------------------

@pytest.mark.parametrize("arguments, option, message", [
    (["--set", "kappa=1,2"], "--set kappa", "unknown swept name 'kappa'"),
    (["--set", "epsilon="], "--set epsilon", "expected values"),
    (["--set", "epsilon=0.1:0.2:0"], "--set epsilon", "whole n from 1"),
    (["--set", "epsilon=0.1:0.2:2000000"], "--set epsilon", "whole n from 1"),
    (["--set", "gamma=1,nan"], "--set gamma", "finite number"),
    (["--set", "epsilon=-0.1,0.1"], "--set epsilon", "must be positive"),
    (["--set", "gamma=1", "--set", "gamma=2"], "--set", "given twice"),
    (["--set", "epsilon=0.1:1:10000", "--set", "gamma=0.1:1:10001"], "--set",
     "100,010,000 runs, more than 100,000,000; give --yes"),
    (["--noise", "-1"], "--noise", "noise level >= 0"),
    (["--noise", "0.1", "--mode", "gradient"], "--noise", "use --mode pi"),
    (["--plant-set", "nope=1"], "--plant-set", "unknown parameter 'nope'"),
    (["--x0-box=1,-1"], "--x0-box", "LO <= HI"),
    (["--x0-box=x9=0,1"], "--x0-box", "unknown state 'x9'"),
    (["--x0-file", "missing.csv"], "--x0-file", "cannot read"),
    (["--scheduler", "local:x"], "--scheduler", "local:N"),
])
def test_bad_study_inputs_exit_2_naming_the_option(tmp_path, arguments, option, message,
                                                    capsys, monkeypatch):
    from gradflow_codegen.cli import main

    monkeypatch.chdir(tmp_path)
    outdir = tmp_path / "study"
    status = main(["sweep", str(UNICYCLE), *arguments, "-o", str(outdir), "--build",
                   str(tmp_path / "build")])
    stderr = capsys.readouterr().err
    assert status == 2, stderr
    line = stderr.strip().splitlines()[-1]
    assert f"unicycle_stabilize.yaml: {option}: " in line, line
    assert message in line, line
    assert not outdir.exists() and not (tmp_path / "build").exists()


def test_an_unreachable_scheduler_fails_within_ten_seconds_and_writes_nothing(tmp_path):
    """(With the connection timeout at 3 s instead of the default 10 s, to save time.)"""
    import resource

    port = _free_port()  # nothing listens there
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    result = subprocess.run([sys.executable, "-m", "gradflow_codegen.cli", "sweep",
                             str(UNICYCLE), "--set", "gamma=1", "--scheduler",
                             f"tcp://127.0.0.1:{port}", "-o", str(tmp_path / "study"),
                             "--build", str(tmp_path / "build")], capture_output=True,
                            text=True, timeout=60,
                            env={**os.environ, "GRADFLOW_CONNECT_SECONDS": "3"})
    assert result.returncode == 2
    assert "--scheduler: cannot reach the scheduler" in result.stderr
    assert "within 3 s" in result.stderr  # the configured timeout is the one applied
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    assert after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime < 20  # CPU
    assert not (tmp_path / "study").exists() and not (tmp_path / "build").exists()


def test_an_outdir_of_another_study_is_refused_naming_the_difference(build, tmp_path):
    sweep(UNICYCLE, {"gamma": [1.0]}, outdir=tmp_path / "study", build=build())
    with pytest.raises(UsageError, match="another study .its grid differ"):
        sweep(UNICYCLE, {"gamma": [2.0]}, outdir=tmp_path / "study", build=build())
    with pytest.raises(UsageError, match="its seed, noise differ"):
        sweep(UNICYCLE, {"gamma": [1.0]}, outdir=tmp_path / "study", build=build(), seed=1,
              noise=0.1)


def test_value_lists_and_ranges():
    assert parse_values("0.05:0.25:5") == pytest.approx((0.05, 0.1, 0.15, 0.2, 0.25))
    assert parse_values("0.5,1,2") == (0.5, 1.0, 2.0)
    assert parse_values("3") == (3.0,)
    assert parse_values("1:1:1") == (1.0,)


def test_a_study_of_initial_states_alone_writes_its_summary(build, tmp_path, capsys):
    """No --set: the whole study is one grid point (it used to crash in the summary)."""
    from gradflow_codegen.cli import main

    outdir = tmp_path / "study"
    status = main(["sweep", str(UNICYCLE), "--x0-box=-1,1", "--samples", "6", "--seed", "2",
                   "--build", str(build()), "-o", str(outdir), "--quiet"])
    assert status == 0, capsys.readouterr().err
    summary = (outdir / "summary.md").read_text()
    rows = [line for line in summary.splitlines() if line.startswith("| ") and "%" in line]
    assert len(rows) == 1, summary
    table = pd.read_parquet(outdir / "sweep.parquet")
    assert len(table) == 6 and rows[0].startswith(f"| {table['final_distance'].le(0.05).mean():.0%}")


def test_a_chunk_in_which_every_run_fails_is_recorded_as_such(build, tmp_path, capsys):
    from gradflow_codegen.cli import main

    model = ROOT / "tests" / "models" / "overflow.yaml"
    outdir = tmp_path / "study"
    status = main(["sweep", str(model), "--x0-box=x1=8,9", "--samples", "4", "--seed", "1",
                   "--build", str(build(model)), "-o", str(outdir), "--quiet"])
    assert status == 0, capsys.readouterr().err
    table = pd.read_parquet(outdir / "sweep.parquet")
    assert list(table["status"]) == ["nonfinite"] * 4
    assert "| nonfinite | 4 |" in (outdir / "summary.md").read_text()


@pytest.mark.parametrize("arguments, field, message", [
    (dict(grid={"kappa": [1, 2]}), "grid['kappa']", "unknown swept name 'kappa'"),
    (dict(grid={"epsilon": ["fast"]}), "grid['epsilon']", "expected numbers"),
    (dict(grid={"gamma": [1.0]}, noise=0.1, mode="gradient"), "noise", "use mode='pi'"),
    (dict(grid={"gamma": [1.0]}, chunk=0), "chunk", "chunk size >= 1"),
])
def test_sweep_from_python_names_its_arguments_not_options(arguments, field, message):
    with pytest.raises(UsageError, match=re.escape(message)) as caught:
        sweep(UNICYCLE, **arguments)
    assert caught.value.field == field
    assert "--" not in str(caught.value)


class _FakeScheduler:
    """A listener on 127.0.0.1 that is not a Dask scheduler: it stays silent, answers like a
    web server once asked, or announces a 2 GiB first message. It stops after 60 s."""

    def __init__(self, behaviour: str):
        import socket
        import threading

        self.behaviour = behaviour
        self.server = socket.create_server(("127.0.0.1", 0))
        self.server.settimeout(0.2)
        self.port = self.server.getsockname()[1]
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._serve, daemon=True)
        self.thread.start()

    def _serve(self):
        import socket
        import struct

        connections, deadline = [], time.monotonic() + 60
        while not self.stop.is_set() and time.monotonic() < deadline:
            try:
                connection, _ = self.server.accept()
            except socket.timeout:
                continue
            connections.append(connection)
            if self.behaviour == "huge":
                connection.sendall(struct.pack("<Q", 2 ** 31))
            elif self.behaviour == "http":
                connection.settimeout(0.5)
                try:
                    if connection.recv(1024):
                        connection.sendall(b"HTTP/1.1 200 OK\r\ncontent-length: 0\r\n\r\n")
                except OSError:
                    pass
        for connection in connections:
            connection.close()
        self.server.close()

    def close(self):
        self.stop.set()
        self.thread.join()


@pytest.mark.parametrize("behaviour", ["silent", "http", "huge"])
def test_a_listener_that_is_not_a_scheduler_is_refused_within_the_connect_budget(
        tmp_path, behaviour):
    fake = _FakeScheduler(behaviour)
    try:
        result = subprocess.run(
            [sys.executable, "-m", "gradflow_codegen.cli", "sweep", str(UNICYCLE), "--set",
             "gamma=1", "--scheduler", f"tcp://127.0.0.1:{fake.port}", "-o",
             str(tmp_path / "study"), "--build", str(tmp_path / "build")],
            capture_output=True, text=True, timeout=45,  # a hang fails the test here
            env={**os.environ, "GRADFLOW_CONNECT_SECONDS": "2"})
    finally:
        fake.close()
    assert result.returncode == 2, result.stderr
    line = result.stderr.strip().splitlines()[-1]
    assert "--scheduler: " in line
    assert ("not a Dask scheduler" if behaviour == "huge" else "no Dask handshake") in line
    assert not (tmp_path / "study").exists() and not (tmp_path / "build").exists()


@pytest.mark.parametrize("address", ["ucx://127.0.0.1:8786", "tcp://127.0.0.1", "tcp://:8786",
                                     "tcp://host:99999", "127.0.0.1:8786", "local:x"])
def test_addresses_that_are_not_tcp_or_local_exit_2_naming_the_option(tmp_path, address,
                                                                       capsys):
    from gradflow_codegen.cli import main

    status = main(["sweep", str(UNICYCLE), "--set", "gamma=1", "--scheduler", address,
                   "-o", str(tmp_path / "study"), "--build", str(tmp_path / "build")])
    line = capsys.readouterr().err.strip().splitlines()[-1]
    assert status == 2 and "--scheduler: expected" in line, line


def test_an_x0_file_that_is_a_fifo_or_repeats_a_column_is_refused(tmp_path, capsys):
    from gradflow_codegen.cli import main

    fifo = tmp_path / "states.csv"
    os.mkfifo(fifo)
    repeated = tmp_path / "repeated.csv"
    repeated.write_text("x1,x2,x3,x1\n0,0,0,1\n")
    for path, message in ((fifo, "is not a regular file"), (repeated, "more than once")):
        status = main(["sweep", str(UNICYCLE), "--set", "gamma=1", "--x0-file", str(path),
                       "-o", str(tmp_path / "study"), "--build", str(tmp_path / "build")])
        line = capsys.readouterr().err.strip().splitlines()[-1]
        assert status == 2 and "--x0-file: " in line and message in line, line


@pytest.mark.parametrize("arguments, option, message", [
    (["--set", "substeps=2000000"], "--set substeps", "more than 1000000"),
    (["--set", "epsilon=1e-12"], "--set epsilon", "at least 1e-09"),
    (["--set", "t_final=1e300"], "--set t_final", "RK4 steps is more than"),
    (["--set", "epsilon=100"], "--set epsilon", "longer than the horizon"),
    (["--set", "gamma=1", "--noise", "1e308"], "--noise", "noise level"),
    (["--set", "gamma=1", "--seed", "-1"], "--seed", "seed from 0"),
    (["--set", "gamma=1", "--seed", str(2 ** 64)], "--seed", "seed from 0"),
    (["--set", "gamma=1", "--x0-box=-1e308,1e308"], "--x0-box", "wider than a double"),
])
def test_run_settings_are_checked_before_anything_is_written(tmp_path, arguments, option,
                                                               message, capsys):
    from gradflow_codegen.cli import main

    status = main(["sweep", str(UNICYCLE), *arguments, "-o", str(tmp_path / "study"),
                   "--build", str(tmp_path / "build")])
    err = capsys.readouterr().err
    line = err.strip().splitlines()[-1]
    assert status == 2 and f": {option}: " in line and message in line, line
    assert err.count("\n") == 1  # no numpy warning on the way
    assert not (tmp_path / "study").exists() and not (tmp_path / "build").exists()


def test_a_core_install_without_the_studies_extra_says_what_to_install(monkeypatch, capsys):
    """Without pandas or pyarrow (a core install) a study is refused before anything is
    derived or written, naming the extra to install."""
    from gradflow_codegen import extras
    from gradflow_codegen.cli import main
    from gradflow_codegen.studies import sweep as module

    monkeypatch.setitem(extras.EXTRAS, "studies", ("pandas", "no_such_package_here"))
    status = main(["sweep", str(ROOT / "models" / "unicycle_stabilize.yaml"),
                   "--set", "gamma=1,2"])
    error = capsys.readouterr().err
    assert status == 2 and "sweep: a study needs no_such_package_here" in error
    assert "pip install 'gradflow-codegen[studies]'" in error
    with pytest.raises(UsageError, match=r"gradflow-codegen\[studies\]"):
        module.sweep(ROOT / "models" / "unicycle_stabilize.yaml", {"gamma": [1.0]})
