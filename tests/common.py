"""Shared oracles for the tests: independent re-implementations, never the library's code."""

from __future__ import annotations

import os
import shutil
from math import comb

import numpy as np

__all__ = ["fcl_bvh", "cox_de_boor", "bernstein_eval", "bezier_end_derivatives", "normalized_jets",
           "pose_matrix_eq2", "translation", "quaternion_h", "rotation_bezier", "chromium",
           "polyline_poses"]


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


def translation(p0, p1):
    """Degree-1 Bezier translation from p0 to p1 on [0, 1]: (breaks, control (1, 2, 4, 4))."""
    E = np.zeros((1, 2, 4, 4))
    for j, p in enumerate((p0, p1)):
        E[0, j] = np.eye(4)
        E[0, j, 1:, 0] = p
    return np.array([0.0, 1.0]), E


def quaternion_h(q):
    """Weight-first 4x4 of the homogeneous quaternion q (scalar last): |q|^2 [[1,0],[0,R]],
    with R from scipy (independent of ratmotion's quaternion helpers)."""
    from scipy.spatial.transform import Rotation

    n2 = float(q @ q)
    m = np.zeros((4, 4))
    m[0, 0] = n2
    m[1:, 1:] = n2 * Rotation.from_quat(q / np.sqrt(n2)).as_matrix()
    return m


def rotation_bezier(q0, q1, shift=(0, 0, 0)):
    """Degree-2 rational rotation of the linear quaternion curve (1-t) q0 + t q1 (ASME 1998,
    eq. 11 through the polarization of H: B(a, b) = (H(a+b) - H(a) - H(b)) / 2), followed by
    a constant shift: (breaks, control (1, 3, 4, 4))."""
    q0, q1 = np.asarray(q0, float), np.asarray(q1, float)
    B = (quaternion_h(q0 + q1) - quaternion_h(q0) - quaternion_h(q1)) / 2
    E = np.stack([quaternion_h(q0), B, quaternion_h(q1)])
    E[:, 1:, 0] = E[:, 0, 0][:, None] * np.asarray(shift, float)  # w * shift: constant shift
    return np.array([0.0, 1.0]), E[None]


def chromium() -> str | None:
    """The Chromium binary: $RATMOTION_CHROMIUM, else chromium / chromium-browser on PATH."""
    env = os.environ.get("RATMOTION_CHROMIUM")
    if env:
        return env
    for name in ("chromium", "chromium-browser", "google-chrome"):
        found = shutil.which(name)
        if found:
            return found
    return None


def fcl_bvh(mesh):
    """A python-fcl BVHModel of a trimesh mesh's triangles, built from its raw arrays (the
    tests' independent fcl geometry)."""
    import fcl

    b = fcl.BVHModel()
    b.beginModel(len(mesh.faces), len(mesh.vertices))
    b.addSubModel(np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.int64))
    b.endModel()
    return b


def polyline_poses(path, radius, spacing):
    """Poses (m, 7) along every segment of a spatial polyline (k, 7) ``x, y, z, qx, qy, qz, qw``:
    straight positions and scipy's slerp, at most ``spacing`` apart in point displacement
    ``|dx| + radius * angle`` and at least two steps a segment, each segment's ends included
    (independent of the library's interpolation)."""
    from scipy.spatial.transform import Rotation, Slerp

    path = np.asarray(path, float)
    out = []
    for a, b in zip(path[:-1], path[1:]):
        rots = Rotation.from_quat([a[3:], b[3:]])
        angle = (rots[0].inv() * rots[1]).magnitude()
        n = max(2, int(np.ceil((np.linalg.norm(b[:3] - a[:3]) + radius * angle) / spacing)))
        s = np.linspace(0.0, 1.0, n + 1)
        out.append(np.column_stack([a[:3] + s[:, None] * (b[:3] - a[:3]),
                                    Slerp([0, 1], rots)(s).as_quat()]))
    return np.concatenate(out)
