"""fem_chute: steady dense granular flow down an inclined plane (Kumaran, J. Fluid Mech. 2008).

The public API, re-exported here (each object lives in the module named beside it):

* ``Material`` (physics.material), ``Scene`` (scene): plain validated data in.
* ``bulk_state`` (physics.bulk): the bulk state and boundary-layer parameters of sections 3-4.
* ``solve`` (solvers.layer): the complete model, mesh-adaptive, with error estimates;
  ``solve_all_branches`` (solvers.layer): every steady state found through the folds of its curve.
* ``solve_tiered`` (solvers.tiers.solve): the requested scalars from the cheapest model (bulk state,
  composite asymptotics, (6.4), complete model) whose error estimate meets a tolerance.
* ``complete_hstop``, ``simplified_hstop_continuation`` (solvers.hstop): h_stop by continuation;
  ``simplified_hstop``, ``dense_limit_hstop`` (physics.hstop): the closed forms of the linear limit.
* ``sweep``, ``grid`` (sweep): parameter grids through any concurrent.futures executor.
* the exceptions of ``errors``.

Units: particle mass = diameter d = g = 1; beta means beta d; angles in radians in the
physics layer and in degrees (``theta_deg``) in scenes and outputs.
"""

from .errors import (BelowHStop, BeyondFold, BranchEndsBeforeTarget, ConvergenceError, FemChuteError,
                     InvalidInputError, NoBoundaryLayer, NoBulkState, NoSteadyFlow, SolveTimeout,
                     StressRatioUnattainable)
from .physics.bulk import bulk_state
from .physics.hstop import dense_limit_hstop, simplified_hstop
from .physics.material import Material
from .scene import Scene
from .solvers.hstop import complete_hstop, simplified_hstop_continuation
from .solvers.layer import solve, solve_all_branches
from .solvers.tiers import solve as solve_tiered
from .sweep import grid, sweep

__version__ = "0.1.0"

__all__ = ["Material", "Scene", "bulk_state", "solve", "solve_all_branches", "solve_tiered", "complete_hstop", "simplified_hstop_continuation",
           "simplified_hstop", "dense_limit_hstop", "sweep", "grid", "FemChuteError", "InvalidInputError",
           "NoSteadyFlow", "BelowHStop", "NoBoundaryLayer", "BeyondFold", "StressRatioUnattainable", "NoBulkState",
           "ConvergenceError", "SolveTimeout", "BranchEndsBeforeTarget"]
