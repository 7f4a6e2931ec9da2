"""Design-space exploration: parameter sweeps of a generated module over a drive cycle, and
objectives for optimisation loops (thesis section 5.3.2: the 5^5 = 3125-run gear-ratio sweep).

::

    module = mdlsim.compiler.pipeline.load("models/BasicPowertrainFlat.mdl", "inverse")
    space = ParamSpace.parse(["i[1]=11.8:14.5:5", "r=0.3,0.45"], base={"m": 1500})
    res = sweep(module, "NEDC", space, driver="smooth:a=2", dt=0.1)
    res.to_csv("out.csv"); print(res.top(10).table()); res["fuel_l_per_100km"]

    objective = CycleObjective(module, "NEDC", "smooth:a=2", names=["i[1]", "i[2]"])
    objective([13.0, 6.8])     # a float (the metric) carrying every metric: ev["distance_km"]
    objective.batch(X)         # a SweepResult, one row per row of X (vectorised)

The parts: the parameter space (:mod:`.space`), the prepared run (:mod:`.context`), one chunk's
run and metrics (:mod:`.runs`, :mod:`.measures`), the chunk plan (:mod:`.plan`), the backends
(:mod:`.backends`), the result table (:mod:`.result`), the sweep (:mod:`.run`) and the objective
(:mod:`.objective`). docs/sweep.md describes the metrics, the backends and the gear schedules.
"""
from .context import SweepSettings
from .measures import METRICS
from .objective import CycleObjective, Evaluation, Goal
from .result import SweepResult
from .run import Execution, sweep
from .space import ParamAxis, ParamSpace, SweepError, parse_param, parse_values

__all__ = ["SweepError", "ParamAxis", "ParamSpace", "parse_values", "parse_param", "sweep", "SweepResult",
           "CycleObjective", "Evaluation", "Goal", "SweepSettings", "Execution", "METRICS"]
