"""Write the example meshes of this folder with meshio (run from the repository root:
``python3 meshes/make_meshes.py``).

Every mesh is a 1D line mesh in the normalised overburden xi = m/M in [0, 1]
(xi = 0 at the free surface, 1 at the base), stored with 3-component points
(xi, 0, 0) and ``line`` cells; ``fem_chute.fem.mesh.read_mesh`` scales the
nodes onto [0, M] of the scene being solved.
"""

from pathlib import Path

import meshio
import numpy as np

from fem_chute.fem.mesh import graded_nodes
from fem_chute.scene import Scene
from fem_chute.solvers.layer_setup import setup

HERE = Path(__file__).resolve().parent


def line_mesh(xi: np.ndarray, cell_data: dict | None = None) -> meshio.Mesh:
    xi = np.sort(np.asarray(xi, dtype=float))
    points = np.column_stack([xi, np.zeros_like(xi), np.zeros_like(xi)])
    cells = np.column_stack([np.arange(xi.size - 1), np.arange(1, xi.size)])
    return meshio.Mesh(points, [("line", cells)], cell_data=cell_data)


def main() -> None:
    # uniform: the plainest start; adaptivity does the rest
    meshio.write(HERE / "uniform_32.vtu", line_mesh(np.linspace(0.0, 1.0, 33)))
    # Chebyshev-Gauss-Lobatto points, the 100 collocation points of the paper's section 7,
    # clustered at both ends like the boundary layers (gmsh 2.2 format)
    chebyshev = 0.5 * (1.0 - np.cos(np.pi * np.arange(100) / 99))
    tags = {name: [np.ones(chebyshev.size - 1, dtype=int)] for name in ("gmsh:physical", "gmsh:geometrical")}
    meshio.write(HERE / "chebyshev_100.msh", line_mesh(chebyshev, tags), file_format="gmsh22", binary=False)
    # the graded mesh fem_chute builds for the default scene, normalised (XDMF, data as XML text)
    s = setup(Scene())
    meshio.write(HERE / "graded_default.xdmf", line_mesh(graded_nodes(s.scales) / s.mass), data_format="XML")


if __name__ == "__main__":
    main()
