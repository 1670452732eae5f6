"""FE functions as element polynomials, and their compiled evaluation at arbitrary points.

On element [x_e, x_(e+1)] a function of the space is a polynomial of degree p in the reference
coordinate X = (xi - x_e)/h_e; here it is written in Legendre polynomials of s = 2 X - 1,
u = sum_k c_ek P_k(s), a well-conditioned form at every degree (monomials would lose digits at
p ~ 10). ``element_polynomials`` gives the coefficients c (one matrix product per function);
``evaluate`` gives u and du/dxi at any points in one compiled pass (an interior vertex belongs to
the element on its right, as ``LayerSpace.evaluation_matrix``). The derivative of an element's
polynomial, its roots (``numpy.polynomial.legendre.legder``, ``legroots``) or its integral
follow from c directly (a temperature maximum inside an element, for instance).

Importing this module imports numba.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.polynomial import legendre

from ..physics.compiled import jit
from .space import line_element


@lru_cache(maxsize=None)
def legendre_coefficients(order: int) -> np.ndarray:
    """(p + 1, p + 1): row i holds the Legendre coefficients in s = 2X - 1 of the i-th local basis
    function (interpolated exactly at p + 1 Chebyshev-Lobatto points)."""
    s = -np.cos(np.pi * np.arange(order + 1) / order) if order > 0 else np.zeros(1)
    X = 0.5 * (s + 1.0)
    element = line_element(order)           # a fresh element: ElementLinePp caches by point count
    values = np.array([np.ravel(element.lbasis(X[None, :], i)[0]) for i in range(order + 1)])
    return np.linalg.solve(legendre.legvander(s, order), values.T).T


def element_polynomials(space, dofs) -> np.ndarray:
    """(elements, p + 1): the Legendre coefficients of the FE function with these DOFs on each element."""
    return np.ascontiguousarray(np.asarray(dofs, dtype=float)[space.element_dofs].T @ legendre_coefficients(space.order))


@jit
def _evaluate(coefficients, nodes, points, out_u, out_du):
    elements, terms = coefficients.shape
    for k in range(points.size):
        xi = min(max(points[k], nodes[0]), nodes[elements])
        low, high = 0, elements                  # the element with nodes[e] <= xi < nodes[e + 1]
        while high - low > 1:
            middle = (low + high) // 2
            if nodes[middle] <= xi:
                low = middle
            else:
                high = middle
        h = nodes[low + 1] - nodes[low]
        s = 2.0 * (xi - nodes[low]) / h - 1.0
        p_previous, p_current = 0.0, 1.0        # P_(k-1), P_k and their derivatives in s
        d_previous, d_current = 0.0, 0.0
        u, du = 0.0, 0.0
        for n in range(terms):
            u += coefficients[low, n] * p_current
            du += coefficients[low, n] * d_current
            p_next = ((2 * n + 1) * s * p_current - n * p_previous) / (n + 1)
            d_next = d_previous + (2 * n + 1) * p_current        # P'_(n+1) = P'_(n-1) + (2n + 1) P_n
            p_previous, p_current = p_current, p_next
            d_previous, d_current = d_current, d_next
        out_u[k] = u
        out_du[k] = du * 2.0 / h


def evaluate(coefficients, nodes, points) -> tuple[np.ndarray, np.ndarray]:
    """(u, du/dxi) at ``points`` (clipped to the mesh) of the element polynomials ``coefficients``
    on the mesh ``nodes`` (``LayerSpace.nodes``)."""
    points = np.ascontiguousarray(np.atleast_1d(np.asarray(points, dtype=float)))
    u, du = np.empty(points.size), np.empty(points.size)
    _evaluate(np.ascontiguousarray(coefficients, dtype=float), np.ascontiguousarray(nodes, dtype=float), points, u, du)
    return u, du
