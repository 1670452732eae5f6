"""fem_chute: steady dense granular flow down an inclined plane (Kumaran, J. Fluid Mech. 2008).

The public API, re-exported here (each object lives in the module named beside it):

* ``Material`` (physics.material), ``Scene`` (scene): plain validated data in.
* ``bulk_state`` (physics.bulk): the bulk state and boundary-layer parameters of sections 3-4.
* ``solve`` (solvers.layer): the complete model, mesh-adaptive, with error estimates.
* ``solve_tiered`` (solvers.tiers.solve): the requested scalars from the cheapest model (bulk state,
  composite asymptotics, (6.4), complete model) whose error estimate meets a tolerance.
* ``complete_hstop``, ``simplified_model_hstop`` (solvers.hstop): h_stop, the minimum flowing
  thickness, of the complete model and of (6.4): the closed form where it is exact, else (or as
  the check, ``method='continuation'``) by continuation of the flowing branch;
  ``simplified_hstop``, ``dense_limit_hstop`` (physics.hstop): the closed forms of the linear limit.
* ``sweep``, ``grid`` (sweep): parameter grids through any concurrent.futures executor.
* ``evolve`` (solvers.evolve): time integration of a layer; ``linear_stability``
  (solvers.stability): eigenvalues of a steady layer (docs/derivations.md, (D1)-(D11)).
* ``fit``, ``MeasuredProfile``, ``HStopTable`` (solvers.fit), ``read_data`` (io.fitdata): calibration of
  scene parameters against measured profiles or h_stop tables; ``solve(scene, sensitivities=True)``
  gives the derivatives it uses (solvers.sensitivity), ``hstop_sensitivities`` (solvers.hstop_sensitivity)
  those of h_stop.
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
from .io.fitdata import read_data
from .solvers.fit import HStopTable, MeasuredProfile, fit
from .solvers.hstop import complete_hstop, simplified_model_hstop
from .solvers.hstop_sensitivity import hstop_sensitivities
from .solvers.layer import solve
from .solvers.tiers import solve as solve_tiered
from .sweep import grid, sweep
from .solvers.evolve import evolve
from .solvers.stability import linear_stability

__version__ = "0.1.0"

__all__ = ["Material", "Scene", "bulk_state", "solve", "solve_tiered", "complete_hstop", "simplified_model_hstop",
           "simplified_hstop", "dense_limit_hstop", "sweep", "grid", "evolve", "linear_stability", "fit",
           "MeasuredProfile", "HStopTable", "read_data", "hstop_sensitivities", "FemChuteError", "InvalidInputError",
           "NoSteadyFlow", "BelowHStop", "NoBoundaryLayer", "BeyondFold", "StressRatioUnattainable", "NoBulkState",
           "ConvergenceError", "SolveTimeout", "BranchEndsBeforeTarget"]
