"""Outputs under attack: device nodes and FIFOs as -o, folders and unwritable places, the
user's umask, interrupted CSV writes, a closed pipe, a full disk (issue 17)."""
from __future__ import annotations

import os
import signal
import stat
import subprocess
import sys
import threading
import time

import numpy as np

from mdlsim.stdlib.runtime.files import open_atomic, umask

from .conftest import MODEL, ROOT, default_sigint, mdlc, write_model


def test_output_fifo_is_written_as_a_stream_not_replaced(tmp_path, cli):
    path = write_model(tmp_path, "Decay", MODEL)
    fifo = tmp_path / "out.fifo"
    os.mkfifo(fifo)
    got = []
    reader = threading.Thread(target=lambda: got.append(fifo.read_text()))
    reader.start()
    rc, _, err = cli("compile", path, "-o", fifo)
    reader.join(timeout=60)
    assert rc == 0, err
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)                # still a FIFO
    assert got and got[0].rstrip().endswith("_MODULE = _sys.modules[__name__]")
    assert not [f for f in tmp_path.iterdir() if f.name.endswith(".tmp")]


def test_output_to_a_full_device_is_an_error_and_the_device_stays(tmp_path):
    """``-o`` naming /dev/full (through a link, so that a regression replaces the link, never the
    system's device): the device is written to as a stream (and is full), not replaced by a file."""
    path = write_model(tmp_path, "Decay", MODEL)
    link = tmp_path / "full"
    link.symlink_to("/dev/full")
    done = mdlc("compile", path, "-o", link)
    assert done.returncode == 2, done.stderr
    assert "/dev/full: No space left on device" in done.stderr
    assert link.is_symlink() and stat.S_ISCHR(os.stat(link).st_mode)


def test_output_path_that_is_a_folder(tmp_path, cli):
    path = write_model(tmp_path, "Decay", MODEL)
    rc, _, err = cli("compile", path, "-o", tmp_path)
    assert rc == 2 and f"mdlc: error: {tmp_path}: is a folder, not a file" in err
    rc, _, err = cli("simulate", path, "--mode", "forward", "--input", "u=0", "--t-end", "1", "--csv", tmp_path)
    assert rc == 2 and "is a folder, not a file" in err


def test_output_path_that_cannot_be_written(tmp_path, cli):
    """A place no one can write (/proc, for root too) and a path under a file."""
    path = write_model(tmp_path, "Decay", MODEL)
    rc, _, err = cli("compile", path, "-o", "/proc/mdlc-out.py")
    assert rc == 2 and err.startswith("mdlc: error: /proc") and "internal error" not in err
    (tmp_path / "file").write_text("")
    rc, _, err = cli("compile", path, "-o", tmp_path / "file" / "out.py")
    assert rc == 2 and "Not a directory" in err


def test_outputs_get_the_users_umask(tmp_path, cli):
    path = write_model(tmp_path, "Decay", MODEL)
    old = os.umask(0o027)
    try:
        assert umask() == 0o027
        rc, _, err = cli("compile", path, "-o", tmp_path / "m.py")
        assert rc == 0, err
        rc, _, err = cli("simulate", path, "--mode", "forward", "--input", "u=0", "--t-end", "1",
                         "--csv", tmp_path / "out.csv")
        assert rc == 0, err
    finally:
        os.umask(old)
    for name in ("m.py", "out.csv"):
        assert stat.S_IMODE((tmp_path / name).stat().st_mode) == 0o640, name


def test_interrupted_write_leaves_the_previous_file(tmp_path):
    target = tmp_path / "out.csv"
    target.write_text("previous\n")
    try:
        with open_atomic(target) as fh:
            fh.write("half of the new file")
            raise KeyboardInterrupt
    except KeyboardInterrupt:
        pass
    assert target.read_text() == "previous\n"
    assert [f.name for f in tmp_path.iterdir()] == ["out.csv"]


BIG_CSV = """
import sys, numpy as np
from mdlsim.stdlib.runtime import Result
n = 2_000_000
t = np.arange(n) * 0.1
r = Result(t=t, x=np.vstack([np.sin(t), np.cos(t)]), u=np.zeros((1, n)), y=np.sin(t)[None],
           states=("a", "b"), inputs=("u",), outputs=("y",))
print("writing", flush=True)
r.to_csv(sys.argv[1])
"""


def test_sigint_during_a_large_csv_write_keeps_the_previous_file(tmp_path):
    """SIGINT while a 2M-row CSV is being written: the previous file is whole, no temporary left."""
    target = tmp_path / "out.csv"
    target.write_text("t,a\n0,1\n")
    proc = subprocess.Popen([sys.executable, "-c", BIG_CSV, str(target)], cwd=ROOT, stdout=subprocess.PIPE,
                            text=True, preexec_fn=default_sigint)
    assert proc.stdout.readline() == "writing\n"
    deadline = time.monotonic() + 60
    while not [f for f in tmp_path.iterdir() if f.name.endswith(".tmp")] and time.monotonic() < deadline:
        time.sleep(0.001)
    proc.send_signal(signal.SIGINT)                           # at once: the write takes seconds
    proc.wait(timeout=60)
    assert proc.returncode != 0                               # interrupted before it finished
    assert target.read_text() == "t,a\n0,1\n"
    assert [f.name for f in tmp_path.iterdir()] == ["out.csv"]


def test_closed_pipe_ends_quietly(tmp_path):
    """``mdlc ... | head -1``: the reader goes away; no traceback, no internal error."""
    path = write_model(tmp_path, "Decay", MODEL)
    proc = subprocess.Popen([sys.executable, "-m", "mdlsim.compiler.cli", "compile", str(path)], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.close()                                       # before it writes anything
    err = proc.stderr.read().decode()
    proc.wait(timeout=120)
    assert proc.returncode == 141 and err == ""


def test_stdout_to_a_full_disk(tmp_path):
    path = write_model(tmp_path, "Decay", MODEL)
    with open("/dev/full", "w") as full:
        done = subprocess.run([sys.executable, "-m", "mdlsim.compiler.cli", "compile", str(path)], cwd=ROOT,
                              stdout=full, stderr=subprocess.PIPE, text=True, timeout=120)
    assert done.returncode == 2
    assert done.stderr == "mdlc: error: cannot write the output: No space left on device\n"


def test_mode_both_keeps_the_inverse_run_when_the_forward_one_fails(tmp_path, cli):
    """A forward run that blows up (x' = x^2 + u) after an inverse run that worked: the inverse
    run's CSV is written, the exit status says the forward run failed."""
    path = write_model(tmp_path, "Blow", """
model Blow
  input Real u(start=0);
  output Real x(start=1);
equation
  der(x) = x^2 + u;
end Blow;
""")
    t = np.linspace(0, 2, 21)
    (tmp_path / "y.csv").write_text("t,x,der(x)\n" + "".join(f"{a:g},1,0\n" for a in t))
    (tmp_path / "u.csv").write_text("t,u\n" + "".join(f"{a:g},0\n" for a in t))
    rc, out, err = cli("simulate", path, "--mode", "both", "--Y", tmp_path / "y.csv", "--input", tmp_path / "u.csv",
                       "--csv", tmp_path / "out.csv")
    assert rc == 1
    assert "the forward run failed; the results of the inverse run were kept" in err
    assert "cannot be evaluated at t = " in err and "a result too large for a number" in err
    rows = (tmp_path / "out_inverse.csv").read_text().splitlines()
    assert rows[0].split(",")[:3] == ["t [s]", "x", "u"] and len(rows) == 22     # (t with its unit)
    assert [float(v) for v in rows[5].split(",")[:3]] == [0.4, 1.0, -1.0]      # u = x' - x^2
