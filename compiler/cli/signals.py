"""``mdlc simulate`` without a drive cycle: a forward run over given inputs (``--input``
constants or a CSV table) or an inverse run over given outputs (``--Y``, a CSV table of each
prescribed output and, where given, its derivatives)."""
from __future__ import annotations

import argparse
import csv
import io

import numpy as np

from mdlsim.stdlib.drivers import parse_driver
from mdlsim.stdlib.runtime.inverse_compiled import single_run_options
from mdlsim.stdlib.tabular import TableError, number, read_text

from .common import UsageError, assignments, solver_options

TIME_COLUMNS = ("t", "time", "time_s", "t_s")
DEFAULT_T_END = 10.0                     # s, a forward run of constant inputs without --t-end
#: the smoothing driver that makes the derivatives a --Y table lacks, when --driver gives none
DEFAULT_SMOOTHING = "smooth:a=1"


def simulate(module, mode: str, args: argparse.Namespace, params: dict):
    """The run's ``Result``."""
    if mode == "forward":
        return _forward(module, args, params)
    return _inverse(module, args, params)


def read_table(path: str) -> tuple[list[str], np.ndarray]:
    """A numeric CSV table: its column names (time first) and its columns as rows; every cell a
    finite decimal number (``mdlsim.stdlib.tabular``), or an error naming its line and column."""
    try:
        text = read_text(path)
    except OSError as exc:
        raise UsageError(f"cannot read {path}: {exc.strerror}") from None
    except TableError as exc:
        raise UsageError(str(exc)) from None
    rows = [(no, r) for no, r in enumerate(csv.reader(io.StringIO(text)), start=1)
            if r and not r[0].lstrip().startswith("#")]
    if len(rows) < 3:
        raise UsageError(f"{path}: needs a header row and at least two data rows")
    header = [_column_name(h) for h in rows[0][1]]
    for no, r in rows[1:]:
        if len(r) != len(header):
            raise UsageError(f"{path}, line {no}: {len(r)} columns, the header has {len(header)}")
    try:
        data = np.array([[number(c, f"{path}, line {no}, column {j + 1} ({header[j]!r})") for j, c in enumerate(r)]
                         for no, r in rows[1:]], dtype=float)
    except TableError as exc:
        raise UsageError(str(exc)) from None
    tcol = next((k for k, h in enumerate(header) if h.lower() in TIME_COLUMNS), None)
    if tcol is None:
        raise UsageError(f"{path}: no time column (t, time or time_s)")
    if np.any(np.diff(data[:, tcol]) <= 0):
        bad = rows[int(np.nonzero(np.diff(data[:, tcol]) <= 0)[0][0]) + 2][0]
        raise UsageError(f"{path}, line {bad}: time does not increase")
    order = [tcol] + [k for k in range(len(header)) if k != tcol]
    return [header[k] for k in order], data[:, order].T


def _column_name(header: str) -> str:
    """A column's variable name: the header without its unit (``v [m/s]`` -> ``v``), as
    ``mdlc simulate --csv`` writes them."""
    name, bracket, _ = header.strip().partition(" [")
    return name.strip() if bracket and header.strip().endswith("]") else header.strip()


def _forward_table(args: argparse.Namespace):
    """The ``--input`` constants, and the table's columns (or just a time grid without one)."""
    constants: dict[str, float] = {}
    table = None
    for item in args.input:
        if "=" in item and not item.lower().endswith(".csv"):
            constants.update(assignments([item], "--input"))
        else:
            table = read_table(item)
    if table is not None:
        return constants, table
    t_end = args.t_end if args.t_end is not None else DEFAULT_T_END
    t = np.arange(0.0, t_end + 0.5 * args.dt, args.dt)
    return constants, (["t"], t[None])


def _forward(module, args: argparse.Namespace, params: dict):
    constants, (names, data) = _forward_table(args)
    t = data[0]
    u = np.empty((len(module.INPUTS), len(t)))
    for k, name in enumerate(module.INPUTS):
        if name in constants:
            u[k] = constants[name]
        elif name in names:
            u[k] = data[names.index(name)]
        else:
            raise UsageError(f"--input: no value for the input {name!r} (inputs: {', '.join(module.INPUTS)})")
    w = {n: data[names.index(n)] for n in module.KNOWN if n in names}
    w.update({n: v for n, v in constants.items() if n in module.KNOWN})
    for n in constants:
        if n not in module.INPUTS and n not in module.KNOWN:
            raise UsageError(f"--input: {n!r} is not an input of {module.MODEL} "
                             f"(inputs: {', '.join(module.INPUTS + module.KNOWN)})")
    return module.simulate(t, u, p=params, w=w, **solver_options(args, "forward"))


def _output_rows(names: list[str], data: np.ndarray, name: str, r: int) -> list[np.ndarray]:
    """The columns of y, y', ... (as ``der(y)``, ``y'`` or ``y_1``), up to y^(r), while they are there."""
    rows = []
    col = name
    for k in range(r + 1):
        alternatives = [col] + ([name + "'" * k, f"{name}_{k}"] if k else [])
        hit = next((a for a in alternatives if a in names), None)
        if hit is None:
            break
        rows.append(data[names.index(hit)])
        col = f"der({col})"
    return rows


def _inverse(module, args: argparse.Namespace, params: dict):
    if not args.ycsv:
        raise UsageError("an inverse run without --cycle needs --Y FILE.csv")
    names, data = read_table(args.ycsv)
    t = data[0]
    Y = {}
    for name, r in zip(module.OUTPUTS, module.RELATIVE_DEGREE):
        rows = _output_rows(names, data, name, r)
        if not rows:
            raise UsageError(f"{args.ycsv}: no column for the prescribed output {name!r}")
        if len(rows) < r + 1:
            spec = next((d for d in args.driver if not d.lower().startswith("pid")), DEFAULT_SMOOTHING)
            rows = list(parse_driver(spec).reference((t, rows[0]), t, r))
        Y[name] = np.vstack(rows)
    w = {n: data[names.index(n)] for n in module.KNOWN if n in names}
    return module.simulate(t, Y, p=params, w=w, **single_run_options(module, solver_options(args, "inverse")))
