"""A solved nearby scene as the start of a solve (``solve(scene, start=...)``, route 1 of ``routes``).

``start_guess`` turns the nearby solution into unknowns of the scene on the solution's own final
mesh, which one small step away is already adapted to the scene, so that Newton converges in a
few iterations and the adaptive loop usually ends after one cycle. A chain of such solves (a
sweep) would carry every refinement along, the adaptive loop only refining: ``coarsened`` merges
neighbouring elements where one represents the solution well (``element_change``, which the
adaptive loop's indicator shares). ``continues_from`` says whether a continuation in h and the
base's homotopy parameter can reach the scene from the start (same material, inclination and
other base parameters).
"""

from __future__ import annotations

import numpy as np

from ..fem.mesh import layer_mesh
from ..fem.space import LayerSpace
from .layer_setup import LayerSetup, equations_for

#: a start's mesh with more than this many times the elements of the scene's first mesh is coarsened
#: (the adaptive loop typically adds a half to the first mesh; a coarsening test costs a transfer)
COARSEN_ABOVE = 2.0
#: a start's mesh with at most this many times the elements of the scene's first mesh is not used:
#: the start's solution is carried to the scene's own first mesh
NO_FINER = 1.1


def start_guess(start, s: LayerSetup, first: LayerSpace):
    """A solved nearby scene (a LayerSolution) as unknowns of this scene's formulation and of the
    degree of its first space ``first``, on the start's own final mesh - coarsened where that has
    more than COARSEN_ABOVE times the elements of ``first`` (``coarsened``), replaced by ``first``
    where it has at most NO_FINER times as many: (the scene's equations there, x). Exact from the start's ``dofs`` (carried to this degree if it differs); a solution
    without them, or of the other formulation, is interpolated from its profiles."""
    nodes = np.sort(start.mesh_nodes) / start.M
    nodes[0], nodes[-1] = 0.0, 1.0
    mesh, order = layer_mesh(nodes), first.order
    eq = equations_for(LayerSpace(mesh, order), s)
    if start.dofs is not None and start.formulation == s.scene.formulation:
        x = (np.array(start.dofs, dtype=float) if start.order == order else
             equations_for(LayerSpace(mesh, start.order), s).transfer_to(start.dofs, eq.space))
    else:
        P = start.profiles
        by_m = np.argsort(P.m)
        xi_p, chi_p, T_p = P.m[by_m] / start.M, P.chi[by_m], P.T[by_m]
        chi_0 = s.scene.material.pair.chi_0
        x = eq.from_fields(lambda xi: np.interp(xi, np.append(0.0, xi_p), np.append(chi_0 * (1 + 1e-9), chi_p)),
                           lambda xi: np.interp(xi, xi_p, T_p))
    if eq.space.n_elements > COARSEN_ABOVE * first.n_elements:
        return coarsened(eq, x, s.scene.rtol)
    if eq.space.n_elements <= NO_FINER * first.n_elements:
        # no finer than the scene's own first mesh, which follows the scene's scales: the start's
        # mesh carries no refinement worth keeping (e_n 0.978 -> 0.980 on the neighbour's unrefined
        # 15 elements took 5 adaptive cycles where the scene's own 16 needed one)
        target = equations_for(first, s)
        return target, eq.transfer_to(x, first)
    return eq, x


#: pairs of neighbouring elements are merged where the merged element represents the solution to
#: within this fraction of the tolerance (relative change of T and chi at Gauss points)
COARSENING = 0.1
#: passes of pairwise merging (each at most halves the elements)
COARSENING_PASSES = 3


def coarsened(equations, x, rtol: float):
    """(equations, x) on a mesh with neighbouring elements merged where one element of the same
    degree represents x there to within COARSENING rtol (the L2 projection onto the merged
    element, compared at its Gauss points), repeated COARSENING_PASSES times.

    A chain of solves from neighbours (a sweep) inherits each mesh from the previous solution,
    and the adaptive loop only refines: without this a mesh refined where one scene needed it
    (near h_stop, or on a route's union mesh: 245 elements against 62-114 further on) would be
    carried along the whole chain."""
    for _ in range(COARSENING_PASSES):
        nodes = equations.space.nodes
        if nodes.size < 4:
            break
        pairs = np.append(nodes[::2], nodes[-1]) if (nodes.size - 1) % 2 else nodes[::2]
        trial = equations.with_space(LayerSpace(layer_mesh(np.unique(pairs)), equations.space.order))
        x_trial = equations.transfer_to(x, trial.space)
        change = element_change(equations, x, trial, x_trial, trial.space)
        merge = change <= COARSENING * rtol
        if not merge.any():
            break
        keep = [trial.space.nodes[:1]]
        for k, merged in enumerate(merge):
            left, right = trial.space.nodes[k], trial.space.nodes[k + 1]
            inside = nodes[(nodes > left) & (nodes < right)]
            keep.append(np.array([right]) if merged else np.append(inside, right))
        space = LayerSpace(layer_mesh(np.concatenate(keep)), equations.space.order)
        if space.n_elements == equations.space.n_elements:
            break
        x, equations = equations.transfer_to(x, space), equations.with_space(space)
    return equations, x


def element_change(fine, x_fine, coarse, x_coarse, space) -> np.ndarray:
    """Per element of ``space``: max |T_f - T_c|/|T_f| + |chi_f - chi_c|/|chi_f| at its Gauss points
    (the adaptive loop's indicator, ``layer.element_indicator``, of two representations)."""
    gauss = (np.polynomial.legendre.leggauss(space.order + 2)[0] + 1.0) / 2.0
    nodes = space.nodes
    points = (nodes[:-1, None] + np.diff(nodes)[:, None] * gauss[None, :]).ravel()
    chi_f, T_f = fine.fields_at(points, x_fine)
    chi_c, T_c = coarse.fields_at(points, x_coarse)
    local = np.abs(T_f - T_c) / np.abs(T_f) + np.abs(chi_f - chi_c) / np.abs(chi_f)
    return local.reshape(-1, gauss.size).max(axis=1)


def continues_from(start, s: LayerSetup) -> bool:
    """Can a continuation in h and the base's homotopy parameter reach the scene from ``start``:
    the same material, inclination and other base parameters?"""
    base, start_base = s.base, start.scene.base_condition
    homotopy = base.homotopy.name if base.homotopy else None
    return (start.scene.material == s.scene.material and abs(start.theta_deg - s.state.theta_deg) <= 1e-9 *
            s.state.theta_deg and all(v == getattr(start_base, k) for k, v in base.parameters().items()
                                      if k != homotopy))
