"""Steady states along a branch in beta, through its folds, with their stability.

The branch is that of the time-dependent discretisation's steady residual R(y; beta) = 0
(``fem.dynamics``), followed in the base temperature tau = T_base as amplitude with beta solved
for (``solvers.bordered``), so that it passes folds in beta; at each point the leading
eigenvalues of -J v = s B v (``solvers.stability``) say whether the state is stable. At a fold
one real eigenvalue crosses zero; near it s ~ +-C (beta - beta_fold)^(1/2) on the two sides
(the eigenvalue is linear in tau - tau_fold, beta - beta_fold quadratic): ``fold_exponent``
measures that power.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..fem.dynamics import LayerDynamics
from ..results import LayerSolution
from .bordered import BranchPoint, branch_point, follow_amplitude, locate_fold
from .dynamic_setup import SteadyDynamics, steady_dynamics
from .stability import spectrum


@dataclass(frozen=True)
class BranchState:
    """One steady state on the branch: beta d, T_base, dbeta/dT_base, its leading eigenvalues
    (largest real part first, (g/d)^(1/2)) and whether it is stable."""

    beta: float
    T_base: float
    dbeta_dT_base: float
    eigenvalues: np.ndarray
    y: np.ndarray

    @property
    def stable(self) -> bool:
        return bool(self.eigenvalues[0].real < 0)

    def record(self) -> dict:
        return {"beta": self.beta, "T_base": self.T_base, "dbeta_dT_base": self.dbeta_dT_base,
                "stable": self.stable, "leading": float(self.eigenvalues[0].real),
                "leading_imag": float(self.eigenvalues[0].imag),
                "eigenvalues": [{"re": float(s.real), "im": float(s.imag)} for s in self.eigenvalues]}


class BetaBranch:
    """The branch of steady states through a steady state, parameterised by T_base."""

    def __init__(self, start: SteadyDynamics | LayerSolution):
        steady = steady_dynamics(start) if isinstance(start, LayerSolution) else start
        self.dynamics: LayerDynamics = steady.dynamics
        self.ell = np.zeros(self.dynamics.n_unknowns)
        self.ell[self.dynamics.T_base] = 1.0
        beta = self.dynamics.parameters.beta
        self.start = branch_point(self.family, "beta", self.ell, float(steady.y[self.dynamics.T_base]), steady.y, beta)

    def family(self, beta: float) -> LayerDynamics:
        return self.dynamics.with_parameters(beta=beta)

    def follow(self, T_base_end: float, steps: int = 40, stop=None) -> list[BranchPoint]:
        return follow_amplitude(self.family, "beta", self.ell, self.start, T_base_end, steps=steps, stop=stop)

    def point(self, T_base: float, near: BranchPoint) -> BranchPoint:
        """The branch point at amplitude T_base, from a nearby one."""
        return branch_point(self.family, "beta", self.ell, T_base, near.x + near.dx_dtau * (T_base - near.tau),
                            near.p + near.dp_dtau * (T_base - near.tau))

    def fold(self, points: list[BranchPoint]) -> BranchPoint:
        """The first fold (sign change of dbeta/dT_base) among consecutive points."""
        for a, b in zip(points[:-1], points[1:]):
            if np.sign(a.dp_dtau) != np.sign(b.dp_dtau):
                return locate_fold(self.family, "beta", self.ell, a, b)
        raise ValueError("the points do not straddle a fold")

    def state(self, point: BranchPoint, n: int = 6) -> BranchState:
        s, _ = spectrum(self.family(point.p), point.x)
        return BranchState(point.p, point.tau, point.dp_dtau, s[:n], point.x)


def fold_exponent(fold: BranchPoint, states: list[BranchState]) -> float:
    """The power a in |s_leading| ~ C |beta - beta_fold|^a, least squares in log-log over ``states``
    (taken on one side of the fold, close to it)."""
    x = np.log(np.abs([s.beta - fold.p for s in states]))
    y = np.log(np.abs([s.eigenvalues[0].real for s in states]))
    return float(np.polyfit(x, y, 1)[0])
