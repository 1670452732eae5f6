"""Chebyshev collocation: the paper's numerical method, as a baseline.

All three problems are posed on [0, 1] with the N + 1 Gauss-Lobatto points
xi_j = (1 - cos(pi j/N))/2 (xi_0 = 0 the free surface, xi_N = 1 the base; they cluster
like 1/N^2 at both ends) and the dense differentiation matrix D. Newton's method with
the exact Jacobian solves the dense collocation system (LU, O(N^3) per step), damped by
halving until the trial is admissible and lowers the residual.

Complete model, in the overburden coordinate as the finite elements (chi from the momentum
balance at every point, which is what collocating the mixed form gives):

    rows 1..N-1   D (a D T) + M^2 b = 0,       a = K_phi phi T^(1/2), b = S T^(3/2)/phi,
    row 0         (D T)_0 = 0                 (regularity at the free surface, a ~ xi, b ~ xi),
    row N         a (D T)_N + beta M K_phi T^(3/2) = 0   (dT/dy = beta T).

The free surface is a weak singularity of the solution (the isothermal atmosphere: phi ~ xi,
chi - chi(0) ~ xi, over a depth 1e-3 of the layer and less near h_stop), so the collocation
converges only algebraically there.

(6.4) in Y*: Y v'' + v' + k^2 (Y v - v^3) = 0 at rows 0..N-1 (row 0 is the regular top
condition v'(0) = k^2 v(0)^3), v'(1) + (beta h/2) v(1) = 0 at row N: analytic, so the
error falls geometrically in N.

h_stop (linear limit, ``physics.hstop``): the lowest eigenvalue mu(M) of
-(xi s')' = mu xi s with s'(0) = 0 and s'(1) + (beta M/(2 phi_c)) s(1) = 0, a dense
generalised eigenproblem, and mu(M) = lambda M^2 by a bracketed root.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
from scipy.fft import dct
from scipy.optimize import brentq

from fem_chute.errors import StressRatioUnattainable
from fem_chute.fem.simplified import SimplifiedParameters
from fem_chute.physics.asymptotics import composite_scaled_temperature, composite_temperature, robin_constant
from fem_chute.physics.hstop import J01, dense_limit_hstop
from fem_chute.scene import Scene, bulk_for
from fem_chute.solvers import layer
from fem_chute.solvers.top_layer import chebyshev, top_layer_w

from . import PeerResult, Pointwise, polished_maximum


def grid(N: int):
    """Gauss-Lobatto points on [0, 1] (ascending) and d/dxi there."""
    x, D = chebyshev(N)
    return 0.5 * (1.0 - x), -2.0 * D


def clenshaw_curtis(N: int) -> np.ndarray:
    """Clenshaw-Curtis weights of the points of ``grid(N)`` for integrals over [0, 1]."""
    theta = np.pi * np.arange(N + 1) / N
    w = np.zeros(N + 1)
    v = np.ones(N - 1)
    inner = theta[1:-1]
    if N % 2 == 0:
        w[0] = w[N] = 1.0 / (N**2 - 1)
        for k in range(1, N // 2):
            v -= 2.0 * np.cos(2 * k * inner) / (4 * k * k - 1)
        v -= np.cos(N * inner) / (N**2 - 1)
    else:
        w[0] = w[N] = 1.0 / N**2
        for k in range(1, (N - 1) // 2 + 1):
            v -= 2.0 * np.cos(2 * k * inner) / (4 * k * k - 1)
    w[1:-1] = 2.0 * v / N
    return 0.5 * w


def interpolant(values):
    """The polynomial through values at the points of ``grid(N)``, as a callable on [0, 1]."""
    N = values.size - 1
    coefficients = dct(values, type=1) / N
    coefficients[0] *= 0.5
    coefficients[-1] *= 0.5
    return lambda xi: np.polynomial.chebyshev.chebval(1.0 - 2.0 * np.asarray(xi), coefficients)


def _newton(evaluate, x0, admissible, *, xtol: float, max_iterations: int):
    """Damped Newton for a dense system: evaluate(x) -> (R, J). Returns (x, iterations, message).

    Converged when the relative step is below ``xtol``, or once it is below 1e-8 and no
    longer falls (the rounding floor of the collocation matrices grows like N^2 to N^4)."""
    x = x0.copy()
    R, J = evaluate(x)
    previous = np.inf
    for k in range(1, max_iterations + 1):
        try:
            step = scipy.linalg.solve(J, -R, check_finite=True)
        except (np.linalg.LinAlgError, ValueError) as exc:
            return x, k, f"singular collocation Jacobian: {exc}"
        norm = np.linalg.norm(R)
        lam = 1.0
        while lam >= 1e-8:
            trial = x + lam * step
            if admissible(trial):
                try:
                    R_trial, J_trial = evaluate(trial)
                except StressRatioUnattainable:
                    R_trial = None
                if R_trial is not None and np.all(np.isfinite(R_trial)) and (
                        np.linalg.norm(R_trial) < norm or np.max(np.abs(lam * step) / np.abs(x)) < 1e-10):
                    break
            lam *= 0.5
        else:
            return x, k, f"damping below 1e-8 at Newton step {k}"
        x, R, J = trial, R_trial, J_trial
        size = float(np.max(np.abs(lam * step) / np.maximum(np.abs(x), 1e-300)))
        if size <= xtol or (size < 1e-8 and size > 0.5 * previous):
            return x, k, ""
        previous = size
    return x, max_iterations, f"no convergence in {max_iterations} Newton steps"


def solve_complete(scene: Scene, N: int, *, xtol: float = 1e-13, max_iterations: int = 60,
                   inversion: str = "reference") -> PeerResult:
    """The complete model on N + 1 Chebyshev points: T_base, T_max, chi_base, flow_rate.

    ``inversion``: the density inversion of ``physics`` ('reference') or the compiled one."""
    s = layer.setup(scene)
    p, M = s.parameters, s.mass
    xi, D = grid(N)
    P = p.c * M * xi[1:]                  # normal stress below the free surface
    T0 = np.maximum(composite_temperature(s.state, scene.beta, M, xi * M), 1e-8 * p.c * M / s.state.F)
    pointwise = Pointwise(p.material, p.tan_theta, inversion)

    def evaluate(T):
        cc = pointwise(P, T[1:])[0]
        a, a_T = np.append(0.0, cc.a), np.append(0.0, cc.a_T)
        b, b_T = np.append(0.0, cc.b), np.append(0.0, cc.b_T)
        dT = D @ T
        R = D @ (a * dT) + M**2 * b
        J = D @ (a[:, None] * D) + D * (a_T * dT)[None, :] + np.diag(M**2 * b_T)
        R[0], J[0] = dT[0], D[0]
        K, K_T, T_b = cc.K[-1], cc.K_T[-1], T[-1]
        R[-1] = a[-1] * dT[-1] + p.beta * M * K * T_b**1.5
        J[-1] = a[-1] * D[-1]
        J[-1, -1] += a_T[-1] * dT[-1] + p.beta * M * (K_T * T_b**1.5 + 1.5 * K * T_b**0.5)
        return R, J

    T, iterations, message = _newton(evaluate, T0, lambda T: bool(np.all(T > 0)), xtol=xtol,
                                     max_iterations=max_iterations)
    if message:
        return PeerResult(converged=False, iterations=iterations, size=N + 1, message=message)
    cc, G, _ = pointwise(P, T[1:])        # the last evaluation: no inversion
    T_of = interpolant(T)
    T_max = polished_maximum(T_of, xi, T)[0]
    w = clenshaw_curtis(N)[1:]
    flow = M**2 * float(np.sum(w * xi[1:] * G * np.sqrt(T[1:]) / cc.phi))
    return PeerResult({"T_base": float(T[-1]), "T_max": T_max, "chi_base": float(cc.chi[-1]), "flow_rate": flow},
                      iterations=iterations, size=N + 1)


def solve_simplified(parameters: SimplifiedParameters, N: int, *, xtol: float = 1e-14,
                     max_iterations: int = 40) -> PeerResult:
    """(6.4) on N + 1 Chebyshev points: T*_base, T*_top, T*_max, flux* = int Y v dY."""
    Y, D = grid(N)
    D2 = D @ D
    k2, robin = parameters.k2, 0.5 * parameters.beta * parameters.h
    k = np.sqrt(k2)
    c = robin_constant(np.sqrt(parameters.A), parameters.beta)
    v0 = np.sqrt(np.maximum(composite_scaled_temperature(k, c, Y, top_layer_w), 1e-4))
    operator = Y[:, None] * D2 + D

    def evaluate(v):
        R = operator @ v + k2 * (Y * v - v**3)
        J = operator + np.diag(k2 * (Y - 3.0 * v**2))
        R[-1] = D[-1] @ v + robin * v[-1]
        J[-1] = D[-1]
        J[-1, -1] += robin
        return R, J

    v, iterations, message = _newton(evaluate, v0, lambda v: bool(np.all(v > 0)), xtol=xtol,
                                     max_iterations=max_iterations)
    if message:
        return PeerResult(converged=False, iterations=iterations, size=N + 1, message=message)
    v_max = polished_maximum(interpolant(v), Y, v)[0]
    flux = float(np.sum(clenshaw_curtis(N) * Y * v))
    return PeerResult({"T_star_base": float(v[-1] ** 2), "T_star_top": float(v[0] ** 2), "T_star_max": v_max**2,
                       "flux_star": flux}, iterations=iterations, size=N + 1)


def lowest_eigenvalue(N: int, robin: float) -> float:
    """Smallest mu of -(xi s')' = mu xi s, s'(0) = 0, s'(1) + robin s(1) = 0 on N + 1 points."""
    xi, D = grid(N)
    A = -(xi[:, None] * (D @ D) + D)
    B = np.diag(xi)
    A[0], B[0] = D[0], 0.0
    A[-1], B[-1] = D[-1], 0.0
    A[-1, -1] += robin
    mu = scipy.linalg.eigvals(A, B)
    finite = mu[np.isfinite(mu) & (np.abs(mu.imag) < 1e-8 * np.maximum(np.abs(mu.real), 1.0))].real
    return float(np.min(finite[finite > 0]))


def hstop_complete(scene: Scene, N: int) -> PeerResult:
    """h_stop of the complete model from its linear limit on N + 1 Chebyshev points."""
    state = bulk_for(scene)
    stop = dense_limit_hstop(scene.material, state, scene.beta)         # for lambda only
    b = scene.beta / (2.0 * scene.material.pair.phi_c)
    lam = stop.lam
    hi = J01 / np.sqrt(lam)
    lo = min(b / lam, 0.5 * hi)
    evaluations = [0]

    def excess(M):
        evaluations[0] += 1
        return lowest_eigenvalue(N, b * M) / (lam * M * M) - 1.0

    M_stop = brentq(excess, lo, hi, xtol=1e-15 * lo, rtol=1e-15)
    return PeerResult({"h_stop": M_stop / state.phi_o}, iterations=evaluations[0], size=N + 1)
