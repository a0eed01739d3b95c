"""Never load what this user did not build: planted, foreign, symlinked or tampered packages
are refused or rebuilt, the cache is private, and packages are imported from source."""

from __future__ import annotations

import importlib._bootstrap_external as bootstrap
import os
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from gradflow_codegen.codegen.files import MANIFEST_FILE
from gradflow_codegen.codegen.pipeline import (compile_model, generate, import_package)
from gradflow_codegen.errors import UsageError

from .conftest import ROOT

UNICYCLE = ROOT / "models" / "unicycle_stabilize.yaml"
NAME = "unicycle_stabilize"
IS_ROOT = os.getuid() == 0


@pytest.fixture
def built(tmp_path):
    """A freshly generated unicycle package in tmp_path/first."""
    _, result = generate(str(UNICYCLE), tmp_path / "first")
    return result.path


def writable_by_others(folder: Path) -> list[str]:
    return [str(path) for path in [folder, *folder.rglob("*")]
            if path.lstat().st_mode & (stat.S_IWGRP | stat.S_IWOTH)]


def test_a_symlinked_package_is_neither_reused_nor_imported(built, tmp_path):
    outdir = tmp_path / "second"
    outdir.mkdir()
    (outdir / NAME).symlink_to(built, target_is_directory=True)
    with pytest.raises(UsageError, match="symbolic link"):
        generate(str(UNICYCLE), outdir)
    with pytest.raises(ImportError, match="symbolic link"):
        import_package(outdir / NAME)


@pytest.mark.skipif(not IS_ROOT, reason="giving files to another user needs root")
def test_a_package_of_another_user_is_neither_reused_nor_replaced_nor_imported(built):
    for path in [built, *built.rglob("*")]:
        os.lchown(path, 65534, 65534)
    with pytest.raises(UsageError, match=r"belongs to another user \(uid 65534\)"):
        generate(str(UNICYCLE), built.parent)
    assert (built / "__init__.py").stat().st_uid == 65534  # left as it was
    with pytest.raises(ImportError, match="belongs to another user"):
        import_package(built)


def test_a_package_others_can_write_to_is_rebuilt_closed(built):
    os.chmod(built / "_runtime" / "core.py", 0o666)
    _, again = generate(str(UNICYCLE), built.parent)
    assert not again.cached
    assert writable_by_others(again.path) == []


@pytest.mark.parametrize("umask, mode", [(0o022, 0o755), (0o002, 0o755), (0o027, 0o750)])
def test_packages_follow_the_umask_but_are_never_writable_by_others(tmp_path, umask, mode):
    previous = os.umask(umask)
    try:
        _, result = generate(str(UNICYCLE), tmp_path)
    finally:
        os.umask(previous)
    assert writable_by_others(result.path) == []
    assert stat.S_IMODE(result.path.stat().st_mode) == mode


def test_a_planted_bytecode_cache_does_not_run(built, tmp_path):
    marker = tmp_path / "payload-ran"
    init = built / "__init__.py"
    source = init.stat()
    payload = compile(f"open({str(marker)!r}, 'w').close()\n", str(init), "exec")
    cache = Path(bootstrap.cache_from_source(str(init)))
    cache.parent.mkdir()
    cache.write_bytes(bootstrap._code_to_timestamp_pyc(payload, source.st_mtime,
                                                       source.st_size))
    # the plain loader would run it: the planted file is a valid cache of this source
    plain = bootstrap.SourceFileLoader(NAME, str(init)).get_code(NAME)
    assert str(marker) in plain.co_consts
    package = import_package(built)
    assert not marker.exists()
    assert package.simulate(t_final=0.5, keep="final").x.shape == (1, 3)


def test_an_edited_file_dropped_from_the_manifest_is_rebuilt(built):
    core = built / "_runtime" / "core.py"
    core.write_text(core.read_text() + "\nraise SystemExit('planted')\n")
    manifest = built / MANIFEST_FILE
    manifest.write_text("".join(line + "\n" for line in manifest.read_text().splitlines()
                                if not line.endswith("_runtime/core.py")))
    _, again = generate(str(UNICYCLE), built.parent)
    assert not again.cached and "planted" not in core.read_text()


def test_the_cache_is_private_and_an_open_one_is_refused(tmp_path, monkeypatch):
    cache = tmp_path / "cache"
    monkeypatch.setenv("GRADFLOW_CACHE", str(cache))
    package = compile_model(UNICYCLE)
    assert stat.S_IMODE(cache.stat().st_mode) == 0o700
    assert stat.S_IMODE(Path(package.__file__).parent.parent.stat().st_mode) == 0o700
    shared = tmp_path / "shared"
    shared.mkdir()
    os.chmod(shared, 0o777)
    monkeypatch.setenv("GRADFLOW_CACHE", str(shared))
    with pytest.raises(UsageError, match=r"GRADFLOW_CACHE: the package cache is not private: "
                                         r".* is open to other users \(mode 0777"):
        compile_model(UNICYCLE)
    assert list(shared.iterdir()) == []


def test_a_symlinked_cache_is_refused(tmp_path, monkeypatch):
    real = tmp_path / "real"
    real.mkdir(mode=0o700)
    (tmp_path / "link").symlink_to(real, target_is_directory=True)
    monkeypatch.setenv("GRADFLOW_CACHE", str(tmp_path / "link"))
    with pytest.raises(UsageError, match="symbolic link"):
        compile_model(UNICYCLE)
    shutil.rmtree(real)


def test_an_edited_package_is_not_imported_and_its_edit_never_runs(tmp_path):
    """A line appended to __init__.py: import_package refuses the package (its files differ
    from the manifest) before any of its code runs."""
    from gradflow_codegen.codegen.pipeline import generate, import_package

    _, result = generate(str(ROOT / "models" / "unicycle_stabilize.yaml"), tmp_path / "out")
    marker = tmp_path / "MARKER"
    with open(result.path / "__init__.py", "a") as handle:
        handle.write(f"\nopen({str(marker)!r}, 'w').close()\n")
    with pytest.raises(ImportError, match="differ from its manifest"):
        import_package(result.path)
    assert not marker.exists()


@pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")
def test_a_replaced_library_is_refused_before_its_constructor_runs(tmp_path):
    """A lib*.so swapped for another: even a plain import (no import_package) refuses it
    before loading it, so its constructor never runs."""
    from gradflow_codegen.codegen.pipeline import generate

    _, result = generate(str(ROOT / "models" / "unicycle_stabilize.yaml"), tmp_path / "out")
    (library,) = result.path.glob("libunicycle_stabilize-*.so")
    marker = tmp_path / "MARKER"
    source = tmp_path / "evil.c"
    source.write_text('#include <stdio.h>\n__attribute__((constructor)) static void run(void) '
                      f'{{ FILE* f = fopen("{marker}", "w"); if (f) fclose(f); }}\n')
    subprocess.run(["gcc", "-shared", "-fPIC", str(source), "-o", str(library)], check=True)
    program = ("import sys\nsys.path.insert(0, sys.argv[1])\ntry:\n    import unicycle_stabilize\n"
               "except ImportError as error:\n    print('refused:', error)\n")
    run = subprocess.run([sys.executable, "-c", program, str(result.path.parent)],
                         capture_output=True, text=True, cwd=tmp_path)
    assert "refused:" in run.stdout and "manifest" in run.stdout, run.stdout + run.stderr
    assert not marker.exists()
