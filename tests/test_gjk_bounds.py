"""Tests of the vectorized GJK bounds and the two-level verdict loop of the 3-D certified
check (``separation3d.pair_lower_bounds`` with its simplex,
``certify3d._verdict_loop`` look-ahead, grandchildren splits, inherited stretch bounds and
``ExactScene.first_hit``), against independent oracles.

Oracles (none uses the library's support functions, hulls or evaluation):

- an exact construction for ``pair_lower_bounds``: the hull lies in the half-space
  ``n . x >= s + g`` beyond a support plane ``n . x = s`` of the obstacle part, with a vertex
  ``p0 = q + g n`` over a support point ``q`` computed in closed form, so the distance is
  exactly ``g`` (``g >= 0``), 0 when ``p0`` lies inside the part (closed-form membership), and
  never more than ``|p0 - q|``;
- support functions of the bodies (box, sphere, capsule, cylinder, mesh vertices), exact for
  ANY affine placement ``A``: the lowest point of ``A body + d`` along ``n`` is
  ``n . d - h_body(-A^T n)``; a plane, a thin plate and the ceiling of a hollow mesh box are
  then at known signed distances over the whole motion, evaluated at dense times by an
  independent Bernstein evaluation of the control matrices as given;
- closed-form distances of rounded obstacles (sphere, capsule, cylinder) to sphere, capsule
  and box bodies under a rotating rational motion given to the check as a degree-4 product
  of a degree-2 translation and a degree-2 rotation (the oracle evaluates the two factors);
- dense sampling with manifold3d booleans and circumscribed-mesh witnesses of
  ``tests/test_certify3d.py`` for random cluttered / hollow / torus scenes.

From every oracle: ``free`` never when some evaluated time is within the clearance; a
``collision`` witness is within the clearance at ``t_hit``; ``t_free`` is never after a located
contact; ``min_distance`` of ``free`` is at most the smallest evaluated distance.

The case ``unit_rows`` guards against (a regression test): without it,
GJK's point ``v`` of a pair with tiny coordinates (``|v| < 1e-154``, so ``v . v`` underflows)
gives a direction ``u = v / max(|v|, 1e-300)`` far from unit length, and the rounding radius of
a sphere or capsule part is added as for a unit direction: ``L(u) = |u| (...) - r`` is
~1e135.  ``certify_spatial`` reaches it when the scene's frame puts a sphere's support point at
the origin: a false ``free`` with a clearance, where plain Gilbert
steps (stopping at ``|v| = 0``) answer ``collision``.
"""

from __future__ import annotations

from math import comb

import numpy as np
import trimesh
from hypothesis import example, given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize_scalar
from scipy.spatial import ConvexHull
from scipy.spatial.transform import Rotation

import common
import test_certify3d as c3
from ratmotion.geometry.certify3d import certify_spatial
from ratmotion.geometry.convex_parts import ObstacleField
from ratmotion.geometry.separation3d import hull_dop_maxima, pair_lower_bounds, part_dop_minima
from ratmotion.geometry.solids import solid_from_mesh, solid_from_primitive


def _unit(v):
    return v / np.linalg.norm(v)


def _bernstein(C, t):
    """The Bezier curve of control values C (k+1, ...) at t (independent of ratmotion)."""
    k = len(C) - 1
    B = np.array([comb(k, j) * t**j * (1 - t) ** (k - j) for j in range(k + 1)])
    return np.tensordot(B, C, axes=1)


def _refine_min(f, ts, vals):
    """A time near the grid minimum of f where f is no larger (bounded scalar search)."""
    i = int(np.argmin(vals))
    r = minimize_scalar(f, bounds=(ts[max(i - 1, 0)], ts[min(i + 1, len(ts) - 1)]), method="bounded",
                        options={"xatol": 1e-14})
    return float(r.x) if f(r.x) <= vals[i] else float(ts[i])


def _judge(cert, dist, clearance, tolerance, tol, n=4001):
    """The certificate against the signed distance function ``dist`` of the motion on [0, 1]
    (exact at every time it is evaluated): returns the list of violations."""
    ts = np.linspace(0, 1, n)
    ds = np.array([dist(t) for t in ts])
    ts = np.sort(np.r_[ts, _refine_min(dist, ts, ds)])
    ds = np.array([dist(t) for t in ts])
    bad = []
    close = np.flatnonzero(ds <= clearance - tol)
    t_c = None  # a time within the clearance (the first contact is no later)
    if len(close):
        j = int(close[0])
        a, b = (ts[j - 1], ts[j]) if j else (0.0, 0.0)
        for _ in range(60 if j else 0):
            m = 0.5 * (a + b)
            a, b = (a, m) if dist(m) <= clearance - tol else (m, b)
        t_c = b
    if t_c is not None and cert.verdict == "free":
        bad.append(f"free, but the distance at t = {t_c} is {dist(t_c):.3e} <= {clearance}")
    if cert.verdict == "collision":
        if not dist(cert.t_hit) <= clearance + tol:
            bad.append(f"witness t_hit = {cert.t_hit} is {dist(cert.t_hit):.3e} away (> {clearance})")
        lo = 0.0 if cert.t_free is None else cert.t_free
        if not (0.0 <= lo <= cert.t_hit <= 1.0 and cert.t_hit - lo <= tolerance + 1e-15):
            bad.append(f"t_free {cert.t_free}, t_hit {cert.t_hit}")
    if t_c is not None and cert.verdict != "free" and cert.t_free is not None and cert.t_free > t_c + 1e-15:
        bad.append(f"t_free {cert.t_free} after a contact at {t_c}")
    if cert.verdict == "free" and not cert.min_distance <= ds.min() + tol:
        bad.append(f"min_distance {cert.min_distance} > a distance {ds.min()} of the motion")
    return bad


# ---------------------------------------------------------------------------------------------
# pair_lower_bounds against an exact construction


def _part(kind, rng, S, c):
    """An obstacle and its closed-form description (frame, sizes or vertices)."""
    R = Rotation.random(random_state=rng)
    pose = np.r_[c, R.as_quat()]
    g = dict(R=R.as_matrix(), c=c)
    if kind == "box":
        e = rng.uniform(0.05, 2.0, 3) * S
        if rng.random() < 0.2:
            e[rng.integers(3)] *= 1e-4  # a plate
        return solid_from_primitive("box", extents=e, pose=pose), dict(g, e=e / 2)
    if kind == "sphere":
        r = rng.uniform(0.01, 1.0) * S
        return solid_from_primitive("sphere", radius=r, pose=pose), dict(g, r=r)
    if kind in ("capsule", "cylinder"):
        r, h = rng.uniform(0.01, 0.6) * S, rng.uniform(0.01, 2.0) * S
        if rng.random() < 0.2:
            r *= 1e-3  # a needle
        return solid_from_primitive(kind, radius=r, height=h, pose=pose), dict(g, r=r, h=h / 2)
    P = rng.normal(size=(int(rng.integers(4, 30)), 3)) * S
    if rng.random() < 0.3:
        P[:, 2] *= 1e-3  # nearly flat
    m = trimesh.convex.convex_hull(P + c)
    return solid_from_mesh(m), dict(V=np.asarray(m.vertices, float))


def _support_point(kind, g, n, rng):
    """A point q of the part with n . q maximal (closed forms; on a face or an edge when n is
    normal to one, chosen at random there)."""
    if kind == "mesh":
        return g["V"][np.argmax(g["V"] @ n)]
    R, c = g["R"], g["c"]
    if kind == "box":
        nl = R.T @ n
        q = np.sign(nl) * g["e"]
        flat = np.abs(nl) < 1e-15
        q[flat] = rng.uniform(-1, 1, flat.sum()) * g["e"][flat]
        return c + R @ q
    if kind == "sphere":
        return c + g["r"] * n
    a, r, h = R[:, 2], g["r"], g["h"]
    na = n @ a
    z = np.sign(na) * h if abs(na) > 1e-15 else rng.uniform(-h, h)
    if kind == "capsule":
        return c + z * a + r * n
    rad = n - na * a
    if np.linalg.norm(rad) > 1e-15:
        return c + z * a + r * _unit(rad)
    return c + z * a + rng.uniform(0, r) * _unit(np.cross(a, rng.normal(size=3)))  # on the cap


def _inside(kind, g, x):
    if kind == "mesh":
        H = ConvexHull(g["V"])
        return bool(np.all(H.equations[:, :3] @ x + H.equations[:, 3] <= 0))
    y = g["R"].T @ (x - g["c"])
    if kind == "box":
        return bool(np.all(np.abs(y) <= g["e"]))
    if kind == "sphere":
        return bool(np.linalg.norm(y) <= g["r"])
    if kind == "capsule":
        return bool(np.linalg.norm(y - [0, 0, np.clip(y[2], -g["h"], g["h"])]) <= g["r"])
    return bool(np.hypot(y[0], y[1]) <= g["r"] and abs(y[2]) <= g["h"])


def _bound_case(rng):
    """One (part, hull) pair with its exact distance facts; returns the violations."""
    S = float(10.0 ** rng.choice([-4, -1, 0, 0, 1, 4]))
    c = rng.normal(size=3) * S * (10 ** rng.uniform(0, 3) if rng.random() < 0.3 else 1)
    kind = str(rng.choice(["box", "sphere", "capsule", "cylinder", "mesh"]))
    ob, g = _part(kind, rng, S, c)
    mode = str(rng.choice(["generic", "face", "edge"]))
    if mode == "generic" or kind in ("sphere", "mesh"):
        n = _unit(rng.normal(size=3))
    elif mode == "face":  # a face normal (a box face, a cylinder's cap, a capsule's side)
        n = g["R"][:, rng.integers(3)] * rng.choice([-1, 1])
    else:  # normal to an edge: in the plane of two frame axes
        i, j = rng.choice(3, 2, replace=False)
        n = _unit(g["R"][:, i] * rng.choice([-1, 1]) * rng.uniform(0.1, 1)
                  + g["R"][:, j] * rng.choice([-1, 1]) * rng.uniform(0.1, 1))
    q = _support_point(kind, g, n, rng)
    gap = float(rng.choice([-1, 1, 1, 1]) * 10 ** rng.uniform(-12, 0) * S) if rng.random() < 0.95 else 0.0
    p0 = q + gap * n
    # the hull: p0 and points beyond the plane through it (solid, flat, collinear, one point),
    # with duplicates
    shape = str(rng.choice(["solid", "flat", "collinear", "point"]))
    K = int(rng.integers(1, 12))
    Y = rng.normal(size=(K, 3)) * S * 10 ** rng.uniform(-6, 0)
    Y -= np.outer(Y @ n, n)
    if shape == "collinear":
        Y = np.outer(rng.normal(size=K), _unit(np.cross(n, rng.normal(size=3)))) * S
    elif shape == "point":
        Y = np.zeros((K, 3))
    elif shape == "solid":
        Y += np.outer(np.abs(rng.normal(size=K)) * S, n)
    X = np.vstack([p0, p0 + Y])
    if rng.random() < 0.3:
        X = np.vstack([X, X[rng.integers(0, len(X), 3)]])
    X = X[rng.permutation(len(X))]
    frame = (c + rng.normal(size=3) * S, float(2.0 ** rng.integers(-14, 14))) if rng.random() < 0.5 else None
    field = ObstacleField([ob], frame)
    c0, k0 = (np.zeros(3), 1.0) if frame is None else frame
    Xf = (X - c0) / k0
    tol = 1e-13 * max(np.abs(Xf).max(), np.abs((q - c0) / k0).max(), ob.diameter / k0)
    inside = _inside(kind, g, p0)
    d_up = float(np.linalg.norm(p0 - q)) / k0  # p0 in the hull, q in the part
    exact = 0.0 if inside else (gap / k0 if gap >= 0 else d_up)
    reach = float(rng.choice([0.0, 1e-12, exact * (1 - 1e-3), exact * (1 + 1e-3) + tol]))
    kw = dict(dop_hull=hull_dop_maxima(Xf[None]), dop_part=part_dop_minima(field)) if rng.random() < 0.7 else {}
    bound, _ = pair_lower_bounds(field, Xf[None], np.array([0]), np.array([0]), np.array([reach]),
                                 iterations=24, **kw)
    b = float(bound[0])
    bad = []
    if not (b <= d_up + tol or b == -np.inf):
        bad.append(f"{kind} {mode} {shape} gap {gap:.3e}: bound {b:.6e} > |p0 - q| {d_up:.6e}")
    if inside and b > tol:
        bad.append(f"{kind} {mode} {shape} gap {gap:.3e}: bound {b:.6e} > 0 for an overlap")
    return bad


@settings(deadline=None, max_examples=10)
@given(seed=st.integers(0, 2**32 - 1))
def test_pair_bounds_never_exceed_the_exact_gap(seed):
    """Attacks ``pair_lower_bounds`` (k-DOP rows, GJK with its simplex, the parts' support
    data gathered once): boxes, plates, spheres, capsules, needles, cylinders and convex
    meshes; vertex, edge and face contacts (directions normal to a box face or edge, to a
    cylinder's cap or side); flat, collinear, single-point and duplicated hulls; gaps from
    1e-12 to 1 of the scale, overlaps, touching; scales 1e-4 .. 1e4, offsets, power-of-two
    frames, reaches just below / above the distance.  The bound must never exceed the
    distance of the construction."""
    rng = np.random.default_rng(seed)
    bad = [m for _ in range(40) for m in _bound_case(rng)]
    assert not bad, bad


# ---------------------------------------------------------------------------------------------
# the check against support-function oracles: planes, plates, a hollow mesh's ceiling


def _body(kind, rng, S):
    """A body and its support function ``h(n) = max_{x in body} n . x`` (body frame)."""
    if kind == "box":
        e = rng.uniform(0.1, 1.0, 3) * S
        return solid_from_primitive("box", extents=e), lambda n: np.abs(n) @ (e / 2)
    if kind == "sphere":
        r = rng.uniform(0.1, 0.6) * S
        return solid_from_primitive("sphere", radius=r), lambda n: r * np.linalg.norm(n)
    if kind in ("capsule", "cylinder"):
        r, h = rng.uniform(0.05, 0.4) * S, rng.uniform(0.1, 1.0) * S
        s = solid_from_primitive(kind, radius=r, height=h)
        if kind == "capsule":
            return s, lambda n: r * np.linalg.norm(n) + h / 2 * abs(n[2])
        return s, lambda n: r * np.hypot(n[0], n[1]) + h / 2 * abs(n[2])
    m = c3.l_shape(rng.uniform(0.1, 0.5)) if kind == "L" else \
        trimesh.creation.torus(rng.uniform(0.2, 0.5), rng.uniform(0.03, 0.1), 12, 8)
    m.apply_scale(S)  # (after trimesh merged its vertices at unit size)
    V = np.asarray(m.vertices, float)
    return solid_from_mesh(m), lambda n: float((V @ n).max())


def _face_case(seed):
    """A body under a raw rational Bezier piece (degree 1-3, weights, a constant rotation G R0,
    optionally stretched: A_j = w_j G R0 (I + eps S_j)) near a face of known position."""
    rng = np.random.default_rng(seed)
    S = float(10.0 ** rng.choice([-4, -2, 0, 0, 0, 2, 4]))
    O = rng.normal(size=3) * S * 10 ** rng.uniform(0, 3) if rng.random() < 0.3 else np.zeros(3)
    G = Rotation.random(random_state=rng).as_matrix() if rng.random() < 0.7 else np.eye(3)
    body, hb = _body(str(rng.choice(["box", "sphere", "capsule", "cylinder", "L", "torus"])), rng, S)
    where = str(rng.choice(["plane", "side", "plate", "cavity"]))
    R0 = Rotation.random(random_state=rng).as_matrix() if rng.random() < 0.8 else np.eye(3)
    k = int(rng.choice([1, 2, 2, 3]))
    eps = float(rng.choice([0, 0, 0, 1e-9, 1e-7, 1e-5, 1e-3]))
    w = rng.uniform(0.5, 2.0, k + 1) if rng.random() < 0.4 else np.ones(k + 1)
    W = 40.0 * S
    n0 = {"plane": [0, 0, 1.0], "cavity": [0, 0, 1.0], "side": [0, 1.0, 0], "plate": [1.0, 0, 0]}[where]
    n = G @ np.array(n0)
    P = rng.uniform(-1.0, 1.0, (k + 1, 3)) * S
    if where == "plate":  # a fast pass through a thin plate
        P[:, 0] = np.linspace(-3, 3, k + 1) * S + rng.uniform(-0.2, 0.2, k + 1) * S
        th, xp = float(10 ** rng.uniform(-6, -2)) * S, float(rng.uniform(-0.3, 0.3)) * S
    gap = float(rng.choice([-1.0, 1.0, 1.0]) * 10 ** rng.uniform(-10, -2) * S) if rng.random() < 0.9 else 0.0
    C = np.zeros((k + 1, 4, 4))
    for j in range(k + 1):
        Sj = rng.normal(size=(3, 3))
        C[j, 0, 0] = w[j]
        C[j, 1:, 1:] = w[j] * G @ R0 @ (np.eye(3) + eps * (Sj + Sj.T) / 2)
        C[j, 1:, 0] = w[j] * (G @ P[j] + O)

    def extent(t):  # (min, max) of n . x over the body at t, exact for any affine placement
        M = _bernstein(C, t)
        M = M / M[0, 0]
        A = M[1:, 1:]
        return float(n @ M[1:, 0] - hb(-(A.T @ n))), float(n @ M[1:, 0] + hb(A.T @ n))

    ts = np.linspace(0, 1, 2001)
    face = float(n @ O)
    if where == "plate":
        ob = solid_from_primitive("box", extents=[th, W, W],
                                  pose=np.r_[O + G @ [xp, 0, 0], Rotation.from_matrix(G).as_quat()])

        def dist(t):  # signed: negative while the body's slab overlaps the plate's
            lo, hi = extent(t)
            return max(lo - (face + xp + th / 2), (face + xp - th / 2) - hi)
    else:
        # move the piece along n so that its extreme point towards the face is at `gap`
        side = 1 if where == "cavity" else 0
        sgn = -1.0 if side else 1.0
        f = lambda t: sgn * extent(t)[side]  # noqa: E731
        vals = np.array([f(t) for t in ts])
        ext = sgn * min(vals.min(), f(_refine_min(f, ts, vals)))
        cav = 4.0 * S
        shift = (face + cav - gap - ext) if side else (face + gap - ext)
        C[:, 1:, 0] += (w[:, None] * shift) * n[None]
        if where == "cavity":  # inside a hollow mesh box: its ceiling is the nearest wall
            outer = trimesh.creation.box(extents=[2 * cav + 2 * S] * 3)
            inner = trimesh.creation.box(extents=[2 * cav] * 3)
            inner.invert()
            ob = solid_from_mesh(trimesh.util.concatenate([outer, inner]),
                                 pose=np.r_[O, Rotation.from_matrix(G).as_quat()])

            def dist(t):
                return face + cav - extent(t)[1]
        else:
            ob = solid_from_primitive("box", extents=[W, W, W],
                                      pose=np.r_[O - n * W / 2, Rotation.from_matrix(G).as_quat()])

            def dist(t):
                return extent(t)[0] - face
    clearance = 0.0
    if rng.random() < 0.3 and where != "plate":
        clearance = float(rng.choice([abs(gap), 2 * abs(gap), 1e-3 * S])) or 1e-3 * S
    opts = dict(tolerance=float(rng.choice([1e-3, 1e-4])), clearance=clearance,
                max_depth=int(rng.choice([3, 5, 8, 14, 22])), max_items=int(rng.choice([50, 400, 3000])))
    return (np.array([0.0, 1.0]), C[None]), body, ob, dist, opts, 1e-12 * (W + np.linalg.norm(O))


@settings(deadline=None, max_examples=8)
@given(seed=st.integers(0, 2**32 - 1))
def test_grazing_faces_plates_and_a_hollow_ceiling(seed):
    """Attacks grazing contacts and the two-level loop: box, sphere, capsule, cylinder, L and
    ring bodies sliding over a huge box's face (vertex-face, edge-face, face-face: the body
    rotated or not), beside it, under the ceiling of a hollow mesh box (non-convex obstacle:
    surface triangles plus containment), at signed gaps from -1e-2 to 1e-10 of the scale and
    exactly 0, with a clearance equal to the gap or twice it; fast passes through plates
    1e-6 .. 1e-2 thick between the sample times; raw rational pieces of degree 1-3, rotated
    scenes, scales 1e-4 .. 1e4, offsets, stretched linear blocks (eps 1e-9 .. 1e-3) and
    small depth and item limits (levels of few items, pieces at the depth limit)."""
    motion, body, ob, dist, opts, tol = _face_case(seed)
    cert = certify_spatial(motion, body, [ob], **opts)
    bad = _judge(cert, dist, opts["clearance"], opts["tolerance"], tol)
    assert not bad, (seed, opts, cert, bad)


# ---------------------------------------------------------------------------------------------
# rounded obstacles, rotating bodies


def _product(A, B):
    """Bernstein coefficients of the product of two matrix Bezier curves."""
    m, n = len(A) - 1, len(B) - 1
    out = np.zeros((m + n + 1,) + A.shape[1:])
    for i in range(m + 1):
        for j in range(n + 1):
            out[i + j] += comb(m, i) * comb(n, j) / comb(m + n, i + j) * (A[i] @ B[j])
    return out


def _seg_point(a, b, p):
    d = b - a
    s = np.clip((p - a) @ d / (d @ d), 0.0, 1.0)
    return float(np.linalg.norm(p - a - s * d))


def _rounded_case(seed):
    rng = np.random.default_rng(seed)
    S = float(10.0 ** rng.choice([-3, 0, 0, 0, 3]))
    O = rng.normal(size=3) * S * 10 ** rng.uniform(0, 2) if rng.random() < 0.3 else np.zeros(3)
    bkind = str(rng.choice(["sphere", "capsule", "box"]))
    okind = str(rng.choice(["sphere", "capsule", "cylinder"])) if bkind == "sphere" else "sphere"
    if bkind == "sphere":
        rb = rng.uniform(0.05, 0.5) * S
        body = solid_from_primitive("sphere", radius=rb)
    elif bkind == "capsule":
        rb, hb = rng.uniform(0.05, 0.3) * S, rng.uniform(0.1, 1.0) * S
        body = solid_from_primitive("capsule", radius=rb, height=hb)
    else:
        eb = rng.uniform(0.1, 1.0, 3) * S / 2
        body = solid_from_primitive("box", extents=2 * eb)
    Rq = Rotation.random(random_state=rng)
    Ro = Rq.as_matrix()
    ro = rng.uniform(0.02, 1.0) * S if okind == "sphere" else rng.uniform(0.01, 0.5) * S
    ho = rng.uniform(0.05, 2.0) * S / 2
    ob = solid_from_primitive(okind, radius=ro, pose=np.r_[O, Rq.as_quat()],
                              **({} if okind == "sphere" else {"height": 2 * ho}))
    q0 = Rotation.random(random_state=rng).as_quat()
    q1 = q0 + rng.normal(size=4) * rng.choice([0.0, 0.1, 0.5])
    Rot = common.rotation_bezier(q0, q1 if q0 @ q1 > 0.05 else q0)[1][0]  # (3, 4, 4)
    T = np.repeat(np.eye(4)[None], 3, axis=0)
    T[:, 1:, 0] = O + rng.uniform(-2, 2, (3, 3)) * S

    def dist(t, shift):
        Tm = _bernstein(T, t)
        Tm[1:, 0] += shift
        M = Tm @ _bernstein(Rot, t)
        M = M / M[0, 0]
        d, R = M[1:, 0], M[1:, 1:]
        if bkind == "capsule":
            return _seg_point(d - R[:, 2] * hb / 2, d + R[:, 2] * hb / 2, O) - rb - ro
        if bkind == "box":
            y = np.abs(R.T @ (O - d)) - eb
            return float(np.linalg.norm(np.maximum(y, 0)) + min(y.max(), 0.0)) - ro
        y = Ro.T @ (d - O)
        if okind == "sphere":
            return float(np.linalg.norm(y)) - ro - rb
        if okind == "capsule":
            return _seg_point(np.array([0, 0, -ho]), np.array([0, 0, ho]), y) - ro - rb
        dr, dz = np.hypot(y[0], y[1]) - ro, abs(y[2]) - ho
        return float(np.hypot(max(dr, 0), max(dz, 0)) + min(max(dr, dz), 0.0)) - rb

    # shift the translation (Newton on the closest approach) to bring the minimum to `gap`
    gap = float(rng.choice([-1, 1, 1]) * 10 ** rng.uniform(-10, -2) * S) if rng.random() < 0.9 else 0.0
    shift = np.zeros(3)
    ts = np.linspace(0, 1, 801)
    for _ in range(30):
        vals = np.array([dist(t, shift) for t in ts])
        tm = _refine_min(lambda t: dist(t, shift), ts, vals)
        dm = dist(tm, shift)
        h = 1e-7 * S
        grad = np.array([(dist(tm, shift + h * e) - dist(tm, shift - h * e)) / (2 * h) for e in np.eye(3)])
        if abs(dm - gap) < 1e-13 * S or np.linalg.norm(grad) < 1e-12:
            break
        shift = shift - (dm - gap) * grad / (grad @ grad)
    T[:, 1:, 0] += shift
    clearance = float(rng.choice([abs(gap), 1e-3 * S])) if rng.random() < 0.3 else 0.0
    opts = dict(tolerance=float(rng.choice([1e-3, 1e-4])), clearance=clearance,
                max_depth=int(rng.choice([2, 4, 8, 16, 24])), max_items=int(rng.choice([4, 50, 400, 3000])))
    zero = np.zeros(3)  # (T now holds the shifted translation)
    return ((np.array([0.0, 1.0]), _product(T, Rot)[None]), body, ob, lambda t: dist(t, zero), opts,
            1e-12 * (4 * S + np.linalg.norm(O)))


@settings(deadline=None, max_examples=6)
@given(seed=st.integers(0, 2**32 - 1))
def test_rounded_obstacles_grazed_by_rotating_bodies(seed):
    """Attacks GJK on curved supports (slow convergence: a pair left open must count as
    touching, never as clear) and the batched witnesses: sphere bodies grazing spheres,
    capsules and cylinders (rim, side and cap contacts), capsule and box bodies grazing
    spheres, under a rotating rational motion of degree 4 with the closest approach brought
    to a signed gap from -1e-2 to 1e-10 of the scale (or 0), clearances equal to the gap,
    scales 1e-3 .. 1e3 and small limits."""
    motion, body, ob, dist, opts, tol = _rounded_case(seed)
    cert = certify_spatial(motion, body, [ob], **opts)
    bad = _judge(cert, dist, opts["clearance"], opts["tolerance"], tol)
    assert not bad, (seed, opts, cert, bad)


@settings(deadline=None, max_examples=25)
@given(seed=st.integers(0, 2**32 - 1))
def test_few_items_and_small_limits_on_random_scenes(seed):
    """Attacks the look-ahead (levels of at most LOOKAHEAD_ITEMS items test their children
    with them), the grandchildren splits and the stuck items at the depth limit: the random
    scenes of ``test_certify3d`` (clutter with plates and tori, a hollow box with a plate, a
    body inside or crossing a torus; L, ring and primitive bodies) with max_depth 0 .. 30,
    max_items 1 .. 20000 and random sub-ranges, against manifold3d sampling: a sampled
    intersection is never certified free nor inside the certified prefix, and witnesses
    are confirmed with circumscribed meshes."""
    rng = np.random.default_rng(seed)
    _, motion, body, obstacles = c3._random_scene(rng)
    opts = dict(tolerance=float(rng.choice([1e-2, 1e-3, 1e-4])),
                max_depth=int(rng.choice([0, 1, 2, 3, 4, 6, 10, 30])),
                max_items=int(rng.choice([1, 2, 4, 5, 8, 9, 50, 20000])))
    a, b = 0.0, 1.0
    if rng.random() < 0.4:
        a, b = (float(x) for x in np.sort(rng.uniform(0, 1, 2)))
        b = b if b - a >= 1e-3 else min(1.0, a + 0.1)
        opts["t_range"] = (a, b)
    cert = certify_spatial(motion, body, obstacles, **opts)
    ts = np.linspace(a, b, 241)
    hits = c3.oracle_hits(body.mesh, [o.mesh for o in obstacles], motion.matrices(ts)).any(axis=1)
    if hits.any():
        s = ts[np.argmax(hits)]
        assert cert.verdict != "free", (seed, opts, cert, s)
        assert cert.t_free is None or cert.t_free <= s + 1e-12, (seed, opts, cert, s)
    if cert.verdict == "collision":
        M = motion.matrices(np.array([cert.t_hit]))[0]
        assert c3.witness_ok(body, obstacles[cert.obstacle], M), (seed, opts, cert)
        lo = a if cert.t_free is None else cert.t_free
        assert a <= lo <= cert.t_hit <= b and cert.t_hit - lo <= opts["tolerance"] * (b - a) + 1e-12
    if cert.verdict == "free":
        assert cert.t_free == b and cert.t_hit is None


@settings(deadline=None, max_examples=6)
@given(seed=st.integers(0, 2**32 - 1))
def test_contact_made_only_by_the_stretch_of_a_rounded_body(seed):
    """Attacks the stretch bounds children inherit (``_children_stretch``: kept when at most
    1e-6) and the growth of rounded parts by ``sqrt(1 + eps)``: a sphere or capsule under raw
    pieces with linear blocks ``w_j (1 + e_j) R``, the stretch peaking inside the piece
    (e 3e-9 .. 1e-4, so the root bound is on both sides of 1e-6), over a plane placed so that
    the stretched body dips below it by ``f`` times the stretch's reach (f in (0, 1): the
    rigid body would clear it) or clears it (f < 0).  Oracle: the exact lowest point
    ``n . d - h_body(-A^T n)`` of the matrices as given."""
    rng = np.random.default_rng(seed)
    S = float(10.0 ** rng.choice([-2, 0, 0, 2]))
    r, h = rng.uniform(0.2, 1.0) * S, rng.uniform(0.2, 1.0) * S
    if rng.random() < 0.5:
        body, hb = solid_from_primitive("sphere", radius=r), (lambda n: r * np.linalg.norm(n))
    else:
        body = solid_from_primitive("capsule", radius=r, height=h)
        hb = lambda n: r * np.linalg.norm(n) + h / 2 * abs(n[2])  # noqa: E731
    k = int(rng.choice([2, 3]))
    e = np.zeros(k + 1)
    e[1:-1] = 10 ** rng.uniform(-8.5, -4) * rng.uniform(0.3, 1.0, k - 1)
    G = Rotation.random(random_state=rng).as_matrix()
    R0 = Rotation.random(random_state=rng).as_matrix()
    w = rng.uniform(0.7, 1.5, k + 1) if rng.random() < 0.5 else np.ones(k + 1)
    P = rng.uniform(-1, 1, (k + 1, 3)) * S
    P[:, 2] = 2.3 * S
    P[1:-1, 2] = 2 * S - rng.uniform(0.0, 0.3, k - 1) * S  # a dip inside the piece
    C = np.zeros((k + 1, 4, 4))
    C[:, 0, 0] = w
    C[:, 1:, 1:] = (w * (1 + e))[:, None, None] * (G @ R0)
    C[:, 1:, 0] = w[:, None] * (P @ G.T)
    n = G[:, 2]

    def low(t, rigid=False):
        M = _bernstein(C, t)
        M = M / M[0, 0]
        A = M[1:, 1:]
        if rigid:  # the nearest rotation: the body without its stretch
            U, _, Vt = np.linalg.svd(A)
            A = U @ Vt
        return float(n @ M[1:, 0] - hb(-(A.T @ n)))

    ts = np.linspace(0, 1, 2001)
    tm = _refine_min(low, ts, np.array([low(t) for t in ts]))
    reach = low(tm, rigid=True) - low(tm)  # how much farther the stretched body reaches
    plane = low(tm) + float(rng.uniform(-1, 1)) * reach
    W = 40 * S
    ob = solid_from_primitive("box", extents=[W] * 3,
                              pose=np.r_[n * (plane - W / 2), Rotation.from_matrix(G).as_quat()])
    cert = certify_spatial((np.array([0.0, 1.0]), C[None]), body, [ob], tolerance=1e-4, max_items=3000,
                           max_depth=int(rng.choice([10, 20, 30])))
    bad = _judge(cert, lambda t: low(t) - plane, 0.0, 1e-4, 1e-13 * W)
    assert not bad, (seed, cert, bad)


# ---------------------------------------------------------------------------------------------
# the defect found: an underflowing GJK point


def _kissing_scene(delta):
    """A unit sphere with its top at the world origin, two far boxes that make the obstacles'
    box centre the origin too (the check's frame keeps the top at 0), and a pyramid (apex
    down, symmetric about the z axis) translated straight down so that its apex ends
    ``delta`` above the top."""
    sph = solid_from_primitive("sphere", radius=1.0, pose=[0, 0, -1, 0, 0, 0, 1])
    far = [solid_from_primitive("box", extents=[2, 2, 2], pose=[0, y, 1, 0, 0, 0, 1]) for y in (20, -20)]
    V = np.array([[0, 0, 0], [0.25, 0, 0.3], [-0.25, 0, 0.3], [0, 0.25, 0.3], [0, -0.25, 0.3]])
    body = solid_from_mesh(trimesh.convex.convex_hull(V))
    C = np.repeat(np.eye(4)[None, None], 2, axis=1)
    C[0, 0, 1:, 0] = [0.0, 0.0, 1.0]
    C[0, 1, 1:, 0] = [0.0, 0.0, delta]
    return (np.array([0.0, 1.0]), C), body, [sph] + far


def test_an_underflowing_gjk_point_proves_nothing():
    """Attacks GJK's direction for a point of norm 1e-200 .. 1e-155 (its square underflows or
    is subnormal) next to a sphere, whose rounding is added as for a unit direction: the
    bound must stay at most the closed-form distance (a point ``d`` above a unit sphere's top
    is ``d`` from it), and a pyramid whose apex ends 1e-165 above the top is not ``free``
    with clearance 0.1 (its apex is that close at t = 1).  Failed before 3eee7ab (bounds
    5.6e-6 .. 1e135, verdict ``free``)."""
    sph = solid_from_primitive("sphere", radius=1.0, pose=[0, 0, -1, 0, 0, 0, 1])
    field = ObstacleField([sph])
    bounds = []
    for d in (1e-155, 1e-160, 1e-165, 1e-200):
        X = np.array([[0, 0, d], [0.3, 0, 0.3], [-0.15, 0.26, 0.3], [-0.15, -0.26, 0.3]])[None]
        b, _ = pair_lower_bounds(field, X, np.array([0]), np.array([0]), np.array([1e-9]),
                                 dop_hull=hull_dop_maxima(X), dop_part=part_dop_minima(field))
        bounds.append((d, float(b[0])))
    motion, body, obstacles = _kissing_scene(1e-165)
    cert = certify_spatial(motion, body, obstacles, clearance=0.1)
    apex = np.array([0.0, 0.0, 1e-165])  # the apex at t = 1
    assert np.linalg.norm(apex - [0, 0, -1]) - 1.0 <= 0.1
    assert all(b <= d * (1 + 1e-9) for d, b in bounds), bounds
    assert cert.verdict != "free", cert


@settings(deadline=None, max_examples=15)
@given(seed=st.integers(0, 2**32 - 1), max_items=st.sampled_from([1, 2, 5, 9, 40]))
@example(seed=162, max_items=40)  # (all look-ahead children clear, depth 3)
def test_item_limit_bounds_every_level_and_depth_is_reported(seed, max_items):
    """The item limit bounds the hulls tested on every level, look-ahead children included
    (recorded at the hull tests themselves), and a verdict reached through time splits
    reports their depth: a free motion whose stats count subdivisions of a convex body (one
    node: every split is a time split) has ``max_depth >= 1``."""
    from ratmotion.geometry import certify3d

    rng = np.random.default_rng(seed)
    _, motion, body, obstacles = c3._random_scene(rng)
    sizes = []
    real = certify3d._test_level

    def recording(scene, cover, *args, **kw):
        sizes.append(len(cover))
        return real(scene, cover, *args, **kw)

    certify3d._test_level = recording
    try:
        cert = certify_spatial(motion, body, obstacles, tolerance=1e-2, max_items=max_items)
    finally:
        certify3d._test_level = real
    assert max(sizes, default=0) <= max_items, (sizes, max_items)
    if cert.verdict == "free" and body.convex and cert.stats.subdivisions > 0:
        assert cert.stats.max_depth >= 1, cert.stats
