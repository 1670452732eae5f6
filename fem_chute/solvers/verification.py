"""Independent checks of a returned solution.

``verify(equations, x)`` recomputes from the final iterate, apart from the Newton loop:

* the relative residual of each equation (against the size of its own terms,
  assembled here with separate forms) and of the base condition;
* a forward-error estimate: one Newton correction |J^-1 r| from the recomputed
  residual and Jacobian, in the scaled unknowns. A residual can sit above the
  tolerance only at its rounding floor (very thick layers, where the bulk's
  T ~ m makes the energy rows cancel to ~ eps m/dm): then the correction is
  at rounding level (below CORRECTION_TOLERANCE) and the residual still below
  ROUNDING_RESIDUAL;
* positivity of T and 0 < phi < phi_c at every quadrature point and vertex;
* the momentum balance at the base, P = F(chi_b) T_b = c M (reported: exact for the
  condensed form, within the discretisation error for the L2-projected mixed form);
* mass balance: the hold-up recovered from the pressure field, 2 int_0^1 F T dxi / c,
  equals M (the momentum balance tested with v = 1: exact for both formulations);
* the global energy balance: production minus dissipation in the layer equals the
  energy flux into the wall, the wall's dissipation less the work its shear stress
  does on the slipping layer (``physics.base``),

      int_0^M S T^(3/2)/phi dm = q = wall dissipation - sigma_w u_slip   (Robin: beta K_phi T^(3/2)),

  which holds exactly for the discrete solution (v = 1 is in the space), so it
  closes to the solver tolerance (or to the rounding floor, as above). The
  imbalance is measured against the layer's energy turnover, production plus
  dissipation plus the wall's dissipation and slip work: in a thick adiabatic
  layer S is ~ 0 through the bulk, so the net |S| alone would measure rounding in
  the cancellation of production against dissipation, not the balance;
* finiteness of every number used.

``verify_outputs(...)`` checks what ``layer.package`` derives from it: every
reported scalar and profile finite, T > 0 and 0 < phi < phi_c in the profiles,
heights strictly increasing from y = 0, the velocity at the base the wall's slip
velocity (0: no slip), velocity non-decreasing upwards (G T^(1/2)/phi > 0), mean
velocity = Q/M.

A solution that fails a check is never returned: :class:`ConvergenceError` is
raised, carrying the checks and the iterate.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ConvergenceError, StressRatioUnattainable
from ..fem.forms import coefficients_of
from ..physics.base import BaseState
from ..results import SCALARS, Quantity
from . import banded

#: relative residual of each equation, base condition, mass and energy balance
TOLERANCE = 1e-8
#: a scaled Newton correction below this means the iterate is converged to rounding
CORRECTION_TOLERANCE = 1e-10
#: where the correction is at rounding level, the residuals must still be below this
ROUNDING_RESIDUAL = 1e-5


def _fail(message, checks, x):
    raise ConvergenceError(f"the solution failed verification: {message}",
                           parameters=dict(checks), last_iterate=np.array(x, copy=True))


def newton_correction(equations, x) -> float:
    """max |J^-1 r| / scale(x) at x (inf if the Jacobian cannot be factorised)."""
    try:
        r, J = equations.linearize(x)
        scale = np.maximum(equations.scale(x) if hasattr(equations, "scale") else np.abs(x), 1e-300)
        with np.errstate(all="ignore"):
            dx = banded.solve(J, -np.asarray(r, dtype=float))
        value = float(np.max(np.abs(dx) / scale))
    except (RuntimeError, ValueError, ArithmeticError, StressRatioUnattainable, np.linalg.LinAlgError):
        return float("inf")
    return value if math.isfinite(value) else float("inf")


def verify(equations, x) -> dict:
    """Check a solution of LayerEquations or CondensedLayerEquations; raise if it fails."""
    x = np.asarray(x, dtype=float)
    if x.shape != (equations.n_unknowns,) or not np.all(np.isfinite(x)):
        _fail("non-finite or misshapen unknowns", {"n_unknowns": equations.n_unknowns}, x)
    p, space = equations.parameters, equations.space
    tables = space.tables
    T_dofs = equations.temperature_dofs(x)
    try:
        chi_q, T_q = equations.quadrature_fields(x)
        chi_q, T_q = np.asarray(chi_q), np.asarray(T_q)
        r_q = equations.rheology(chi_q)
        phi_q = r_q.phi.val
        pc = coefficients_of(r_q, T_q)
        r = equations.residual(x)
    except StressRatioUnattainable as exc:
        _fail(f"the stress ratio has no real root at the solution ({exc})", {}, x)
    N = space.N
    load = p.c * p.mass * tables.x
    dT_q = tables.values(T_dofs)[1]
    if r.size == 2 * N:       # mixed: the momentum balance is a projected equation, measured against
        # int (|F T| + c M xi) |q| dxi, the size of its terms tested with each |basis function|
        momentum = float(np.linalg.norm(r[:N]) / np.linalg.norm(tables.vector(np.abs(pc.F * T_q) + load,
                                                                                absolute=True)))
    else:                     # condensed: it holds pointwise at the quadrature points
        momentum = float(np.max(np.abs(pc.F * T_q - load) / np.maximum(load, 1e-300)))
    # against int |a T' v'|/M^2 + |b v| dxi
    energy = float(np.linalg.norm(r[-N:]) / np.linalg.norm(tables.vector(np.abs(pc.b), np.abs(pc.a * dT_q) / p.mass**2,
                                                                          absolute=True)))
    production = float(p.mass * np.sum(pc.b * tables.dx))
    turnover_q = (2.0 * r_q.mu.val * r_q.G.val**2 - r_q.S.val) / r_q.phi.val * T_q**1.5   # (mu G^2 + eps^2 D) T^3/2/phi
    chi_b, T_b = equations.base_values(x)
    r_b = equations.rheology(np.array([chi_b]))
    wall = BaseState(T=T_b, chi=chi_b, phi=float(r_b.phi.val[0]), K=float(r_b.K.val[0]),
                     shear_stress=p.base_shear_stress, material=p.material)
    wall_dissipation, slip_work = float(p.base.wall_dissipation(wall)), float(p.base.slip_work(wall))
    base_loss = wall_dissipation - slip_work
    energy_scale = float(p.mass * np.sum(turnover_q * tables.dx)) + abs(wall_dissipation) + abs(slip_work)
    recovered_mass = float(2.0 * np.sum(pc.F * T_q * tables.dx) / p.c)     # 2 int F T dxi / c = M
    F_b = float(r_b.F.val[0])
    vertices = space.vertex_dofs
    chi_v = None
    if hasattr(equations, "split"):
        chi_v = equations.split(x)[0][vertices[vertices != space.top_dof]]
    checks = {
        "momentum_residual": momentum,
        "energy_residual": energy,
        "energy_balance": abs(production - base_loss) / energy_scale if energy_scale > 0 else float("inf"),
        "base_pressure": abs(F_b * T_b - p.c * p.mass) / (p.c * p.mass),
        "mass_balance": abs(recovered_mass - p.mass) / p.mass,
        "newton_correction": newton_correction(equations, x),
        "T_min": float(min(T_q.min(), T_dofs[vertices].min())),
        "phi_min": float(phi_q.min()),
        "phi_max": float(phi_q.max()),
        "production_minus_dissipation": production,
        "base_heat_loss": float(base_loss),
        "wall_dissipation": wall_dissipation,
        "slip_work": slip_work,
    }
    if chi_v is not None and chi_v.size:
        checks["phi_max"] = max(checks["phi_max"], float(p.material.pair.phi(chi_v).max()))
    at_rounding = checks["newton_correction"] <= CORRECTION_TOLERANCE
    failures = []
    for name in ("momentum_residual", "energy_residual", "energy_balance", "mass_balance"):
        value = checks[name]
        if not (value <= TOLERANCE or (at_rounding and value <= ROUNDING_RESIDUAL)):
            failures.append(f"{name} = {value:.3g}")
    for name, value in checks.items():
        if not math.isfinite(value):
            failures.append(f"{name} not finite")
    if not checks["T_min"] > 0:
        failures.append(f"T_min = {checks['T_min']:.3g}")
    if not (checks["phi_min"] > 0 and checks["phi_max"] < p.material.pair.phi_c):
        failures.append(f"phi range [{checks['phi_min']:.6g}, {checks['phi_max']:.6g}]")
    if failures:
        _fail(", ".join(dict.fromkeys(failures)), checks, x)
    checks["residual_at_rounding_floor"] = bool(max(checks[k] for k in ("momentum_residual", "energy_residual",
                                                                          "energy_balance")) > TOLERANCE)
    checks["passed"] = True
    return checks


def verify_outputs(scalars: dict, profiles: dict, *, phi_c: float, mass: float, x=None) -> dict:
    """Check the derived scalars and profiles of a solution; raise ConvergenceError if any fails.

    ``scalars`` maps names to numbers: the entries of ``results.SCALARS`` (each finite or one
    of its special values: ``y_T_max`` inf, ``surface_height`` None) and any other (error
    estimates), which must be finite; ``profiles`` maps names to arrays from the base upwards
    (``y``, ``T``, ``phi``, ``velocity``, ...), the velocity starting from ``slip_velocity``
    (0 where not given: no slip).
    """
    failures = []
    quantities = {q.name: q for q in SCALARS}
    for name, value in scalars.items():
        if not quantities.get(name, Quantity(name, "", "")).admits(value):
            failures.append(f"{name} = {value!r}")
    for name, array in profiles.items():
        if not np.all(np.isfinite(array)):
            failures.append(f"profile {name} not finite")
    y, T, phi, u = (np.asarray(profiles[k]) for k in ("y", "T", "phi", "velocity"))
    if y.size < 2:
        failures.append("profiles have fewer than two points")
    else:
        if not (y[0] == 0.0 and np.all(np.diff(y) > 0)):
            failures.append("heights not strictly increasing from y = 0 at the base")
        slip = scalars.get("slip_velocity", 0.0)
        if u[0] != slip:
            failures.append(f"no slip violated: u(0) = {u[0]!r}" if slip == 0.0 else
                            f"u(0) = {u[0]!r} is not the slip velocity {slip!r}")
        if not np.all(np.diff(u) >= 0):
            failures.append("velocity decreases upwards somewhere")
    if not np.all(T > 0):
        failures.append("T <= 0 in the profiles")
    if not np.all((phi > 0) & (phi < phi_c)):
        failures.append("phi outside (0, phi_c) in the profiles")
    Q, mean = scalars.get("flow_rate"), scalars.get("mean_velocity")
    if Q is not None and mean is not None and not abs(mean * mass - Q) <= 1e-12 * abs(Q) + 1e-300:
        failures.append("mean velocity != Q/M")
    if failures:
        raise ConvergenceError("the solution's outputs failed verification: " + ", ".join(failures),
                               parameters={"failures": failures}, last_iterate=None if x is None else np.array(x))
    return {"outputs_finite": True, "heights_increasing": True, "no_slip": scalars.get("slip_velocity", 0.0) == 0.0,
            "velocity_starts_at_the_slip_velocity": True, "velocity_monotone": True}
