"""Forward-mode derivatives with one direction: numbers that carry d/ds.

The constitutive relations are written once, as formulas, on ``Dual`` values;
their exact first derivative with respect to the chosen independent variable
(phi in the bulk theory, chi in the solver) comes out alongside. ``val`` and
``der`` may be floats or numpy arrays (vectorised over quadrature points).
"""

from __future__ import annotations

import numpy as np


class Dual:
    """A value ``val`` with its derivative ``der`` along one direction."""

    __slots__ = ("val", "der")
    __array_priority__ = 1000  # numpy scalars/arrays defer to Dual's operators

    def __init__(self, val, der=0.0):
        self.val = val
        self.der = der

    @staticmethod
    def lift(x) -> "Dual":
        return x if isinstance(x, Dual) else Dual(x, 0.0)

    def __add__(self, other):
        o = Dual.lift(other)
        return Dual(self.val + o.val, self.der + o.der)

    __radd__ = __add__

    def __sub__(self, other):
        o = Dual.lift(other)
        return Dual(self.val - o.val, self.der - o.der)

    def __rsub__(self, other):
        return Dual.lift(other) - self

    def __neg__(self):
        return Dual(-self.val, -self.der)

    def __mul__(self, other):
        o = Dual.lift(other)
        return Dual(self.val * o.val, self.der * o.val + self.val * o.der)

    __rmul__ = __mul__

    def __truediv__(self, other):
        o = Dual.lift(other)
        q = self.val / o.val
        return Dual(q, (self.der - q * o.der) / o.val)

    def __rtruediv__(self, other):
        return Dual.lift(other) / self

    def __pow__(self, n):
        if isinstance(n, Dual):
            raise TypeError("Dual ** Dual is not needed here")
        return Dual(self.val**n, n * self.val ** (n - 1) * self.der)

    def __repr__(self) -> str:
        return f"Dual({self.val!r}, {self.der!r})"


def sqrt(x):
    """Square root of a Dual or a plain number."""
    if isinstance(x, Dual):
        r = np.sqrt(x.val)
        return Dual(r, 0.5 * x.der / r)
    return np.sqrt(x)


def value(x):
    """The value of a Dual, or the number itself."""
    return x.val if isinstance(x, Dual) else x


def derivative(x):
    """The derivative carried by a Dual (0 for a plain number)."""
    return x.der if isinstance(x, Dual) else 0.0 * np.asarray(x)
