"""``scipy.integrate.solve_bvp`` on the same equations, in the best form found for it.

solve_bvp (4th-order Lobatto IIIA collocation, mesh adapted to its residual ``tol``)
takes first-order systems y' = S y/x + f(x, y) on [0, 1] with a regular singular point at
x = 0 written through the matrix S (it then needs S y(0) = 0 among the boundary
conditions). Analytic Jacobians of f and of the boundary conditions are supplied, the
node limit is raised to ``MAX_NODES``, the initial mesh is the package's graded mesh of
the scene (the scales solve_bvp would otherwise have to discover) and the initial guess
is the package's composite asymptotics.

Complete model, overburden coordinate xi (chi from the momentum balance at every point,
as in the condensed finite elements). The flux f = a T'/M^2 vanishes like xi^2 at the free
surface (a ~ xi, b ~ xi), so with g = f/xi (g ~ xi):

    T' = M^2 g / (a/xi),   g' = -g/xi - b/xi,   q' = M^2 xi G T^(1/2)/phi   (q: flow rate),
    g(0) = 0,  q(0) = 0,   g(1) + (beta/M) K_phi T^(3/2) = 0   (dT/dy = beta T),

S = diag(0, -1, 0); a/xi and b/xi are evaluated at xi = 1e-12 at the free-surface node
(their limits, to 1e-12 relative). The density is inverted pointwise at every evaluation.

(6.4) with r = v' - k^2 v^3 (which vanishes at the regular top): v' = r + k^2 v^3,
r' = -r/Y - k^2 v - 3 k^2 v^2 (r + k^2 v^3), q' = Y v; r(0) = 0, q(0) = 0,
v'(1) + (beta h/2) v(1) = 0.

h_stop: the linear limit s'' = -s'/xi - lambda M^2 s, s'(0) = 0, s(0) = 1,
s'(1) + (beta M/(2 phi_c)) s(1) = 0 with the unknown parameter M.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_bvp

from fem_chute.errors import StressRatioUnattainable
from fem_chute.fem.mesh import graded_nodes
from fem_chute.fem.simplified import SimplifiedParameters
from fem_chute.physics.asymptotics import composite_scaled_temperature, composite_temperature, robin_constant
from fem_chute.physics.hstop import J01, dense_limit_hstop
from fem_chute.scene import Scene, bulk_for
from fem_chute.solvers import layer
from fem_chute.solvers.simplified import mesh_for
from fem_chute.solvers.top_layer import top_layer_w

from . import PeerResult, Pointwise, polished_maximum

MAX_NODES = 1_000_000
#: where the free-surface limits a/xi, b/xi are evaluated
SURFACE_XI = 1e-12


def _result(sol, values, n_components) -> PeerResult:
    return PeerResult(values, converged=True, iterations=int(sol.niter), size=int(sol.x.size * n_components))


def _failure(sol, n_components, message=None) -> PeerResult:
    return PeerResult(converged=False, iterations=int(getattr(sol, "niter", 0)),
                      size=int(sol.x.size * n_components) if sol is not None else 0,
                      message=message or sol.message)


def solve_complete(scene: Scene, tol: float, *, max_nodes: int = MAX_NODES, inversion: str = "reference") -> PeerResult:
    """The complete model by solve_bvp to residual tolerance ``tol``: T_base, T_max, chi_base, flow_rate.

    One density inversion per evaluation of the right-hand side (``Pointwise``: solve_bvp's
    ``fun_jac`` at the state ``fun`` was just called at reuses it), by the reference path or the
    compiled one (``inversion``)."""
    s = layer.setup(scene)
    p, M = s.parameters, s.mass
    material, tan = p.material, p.tan_theta
    inner, at_base = Pointwise(material, tan, inversion), Pointwise(material, tan, inversion)

    T_floor = 1e-10 * p.c * M / s.state.F

    def pointwise(x, T):
        # solve_bvp's Newton iterates may leave T > 0, where the density is undefined: the
        # coefficients are evaluated at T >= T_floor (inactive at any converged solution)
        T = np.maximum(T, T_floor)
        xi = np.where(x > 0, x, SURFACE_XI)
        return (xi, T, *inner(p.c * M * xi, T))

    def fun(x, y):
        g = y[1]
        xi, T, cc, G, _ = pointwise(x, y[0])
        return np.vstack([M**2 * g * xi / cc.a, -cc.b / xi, M**2 * x * G * np.sqrt(T) / cc.phi])

    def fun_jac(x, y):
        g = y[1]
        xi, T, cc, G, G_T = pointwise(x, y[0])
        rate_T = (G_T - G / cc.phi * cc.phi_T) / cc.phi      # d(G/phi)/dT along the momentum balance
        J = np.zeros((3, 3, x.size))
        J[0, 0] = -M**2 * g * xi * cc.a_T / cc.a**2
        J[0, 1] = M**2 * xi / cc.a
        J[1, 0] = -cc.b_T / xi
        J[2, 0] = M**2 * x * (rate_T * np.sqrt(T) + G / cc.phi * 0.5 / np.sqrt(T))
        return J

    def base(T_b):
        return at_base(np.array([p.c * M]), np.array([T_b]))[0]

    def bc(ya, yb):
        T_b = max(yb[0], T_floor)
        return np.array([ya[1], ya[2], yb[1] + p.beta / M * base(T_b).K[0] * T_b**1.5])

    def bc_jac(ya, yb):
        T_b = max(yb[0], T_floor)
        cc = base(T_b)
        Ja, Jb = np.zeros((3, 3)), np.zeros((3, 3))
        Ja[0, 1] = Ja[1, 2] = 1.0
        Jb[2, 1] = 1.0
        Jb[2, 0] = p.beta / M * (cc.K_T[0] * T_b**1.5 + 1.5 * cc.K[0] * T_b**0.5)
        return Ja, Jb

    x = graded_nodes(s.scales) / M
    T0 = np.maximum(composite_temperature(s.state, scene.beta, M, x * M), 1e-8 * p.c * M / s.state.F)
    # flux of the guess from the energy balance f = -int_0^xi b (trapezoid), and its flow rate
    _, _, cc0, G0, _ = pointwise(x, T0)
    f0 = -np.concatenate([[0.0], np.cumsum(0.5 * (cc0.b[1:] + cc0.b[:-1]) * np.diff(x))])
    q_rate = M**2 * x * G0 * np.sqrt(T0) / cc0.phi
    q0 = np.concatenate([[0.0], np.cumsum(0.5 * (q_rate[1:] + q_rate[:-1]) * np.diff(x))])
    y0 = np.vstack([T0, f0 / np.where(x > 0, x, 1.0), q0])
    S = np.diag([0.0, -1.0, 0.0])
    try:
        sol = solve_bvp(fun, bc, x, y0, S=S, fun_jac=fun_jac, bc_jac=bc_jac, tol=tol, max_nodes=max_nodes)
    except (StressRatioUnattainable, FloatingPointError, ValueError) as exc:
        return PeerResult(converged=False, message=f"{type(exc).__name__}: {exc}")
    if sol.status != 0:
        return _failure(sol, 3)
    T_b = float(sol.y[0, -1])
    T_max = polished_maximum(lambda xi: sol.sol(xi)[0], sol.x, sol.y[0])[0]
    chi_b = float(base(T_b).chi[0])
    return _result(sol, {"T_base": T_b, "T_max": T_max, "chi_base": chi_b, "flow_rate": float(sol.y[2, -1])}, 3)


def solve_simplified(parameters: SimplifiedParameters, tol: float, *, max_nodes: int = MAX_NODES) -> PeerResult:
    """(6.4) by solve_bvp: T*_base, T*_top, T*_max, flux*."""
    k2, robin = parameters.k2, 0.5 * parameters.beta * parameters.h
    k = np.sqrt(k2)

    def fun(Y, y):
        v, r = y[0], y[1]
        dv = r + k2 * v**3
        return np.vstack([dv, -k2 * v - 3.0 * k2 * v**2 * dv, Y * v])

    def fun_jac(Y, y):
        v, r = y[0], y[1]
        dv = r + k2 * v**3
        J = np.zeros((3, 3, Y.size))
        J[0, 0], J[0, 1] = 3.0 * k2 * v**2, 1.0
        J[1, 0] = -k2 - 6.0 * k2 * v * dv - 9.0 * k2**2 * v**4
        J[1, 1] = -3.0 * k2 * v**2
        J[2, 0] = Y
        return J

    def bc(ya, yb):
        return np.array([ya[1], ya[2], yb[1] + k2 * yb[0] ** 3 + robin * yb[0]])

    def bc_jac(ya, yb):
        Ja, Jb = np.zeros((3, 3)), np.zeros((3, 3))
        Ja[0, 1] = Ja[1, 2] = 1.0
        Jb[2, 0], Jb[2, 1] = 3.0 * k2 * yb[0] ** 2 + robin, 1.0
        return Ja, Jb

    Y = np.sort(mesh_for(parameters).p[0])
    c = robin_constant(np.sqrt(parameters.A), parameters.beta)
    v0 = np.sqrt(np.maximum(composite_scaled_temperature(k, c, Y, top_layer_w), 1e-4))
    dv0 = np.gradient(v0, Y)
    y0 = np.vstack([v0, dv0 - k2 * v0**3, np.concatenate([[0.0], np.cumsum(0.5 * (Y[1:] * v0[1:] + Y[:-1] * v0[:-1])
                                                                         * np.diff(Y))])])
    sol = solve_bvp(fun, bc, Y, y0, S=np.diag([0.0, -1.0, 0.0]), fun_jac=fun_jac, bc_jac=bc_jac, tol=tol,
                    max_nodes=max_nodes)
    if sol.status != 0:
        return _failure(sol, 3)
    v = sol.y[0]
    v_max = polished_maximum(lambda Y_: sol.sol(Y_)[0], sol.x, v)[0]
    return _result(sol, {"T_star_base": float(v[-1] ** 2), "T_star_top": float(v[0] ** 2), "T_star_max": v_max**2,
                         "flux_star": float(sol.y[2, -1])}, 3)


def hstop_complete(scene: Scene, tol: float, *, max_nodes: int = MAX_NODES) -> PeerResult:
    """h_stop of the complete model from its linear limit, M an unknown parameter of solve_bvp."""
    state = bulk_for(scene)
    lam = dense_limit_hstop(scene.material, state, scene.beta).lam          # lambda only
    b = scene.beta / (2.0 * scene.material.pair.phi_c)

    def fun(x, y, p):
        return np.vstack([y[1], -lam * p[0] ** 2 * y[0]])

    def fun_jac(x, y, p):
        J = np.zeros((2, 2, x.size))
        J[0, 1] = 1.0
        J[1, 0] = -lam * p[0] ** 2
        dp = np.zeros((2, 1, x.size))
        dp[1, 0] = -2.0 * lam * p[0] * y[0]
        return J, dp

    def bc(ya, yb, p):
        return np.array([ya[1], ya[0] - 1.0, yb[1] + b * p[0] * yb[0]])

    x = np.linspace(0.0, 1.0, 11)
    M_guess = 0.5 * J01 / np.sqrt(lam)
    y0 = np.vstack([1.0 - 0.25 * x**2, -0.5 * x])
    sol = solve_bvp(fun, bc, x, y0, p=[M_guess], S=np.diag([0.0, -1.0]), fun_jac=fun_jac, tol=tol,
                    max_nodes=max_nodes)
    if sol.status != 0:
        return _failure(sol, 2)
    return _result(sol, {"h_stop": float(sol.p[0]) / state.phi_o}, 2)
