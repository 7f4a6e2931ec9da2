"""``mdlc info``: what the compiler found in a model (states, equations, blocks, index reduction)
and its inverse problem (relative degree, η, zero dynamics), as text or as one JSON object
(docs/architecture.md lists the keys)."""
from __future__ import annotations

import argparse
import json
import sys

import numpy as np
import sympy as sp

from mdlsim.dsl.diagnostics import MdlError, render_all

from ..algebra import NewtonBlock
from ..inversion import InverseSystem, invert
from ..pipeline import Compiled, Options, analyse_file
from .common import EXIT_OK, add_interface, compile_options, describe

#: the inverse keys when the model has no inverse problem
_NO_INVERSE = ("relative_degree", "eta", "zero_dynamics_dim", "zero_dynamics_eigenvalues", "zero_dynamics_class")


DESCRIPTION = """\
What the compiler finds in a model: its states, inputs and outputs, equations and blocks, the
index reduction; and its inverse problem: the relative degree, the zero-dynamics coordinates eta,
the zero dynamics' eigenvalues and class (stable, unstable, none)."""
EXAMPLES = """\
  mdlc info models/FlexPowertrain.mdl
  mdlc info models/DieselEGRVGT.mdl --json
  mdlc info models/FlexPowertrain.mdl --at v=20 --eta theta_d   # another operating point, eta given"""


def register(p: argparse.ArgumentParser) -> None:
    describe(p, DESCRIPTION, EXAMPLES)
    p.add_argument("file", metavar="FILE")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    add_interface(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    info = info_dict(args.file, compile_options(args))
    print(json.dumps(info, indent=2) if args.json else format_info(info))
    return EXIT_OK


def print_warnings(compiled: Compiled) -> None:
    """The compiler's warnings (e.g. a state started from its start value), on stderr."""
    if compiled.warnings:
        print(render_all(compiled.warnings), file=sys.stderr)


# ============================================================================ the object

def info_dict(path, options: Options) -> dict:
    """What ``mdlc info --json`` prints."""
    compiled = analyse_file(path, options)
    print_warnings(compiled)
    info = _structure_info(compiled, path)
    try:
        inv = invert(compiled.statespace, dict(options.at))
    except MdlError as err:
        if compiled.structured.inverse is not None or options.inputs or options.outputs:
            raise
        info.update(dict.fromkeys(_NO_INVERSE), inverse_error=err.diagnostics[0].message)
        return info
    info.update(_inverse_info(inv))
    return info


def _structure_info(compiled: Compiled, path) -> dict:
    ss, st = compiled.statespace, compiled.structured
    blocks = [len(b.unknowns) if isinstance(b, NewtonBlock) else 1 for b in ss.blocks]
    return {
        "model": ss.name,
        "file": str(path),
        "description": ss.description,
        "states": list(ss.states),
        "inputs": list(ss.inputs),
        "known_inputs": list(ss.known),
        "outputs": list(ss.outputs),
        "extra_outputs": list(ss.extra_outputs),
        "parameters": {n: float(ss.parameter_values[n]) for n in ss.parameters},
        "n_equations": st.n_equations,
        "n_variables": len(compiled.flat.variables),
        "aliases_eliminated": len(st.aliases),
        "blocks": {"count": len(blocks), "sizes": sorted(set(blocks)),
                   "newton_blocks": sum(1 for b in ss.blocks if isinstance(b, NewtonBlock))},
        "index_reduction": {"index": st.reduction.index,
                            "differentiated_equations": list(st.reduction.differentiated),
                            "dummy_derivatives": list(st.reduction.dummy_derivatives)},
        "events": [str(e.condition) for e in ss.events],
        "initialization": _initialization_info(compiled),
        **_hybrid_info(ss),
    }


def _hybrid_info(ss) -> dict:
    """The when-clauses (each branch: its place, condition and what it sets), the discrete states
    (each defined by its when-clause, an equation of the balance) and the sample() calls."""
    hybrid = ss.hybrid
    if hybrid is None:
        return {"when_clauses": [], "discrete_states": [], "samples": []}

    def shown(e) -> str:
        return f"{float(e):g}" if e.is_number else str(e)

    samples = [f"sample({shown(a)}, {shown(b)})" for a, b in hybrid.samples]
    names = {sp.Symbol(f"_sample{k}"): sp.Symbol(text) for k, text in enumerate(samples)}
    names.update({sp.Symbol("_initial"): sp.Symbol("initial()"), sp.Symbol("_terminal"): sp.Symbol("terminal()")})
    clauses = [[{"place": b.text, "condition": str(sp.sympify(b.condition).xreplace(names)),
                 "sets": [f"{'reinit ' if a.kind == 'reinit' else ''}{a.target}" for a in b.actions if a.target],
                 "checks": [a.kind for a in b.actions if a.kind in ("assert", "terminate")]}
                for b in c.branches] for c in hybrid.clauses]
    return {"when_clauses": clauses, "discrete_states": list(hybrid.discrete_states),
            "samples": samples}


def _initialization_info(compiled: Compiled) -> dict:
    """State -> how it gets its initial value (by: the kind of condition; conditions: which)."""
    init = compiled.initialization
    if init is None:
        return {}
    return {v.state: {"by": v.by, "conditions": list(v.conditions)} for v in init.values}


def _inverse_info(inv: InverseSystem) -> dict:
    return dict(
        relative_degree=list(inv.relative_degree),
        eta=list(inv.eta),
        eta_reason=inv.eta_reason,
        psi_inverse="closed form" if inv.psi_closed else "numeric (Newton)",
        inputs_affine=inv.affine,
        zero_dynamics_dim=len(inv.eta),
        zero_dynamics_eigenvalues=[[float(np.real(e)), float(np.imag(e))] for e in inv.zd_eigenvalues],
        zero_dynamics_class=inv.zd_class,
        zero_dynamics_linear=bool(inv.zd_linear),
        operating_point={"source": inv.operating_point.source,
                         **{k: float(v) for k, v in inv.operating_point.values.items()}},
        decoupling_matrix=inv.decoupling.tolist(),
        relative_degree_fails_where=list(inv.singular_where),
    )


# ============================================================================ the text

def format_info(info: dict) -> str:
    """The text ``mdlc info`` prints for ``info_dict``'s object."""
    lines = _format_structure(info)
    if info.get("relative_degree") is None:
        lines.append(f"  inverse: not available ({info.get('inverse_error')})")
    else:
        lines += _format_inverse(info)
    return "\n".join(lines)


def _joined(items, empty: str = "(none)") -> str:
    return ", ".join(items) or empty


def _format_structure(info: dict) -> list[str]:
    lines = [f"model {info['model']}" + (f": {info['description']}" if info.get("description") else "")]
    add = lines.append
    add(f"  states ({len(info['states'])}): {_joined(info['states'])}")
    add(f"  inputs solved for: {_joined(info['inputs'])}"
        + (f"; known inputs: {', '.join(info['known_inputs'])}" if info["known_inputs"] else ""))
    add(f"  prescribed outputs: {_joined(info['outputs'])}"
        + (f"; other outputs: {', '.join(info['extra_outputs'])}" if info["extra_outputs"] else ""))
    add(f"  {info['n_equations']} equations, {len(info['parameters'])} parameters, "
        f"{info['aliases_eliminated']} aliases eliminated, {info['blocks']['count']} blocks "
        f"(sizes {info['blocks']['sizes']}, {info['blocks']['newton_blocks']} solved by Newton)")
    red = info["index_reduction"]
    if red["index"] > 1:
        add(f"  index {red['index']}: reduced by differentiating {len(red['differentiated_equations'])} "
            f"equation(s) (Pantelides); dummy derivatives for: {_joined(red['dummy_derivatives'])}")
        lines += [f"    differentiated: {eq}" for eq in red["differentiated_equations"]]
    else:
        add("  index 1: no index reduction needed")
    if info["events"]:
        add(f"  switching conditions (events): {'; '.join(info['events'])}")
    lines += _format_hybrid(info)
    if info.get("initialization"):
        add("  initial values:")
        lines += [f"    {name}: {'; '.join(how['conditions'])}" for name, how in info["initialization"].items()]
    return lines


def _format_hybrid(info: dict) -> list[str]:
    if not info.get("when_clauses"):
        return []
    lines = [f"  when-clauses ({len(info['when_clauses'])}):"]
    for clause in info["when_clauses"]:
        for k, b in enumerate(clause):
            what = ", ".join(b["sets"] + b["checks"]) or "nothing"
            lines.append(f"    {'when' if k == 0 else 'elsewhen'} {b['condition']} ({b['place']}): {what}")
    if info["discrete_states"]:
        lines.append(f"  discrete variables (each defined by its when-clause, constant between events): "
                     f"{', '.join(info['discrete_states'])}")
    if info["samples"]:
        lines.append("  time events: " + ", ".join(info["samples"]))
    return lines


def _format_inverse(info: dict) -> list[str]:
    lines = [f"  relative degree: {tuple(info['relative_degree'])}"]
    add = lines.append
    if info["zero_dynamics_dim"] == 0:
        add("  zero dynamics: none (the inverse model is algebraic)")
    else:
        eig = ", ".join(f"{re:.4g}" + (f"{im:+.4g}j" if im else "") for re, im in info["zero_dynamics_eigenvalues"])
        add(f"  eta = ({', '.join(info['eta'])}): {info['eta_reason']}")
        add(f"  zero dynamics: dimension {info['zero_dynamics_dim']}, {info['zero_dynamics_class']}, "
            f"eigenvalues {eig} at the operating point ({info['operating_point']['source']})"
            + (" (linear: solved exactly)" if info.get("zero_dynamics_linear") else ""))
    add(f"  psi^-1: {info['psi_inverse']}; inputs enter {'affinely' if info['inputs_affine'] else 'non-affinely'}")
    if info["relative_degree_fails_where"]:
        add(f"  the relative degree is undefined where {'; '.join(info['relative_degree_fails_where'])}")
    return lines
