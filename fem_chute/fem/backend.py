"""Which implementation evaluates the discrete equations.

* ``"compiled"`` (the default): the numba kernels of ``fem.kernels`` and ``physics.compiled``
  evaluate residual, exact Jacobian (banded, ``fem.banded``) and d/dM in one pass per state,
  and Newton solves with a banded LU (``solvers.banded``);
* ``"reference"``: the Dual-number coefficients of ``physics`` and the numpy forms of
  ``fem.forms`` with sparse Jacobians - the definition the compiled path is tested against.

Both give the same results to rounding. An equations object takes its backend when it is
created (``LayerEquations(space, parameters, backend=...)``, carried on by ``with_parameters``
and ``with_space``); the default is the innermost ``use_backend`` block, else the environment
variable ``FEM_CHUTE_BACKEND``, else ``"compiled"``. A material whose pair function has no
``scalar_forms`` (``physics.pair``) is evaluated by the reference path whatever is asked.

Nothing here imports numba: the compiled modules are imported on the first compiled
evaluation, so commands that evaluate no equations (``fem-chute bulk``, closed-form h_stop)
never load it. A command that solves one scene in a new process (``fem-chute solve``, ``export``)
takes :func:`one_shot_backend`: numba's start-up (about 0.5 s of import and target setup, then
the kernels loaded from the cache) costs more than the whole solve on the reference path.
"""

from __future__ import annotations

import contextlib
import contextvars
import os

from ..errors import InvalidInputError

BACKENDS = ("compiled", "reference")

_ACTIVE: contextvars.ContextVar[str | None] = contextvars.ContextVar("fem_chute_backend", default=None)


def check_backend(name) -> str:
    if name not in BACKENDS:
        raise InvalidInputError(f"backend must be one of {', '.join(BACKENDS)}, got {name!r}")
    return name


def default_backend() -> str:
    """The backend new equations objects take: the innermost ``use_backend``, else
    $FEM_CHUTE_BACKEND, else 'compiled'."""
    active = _ACTIVE.get()
    if active is not None:
        return active
    return check_backend(os.environ.get("FEM_CHUTE_BACKEND", "compiled"))


@contextlib.contextmanager
def use_backend(name: str):
    """Create equations objects with backend ``name`` inside the block (``solve`` included)."""
    token = _ACTIVE.set(check_backend(name))
    try:
        yield name
    finally:
        _ACTIVE.reset(token)


def one_shot_backend() -> str:
    """The backend of a one-scene command in a fresh process: $FEM_CHUTE_BACKEND if set, else
    'reference'. Measured (``validation/results/benchmark_solve.md``): ``solve(Scene())`` as the first
    solve of a process takes about 25 ms on the reference path against 0.3-0.6 s compiled (numba's
    import and the cached kernels' loading), and 2-5 ms per solve once loaded."""
    return check_backend(os.environ.get("FEM_CHUTE_BACKEND", "reference"))


def is_compiled(backend: str, material) -> bool:
    """Whether equations with this backend evaluate ``material`` by the compiled kernels."""
    return check_backend(backend) == "compiled" and callable(getattr(material.pair, "scalar_forms", None))
