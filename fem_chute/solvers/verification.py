"""Independent checks of a returned solution.

Recomputed from the final iterate, apart from the Newton loop: the relative
residual of each equation (against the size of its own terms), positivity of
T, 0 < phi < phi_c at every quadrature point, the momentum balance at the base
(P = c M) and the global energy balance: production minus dissipation in the
layer equals the heat lost through the base,

    int_0^M S T^(3/2)/phi dm = beta K_phi T^(3/2) |_base.

The energy balance holds exactly for the discrete solution (the test function
v = 1 is in the space), so it closes to the solver tolerance. A solution that
fails a check is never returned: :class:`ConvergenceError` is raised.
"""

from __future__ import annotations

import numpy as np
from skfem import LinearForm

from ..errors import ConvergenceError
from ..fem.forms import point_coefficients
from ..physics.constitutive import rheology

TOLERANCE = 1e-8


@LinearForm
def _momentum_size(q, w):
    return (np.abs(w.F * w.T) + w.c * w.M * w.x[0]) * np.abs(q)


@LinearForm
def _energy_size(v, w):
    return np.abs(w.a * w.T.grad[0] * v.grad[0]) / w.M**2 + np.abs(w.b * v)


def verify(equations, x) -> dict:
    """Check a solution of LayerEquations or CondensedLayerEquations; raise if it fails."""
    p, space = equations.parameters, equations.space
    basis = space.basis
    T_dofs = equations.temperature_dofs(x)
    T_f = space.interpolate(T_dofs)
    chi_q, T_q = equations.quadrature_fields(x)
    phi_q = p.material.pair.phi(chi_q)
    pc = point_coefficients(p.material, p.tan_theta, chi_q, T_q)
    r = equations.residual(x)
    N = space.N
    load = p.c * p.mass * basis.mapping.F(basis.X)[0]
    if r.size == 2 * N:       # mixed: the momentum balance is a projected equation
        momentum = float(np.linalg.norm(r[:N]) / np.linalg.norm(_momentum_size.assemble(basis, F=pc.F, T=T_f, c=p.c,
                                                                                       M=p.mass)))
    else:                     # condensed: it holds pointwise at the quadrature points
        momentum = float(np.max(np.abs(pc.F * T_q - load) / np.maximum(load, 1e-300)))
    energy = float(np.linalg.norm(r[-N:]) / np.linalg.norm(_energy_size.assemble(basis, a=pc.a, b=pc.b, T=T_f,
                                                                                 M=p.mass)))
    production = float(p.mass * np.sum(pc.b * basis.dx))
    chi_b, T_b = equations.base_values(x)
    K_b = float(rheology(p.material, p.tan_theta, chi=np.array([chi_b])).K.val[0])
    base_loss = p.beta * K_b * T_b**1.5
    energy_scale = float(p.mass * np.sum(np.abs(pc.b) * basis.dx)) + abs(base_loss)
    checks = {
        "momentum_residual": momentum,
        "energy_residual": energy,
        "energy_balance": abs(production - base_loss) / energy_scale,
        "base_pressure": abs(pc.F[-1, -1] * T_q[-1, -1] - load[-1, -1]) / load[-1, -1],
        "T_min": float(min(T_q.min(), T_dofs[space.vertex_dofs].min())),
        "phi_min": float(phi_q.min()),
        "phi_max": float(phi_q.max()),
        "production_minus_dissipation": production,
        "base_heat_loss": float(base_loss),
    }
    failures = [name for name in ("momentum_residual", "energy_residual", "energy_balance")
                if not checks[name] <= TOLERANCE]
    if not checks["T_min"] > 0:
        failures.append("T_min")
    if not (checks["phi_min"] > 0 and checks["phi_max"] < p.material.pair.phi_c):
        failures.append("phi range")
    if failures:
        raise ConvergenceError(f"the solution failed verification: {', '.join(failures)}",
                               parameters={k: checks[k] for k in checks}, last_iterate=np.array(x, copy=True))
    checks["passed"] = True
    return checks
