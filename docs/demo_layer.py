# # Dense granular flow down an incline: the complete model by finite elements
#
# This demo solves the kinetic theory of Kumaran (J. Fluid Mech. 2008) for one layer, step by
# step, with the pieces `fem_chute.solvers.layer.solve` is made of: the weak forms, the mesh,
# Newton's method and the adaptive refinement, then the export. Run it from the repository root,
#
#     python docs/demo_layer.py [OUTPUT_DIR]
#
# Units: particle mass, diameter d and gravity g are 1.
#
# ## The equations
#
# The layer is posed on the overburden m (the mass above a level: 0 at the free surface, M at
# the base) in xi = m/M. The momentum balance integrates to P = F(chi) T = c m with
# c = 6 cos(theta)/pi, and the energy balance is a diffusion equation for the temperature:
#
#     momentum   F(chi) T - c M xi = 0
#     energy     (a T')'/M^2 + b = 0,   a = K_phi phi T^(1/2),  b = S T^(3/2)/phi
#     base       -a dT/dm = q           (q: the energy flux into the wall, Robin: beta K_phi T^(3/2))
#
# With test functions q_, v, the weak forms are
#
#     R_mom(q_) = int (F T - c M xi) q_ dxi
#     R_en(v)   = int (a T' v'/M^2 - b v) dxi + (q/M) v(1)
#
# `fem_chute.fem.forms` writes each as the integrand coefficients of a scikit-fem form, and
# the base condition (`fem_chute.physics.base`) supplies q.

import sys
import tempfile
from pathlib import Path

import numpy as np

from fem_chute.fem.forms import assemble_with_scikit_fem, energy_residual, momentum_residual, point_coefficients
from fem_chute.fem.mesh import first_resolutions, initial_mesh, subdivide
from fem_chute.fem.space import LayerSpace
from fem_chute.io.export import ProfileData, export
from fem_chute.scene import Scene
from fem_chute.solvers.layer import ESTIMATE_STEP, element_indicator, refinement_pieces, scalars, solve
from fem_chute.solvers.layer_setup import asymptotic_guess, equations_for, setup
from fem_chute.solvers.newton import newton

# ## The scene
#
# Partially rough spheres with e_n = 0.7 on a plane where the bulk volume fraction is
# phi_o = 0.6, a layer h = M/phi_o = 100 d deep on a dissipative base, beta d = 1. `setup`
# finds the bulk state (3.11), checks that a steady flow can exist (a bottom boundary layer,
# h above the h_stop of the linear limit) and sets the lengths the mesh must resolve.

scene = Scene(e_n=0.7, phi_o=0.6, h=100.0, beta=1.0, rtol=1e-6, order=3)
s = setup(scene)
print(f"bulk state: theta = {s.state.theta_deg:.4f} deg, chi_o = {s.state.chi_o:.4f}; "
      f"h_stop = {s.h_stop:.4f} d; base: {s.base.describe()}")

# ## The mesh and the space
#
# Elements graded geometrically from the free-surface density drop, the top and bottom
# conduction layers and the base length phi_o/|beta|, at the resolution the a-priori error
# model predicts for rtol (finer at the base); hierarchical elements of degree 3 for chi and T.

resolution, base_resolution = first_resolutions(scene.rtol, scene.order)
mesh = initial_mesh(s.scales, resolution=resolution, base_resolution=base_resolution)
space = LayerSpace(mesh, scene.order)
equations = equations_for(space, s)
print(f"initial mesh: {space.n_elements} elements of degree {space.order}, {equations.n_unknowns} unknowns")

# ## The weak forms, assembled by scikit-fem
#
# The solver assembles from precomputed quadrature tables; scikit-fem's `LinearForm` assembles
# the same integrands. At the asymptotic first guess (the corrected composite (5.13)):

x = asymptotic_guess(equations, s, s.mass)
p, basis, N, base = equations.parameters, space.basis, space.N, space.base_dof
chi, T = equations.split(x)
T_field = basis.interpolate(T)
chi_q, T_q, dT_q = np.asarray(basis.interpolate(chi)), np.asarray(T_field), T_field.grad[0]
coefficients = point_coefficients(p.material, p.tan_theta, chi_q, T_q)
load = p.c * p.mass * basis.mapping.F(basis.X)[0]
r_mom = assemble_with_scikit_fem(basis, momentum_residual(coefficients.F, T_q, load, 0.0))
r_en = assemble_with_scikit_fem(basis, energy_residual(coefficients.a, coefficients.b, dT_q, p.mass, 0.0))
r_en[base] += float(p.base.flux(equations.base_state(x)).val) / p.mass       # the base condition's (q/M) v(1)
r = equations.residual(x)
agreement = max(np.abs(r_mom - r[:N]).max() / np.abs(r_mom).max(), np.abs(r_en - r[N:]).max() / np.abs(r_en).max())
print(f"scikit-fem assembly vs the solver's: {agreement:.1e} (relative)")

# ## Newton's method
#
# Damped Newton with the exact Jacobian (the coefficients' derivatives come from dual numbers):
# the residual falls quadratically.

result = newton(equations, x)
print("Newton residual norms:", ", ".join(f"{r:.1e}" for r in result.residual_norms))
x = result.x

# ## Adaptivity
#
# Each cycle solves again with degree p + 1 on the same mesh, from the degree-p solution (carried
# there exactly): the first Newton step leaves an error of the square of the estimate, so Newton
# stops once its step is below ESTIMATE_STEP. The difference of the reported scalars estimates the
# degree-p error, and where it is above rtol each element is cut into as many pieces as its
# indicator max |dT|/T + |dchi|/chi predicts it needs (order p + 1).

for cycle in range(10):
    richer = equations.with_space(LayerSpace(space.mesh, space.order + 1))
    x_r = newton(richer, equations.transfer_to(x, richer.space), xtol=ESTIMATE_STEP).x
    q, q_r = scalars(equations, x, scene.quantities), scalars(richer, x_r, scene.quantities)
    worst = max(abs(q_r[k] - q[k]) / abs(q[k]) for k in q)
    print(f"cycle {cycle}: {space.n_elements} elements, T_base = {q['T_base']:.10f}, largest relative "
          f"estimate {worst:.1e}")
    if worst <= scene.rtol:
        break
    pieces = refinement_pieces(element_indicator(equations, x, richer, x_r), worst / scene.rtol, space.order)
    space = LayerSpace(subdivide(space.mesh, pieces), space.order)
    equations = equations.with_space(space)
    x = newton(equations, richer.transfer_to(x_r, space)).x

# ## The same in one call
#
# `solve` runs these stages (with fallback routes where Newton from the asymptotics fails),
# verifies the result (residuals, positivity, mass and energy balance) and packages the
# profiles and scalars with their error estimates.

solution = solve(scene)
print(f"solve(): T_base = {solution.T_base:.10f} +- {solution.error_estimate.values['T_base']:.1e}, "
      f"flow rate {solution.flow_rate:.6g}, energy balance {solution.verification['energy_balance']:.1e}")
assert abs(solution.T_base - q["T_base"]) <= 10 * scene.rtol * solution.T_base

# ## Export
#
# Every profile field, from the base upwards, to VTU and XDMF (ParaView, meshio), CSV and JSON.

outdir = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp(prefix="fem_chute_demo_"))
files = export(ProfileData.from_solution(solution), outdir)
print("wrote", ", ".join(str(path) for path in files.values()))
