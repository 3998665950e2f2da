"""Tests of the 3-D body hierarchy, the bulge split rule, the batched stretch bounds and
the lazy k-DOP table of the prepared scene (geometry/prepared3d, certify3d, separation3d,
solids), against independent oracles.

- Known geometry: a ring (torus, annulus, a thin tube shell, a mesh of 2^k + 1 triangles) is
  moved by a straight translation or a rotating rational motion past a huge box whose face is
  a plane at a known signed distance ``delta`` from the swept body (the body's support along
  the normal, from its vertices), or past a small sphere put at ``delta`` beside the extreme
  point of the body in the middle of a translation.  ``delta < 0``: the body certainly
  touches (a vertex lies in the box or the sphere), so the check never answers ``free`` and
  its certified prefix ends before the contact; a ``collision`` witness is confirmed by the
  closed form (vertex support beyond the plane; the sphere centre's distance to the mesh
  surface from ``trimesh.proximity``).
- A large ring (20,000 triangles) translated straight through a slab: the first contact time
  is known in closed form.  A straight translation has no bulge: once a witness is found,
  time splits locate the contact (splitting the body part alone would run the hierarchy
  down to its leaves on the whole time piece and stop at the item limit, ``undecided``).
- The hierarchy: every input triangle is a leaf, every box cover contains the vertices of its
  subtree (the box as the parallelepiped of its corners), for rings, duplicated and
  zero-area triangles, needles, 2^k + 1 triangles, scales 1e-4 .. 1e6 and offsets 1e6.
- ``stretch_bounds``: the Bernstein bound of ``A A^T - w^2 I`` written out with einsum in
  this file, and dense sampling of ``||A A^T / w^2 - I||_2`` (a lower bound of any valid
  bound).
- The certificate's range: its ends are the range asked for, exactly (``a + (b - a)`` is not
  always ``b``: a free verdict claimed ``t_free = 0.8500000000000001`` for ``(0.3, 0.85)``).
- The lazy k-DOP rows: NaN until asked, then valid lower bounds of the obstacle's extent
  (the obstacles' own mesh vertices); obstacle boxes contain their meshes.
- Witnesses and k-DOP rows at their edges: no clearance witness from fcl
  for a body mesh with a zero-area triangle and a positive clearance, none at scale
  1e-4 (fcl's absolute tolerance), and the k-DOP table's NaN rows never settle pairs as clear
  when passed to ``pair_lower_bounds`` (the contract of ``dop_rows``).
"""

from __future__ import annotations

from math import comb

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from ratmotion.geometry.certify3d import certify_spatial, stretch_bounds
from ratmotion.geometry.convex_parts import ObstacleField
from ratmotion.geometry.exact_scene import ExactScene
from ratmotion.geometry.prepared3d import prepare_body3d, prepare_scene3d
from ratmotion.geometry.separation3d import DOP_DIRECTIONS_3D, hull_dop_maxima, pair_lower_bounds
from ratmotion.geometry.solids import solid_boxes, solid_from_mesh, solid_from_primitive
from ratmotion.motions.spatial import interpolate_spatial


# ---------------------------------------------------------------------------------------------
# inputs


def _translation(p0, p1, R=None):
    """An exact straight translation ``x -> R x + p0 + t (p1 - p0)`` as one degree-1 segment."""
    C = np.zeros((1, 2, 4, 4))
    C[0, :, 0, 0] = 1.0
    C[0, :, 1:, 1:] = np.eye(3) if R is None else R
    C[0, 0, 1:, 0] = p0
    C[0, 1, 1:, 0] = p1
    return np.array([0.0, 1.0]), C


def _placements(motion, ts):
    """Normalized 4x4 placements of a motion or a (breaks, control) translation."""
    if isinstance(motion, tuple):
        C = motion[1][0]
        t = np.asarray(ts, float)[:, None, None]
        return (1 - t) * C[0] + t * C[1]
    return motion.matrices(np.asarray(ts, float))


def _ring(kind, rng):
    if kind == "torus":
        return trimesh.creation.torus(1.0, float(rng.uniform(0.05, 0.4)), major_sections=int(rng.integers(8, 40)),
                                      minor_sections=int(rng.integers(6, 20)))
    if kind == "annulus":
        return trimesh.creation.annulus(r_min=float(rng.uniform(0.3, 0.9)), r_max=1.0,
                                        height=float(rng.uniform(0.01, 0.5)), sections=int(rng.integers(8, 64)))
    if kind == "shell":  # a thin tube wall
        return trimesh.creation.annulus(r_min=0.99, r_max=1.0, height=2.0, sections=48)
    m = trimesh.creation.torus(1.0, 0.25, major_sections=16, minor_sections=16)  # 512 triangles
    return trimesh.Trimesh(m.vertices, np.vstack([m.faces, m.faces[:1]]), process=False)  # 513


RINGS = ["torus", "annulus", "shell", "pow2p1"]


def _support(motion, ts, V, u):
    """(len(ts),) largest ``u . x`` over the vertices V placed at the times ts."""
    M = _placements(motion, ts)
    return ((np.einsum("tij,vj->tvi", M[:, 1:, 1:], V) + M[:, None, 1:, 0]) @ u).max(axis=1)


def _halfspace_case(seed, rotating):
    """A ring under a motion and a huge box whose face is the plane ``u . x = h + delta``, h
    the body's largest support along u over the motion; returns (motion, body, box, u, h,
    delta, t_known (first sampled time with a vertex beyond the plane, or None), scale)."""
    rng = np.random.default_rng(seed)
    s = float(10 ** rng.uniform(-2, 3))
    off = rng.normal(size=3) * s * 10 ** rng.uniform(0, 2) * (rng.random() < 0.5)
    mesh = _ring(RINGS[seed % len(RINGS)], rng)
    mesh.apply_scale(s)
    body = solid_from_mesh(mesh)
    V = np.asarray(mesh.vertices)
    d = rng.normal(size=3)
    d /= np.linalg.norm(d)
    if rotating:
        n = int(rng.integers(2, 4))
        poses = np.c_[off + rng.uniform(-2 * s, 2 * s, (n, 3)), Rotation.random(n, random_state=rng).as_quat()]
        motion = interpolate_spatial(poses).motion
    else:
        R = Rotation.random(random_state=rng).as_matrix()
        motion = _translation(off, off + rng.uniform(0.5, 6) * s * d, R)
    u = rng.normal(size=3)
    u /= np.linalg.norm(u)
    if not rotating and u @ d < 0:
        u = -u
    ts = np.linspace(0.0, 1.0, 1001)
    sup = _support(motion, ts, V, u)
    tm = ts[int(np.argmax(sup))]
    fine = np.linspace(max(0.0, tm - 1e-3), min(1.0, tm + 1e-3), 401)
    ts = np.union1d(ts, fine)
    sup = _support(motion, ts, V, u)
    h = float(sup.max())
    delta = float((-1.0 if rng.random() < 0.5 else 1.0) * 10 ** rng.uniform(-7, -2) * s)
    big = 100.0 * (s + np.abs(off).max())
    q = Rotation.align_vectors([u], [[1.0, 0, 0]])[0] * Rotation.from_rotvec([rng.uniform(0, 6.3), 0, 0])
    centre = (h + delta + big / 2) * u + (np.eye(3) - np.outer(u, u)) @ _placements(motion, [tm])[0, 1:, 0]
    box = solid_from_primitive("box", extents=[big] * 3, pose=np.r_[centre, q.as_quat()])
    beyond = sup > h + delta
    t_known = float(ts[int(np.argmax(beyond))]) if delta < 0 else None
    return motion, body, box, u, h, delta, t_known, s


KW = dict(max_items=1500, max_depth=16)


@settings(deadline=None, max_examples=12)
@given(seed=st.integers(0, 2**32 - 1), rotating=st.booleans())
def test_ring_against_a_plane_at_known_distance(seed, rotating):
    motion, body, box, u, h, delta, t_known, s = _halfspace_case(seed, rotating)
    cert = certify_spatial(motion, body, [box], **KW)
    V = np.asarray(body.mesh.vertices)
    if t_known is not None:  # a vertex lies inside the box at t_known
        assert cert.verdict != "free", (seed, rotating, cert)
        assert cert.t_free is None or cert.t_free <= t_known, (seed, rotating, cert, t_known)
    if cert.verdict == "collision":  # the witness: the body's support reaches the plane
        reach = _support(motion, [cert.t_hit], V, u)[0]
        assert reach >= h + delta - 1e-9 * (s + abs(h)), (seed, rotating, cert, reach - h - delta)
    if delta > 0 and not rotating:  # exactly clear (support is linear in t): no witness exists
        assert cert.verdict != "collision", (seed, cert)


def _midsphere_case(seed):
    """A straight translation of a ring and a small sphere at ``delta`` beside the body's
    extreme point (normal to the travel) at t = 0.5: the closest approach is in the middle of
    the piece, where the hull of the whole piece spans the travel."""
    rng = np.random.default_rng(seed)
    mesh = _ring(RINGS[seed % len(RINGS)], rng)
    body = solid_from_mesh(mesh)
    d = rng.normal(size=3)
    d /= np.linalg.norm(d)
    R = Rotation.random(random_state=rng).as_matrix()
    p0 = rng.normal(size=3)
    motion = _translation(p0, p0 + rng.uniform(0.5, 6) * d, R)
    u = rng.normal(size=3)
    u -= (u @ d) * d
    u /= np.linalg.norm(u)
    M = _placements(motion, [0.5])[0]
    W = np.asarray(mesh.vertices) @ M[1:, 1:].T + M[1:, 0]
    x = W[int(np.argmax(W @ u))]
    rho = float(rng.uniform(0.001, 0.3))
    delta = float((-1.0 if rng.random() < 0.5 else 1.0) * 10 ** rng.uniform(-7, -2))
    ob = solid_from_primitive("sphere", radius=rho, pose=np.r_[x + (rho + delta) * u, 0, 0, 0, 1])
    return motion, body, ob, rho, delta


@settings(deadline=None, max_examples=10)
@given(seed=st.integers(0, 2**32 - 1))
def test_ring_passing_a_sphere_in_the_middle_of_a_translation(seed):
    motion, body, ob, rho, delta = _midsphere_case(seed)
    cert = certify_spatial(motion, body, [ob], **KW)
    if delta < 0:  # the extreme vertex lies inside the sphere at t = 0.5
        assert cert.verdict != "free", (seed, cert)
        assert cert.t_free is None or cert.t_free <= 0.5, (seed, cert)
    else:  # the body stays in the half-space u . x <= u . x*: the sphere is delta away
        assert cert.verdict != "collision", (seed, cert)
    if cert.verdict == "collision":
        M = _placements(motion, [cert.t_hit])[0]
        local = M[1:, 1:].T @ (ob.pose[1:, 0] - M[1:, 0])
        dist = trimesh.proximity.closest_point(body.mesh, local[None])[1][0]
        assert dist <= rho + 1e-9 or body.mesh.contains(local[None])[0], (seed, cert, dist - rho)


def test_spinning_ring_around_a_post_in_its_hole_is_free():
    # a box post through the hole of a ring spinning about its axis: the surface never comes
    # nearer than R - r - (post half diagonal) = 0.7 - 0.212
    body = solid_from_mesh(trimesh.creation.torus(1.0, 0.3, major_sections=32, minor_sections=16))
    post = solid_from_primitive("box", extents=[0.3, 0.3, 3.0])
    poses = np.array([np.r_[0, 0, 0, Rotation.from_euler("z", a).as_quat()] for a in (0.0, 1.0, 2.0)])
    cert = certify_spatial(interpolate_spatial(poses).motion, body, [post], max_items=4000)
    assert cert.verdict == "free", cert
    assert 0 < cert.min_distance <= 0.7 - 0.15 * np.sqrt(2)


def _slab_crossing(major, minor):
    body = solid_from_mesh(trimesh.creation.torus(1.0, 0.3, major_sections=major, minor_sections=minor))
    slab = solid_from_primitive("box", extents=[0.1, 4.0, 4.0])
    motion = _translation([-5.0, 0, 0], [5.0, 0, 0])
    # the body's support along +x is linear in t: first contact with the face x = -0.05
    t_star = (-0.05 - float(np.asarray(body.mesh.vertices)[:, 0].max()) + 5.0) / 10.0
    return motion, body, slab, t_star


def test_small_ring_through_a_slab_locates_the_first_contact():
    motion, body, slab, t_star = _slab_crossing(32, 16)
    cert = certify_spatial(motion, body, [slab])
    assert cert.verdict == "collision", cert
    assert cert.t_free <= t_star <= cert.t_hit + 1e-12 and cert.t_hit - cert.t_free <= 1e-3 + 1e-12, (cert, t_star)


def test_large_ring_through_a_slab_locates_the_first_contact():
    # a straight translation has no bulge: once the witness is found, time splits must locate
    # the contact (body splits alone end at the item limit, undecided)
    motion, body, slab, t_star = _slab_crossing(200, 50)
    cert = certify_spatial(motion, body, [slab])
    assert cert.verdict == "collision", cert
    assert cert.t_free <= t_star <= cert.t_hit + 1e-12 and cert.t_hit - cert.t_free <= 1e-3 + 1e-12, (cert, t_star)


@pytest.mark.parametrize("t_range", [(0.2, 0.9), (0.1, 0.45), (0.3, 0.85), None])
def test_certificate_keeps_the_ends_of_the_checked_range(t_range):
    # a + (b - a) != b for these ranges: a free verdict must not claim beyond b
    body = solid_from_primitive("sphere", radius=0.1)
    far = solid_from_primitive("box", extents=[1.0, 1.0, 1.0], pose=[0, 5, 0, 0, 0, 0, 1])
    breaks, C = _translation([0, 0, 0], [1.0, 0, 0])
    breaks = np.array([0.0, 0.85]) if t_range == (0.3, 0.85) else breaks  # b at the motion's end
    cert = certify_spatial((breaks, C), body, [far], t_range=t_range)
    want = (float(breaks[0]), float(breaks[-1])) if t_range is None else t_range
    assert cert.verdict == "free" and cert.t_free == want[1] and cert.t_range == want, cert


# ---------------------------------------------------------------------------------------------
# the hierarchy


def _leaves_below(children):
    """Leaf lists of every node (from the children table)."""
    N = len(children)
    out: list[list[int]] = [[] for _ in range(N)]
    for i in range(N - 1, -1, -1):
        a, b = children[i]
        out[i] = [i] if a < 0 else out[a] + (out[b] if b != a else [])
    return out


def _tri_key(t):
    return tuple(sorted(map(tuple, np.asarray(t, float).tolist())))


def _hierarchy_mesh(kind, rng):
    if kind in RINGS:
        return np.asarray(_ring(kind, rng).triangles, float)
    m = trimesh.creation.torus(1.0, 0.3, major_sections=8, minor_sections=6)  # 96
    tris = np.asarray(m.triangles, float)
    if kind == "degenerate":  # zero-area triangles and duplicates
        k = int(rng.integers(1, 20))
        deg = tris[:k].copy()
        deg[:, 2] = deg[:, 0]
        return np.concatenate([tris, deg, tris[-k:]])
    if kind == "needles":  # collinear groups: triangles along one line
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        n = int(rng.integers(5, 40))
        t = rng.uniform(-1, 1, (n, 3, 1))
        needles = t * d + rng.normal(size=(n, 3, 3)) * 10 ** rng.uniform(-14, -6)
        return np.concatenate([tris[:9], needles])
    return np.repeat(tris[:1], int(rng.integers(3, 40)), axis=0)  # one triangle many times


@settings(deadline=None, max_examples=25)
@given(seed=st.integers(0, 2**32 - 1),
       kind=st.sampled_from(RINGS + ["degenerate", "needles", "repeated"]),
       scale=st.sampled_from([1e-4, 1.0, 1e3, 1e6]), offset=st.sampled_from([0.0, 1.0, 1e6]))
def test_hierarchy_covers_contain_their_subtrees(seed, kind, scale, offset):
    rng = np.random.default_rng(seed)
    tris = _hierarchy_mesh(kind, rng) * scale + rng.normal(size=3) * offset * scale
    mesh = trimesh.Trimesh(tris.reshape(-1, 3), np.arange(tris.size // 3).reshape(-1, 3), process=False)
    pb = prepare_body3d(solid_from_mesh(mesh))
    children = pb.children
    N = len(children)
    L = int(np.log2(N + 1)) - 1
    assert N == 2 ** (L + 1) - 1 and 2**L >= len(tris) > 2 ** (L - 1) - (L == 0)
    order = rng.permutation(N)  # covers built lazily, in any order and repetition
    for part in np.array_split(np.concatenate([order, order[:7]]), 5):
        pb.covers(part)
    pts = pb.points
    assert np.all(np.isfinite(pts))
    below = _leaves_below(children)
    leaf_keys = {_tri_key(pts[j][:3]) for j in below[0]}
    assert {_tri_key(t) for t in tris} <= leaf_keys  # every triangle is a leaf
    for j in below[0]:  # a leaf: its triangle's vertices, then repeats of the first
        assert np.array_equal(pts[j][3:], np.repeat(pts[j][:1], 5, axis=0))
    for i in range(N):
        lv = below[i]
        if len(lv) == 1:
            continue
        P = pts[lv][:, :3].reshape(-1, 3)
        if len(lv) == 2:  # the six vertices themselves
            assert {tuple(p) for p in pts[i]} == {tuple(p) for p in P}
            continue
        c = pts[i]
        E = np.stack([c[4] - c[0], c[2] - c[0], c[1] - c[0]], axis=1)  # the box's edges
        U = np.linalg.lstsq(E, (P - c[0]).T, rcond=None)[0].T
        back = c[0] + U @ E.T
        out = np.maximum(np.maximum(-U, U - 1.0), 0.0) * np.linalg.norm(E, axis=0)
        size = np.abs(P).max() + np.ptp(P, axis=0).max()
        assert np.abs(back - P).max() <= 1e-13 * size  # (the box is a parallelepiped in 3-D)
        assert out.max() <= 1e-14 * size, (i, out.max() / size)


# ---------------------------------------------------------------------------------------------
# stretch bounds


def _stretch_reference(C):
    """The bound of stretch_bounds written with einsum: Bernstein coefficients of
    ``A A^T - w^2 I`` (products of degree-k Bernstein bases), the largest entry per matrix
    position, the Frobenius norm, over ``min w^2``; returns (bound without rounding
    allowance, allowance)."""
    k = C.shape[1] - 1
    K = np.zeros((k + 1, k + 1, 2 * k + 1))
    for i in range(k + 1):
        for j in range(k + 1):
            K[i, j, i + j] = comb(k, i) * comb(k, j) / comb(2 * k, i + j)
    A, w = C[:, :, 1:, 1:], C[:, :, 0, 0]
    ww = w[:, :, None] * w[:, None, :]
    P = np.einsum("niab,njcb->nijac", A, A) - ww[..., None, None] * np.eye(3)
    mag = np.einsum("niab,njcb->nijac", np.abs(A), np.abs(A)) + np.abs(ww)[..., None, None] * np.eye(3)
    G = np.abs(np.einsum("nijac,ijm->nmac", P, K)).max(axis=1)
    Mg = np.einsum("nijac,ijm->nmac", mag, K).max(axis=1)
    wmin2 = w.min(axis=1) ** 2
    return np.sqrt((G * G).sum(axis=(1, 2))) / wmin2, np.sqrt((Mg * Mg).sum(axis=(1, 2))) / wmin2


@settings(deadline=None, max_examples=30)
@given(seed=st.integers(0, 2**32 - 1), k=st.integers(0, 6), near_rigid=st.booleans())
def test_stretch_bounds_bernstein_bound(seed, k, near_rigid):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 12))
    C = np.zeros((n, k + 1, 4, 4))
    w = rng.uniform(0.05, 10.0, (n, k + 1))
    C[:, :, 0, 0] = w
    sc = 10 ** rng.uniform(-4, 4)
    if near_rigid:
        R = Rotation.random(n * (k + 1), random_state=rng).as_matrix().reshape(n, k + 1, 3, 3)
        C[:, :, 1:, 1:] = R * w[..., None, None] + rng.normal(size=(n, k + 1, 3, 3)) * 10 ** rng.uniform(-15, -6)
    else:
        C[:, :, 1:, 1:] = rng.normal(size=(n, k + 1, 3, 3)) * sc
    C[:, :, 1:, 0] = rng.normal(size=(n, k + 1, 3)) * 1e3
    eps = stretch_bounds(C)
    ref, mag = _stretch_reference(C)
    assert np.all(np.abs(eps - ref) <= 1e-13 * (k + 2) * mag + 1e-12 * ref)  # the same bound
    ts = np.linspace(0, 1, 101)
    B = np.array([[comb(k, i) * t**i * (1 - t) ** (k - i) for i in range(k + 1)] for t in ts])
    M = np.einsum("ti,nijk->ntjk", B, C)
    Al = M[:, :, 1:, 1:] / M[:, :, :1, :1]
    true = np.linalg.norm(Al @ Al.transpose(0, 1, 3, 2) - np.eye(3), ord=2, axis=(2, 3)).max(axis=1)
    assert np.all(true <= eps * (1 + 1e-9) + 1e-15)


# ---------------------------------------------------------------------------------------------
# the prepared scene


def _obstacles(rng, n):
    out = []
    for i in range(n):
        kind = ["box", "sphere", "capsule", "cylinder", "mesh"][i % 5]
        pose = np.r_[rng.normal(size=3) * 5, Rotation.random(random_state=rng).as_quat()]
        if kind == "box":
            out.append(solid_from_primitive("box", extents=rng.uniform(0.1, 2, 3), pose=pose))
        elif kind == "sphere":
            out.append(solid_from_primitive("sphere", radius=rng.uniform(0.1, 1), pose=pose))
        elif kind == "mesh":
            m = trimesh.creation.icosphere(subdivisions=int(rng.integers(0, 2)), radius=rng.uniform(0.2, 1))
            if rng.random() < 0.5:
                m = trimesh.creation.torus(1.0, 0.3, major_sections=8, minor_sections=6)
            out.append(solid_from_mesh(m, pose=pose))
        else:
            out.append(solid_from_primitive(kind, radius=rng.uniform(0.1, 0.5), height=rng.uniform(0.2, 2), pose=pose))
    return out


@settings(deadline=None, max_examples=10)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 12))
def test_lazy_dop_rows_and_obstacle_boxes(seed, n):
    rng = np.random.default_rng(seed)
    obs = _obstacles(rng, n)
    scene = prepare_scene3d(obs)
    field = scene.field
    P = field.n_parts
    ask = rng.choice(P, size=int(rng.integers(1, P + 1)), replace=True)
    table = scene.dop_rows(ask)
    asked = np.zeros(P, bool)
    asked[ask] = True
    assert np.all(np.isfinite(table[asked])) and np.all(np.isnan(table[~asked]))
    full = scene.dop
    assert np.array_equal(full[asked], table[asked]) and np.all(np.isfinite(full))
    # a row bounds the part's extent from below: its owner's mesh (inscribed, true points)
    # in the frame of the scene, over the owner's parts
    c0, k = field.frame
    for j in range(len(obs)):
        parts = np.flatnonzero(field.part_obstacle == j)
        V = (np.asarray(obs[j].mesh.vertices) - c0) / k
        lo_part = full[parts].min(axis=0)
        assert np.all(lo_part <= (V @ DOP_DIRECTIONS_3D.T).min(axis=0) + 1e-9)
    # boxes contain the obstacles, and the box of an obstacle holds its parts' boxes
    boxes = solid_boxes(obs)
    for j, o in enumerate(obs):
        V = np.asarray(o.mesh.vertices)
        assert np.all(boxes[j, 0] <= V.min(axis=0) + 1e-12) and np.all(V.max(axis=0) <= boxes[j, 1] + 1e-12)
        parts = np.flatnonzero(field.part_obstacle == j)
        assert np.array_equal(field.obstacle_aabb[j, 0], field.lo[parts].min(axis=0))
        assert np.array_equal(field.obstacle_aabb[j, 1], field.hi[parts].max(axis=0))


def test_unasked_dop_rows_never_settle_a_pair():
    # dop_rows leaves rows not asked for NaN: a NaN row must prove nothing
    box = solid_from_primitive("box", extents=[1.0, 1.0, 1.0])
    field = ObstacleField([box])
    hull = np.array([[[0.4, 0, 0], [0.6, 0.1, 0], [0.6, -0.1, 0.1], [0.7, 0, -0.1]]])  # overlaps the box
    table = np.full((1, len(DOP_DIRECTIONS_3D)), np.nan)  # a row not yet computed
    bound, upper = pair_lower_bounds(field, hull, np.array([0]), np.array([0]), np.array([1e-9]),
                                     dop_hull=hull_dop_maxima(hull), dop_part=table, iterations=6)
    settled = not (bound[0] <= 1e-9) and not (upper[0] <= 1e-9)  # as certify3d._test_level reads it
    assert not settled


# ---------------------------------------------------------------------------------------------
# witnesses (ExactScene)


def test_zero_area_triangle_gives_no_clearance_witness():
    # fcl's distance to a zero-area triangle is 0 wherever it lies: such triangles are left out
    box = trimesh.creation.box(extents=[1.0, 1.0, 1.0])
    faces = np.vstack([box.faces, [[box.faces[0][0], box.faces[0][0], box.faces[0][1]]]])
    body = solid_from_mesh(trimesh.Trimesh(box.vertices, faces, process=False))
    ball = solid_from_primitive("sphere", radius=0.1, pose=[0, 0, 1.2, 0, 0, 0, 1])  # 0.6 above the top face
    assert ExactScene(body, [ball]).hits(np.eye(4), 0.01) == []
    cert = certify_spatial(_translation([0, 0, 0], [0.3, 0, 0]), body, [ball], clearance=0.01)
    assert cert.verdict == "free", cert



def test_small_scale_capsule_gap_is_no_witness():
    # fcl's tolerances are absolute: at scale 1e-4 its capsule-triangle test reports contact
    # across a fifth of the radius, so the witnesses run in the scene's own frame
    s = 1e-4
    wall = trimesh.creation.annulus(r_min=0.99, r_max=1.0, height=2.0, sections=48)
    wall.apply_scale(s)
    body = solid_from_mesh(wall)
    r = 0.05 * s
    x = s + r + 0.2 * r  # outside the outer wall, beside its vertex at angle 0
    cap = solid_from_primitive("capsule", radius=r, height=2 * r, pose=[x, 0, 0, 0, 0, 0, 1])
    gap = trimesh.proximity.closest_point(wall, [[x, 0, 0]])[1][0] - r
    assert gap > 0.19 * r
    assert ExactScene(body, [cap]).hits(np.eye(4)) == []
