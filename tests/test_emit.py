"""The generated package on disk: reproducible, cached, atomic, standalone, and usable for
its model functions when there is no C compiler."""

from __future__ import annotations

import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from gradflow_codegen.cli import main
from gradflow_codegen.codegen.pipeline import generate
from gradflow_codegen.errors import UsageError

from .conftest import PYTHON, ROOT, assert_close, clean_env

UNICYCLE = ROOT / "models" / "unicycle_stabilize.yaml"


def source_files(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file() and p.suffix != ".so"}


def run_standalone(outdir: Path, code: str, env: dict | None = None) -> subprocess.CompletedProcess:
    """Run code with OUTDIR on sys.path and gradflow_codegen made unimportable."""
    prelude = ("import sys\nsys.modules['gradflow_codegen'] = None\n"
               f"sys.path.insert(0, {str(outdir)!r})\n")
    return subprocess.run([PYTHON, "-c", prelude + code], capture_output=True, text=True,
                          cwd=outdir, env=env or clean_env())


def test_regeneration_is_byte_identical(tmp_path):
    _, first = generate(str(UNICYCLE), tmp_path / "a")
    _, second = generate(str(UNICYCLE), tmp_path / "b")
    files = source_files(first.path)
    assert {"__init__.py", "unicycle_stabilize.c", "unicycle_stabilize.h", "model.json",
            "model.sha256", "functions/F.casadi", "_runtime/constants.py"} <= set(files)
    assert files == source_files(second.path)


def test_unchanged_model_is_not_recompiled(tmp_path):
    _, first = generate(str(UNICYCLE), tmp_path)
    (library,) = first.path.glob("libunicycle_stabilize-*.so")
    stamp = library.stat().st_mtime_ns
    _, second = generate(str(UNICYCLE), tmp_path)
    assert second.cached and not first.cached
    assert library.stat().st_mtime_ns == stamp


def test_package_imports_and_runs_without_gradflow_codegen(tmp_path):
    generate(str(UNICYCLE), tmp_path)
    result = run_standalone(tmp_path, (
        "import unicycle_stabilize as u\n"
        "assert u.COMPILED and u.NAME == 'unicycle_stabilize'\n"
        "assert u.STATES == ['x1', 'x2', 'x3'] and u.CONTROLS == ['f1', 'f2'] and u.TIME == 't'\n"
        "assert u.BASIS == {'fields': ['f1', 'f2'], 'brackets': [['f1', 'f2']], 'kappa': [1]}\n"
        "r = u.simulate()\n"
        "print(r.x[-1].tolist())\n"))
    assert result.returncode == 0, result.stderr
    assert_close(eval(result.stdout), [1, -1, np.pi], 1e-4, "final state")  # our own output


def test_without_a_compiler_the_model_functions_work_and_simulation_says_what_to_install(
        tmp_path):
    env = clean_env()
    env["CC"] = "no-such-compiler"
    result = subprocess.run([PYTHON, "-m", "gradflow_codegen.cli", str(UNICYCLE), "-o",
                             str(tmp_path)], capture_output=True, text=True, env=env, cwd=ROOT)
    assert result.returncode == 0, result.stderr
    assert "no C compiler" in result.stdout
    assert not list((tmp_path / "unicycle_stabilize").glob("lib*.so"))
    check = run_standalone(tmp_path, (
        "import numpy as np\n"
        "import unicycle_stabilize as u\n"
        "x = [1.0, 1.0, 0.5]\n"
        "print(u.COMPILED, u.vector_fields(x).tolist(), u.potential(x))\n"
        "for call in (lambda: u.simulate(t_final=1), lambda: u.coefficients(x),\n"
        "             lambda: u.control(x), u.SampledController,\n"
        "             lambda: u.simulate_batch(np.zeros((2, 3)), t_final=1)):\n"
        "    try:\n"
        "        call()\n"
        "    except u.NotCompiledError as error:\n"
        "        print('refused:', 'apt-get install gcc' in str(error))\n"))
    assert check.returncode == 0, check.stderr
    lines = check.stdout.splitlines()
    assert lines[0].startswith("False ")
    assert "[0.8775825618903728, 0.0]" in lines[0]  # cos(0.5): the fields are evaluated
    assert lines[1:] == ["refused: True"] * 5


def variant_model(tmp_path: Path, target: float) -> Path:
    text = UNICYCLE.read_text().replace("xs1: 1,", f"xs1: {target},")
    path = tmp_path / f"model_{target}.yaml"
    path.write_text(text)
    return path


def package_hash(folder: Path) -> str:
    return (folder / "model.sha256").read_text().strip()


def test_a_kill_during_generation_leaves_the_previous_package_intact(tmp_path):
    outdir = tmp_path / "out"
    _, first = generate(str(variant_model(tmp_path, 1)), outdir)
    before, first_hash = source_files(first.path), package_hash(first.path)
    for delay in (0.05, 0.4, 0.8, 1.2):
        process = subprocess.Popen([PYTHON, "-m", "gradflow_codegen.cli",
                                    str(variant_model(tmp_path, 2 + delay)), "-o", str(outdir)],
                                   env=clean_env(), cwd=ROOT, stdout=subprocess.DEVNULL,
                                   stderr=subprocess.DEVNULL)
        time.sleep(delay)
        process.send_signal(signal.SIGKILL)
        process.wait()
        package = outdir / "unicycle_stabilize"
        assert (package / "model.sha256").exists()
        if package_hash(package) == first_hash:  # killed before the swap: untouched
            assert source_files(package) == before
        result = run_standalone(outdir, "import unicycle_stabilize as u; u.simulate(t_final=0.2)")
        assert result.returncode == 0, result.stderr
        visible = [p.name for p in outdir.iterdir() if not p.name.startswith(".")]
        assert visible == ["unicycle_stabilize"]
    generate(str(variant_model(tmp_path, 7)), outdir)  # a later run cleans up the leftovers
    assert not list(outdir.glob(".unicycle_stabilize.tmp-*"))


def test_concurrent_generation_ends_with_one_complete_package(tmp_path):
    outdir = tmp_path / "out"
    outdir.mkdir()
    models = [variant_model(tmp_path, target) for target in (3, 4)]
    processes = [subprocess.Popen([PYTHON, "-m", "gradflow_codegen.cli", str(model), "-o",
                                   str(outdir)], env=clean_env(), cwd=ROOT,
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE)
                 for model in models]
    for process in processes:
        _, err = process.communicate()
        assert process.returncode == 0, err
    package = outdir / "unicycle_stabilize"
    result = run_standalone(outdir, "import unicycle_stabilize as u\nprint(u.PARAMETERS['xs1'])")
    assert result.returncode == 0, result.stderr
    assert float(result.stdout) in (3.0, 4.0)
    expected = {3.0: models[0], 4.0: models[1]}[float(result.stdout)]
    from gradflow_codegen.frontend.model import load_model
    assert package_hash(package) == load_model(str(expected)).hash
    assert [p.name for p in outdir.iterdir() if not p.name.startswith(".")] == [package.name]
    assert not list(outdir.glob(".unicycle_stabilize.tmp-*"))


def test_a_foreign_folder_is_never_overwritten(tmp_path, capsys):
    (tmp_path / "unicycle_stabilize").mkdir()
    (tmp_path / "unicycle_stabilize" / "mine.txt").write_text("keep me")
    assert main([str(UNICYCLE), "-o", str(tmp_path)]) == 2
    assert "not a package made by gradflow-codegen" in capsys.readouterr().err
    assert (tmp_path / "unicycle_stabilize" / "mine.txt").read_text() == "keep me"


@pytest.mark.parametrize("layout, message", [
    ("missing-parent", "parent folder .* does not exist"),
    ("file", "exists and is not a folder"),
    ("unwritable", "cannot write into the output folder /proc"),  # refused even to root
])
def test_unusable_output_locations_exit_2(layout, message, tmp_path, capsys):
    if layout == "missing-parent":
        outdir = tmp_path / "nope" / "out"
    elif layout == "file":
        outdir = tmp_path / "file"
        outdir.write_text("")
    else:
        outdir = Path("/proc")
    assert main([str(UNICYCLE), "-o", str(outdir)]) == 2
    err = capsys.readouterr().err
    assert re.search(message, err), err
    assert "unicycle_stabilize.yaml" in err and err.count("\n") == 1
    assert not (tmp_path / "nope").exists()


def test_plain_pip_install_ships_the_templates(tmp_path):
    import shutil

    source = tmp_path / "source"  # build from a copy: pip leaves build files in the tree
    shutil.copytree(ROOT, source, ignore=shutil.ignore_patterns(
        ".git", ".venv", "build", "*.egg-info", "__pycache__", ".hypothesis", "docs"))
    target = tmp_path / "site"
    install = subprocess.run([PYTHON, "-m", "pip", "install", "--quiet", "--no-deps",
                              "--no-build-isolation", "--target", str(target), str(source)],
                             capture_output=True, text=True, env=clean_env())
    assert install.returncode == 0, install.stderr
    env = clean_env()
    env["PYTHONPATH"] = str(target)
    probe = subprocess.run([PYTHON, "-c", (
        "import gradflow_codegen.codegen.render as e, sys\n"
        "folder = e.template_folder()\n"
        "assert 'site' in str(folder), folder\n"
        "print(sorted(p.name for p in folder.iterdir() if p.name.endswith('.j2')))\n"
        "assert 'site' in str(e.STATIC_C), e.STATIC_C\n"
        "print(sorted(e.static_c_sources()))")],
        capture_output=True, text=True, cwd=tmp_path, env=env)
    assert probe.returncode == 0, probe.stderr
    assert "package_init.py.j2" in probe.stdout and "model.h.j2" in probe.stdout
    assert "gradflow_controller.c" in probe.stdout and "gradflow_common.h" in probe.stdout


def in_process(code: str, env: dict | None = None, source: Path | None = None,
               cwd: Path = ROOT) -> str:
    """What ``code`` prints in a fresh process with the tool's sources from ``source`` when
    given (checked: the process imports that copy), in ``cwd``."""
    env = dict(env or clean_env())
    if source is not None:
        env["PYTHONPATH"] = str(source)
    result = subprocess.run([PYTHON, "-c", (
        "import gradflow_codegen.codegen.cache as c\n"
        f"assert c.__file__.startswith({str(source or ROOT)!r}), c.__file__\n" + code)],
        capture_output=True, text=True, env=env, cwd=cwd)
    assert result.returncode == 0, result.stderr
    return result.stdout.strip()


def generate_in_process(outdir: Path, env: dict | None = None, source: Path | None = None) -> str:
    """Generate the unicycle into OUTDIR in a fresh process (with the tool's sources from
    ``source`` when given); returns "generated" or "reused"."""
    return in_process("from gradflow_codegen.codegen.pipeline import generate\n"
                      f"_, r = generate({str(UNICYCLE)!r}, {str(outdir)!r})\n"
                      "print('reused' if r.cached else 'generated')\n", env, source,
                      cwd=outdir.parent)


def key_in_process(env: dict | None = None, source: Path | None = None) -> str:
    """The unicycle's build key as a fresh process with the tool's sources from ``source``
    (and the environment ``env``) computes it: what its package is reused on."""
    return in_process("from gradflow_codegen.frontend.model import load_model\n"
                      f"print(c.build_key(load_model({str(UNICYCLE)!r}).hash))\n", env, source,
                      cwd=source or ROOT)


def test_the_cache_key_covers_the_generator_flags_and_compiler(tmp_path, monkeypatch):
    """Every input that shapes a package, changed in a copy, changes its build key, and a
    changed key makes it be rebuilt (generation reuses a package whose stored key and
    manifest hold: package_is_current, checked here against the changed key)."""
    import shutil

    from gradflow_codegen.codegen import compiler, emit
    from gradflow_codegen.codegen.cache import package_is_current
    from gradflow_codegen.frontend.model import load_model

    outdir = tmp_path / "out"
    outdir.mkdir()
    assert generate_in_process(outdir) == "generated"
    assert generate_in_process(outdir) == "reused"
    original = key_in_process()
    assert (outdir / "unicycle_stabilize" / "build.key").read_text().strip() == original
    # The compile flags.
    model = load_model(str(UNICYCLE))
    assert emit.reused_package(model, outdir) is not None
    monkeypatch.setattr(compiler, "COMPILE_FLAGS", (*compiler.COMPILE_FLAGS[1:], "-O0"))
    assert emit.reused_package(model, outdir) is None
    monkeypatch.undo()
    # The generator's own code (a copy of the tool with functions.py changed) ...
    source = tmp_path / "source"
    shutil.copytree(ROOT / "gradflow_codegen", source / "gradflow_codegen",
                    ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(ROOT / "templates", source / "templates")
    assert key_in_process(source=source) == original  # an identical copy
    with open(source / "gradflow_codegen" / "codegen" / "functions.py", "a") as handle:
        handle.write("\n# a change to the build stage\n")
    keys = {key_in_process(source=source)}
    # a package is reused on its key alone: another key rebuilds it
    assert not package_is_current(outdir, model.name, model.hash, key=next(iter(keys)))
    assert package_is_current(outdir, model.name, model.hash, key=original)
    # ... and its templates, its static C and its runtime ...
    for changed, line in (("templates/model.h.j2", "/* a change to the tables */"),
                          ("gradflow_codegen/runtime/c/gradflow_loop.c", "/* the loop */"),
                          ("gradflow_codegen/runtime/constants.py", "# the runtime")):
        with open(source / changed, "a") as handle:
            handle.write(f"\n{line}\n")
        keys.add(key_in_process(source=source))
    assert len(keys) == 4 and original not in keys
    # ... but not the command line, analysis, studies or the figures, which shape no file.
    last = key_in_process(source=source)
    for module in ("cli/__init__.py", "viz/plot.py", "studies/sweep.py", "analysis/check.py"):
        with open(source / "gradflow_codegen" / module, "a") as handle:
            handle.write("\n# a change that shapes no generated file\n")
    assert key_in_process(source=source) == last
    # The compiler: another program ($CC), even one that only wraps the same gcc.
    wrapper = tmp_path / "wrapped-cc"
    wrapper.write_text(f"#!/bin/sh\nexec {shutil.which('gcc') or shutil.which('cc')} \"$@\"\n")
    wrapper.chmod(0o755)
    env = clean_env()
    env["CC"] = str(wrapper)
    assert key_in_process(env=env) not in (original, *keys)


def test_a_package_missing_its_runtime_is_rebuilt(tmp_path):
    _, first = generate(str(UNICYCLE), tmp_path)
    for source in (ROOT / "gradflow_codegen" / "runtime").glob("*.py"):  # copied verbatim
        assert (first.path / "_runtime" / source.name).read_bytes() == source.read_bytes()
    (first.path / "_runtime" / "core.py").unlink()
    _, second = generate(str(UNICYCLE), tmp_path)
    assert not second.cached and (second.path / "_runtime" / "core.py").exists()


def test_a_torn_import_is_an_import_error_not_a_mixed_package(tmp_path):
    """Two same-named, same-shaped models regenerated into one folder: a process that read
    the first build's __init__ while the second was swapped in must fail clearly."""
    from gradflow_codegen.codegen.pipeline import import_package

    text = UNICYCLE.read_text()
    first_model, second_model = tmp_path / "a.yaml", tmp_path / "b.yaml"
    first_model.write_text(text)
    second_model.write_text(text.replace("xs1: 1,", "xs1: 2,"))
    _, first = generate(str(first_model), tmp_path / "out")
    stale_init = (first.path / "__init__.py").read_text()
    _, second = generate(str(second_model), tmp_path / "out")
    assert second.path == first.path and not second.cached
    (second.path / "__init__.py").write_text(stale_init)  # the reader's view of the race
    with pytest.raises(ImportError, match="differ from its manifest"):
        import_package(second.path)  # checked before any of the package's code runs
    # a process that had read the first build's __init__ (the manifest check passed then)
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "unicycle_stabilize", second.path / "__init__.py",
        submodule_search_locations=[str(second.path)])
    module = importlib.util.module_from_spec(spec)
    # (this process's other tests keep the package modules they imported)
    saved = {name: value for name, value in sys.modules.items()
             if name.startswith("unicycle_stabilize")}
    sys.modules[spec.name] = module
    try:
        with pytest.raises(ImportError, match="changed while it was being imported"):
            spec.loader.exec_module(module)
    finally:
        for name in [name for name in sys.modules if name.startswith("unicycle_stabilize")]:
            del sys.modules[name]
        sys.modules.update(saved)
    # the library name carries the key: the first build's name is not there any more
    assert not list(second.path.glob(f"libunicycle_stabilize-{first_key(stale_init)}*.so"))


def first_key(init_text: str) -> str:
    return init_text.split("build_key='")[1][:16]


@pytest.mark.parametrize("damage", ["delete __init__", "truncate the library", "edit a source"])
def test_a_damaged_package_is_rebuilt_not_reused(damage, tmp_path):
    _, first = generate(str(UNICYCLE), tmp_path)
    (library,) = first.path.glob("libunicycle_stabilize-*.so")
    if damage == "delete __init__":
        (first.path / "__init__.py").unlink()
    elif damage == "truncate the library":
        library.write_bytes(library.read_bytes()[:1000])
    else:
        with open(first.path / "unicycle_stabilize.c", "a") as handle:
            handle.write("/* edited */\n")
    _, second = generate(str(UNICYCLE), tmp_path)
    assert not second.cached
    assert (second.path / "__init__.py").exists() and library.stat().st_size > 1000
    _, third = generate(str(UNICYCLE), tmp_path)
    assert third.cached


def test_a_planted_lock_symlink_is_not_followed(tmp_path):
    outdir = tmp_path / "out"
    outdir.mkdir()
    victim = tmp_path / "victim"
    (outdir / ".unicycle_stabilize.lock").symlink_to(victim)
    with pytest.raises(UsageError, match="lock file .* symlink"):
        generate(str(UNICYCLE), outdir)
    assert not victim.exists()
    assert sorted(p.name for p in outdir.iterdir()) == [".unicycle_stabilize.lock"]


def test_a_symlink_in_the_packages_place_is_refused_and_nothing_left(tmp_path):
    outdir, elsewhere = tmp_path / "out", tmp_path / "elsewhere"
    outdir.mkdir()
    elsewhere.mkdir()
    (outdir / "unicycle_stabilize").symlink_to(elsewhere)
    with pytest.raises(UsageError, match="is a symbolic link"):
        generate(str(UNICYCLE), outdir)
    assert sorted(p.name for p in outdir.iterdir()) == ["unicycle_stabilize"]
    assert not list(elsewhere.iterdir())
