"""Run every experiment of docs/experiments/ once, in one process, one after another.

    python docs/experiments/run_all.py            # all (about half an hour on 2 shared cores)
    python docs/experiments/run_all.py sec_7_5    # only the named ones

Writes docs/table_5_1.md, sec_7_3.md, sec_7_4.md, sec_7_5.md, diesel_eigenvalues.md, table_7_1.md,
ev_sweep.md and their figures under docs/figures/.
"""
from __future__ import annotations

import importlib
import sys
import time
import traceback

import _common  # noqa: F401  (sets up paths and the Agg backend)

EXPERIMENTS = ("diesel_eigenvalues", "sec_7_5", "sec_7_3", "table_5_1", "sec_7_4", "table_7_1", "ev_sweep")


def main(names=None) -> int:
    failed = []
    for name in names or EXPERIMENTS:
        started = time.perf_counter()
        print(f"=== {name}", flush=True)
        try:
            importlib.import_module(name).main()
        except Exception:
            traceback.print_exc()
            failed.append(name)
        print(f"=== {name}: {time.perf_counter() - started:.1f} s", flush=True)
    if failed:
        print("FAILED: " + ", ".join(failed))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
