"""Shared fixtures: the shipped models, generated packages, one tolerance helper."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
MODELS = sorted((ROOT / "models").glob("*.yaml"))
MODEL_IDS = [path.stem for path in MODELS]


def relative_error(actual, expected) -> float:
    """max |actual - expected| / max(max |expected|, 1): relative for large values, absolute
    near zero (the one tolerance measure of the suite). NaN matches NaN in the same place
    only (gradient-mode controls); a NaN anywhere else is an infinite error."""
    actual, expected = np.broadcast_arrays(np.asarray(actual, dtype=float),
                                           np.asarray(expected, dtype=float))
    both = np.isnan(actual) & np.isnan(expected)
    if np.any(np.isnan(actual) != np.isnan(expected)):
        return np.inf
    actual, expected = actual[~both], expected[~both]
    return float(np.max(np.abs(actual - expected), initial=0.0)
                 / max(np.max(np.abs(expected), initial=0.0), 1.0))


def slope(epsilons, errors) -> float:
    """The fitted log-log slope of errors against epsilons (a convergence order)."""
    return float(np.polyfit(np.log(epsilons), np.log(errors), 1)[0])


def assert_close(actual, expected, tolerance: float, what: str = "") -> None:
    error = relative_error(actual, expected)
    assert error <= tolerance, f"{what}: relative error {error:.3g} > {tolerance:.3g}"


@pytest.fixture(scope="session", autouse=True)
def private_cache(tmp_path_factory):
    """The per-user package cache of the session (commands without -o build there, as
    compile_model does): never the user's own ~/.cache. Tests that need another set their
    own GRADFLOW_CACHE."""
    cache = tmp_path_factory.mktemp("cache")
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("GRADFLOW_CACHE", str(cache))
        yield cache


@pytest.fixture(scope="session")
def generated(tmp_path_factory):
    """generated(model_path) -> the imported generated package (one build per session)."""
    import fcntl
    import hashlib

    from gradflow_codegen.codegen.pipeline import generate, import_package

    # Under xdist the workers share one folder (their common temporary root), so each model
    # is compiled once per run, not once per worker; the second worker finds it complete
    # and reuses it (the cache's own test is in test_emit.py).
    if os.environ.get("PYTEST_XDIST_WORKER"):
        outdir = tmp_path_factory.getbasetemp().parent / "generated-shared"
        outdir.mkdir(exist_ok=True)
    else:
        outdir = tmp_path_factory.mktemp("generated")
    cache: dict = {}

    def build(path):
        path = Path(path).resolve()
        if path not in cache:
            # One folder per model file: a process cannot load two different libraries
            # from one path (dlopen hands back the first), so same-named models stay apart.
            folder = outdir / hashlib.sha256(str(path).encode()).hexdigest()[:16]
            folder.mkdir(exist_ok=True)
            with open(folder / ".fixture.lock", "a") as lock:
                fcntl.flock(lock, fcntl.LOCK_EX)  # one worker builds, the other waits
                _, result = generate(str(path), folder)
            cache[path] = import_package(result.path)
        return cache[path]

    build.outdir = outdir
    return build


@pytest.fixture(scope="session")
def derived():
    """derived(model_path) -> Derivation (cached per session)."""
    from gradflow_codegen.derivation.derive import derive
    from gradflow_codegen.frontend.model import load_model

    cache: dict = {}

    def get(path):
        path = Path(path)
        if path not in cache:
            cache[path] = derive(load_model(str(path)))
        return cache[path]

    return get


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


def clean_env() -> dict:
    """The environment for subprocesses: no stray Python paths."""
    env = dict(os.environ)
    env.pop("PYTHONPATH", None)
    return env


PYTHON = sys.executable

