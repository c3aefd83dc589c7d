"""The truncated, renormalised Gaussian kernel (SCHEME.md, kernel).

    W(r) = (exp(-(r/h)^2) - C0) / C1   for r < delta = q h, else 0,
    C0 = exp(-q^2).

C1 normalises W to unit integral over its support. Exact values:

- 3D: C1 = pi^1.5 h^3 [erf(q) - (2q/sqrt(pi)) exp(-q^2)] - C0 (4/3) pi (q h)^3
- 2D: C1 = pi h^2 (1 - C0) - C0 pi (q h)^2

The paper prints C1 = pi^1.5 h^3 (1 - 10 C0), the 2D bracket with the 3D
prefactor (0.17 % too large in 3D): available as ``normalization="paper"``.

The gradient with respect to r_i is ``gradW_ij = F(r) r_ij`` with
``F(r) = -2 exp(-(r/h)^2) / (h^2 C1)``: no division by r is needed.
"""


import math

import numpy as np
import warp as wp


def normalization(h: float, q: float, dim: int = 3, mode: str = "exact") -> tuple[float, float]:
    """Return (C0, C1) for smoothing length h [m] and support ratio q = delta/h."""
    c0 = math.exp(-q * q)
    if mode == "paper":
        return c0, math.pi**1.5 * h**3 * (1.0 - 10.0 * c0)
    if dim == 3:
        bracket = math.erf(q) - 2.0 * q / math.sqrt(math.pi) * c0
        return c0, math.pi**1.5 * h**3 * bracket - c0 * 4.0 / 3.0 * math.pi * (q * h) ** 3
    if dim == 2:
        return c0, math.pi * h**2 * (1.0 - c0) - c0 * math.pi * (q * h) ** 2
    raise ValueError(f"dimension must be 2 or 3, got {dim}")


def w_numpy(r, h: float, q: float, dim: int = 3, mode: str = "exact"):
    """W(r) [1/m^dim] on NumPy arrays (tests, analysis)."""
    c0, c1 = normalization(h, q, dim, mode)
    r = np.asarray(r, dtype=float)
    return np.where(r < q * h, (np.exp(-(r / h) ** 2) - c0) / c1, 0.0)


def make_kernel_funcs(scalar):
    """Warp functions of the kernel in one scalar type.

    ``kernel_w(r2, inv_h2, c0, inv_c1)`` gives W and ``kernel_f(r2, inv_h2, inv_c1)``
    the factor F with gradW_ij = F r_ij; both take r^2 so no square root is spent.
    """
    S = scalar

    @wp.func
    def kernel_w(r2: S, inv_h2: S, c0: S, inv_c1: S):
        return (wp.exp(-r2 * inv_h2) - c0) * inv_c1

    @wp.func
    def kernel_f(r2: S, inv_h2: S, inv_c1: S):
        return S(-2.0) * inv_h2 * wp.exp(-r2 * inv_h2) * inv_c1

    return kernel_w, kernel_f
