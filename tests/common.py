"""Shared oracles for the tests: independent re-implementations, never the library's code."""

from __future__ import annotations

from math import comb

import numpy as np

__all__ = ["cox_de_boor", "bernstein_eval", "bezier_end_derivatives", "normalized_jets",
           "pose_matrix_eq2"]


def cox_de_boor(knots, coeffs, degree, t):
    """Naive Cox-de Boor recursion, right-continuous, last span closed."""
    u = np.asarray(knots, float)
    c = np.asarray(coeffs, float)
    t = np.atleast_1d(np.asarray(t, float))
    n = len(u) - degree - 1
    a, b = u[degree], u[n]
    out = []
    for x in t:
        N = np.zeros(len(u) - 1)
        for i in range(len(u) - 1):
            # right-continuous inside the domain; at its right end b the left limit
            if (u[i] <= x < u[i + 1]) if x < b else (u[i] < x <= u[i + 1]):
                N[i] = 1.0
        for p in range(1, degree + 1):
            M = np.zeros(len(u) - 1 - p)
            for i in range(len(M)):
                left = 0.0 if u[i + p] == u[i] else (x - u[i]) / (u[i + p] - u[i]) * N[i]
                right = 0.0 if u[i + p + 1] == u[i + 1] else (u[i + p + 1] - x) / (u[i + p + 1] - u[i + 1]) * N[i + 1]
                M[i] = left + right
            N = M
        out.append(np.tensordot(N[:n], c, axes=1))
    return np.array(out)


def bernstein_eval(ctrl, s):
    """Bezier curve with control points ctrl (k+1, ...) at local parameters s (m,)."""
    ctrl = np.asarray(ctrl, float)
    k = ctrl.shape[0] - 1
    s = np.asarray(s, float)
    B = np.stack([comb(k, i) * s**i * (1 - s) ** (k - i) for i in range(k + 1)], axis=-1)
    return np.tensordot(B, ctrl, axes=1)


def bezier_end_derivatives(ctrl, h, end):
    """Value, first and second derivative of a Bezier curve at its start (end=0) or end (end=1)
    from the control-point difference formulas; h is the span length."""
    P = np.asarray(ctrl, float)
    k = P.shape[0] - 1
    if end == 0:
        return P[0], k * (P[1] - P[0]) / h, k * (k - 1) * (P[2] - 2 * P[1] + P[0]) / h**2
    return P[k], k * (P[k] - P[k - 1]) / h, k * (k - 1) * (P[k] - 2 * P[k - 1] + P[k - 2]) / h**2


def normalized_jets(M, M1, M2):
    """N = M / w and its first two derivatives by the quotient rule (w = M[0, 0])."""
    w, w1, w2 = M[..., 0, 0], M1[..., 0, 0], M2[..., 0, 0]
    N = M / w
    N1 = (M1 - N * w1) / w
    N2 = (M2 - 2 * N1 * w1 - N * w2) / w
    return N, N1, N2


def pose_matrix_eq2(x, y, phi, u0=1.0):
    """Wagner eq. 2 with u1 = u0 x, u2 = u0 y."""
    c, s = np.cos(phi), np.sin(phi)
    return np.array([[u0, 0, 0], [u0 * x, u0 * c, -u0 * s], [u0 * y, u0 * s, u0 * c]])
