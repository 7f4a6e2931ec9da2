"""Model names ↔ Python identifiers, and model text made safe for generated code.

No text from a model file reaches generated code unescaped: names become identifiers made of
``[A-Za-z0-9_]`` only, and every other piece of model text (names as data, descriptions, units,
file names) is written with ``repr`` inside string literals; comments only carry sanitised text.
"""
from __future__ import annotations

import builtins
import keyword
import re

#: identifiers the generated code itself uses: a model name equal to one of them (a parameter
#: called ``parameters``, ``beta`` or ``tuple``) would shadow it, so it gets a trailing underscore
RESERVED = {"np", "_rt", "t", "x", "u", "w", "P", "p", "mode", "math", "Y", "eta", "time"} | set(dir(builtins)) | {
    # module-level names of generated modules
    "MODEL", "MODE", "SOURCE", "DESCRIPTION", "DESCRIPTIONS", "STATES", "INPUTS", "KNOWN", "OUTPUTS",
    "EXTRA_OUTPUTS", "DISCRETE", "PARAMETERS", "DEPENDENT_PARAMETERS", "PARAMETER_BINDINGS", "EQUATIONS",
    "INPUT_LIMITS", "KNOWN_LIMITS",
    "STATE_LIMITS", "NOMINAL", "NUMBA_READY", "NUMBA_INVERSE", "NUMBA_ZERO_DYNAMICS", "NUMBA_OUTPUTS", "UNITS",
    "EVENTS", "EVENT_TIME", "TRACKED", "ALGEBRAIC", "INPUT_START", "KNOWN_START", "INITIALIZATION", "ETA_INITIAL",
    "ETA", "RELATIVE_DEGREE", "ETA_REASON", "PSI_INVERSE", "OPERATING_POINT", "OPERATING_POINT_SOURCE",
    "ETA_OPERATING_POINT", "HYBRID", "WHEN_BRANCHES", "WHEN_AT_START", "WHEN_LEVEL", "DISCRETE_STATES",
    "WHEN_OUTPUT_ROWS",
    "pre", "flags", "fire", "new", "notes",
    "ZD_MATRIX", "ZD_EIGENVALUES", "ZD_CLASS", "ZD_LINEAR", "SINGULAR_WHERE", "SINGULAR_CONDITIONS", "NEWTON_START",
    "parameters", "initial_state", "rhs", "outputs", "jacobian", "algebraic", "simulate", "states", "inputs",
    "zero_dynamics",
    # locals and arguments of the generated functions
    "alpha", "beta", "y_r", "Jpsi", "Phi_x", "Phi_u", "F_x", "F_u", "frozen", "out", "x0", "eta0", "method",
    "rtol", "atol", "tol", "max_step", "iterations", "max_iterations", "guess", "strict",
}
COMMENT_CHARS = 200                      # the most of a model's text a comment carries


def comment_text(text: str) -> str:
    """Text safe inside a ``#`` comment: printable ASCII, no line breaks."""
    return re.sub(r"[^ -~]", "?", str(text))[:COMMENT_CHARS]


def py_literal(value) -> str:
    """A Python literal for model data (names, descriptions, units): always via repr."""
    return repr(value)


class Names:
    """Model names ↔ Python identifiers (unique, safe); an alias shares its root's identifier."""

    def __init__(self) -> None:
        self.ident: dict[str, str] = {}
        self.used: set[str] = set()
        self.own: dict[str, str] = {}            # the generated code's own identifiers, by key
        #: the keys of the functions compiled from their algorithms that the printed code calls
        self.numeric: set[str] = set()
        #: the position (in the module's DELAYS) of each delay() by its index in the model
        self.delays: dict[int, int] = {}

    @staticmethod
    def _base(name: str) -> str:
        s = name
        while s.startswith("der(") and s.endswith(")"):
            s = "der_" + s[4:-1]
        s = s.replace("'", "q_").replace(".", "_").replace("[", "_").replace("]", "")
        s = re.sub(r"[^A-Za-z0-9_]", "_", s)
        if not s or s[0].isdigit():
            s = "v_" + s
        if keyword.iskeyword(s) or s in RESERVED or s.startswith("_"):
            s = s + "_"
        return s

    def add(self, name: str) -> str:
        if name in self.ident:
            return self.ident[name]
        base = self._base(name)
        ident, k = base, 2
        while ident in self.used:
            ident = f"{base}_{k}"
            k += 1
        self.ident[name] = ident
        self.used.add(ident)
        return ident

    def fresh(self, key: str, base: str) -> str:
        """An identifier of the generated code itself (``key``: a run's array), unique among all
        and the same for one key in every function."""
        if key in self.own:
            return self.own[key]
        ident, k = base, 2
        while ident in self.used:
            ident = f"{base}_{k}"
            k += 1
        self.used.add(ident)
        self.own[key] = ident
        return ident

    def alias(self, name: str, root: str) -> str:
        """``name`` printed as ``root`` (a parameter that only repeats another one)."""
        self.ident[name] = self[root]
        return self.ident[name]

    def __getitem__(self, name: str) -> str:
        return self.ident[name] if name in self.ident else self.add(name)
