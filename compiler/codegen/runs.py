"""The code of a ``Plan``'s runs (``mdlsim.compiler.vectorise``): one NumPy slice operation per
run in the whole-array flavour (``der_T_2_to_5 = k*(x[1:5] - ...)``), one loop per run in the
compiled flavour (numba compiles loops, not long straight-line code, quickly), and the returned
rows of a function as slices of the runs' arrays."""
from __future__ import annotations

import contextlib
from typing import Iterator, Mapping, Sequence

import sympy as sp

from ..ir import Plan, Run, Slice
from ..vectorise import element
from .names import Names, comment_text
from .printing import Printer

#: the two ways a run is written: one slice expression (NumPy), one loop (compiled)
SLICES, LOOPS = "slices", "loops"
#: the loop variable of a run's loop (model names never start with '_': codegen.names)
LOOP_INDEX = "_j"


class _Overlay:
    """``names`` with some names printed otherwise (an element of a run as its array's entry, a
    placeholder as its operand's slice)."""

    def __init__(self, names, texts: Mapping[str, str]):
        self._names, self._texts = names, texts

    def __getitem__(self, name: str) -> str:
        text = self._texts.get(name)
        return text if text is not None else self._names[name]

    def __getattr__(self, attribute):
        return getattr(self._names, attribute)


@contextlib.contextmanager
def overlay(pr: Printer, texts: Mapping[str, str]) -> Iterator[None]:
    """``pr`` printing the names of ``texts`` as given while the block runs."""
    saved = pr.names
    pr.names = _Overlay(saved, texts)
    try:
        yield
    finally:
        pr.names = saved


def _identifier(names: Names, run: Run) -> str:
    """``der_T_2_to_5`` for the run der(T[2])..der(T[5])."""
    first = names._base(run.targets[0].name)
    last = element(run.targets[-1].name)[1]
    return names.fresh(run.key, f"{first}_to_{'_'.join(str(i) for i in last)}")


def _affine_text(start: int, step: int) -> str:
    """``start + step*_j`` as short as it is."""
    term = LOOP_INDEX if step == 1 else f"{step}*{LOOP_INDEX}" if step > 0 else f"{-step}*{LOOP_INDEX}"
    if start == 0:
        return term if step > 0 else f"-{term}"
    return f"{start} + {term}" if step > 0 else f"{start} - {term}"


def _slice_text(sl: Slice, length: int, whole: int | None) -> str:
    """``[start:stop:step]`` of ``length`` rows (empty where it is the whole of a run's array)."""
    if sl.start == 0 and sl.step == 1 and whole == length:
        return ""
    last = sl.start + sl.step * (length - 1)
    if sl.step > 0:
        stop = str(last + 1)
    else:
        stop = str(last - 1) if last >= 1 else ""
    step = "" if sl.step == 1 else f":{sl.step}"
    return f"[{sl.start}:{stop}{step}]"


class Runs:
    """A plan's runs in one generated function: their identifiers, and their code in ``style``."""

    def __init__(self, plan: Plan, names: Names, style: str):
        self.style = style
        self.ident = {r.key: _identifier(names, r) for r in plan.runs}
        self.length = {r.key: r.length for r in plan.runs}
        self.place = {t.name: (r.key, j) for r in plan.runs for j, t in enumerate(r.targets)}
        #: each element a run computes, printed as its entry of the run's array
        self.elements = {n: f"{self.ident[k]}[{j}]" for n, (k, j) in self.place.items()}

    def _operand(self, sl: Slice, length: int) -> str:
        array = self.ident.get(sl.source, sl.source)
        if self.style == LOOPS:
            return f"{array}[{_affine_text(sl.start, sl.step)}]"
        return array + _slice_text(sl, length, self.length.get(sl.source))

    def lines(self, run: Run, pr: Printer, indent: str, comment: str) -> list[str]:
        """The statements computing ``run`` (``comment``: the place of its equations)."""
        texts = dict(self.elements)
        texts.update({ph.name: self._operand(sl, run.length) for ph, sl in run.operands})
        with overlay(pr, texts):
            text = pr.doprint(run.template)
        name = self.ident[run.key]
        comment = f"  # {comment_text(run.key)}: {comment[4:]}" if comment else f"  # {comment_text(run.key)}"
        if self.style == SLICES:
            return [f"{indent}{name} = {text}{comment}"]
        return [f"{indent}{name} = np.empty({run.length})",
                f"{indent}for {LOOP_INDEX} in range({run.length}):",
                f"{indent}    {name}[{LOOP_INDEX}] = {text}{comment}"]

    def parts(self, results: Sequence) -> list[tuple]:
        """``results`` as consecutive parts: ("entries", [expr, ...]) or ("rows", key, j0, j1),
        the entries j0..j1-1 of one run's array in order."""
        out: list[tuple] = []
        for e in results:
            at = self.place.get(e.name) if isinstance(e, sp.Symbol) else None
            if at is not None and out and out[-1][0] == "rows" and out[-1][1] == at[0] and out[-1][3] == at[1]:
                out[-1] = ("rows", at[0], out[-1][2], at[1] + 1)
            elif at is not None:
                out.append(("rows", at[0], at[1], at[1] + 1))
            elif out and out[-1][0] == "entries":
                out[-1][1].append(e)
            else:
                out.append(("entries", [e]))
        return out

    def rows_text(self, key: str, j0: int, j1: int) -> str:
        name = self.ident[key]
        return name if (j0, j1) == (0, self.length[key]) else f"{name}[{j0}:{j1}]"
