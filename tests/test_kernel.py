"""Kernel normalisation and gradient (SCHEME.md, kernel)."""

import math

import numpy as np

from distsph.kernel import normalization, w_numpy


def test_kernel_integrates_to_one_3d_and_2d():
    h, q = 0.004, 3.0
    delta = q * h
    nodes, weights = np.polynomial.legendre.leggauss(200)  # exact far beyond 1e-12 for this smooth integrand
    r = 0.5 * delta * (nodes + 1)
    wts = 0.5 * delta * weights
    i3 = np.sum(wts * 4 * math.pi * r * r * w_numpy(r, h, q, 3))
    i2 = np.sum(wts * 2 * math.pi * r * w_numpy(r, h, q, 2))
    assert abs(i3 - 1) < 1e-6
    assert abs(i2 - 1) < 1e-6


def test_paper_constant_is_the_2d_bracket_and_too_large_in_3d():
    h, q = 0.01, 3.0
    _, exact = normalization(h, q, 3, "exact")
    _, paper = normalization(h, q, 3, "paper")
    assert 1.0015 < paper / exact < 1.0019  # SCHEME.md: 0.17 % larger


def test_gradient_matches_finite_difference(wp):
    from distsph.kernel import make_kernel_funcs

    h, q = 0.004, 3.0
    c0, c1 = normalization(h, q, 3)
    _, kernel_f = make_kernel_funcs(wp.float64)

    @wp.kernel
    def grad(r: wp.array(dtype=wp.vec3d), out: wp.array(dtype=wp.vec3d), inv_h2: wp.float64, inv_c1: wp.float64):
        i = wp.tid()
        out[i] = kernel_f(wp.dot(r[i], r[i]), inv_h2, inv_c1) * r[i]

    rng = np.random.default_rng(1)
    r = rng.uniform(-0.007, 0.007, size=(50, 3))
    out = wp.zeros(50, dtype=wp.vec3d)
    wp.launch(grad, 50, inputs=[wp.array(r, dtype=wp.vec3d), out, 1 / h**2, 1 / c1])
    eps = 1e-7
    fd = np.stack([(w_numpy(np.linalg.norm(r + eps * e, axis=1), h, q) - w_numpy(np.linalg.norm(r - eps * e, axis=1), h, q))
                   / (2 * eps) for e in np.eye(3)], axis=1)
    np.testing.assert_allclose(out.numpy(), fd, rtol=1e-6, atol=1e-6 * np.abs(fd).max())
