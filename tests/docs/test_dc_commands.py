"""The documentation's commands run as printed: every command line of the shell blocks of README.md
and of docs/ (the same text, comments and all, through bash), each in a fresh copy of the
repository so that what it writes (out/, build/, regenerated models) stays there, and each must
exit with status 0. The README's set-up commands start with ``pip install -e ...``: the test runs
in the installed package already, so that part is checked (mdlsim is importable from this tree)
and the rest of the line runs. The test command itself is what ``.ci/run`` runs, not run here
again (it would run this test inside itself). The Python examples (``python`` blocks) run as
scripts. Inline commands of the prose (in backticks) run too
where they name no placeholder; the experiments' and benchmarks' scripts, which take tens of
minutes, only have to exist. After ``derive_parameters.py --write-models`` the regenerated model
files must equal the shipped ones. A documented command known to fail (an open issue) is listed in
:data:`KNOWN_FAILURES` with the message it fails with: the test asserts that failure, so that the
day it runs, the test says to take it off the list."""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOCUMENTS = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
#: a fenced block: its language and text; a shell block, or one without a language whose first line
#: is a command (the others without a language are program output, diagnostics, diagrams)
BLOCK = re.compile(r"```(\w*)\n(.*?)```", re.S)
COMMAND_WORD = re.compile(r"^(mdlc|python3?|pip) ")
INLINE = re.compile(r"`((?:mdlc|python3?) [^`]+)`")
#: the set-up lines' install step, satisfied by the environment the tests run in
INSTALL = re.compile(r"^pip install -e (?:\.|'\.\[\w+\]') && ")
#: the README's test command: .ci/run runs it (here it would run this test again)
TEST_COMMAND = re.compile(r"python -m pytest\b")
#: scripts that take tens of minutes (the thesis' experiments, the benchmarks) or need the bench
#: extra (FASTSim, not in the test extra): they must exist
LONG_SCRIPTS = ("docs/experiments/run_all.py", "bench/run_all.py", "bench/bench_sweep.py", "bench/bench_feasibility.py",
                "bench/bench_fastsim_ev.py", "bench/bench_fastsim_hev.py", "bench/bench_fastsim_conv.py")
#: words that mark a command as a pattern, not a command (mdlc info FILE --json)
PLACEHOLDER = re.compile(r"\b(FILE|COMMAND|NAME)\b|\.\.\.")
TIMEOUT_S = 1800
#: how a Python example runs: its text on python's standard input
PYTHON_SCRIPT = "python - <<'EOF'"
#: documented commands that fail today (a part of the command → the open issue and what it prints
#: as it fails); each must fail so, clearly, with no traceback
KNOWN_FAILURES: dict[str, tuple[str, str]] = {}

pytestmark = pytest.mark.slow


def _lines(block: str) -> list[str]:
    """The command lines of a shell block: continuation lines joined, blank and comment lines out."""
    text = block.replace("\\\n", " ")
    return [ln.strip() for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]


def documented_commands() -> list[tuple[str, str]]:
    """``(document, command)`` for every command line of the documentation, in order."""
    found = []
    for doc in DOCUMENTS:
        text = doc.read_text(encoding="utf-8")
        rel = str(doc.relative_to(ROOT))
        for lang, block in BLOCK.findall(text):
            lines = _lines(block)
            if lang in ("sh", "bash", "shell") or (not lang and lines and COMMAND_WORD.match(lines[0])):
                found.extend((rel, line) for line in lines)
            elif lang == "python":                  # an example script: run by python from its text
                found.append((rel, f"{PYTHON_SCRIPT}\n{block}EOF"))
        for span in INLINE.findall(text):
            if _whole_command(span):
                found.append((rel, span.strip()))
    return list(dict.fromkeys(found))               # each once, in order


def _whole_command(span: str) -> bool:
    """Whether an inline span is a command to run, not a mention of one (``mdlc simulate``): it
    names a file of the repository, a module (``python -m``) or asks for help."""
    words = span.split()
    return ("-m" in words or words[-1] == "--help"
            or any((ROOT / w).is_file() for w in words[1:] if not w.startswith("-")))


def _runnable(command: str) -> bool:
    if command.startswith(PYTHON_SCRIPT):
        return True
    return not (TEST_COMMAND.search(command) or any(s in command for s in LONG_SCRIPTS)
                or PLACEHOLDER.search(command))


COMMANDS = [(doc, cmd) for doc, cmd in documented_commands() if _runnable(cmd)]


def _copy(tmp_path: Path) -> Path:
    work = tmp_path / "repo"
    shutil.copytree(ROOT, work, ignore=shutil.ignore_patterns(".git", "__pycache__", "out", "build", "*.egg-info"),
                    symlinks=True)
    return work


def test_the_documentation_has_commands_and_the_long_scripts_exist():
    commands = [cmd for _, cmd in documented_commands()]
    assert len(COMMANDS) >= 15
    assert any(TEST_COMMAND.search(c) and '-m "not slow"' in c for c in commands)    # the quick test command
    for script in LONG_SCRIPTS:
        assert (ROOT / script).is_file(), script
        assert any(script in c for c in commands), f"{script} is no longer documented"


@pytest.mark.parametrize("doc, command", COMMANDS, ids=[f"{d}:{c[:60]}" for d, c in COMMANDS])
def test_documented_command_runs(tmp_path, doc, command):
    work = _copy(tmp_path)
    line = INSTALL.sub("", command)
    if line != command:                              # the set-up line: the install is this environment's
        import mdlsim.compiler
        assert Path(mdlsim.compiler.__file__).resolve().is_relative_to(ROOT)
    env = dict(os.environ, MDLSIM_CACHE=os.environ.get("MDLSIM_CACHE", str(tmp_path / "cache")),
               PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}")
    env.pop("MDLPATH", None)
    env.pop("MDLSIM_SOLVER", None)                   # the default solver, as a user has it
    proc = subprocess.run(["bash", "-c", f"set -o pipefail; {line}"], cwd=work, env=env, capture_output=True,
                          text=True, timeout=TIMEOUT_S)
    assert "Traceback" not in proc.stderr
    known = next((v for k, v in KNOWN_FAILURES.items() if k in command), None)
    if known is not None:
        issue, message = known
        assert proc.returncode != 0, f"{doc}: {command} runs now: take it off KNOWN_FAILURES ({issue})"
        assert message in proc.stdout + proc.stderr, (proc.stdout + proc.stderr)[-3000:]
        return
    assert proc.returncode == 0, f"{doc}: {command}\nstdout:\n{proc.stdout[-3000:]}\nstderr:\n{proc.stderr[-3000:]}"
    if "--write-models" in line:                    # the regenerated models are the shipped ones
        for name in ("DieselEGRVGTFlat.mdl", "DieselEGRVGTLinear.mdl"):
            assert (work / "models" / name).read_text() == (ROOT / "models" / name).read_text(), name
