"""The exact solitary wave of the Euler equations: its speed for a given amplitude (pure numpy).

The paper measures its speeds against c1 (KdV) and c2 (second order), two
truncations of the speed-amplitude law of the steady irrotational solitary
wave of the incompressible Euler equations, the flow the SPH scheme
approximates. This module computes that law itself, so a run's speeds can
also be set beside the equations it solves, not only beside a truncation.

Method (Clamond & Dutykh 2013, Comput. Fluids 84, 35-38; Babenko 1987): in
units g = H = 1 and the conformal variable xi of the fluid strip, the
surface elevation eta(xi) of the solitary wave of Froude number
F = c / sqrt(g H) solves Babenko's equation

    F^2 C(eta) - eta = C(eta^2) / 2 + eta C(eta),

with C the Fourier multiplier k coth(k) (1 at k = 0). It is solved
pseudo-spectrally on a periodic xi domain long enough for the tail, which
decays as exp(-kappa |xi|) with tan(kappa) = F^2 kappa, to fall to 1e-17,
by Petviashvili's iteration (exponent 2). The amplitude max(eta) = A/H is
held by rescaling each iterate, and F^2 follows from the wave's mass M and
potential energy V as F^2 = 1 + 3 V / M, the integral identity that
Clamond & Dutykh use for it. The converged wave is checked: the residual of
Babenko's equation must fall under ``RESIDUAL_TOL``, else ValueError.

Checks (tests/test_euler_soliton.py): small waves follow Grimshaw's
third-order law F^2 = 1 + a - a^2/20 - 3 a^3/70 (a = A/H) with an error
that scales as a^4, and F reaches the family's largest Froude number,
1.294, near a = 0.79 (Longuet-Higgins & Fenton 1974; the highest wave,
a = 0.833, is a little slower). At a = 0.25, F = 1.116258, 0.06 %
above c2 and 0.16 % under SGN's sqrt(1 + a); at a = 0.55, F = 1.233391,
0.31 % above c2 and 0.21 % under the third-order law.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

MAX_AMPLITUDE = 0.79
"""Largest A/H this computes: the iteration does not reach the highest wave (a = 0.8332)."""

RESIDUAL_TOL = 1e-9
"""Largest residual of Babenko's equation (units of H) a returned wave may have."""


def froude(a_h: float, *, modes: int | None = None, tol: float = 1e-13, max_iter: int = 5000) -> float:
    """F = c / sqrt(g H) of the Euler solitary wave of amplitude A/H = ``a_h``, 0 < a_h <= 0.79.

    ``modes``: Fourier modes (default 2048, 8192 from a_h = 0.7, where the
    crest sharpens); ``tol``: the change between iterates [H] that ends the
    iteration. Raises ValueError for an amplitude outside (0, 0.79] or a wave
    that did not converge.
    """
    a_h = float(a_h)
    if not 0.0 < a_h <= MAX_AMPLITUDE:
        raise ValueError(f"Euler solitary wave: A/H must lie in (0, {MAX_AMPLITUDE}] (got {a_h:g})")
    n = modes or (2048 if a_h < 0.7 else 8192)
    f2 = 1.0 + a_h - a_h**2 / 20.0 - 3.0 * a_h**3 / 70.0  # Grimshaw's third order, the first guess
    kappa = _tail_rate(f2)
    half = 17.0 * math.log(10.0) / kappa
    dxi = 2.0 * half / n
    xi = (np.arange(n) - n // 2 + 1) * dxi
    c_op = _c_operator(n, dxi)
    eta = a_h / np.cosh(0.5 * kappa * xi) ** 2
    for _ in range(max_iter):
        f2, new = _petviashvili_step(eta, c_op, a_h)
        change = float(np.max(np.abs(new - eta)))
        eta = new
        if change < tol:
            break
    residual = _residual(eta, c_op, f2)
    if not residual < RESIDUAL_TOL:
        raise ValueError(f"Euler solitary wave at A/H = {a_h:g}: Babenko residual {residual:.2e} "
                         f"after {max_iter} iterations (need < {RESIDUAL_TOL:g})")
    return math.sqrt(f2)


def speed(a_h, c0: float) -> np.ndarray:
    """c_E = F(A/H) c0 [m/s] of each amplitude in ``a_h`` (array-like A/H), ``c0`` = sqrt(g H) [m/s].

    NaN where A/H lies outside (0, 0.79] (no such steady wave, or one this does not reach).
    """
    a = np.asarray(a_h, dtype=float)
    return c0 * np.vectorize(_froude_cached, otypes=[float])(np.round(a, 7))


@lru_cache(maxsize=4096)
def _froude_cached(a_h: float) -> float:
    """:func:`froude` at A/H rounded to 1e-7 (F changes by under 1e-7 over that); NaN out of range."""
    return froude(a_h) if 0.0 < a_h <= MAX_AMPLITUDE else float("nan")


def _tail_rate(f2: float) -> float:
    """kappa in (0, pi/2) with sin(kappa) = F^2 kappa cos(kappa): the tail's decay rate in xi."""
    lo, hi = 1e-12, 0.5 * math.pi - 1e-12
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if math.sin(mid) > f2 * mid * math.cos(mid) else (mid, hi)
    return 0.5 * (lo + hi)


def _c_operator(n: int, dxi: float) -> np.ndarray:
    """The multiplier k coth(k) of the C operator on n modes of spacing dxi (1 at k = 0)."""
    k = 2.0 * np.pi * np.fft.fftfreq(n, d=dxi)
    out = np.ones(n)
    nonzero = k != 0.0
    out[nonzero] = k[nonzero] / np.tanh(k[nonzero])
    return out


def _petviashvili_step(eta: np.ndarray, c_op: np.ndarray, a_h: float) -> tuple[float, np.ndarray]:
    """(F^2, the next iterate scaled to max = a_h) of Babenko's equation from ``eta``."""
    eta_hat = np.fft.fft(eta)
    c_eta = np.fft.ifft(c_op * eta_hat).real
    mass = np.sum(eta * (1.0 + c_eta))
    potential = 0.5 * np.sum((1.0 + c_eta) * eta**2)
    f2 = 1.0 + 3.0 * potential / mass
    linear = f2 * c_op - 1.0
    nonlinear_hat = 0.5 * c_op * np.fft.fft(eta**2) + np.fft.fft(eta * c_eta)
    weight = (np.vdot(eta_hat, linear * eta_hat) / np.vdot(eta_hat, nonlinear_hat)).real ** 2
    new = np.fft.ifft(weight * nonlinear_hat / linear).real
    return f2, new * (a_h / new.max())


def _residual(eta: np.ndarray, c_op: np.ndarray, f2: float) -> float:
    """max |F^2 C(eta) - eta - C(eta^2)/2 - eta C(eta)| [H]."""
    eta_hat = np.fft.fft(eta)
    c_eta = np.fft.ifft(c_op * eta_hat).real
    lhs = np.fft.ifft(f2 * c_op * eta_hat - 0.5 * c_op * np.fft.fft(eta**2)).real
    return float(np.max(np.abs(lhs - eta - eta * c_eta)))
