"""The module cache under attack: stale entries, planted code, folders of other users, damaged
entries, a .deps listing a device, concurrent compiles (issue 17, "Security and the cache")."""
from __future__ import annotations

import hashlib
import os
import stat
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mdlsim.compiler import cache
from mdlsim.compiler.pipeline import load

from .conftest import MODEL, ROOT, write_model

LIBRARY = """
package Lib
  model Gain
    parameter Real k = {k};
    input Real u;
    output Real y;
  equation
    y = k*u;
  end Gain;
end Lib;
"""
USER = """
model UsesLib
  input Real u(start=0);
  output Real x(start=1);
  Lib.Gain g;
equation
  g.u = u;
  der(x) = -g.y - x;
end UsesLib;
"""


def _forget_imported_modules(monkeypatch):
    """A new process: the cache's in-memory table empty."""
    monkeypatch.setattr(cache, "_MODULES", {})


def _entry(folder: Path) -> tuple[Path, Path]:
    modules = sorted(folder.glob("*.py"))
    indexes = sorted(folder.glob("*.deps"))
    assert len(modules) == 1 and len(indexes) == 1, (modules, indexes)
    return modules[0], indexes[0]


def test_stale_module_served_when_the_search_path_changes(tmp_path, monkeypatch):
    """The same file with MDLPATH naming another library is another module (k = 2, then k = 5)."""
    for name, k in (("a", 2.0), ("b", 5.0)):
        (tmp_path / name).mkdir()
        (tmp_path / name / "Lib.mdl").write_text(LIBRARY.format(k=k))
    path = write_model(tmp_path, "UsesLib", USER)
    x0, u0 = np.array([1.0]), np.array([1.0])
    slopes = []
    for name in ("a", "b", "a"):
        monkeypatch.setenv("MDLPATH", str(tmp_path / name))
        slopes.append(load(path, "forward").rhs(0.0, x0, u0)[0])
    assert slopes == [-3.0, -6.0, -3.0]                     # -k*u - x


def test_stale_module_served_when_the_path_option_changes(tmp_path):
    for name, k in (("a", 2.0), ("b", 5.0)):
        (tmp_path / name).mkdir()
        (tmp_path / name / "Lib.mdl").write_text(LIBRARY.format(k=k))
    path = write_model(tmp_path, "UsesLib", USER)
    from mdlsim.compiler.pipeline import Options
    mods = [load(path, "forward", Options(paths=(str(tmp_path / n),))) for n in ("a", "b")]
    assert [m.PARAMETERS["g.k"] for m in mods] == [2.0, 5.0]


@pytest.mark.parametrize("shadow", ["file", "package folder"])
def test_a_new_class_that_shadows_the_library_makes_a_new_module(tmp_path, monkeypatch, shadow):
    """Lib is found on MDLPATH (k = 2); then a Lib is made beside the model, which is searched
    first (k = 7): a file Lib.mdl, or a package folder Lib/ with its package.mdl. No file the first
    compile read has changed; the module must be made again from the new Lib."""
    (tmp_path / "lib").mkdir()
    (tmp_path / "lib" / "Lib.mdl").write_text(LIBRARY.format(k=2.0))
    (tmp_path / "model").mkdir()
    path = write_model(tmp_path / "model", "UsesLib", USER)
    monkeypatch.setenv("MDLPATH", str(tmp_path / "lib"))
    first = load(path, "forward").PARAMETERS["g.k"]
    if shadow == "file":
        (tmp_path / "model" / "Lib.mdl").write_text(LIBRARY.format(k=7.0))
    else:
        (tmp_path / "model" / "Lib").mkdir()
        (tmp_path / "model" / "Lib" / "package.mdl").write_text(LIBRARY.format(k=7.0))
    _forget_imported_modules(monkeypatch)                     # as a new process would
    assert (first, load(path, "forward").PARAMETERS["g.k"]) == (2.0, 7.0)


def test_compiler_edit_keeping_size_and_time_changes_the_fingerprint(tmp_path, monkeypatch):
    """The compiler's code is hashed by content: an edit that keeps the file's size and
    modification time still makes a new fingerprint."""
    code = tmp_path / "compiler"
    code.mkdir()
    source = code / "pass.py"
    source.write_text("SCALE = 1\n")
    st = source.stat()
    monkeypatch.setattr(cache, "_code_files", lambda: [("compiler/pass.py", source)])
    monkeypatch.setattr(cache, "_CODE_HASH", None)
    before = cache.compiler_fingerprint()
    source.write_text("SCALE = 2\n")                          # same size
    os.utime(source, ns=(st.st_atime_ns, st.st_mtime_ns))     # same time
    monkeypatch.setattr(cache, "_CODE_HASH", None)
    assert cache.compiler_fingerprint() != before


PLANTED = """
import pathlib
pathlib.Path({marker!r}).write_text("planted code ran")
MODEL = "Decay"
MODE = "forward"
"""


def test_planted_module_is_not_executed(tmp_path, monkeypatch):
    path = write_model(tmp_path, "Decay", MODEL)
    load(path, "forward")
    module_file, _ = _entry(tmp_path / "cache")
    marker = tmp_path / "marker"
    module_file.write_text(PLANTED.format(marker=str(marker)))
    _forget_imported_modules(monkeypatch)
    mod = load(path, "forward")
    assert not marker.exists()
    assert mod.rhs(0.0, np.array([2.0]), np.array([0.0]))[0] == pytest.approx(-1.0, rel=1e-15)
    assert "planted code ran" not in _entry(tmp_path / "cache")[0].read_text()    # compiled again


@pytest.mark.parametrize("mode", [0o777, 0o770, 0o757])
def test_cache_folder_writable_by_others_is_refused(tmp_path, cli, mode):
    path = write_model(tmp_path, "Decay", MODEL)
    folder = tmp_path / "cache"
    folder.mkdir()
    folder.chmod(mode)
    rc, out, err = cli("simulate", path, "--mode", "forward", "--input", "u=0", "--t-end", "1")
    assert rc == 1
    assert f"refusing the module cache folder: it is writable by others (mode {mode:04o})" in err
    assert str(folder) in err and not list(folder.iterdir())


def test_cache_folder_of_another_user_is_refused(tmp_path, monkeypatch):
    path = write_model(tmp_path, "Decay", MODEL)
    folder = tmp_path / "cache"
    folder.mkdir(mode=0o700)
    owner = folder.stat().st_uid
    monkeypatch.setattr(cache.os, "getuid", lambda: owner + 1)
    with pytest.raises(cache.CacheFolderError, match=f"belongs to another user \\(uid {owner}\\)"):
        load(path, "forward")


def test_cache_folder_is_made_private(tmp_path):
    path = write_model(tmp_path, "Decay", MODEL)
    load(path, "forward")
    folder = tmp_path / "cache"
    assert stat.S_IMODE(folder.stat().st_mode) == 0o700
    for f in folder.iterdir():
        assert stat.S_IMODE(f.stat().st_mode) == 0o600, f


@pytest.mark.parametrize("damage", ["truncated", "emptied", "random bytes", "not utf-8"])
@pytest.mark.parametrize("which", ["module", "index"])
def test_damaged_entry_is_discarded_and_rebuilt(tmp_path, monkeypatch, damage, which):
    path = write_model(tmp_path, "Decay", MODEL)
    load(path, "forward")
    folder = tmp_path / "cache"
    target = _entry(folder)[0 if which == "module" else 1]
    data = target.read_bytes()
    target.write_bytes({"truncated": data[:len(data) // 2], "emptied": b"",
                        "random bytes": np.random.default_rng(7).bytes(4096),
                        "not utf-8": b"\xff\xfe" + data}[damage])
    _forget_imported_modules(monkeypatch)
    mod = load(path, "forward")
    assert mod.rhs(0.0, np.array([2.0]), np.array([1.0]))[0] == pytest.approx(0.0, abs=1e-15)
    module_file, index = _entry(folder)                   # whole again
    assert hashlib.sha256(module_file.read_bytes()).hexdigest() in index.read_text()


LOOKUP = """
import sys
from mdlsim.compiler.pipeline import load
print(load(sys.argv[1], "forward").rhs(0.0, [2.0], [0.0])[0])
"""


def test_index_listing_a_device_does_not_hang(tmp_path):
    """A .deps file naming /dev/zero (and a FIFO nobody writes) is not read forever."""
    path = write_model(tmp_path, "Decay", MODEL)
    env = dict(os.environ, MDLSIM_CACHE=str(tmp_path / "cache"))
    run = [sys.executable, "-c", LOOKUP, str(path)]
    subprocess.run(run, env=env, cwd=ROOT, check=True, capture_output=True, timeout=120)
    _, index = _entry(tmp_path / "cache")
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    lines = index.read_text().splitlines()
    index.write_text("\n".join(lines[:1] + ["/dev/zero", str(fifo)] + lines[1:]) + "\n")
    done = subprocess.run(run, env=env, cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert float(done.stdout) == -1.0


def test_four_processes_compiling_into_an_empty_cache(tmp_path):
    """Four processes compile one model into an empty cache at once: one entry, one result."""
    path = write_model(tmp_path, "Decay", MODEL)
    env = dict(os.environ, MDLSIM_CACHE=str(tmp_path / "cache"))
    procs = [subprocess.Popen([sys.executable, "-c", LOOKUP, str(path)], cwd=ROOT, env=env,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(4)]
    outs = [p.communicate(timeout=300) for p in procs]
    assert [p.returncode for p in procs] == [0] * 4, [e for _, e in outs]
    assert {o for o, _ in outs} == {"-1.0\n"}
    module_file, index = _entry(tmp_path / "cache")
    assert not [f for f in (tmp_path / "cache").iterdir() if f not in (module_file, index)]
    assert hashlib.sha256(module_file.read_bytes()).hexdigest() in index.read_text()
