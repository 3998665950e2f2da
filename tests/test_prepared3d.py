"""Tests of the prepared 3-D certified check (prepared3d, batched level tests).

- A regression test of a shortcut the check must not take (``NEAR_SHARE``): if pairs whose
  26-DOP bound is below ``-NEAR_SHARE * hull half diagonal`` get no Gilbert steps and no fcl
  direction and are marked touching, a large *rotated* box defeats it: its k-DOP overlaps a nearby
  elongated hull by a fraction of the *box's* size whatever the true gap, and a convex body's
  hull does not shrink below the body's size when time pieces are split, so such a pair is
  never certified: a capsule 0.5 away from a box face comes back ``undecided`` (after ~30 s with
  the default limits) where the check proves it ``free`` at depth 0.
- Property tests: a body point placed inside an obstacle (independent closed-form containment)
  is never certified free and never inside the certified prefix; prepared, pickled and plain
  inputs give the same certificate; the surface hierarchy's covers contain their subtrees'
  triangles (linear programming).
"""

from __future__ import annotations

import pickle
from fractions import Fraction

import numpy as np
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog
from scipy.spatial.transform import Rotation

from ratmotion.geometry.certify3d import certify_spatial
from ratmotion.geometry.prepared3d import _surface_tree, prepare_body3d, prepare_scene3d
from ratmotion.geometry.solids import solid_from_mesh, solid_from_primitive
from ratmotion.motions.spatial import interpolate_spatial


def _capsule_beside_rotated_box(box_size: float, gap: float):
    """A capsule (radius 0.2, cap distance 4) sliding parallel to the +x face of a rotated cube,
    its surface ``gap`` from the face; returns (motion, body, box, closed-form gap)."""
    R = Rotation.from_euler("xyz", [0.3, 0.5, 0.7])
    box = solid_from_primitive("box", extents=[box_size] * 3, pose=np.r_[0, 0, 0, R.as_quat()])
    n = R.apply([1.0, 0, 0])
    d = R.apply([0, 1.0, 1.0]) / np.sqrt(2)
    e = np.cross(n, d)
    centre = n * (box_size / 2 + gap + 0.2)
    q = Rotation.align_vectors([d], [[0, 0, 1.0]])[0].as_quat()
    body = solid_from_primitive("capsule", radius=0.2, height=4.0)
    poses = np.array([np.r_[centre - 0.5 * e, q], np.r_[centre + 0.5 * e, q]])
    motion = interpolate_spatial(poses).motion
    # closed form: cap centres in the box frame; the segment stays over the face (|y|,|z| <
    # size/2), so its distance to the box is its x-coordinate minus size/2
    ts = np.linspace(0, 1, 201)
    M = motion.matrices(ts)
    ends = np.einsum("tij,kj->tki", M[:, 1:, 1:], body.core) + M[:, None, 1:, 0]
    local = R.inv().apply(ends.reshape(-1, 3))
    assert np.all(np.abs(local[:, 1:]) < box_size / 2)
    true_gap = float((local[:, 0] - box_size / 2).min() - 0.2)
    return motion, body, box, true_gap


def test_capsule_beside_large_rotated_box_is_certified_free():
    motion, body, box, true_gap = _capsule_beside_rotated_box(100.0, 0.5)
    assert abs(true_gap - 0.5) < 1e-9
    cert = certify_spatial(motion, body, [box], max_depth=4)
    # the body is 0.5 (an eighth of its length) away at every time: a convex body, one hull
    # test suffices (a free verdict with hull_tests=1 is within reach)
    assert cert.verdict == "free", cert
    assert 0 < cert.min_distance <= true_gap


def test_capsule_beside_small_rotated_box_is_certified_free():
    # the same configuration with a box of size 10 (its k-DOP overhang stays small): free
    motion, body, box, true_gap = _capsule_beside_rotated_box(10.0, 0.5)
    cert = certify_spatial(motion, body, [box], max_depth=4)
    assert cert.verdict == "free", cert
    assert 0 < cert.min_distance <= true_gap


# ---------------------------------------------------------------------------------------------
# property tests


def _inside_closed_form(ob, x):
    loc = ob.pose[1:, 1:].T @ (x - ob.pose[1:, 0])
    p = ob.params
    if ob.kind == "sphere":
        return np.linalg.norm(loc) <= p["radius"]
    if ob.kind == "box":
        return bool(np.all(np.abs(loc) <= np.asarray(p["extents"]) / 2))
    z = np.clip(loc[2], -p["height"] / 2, p["height"] / 2)
    return np.linalg.norm(loc - [0, 0, z]) <= p["radius"]  # capsule


def _primitive(kind, rng, s, pose=None):
    if kind == "box":
        return solid_from_primitive("box", extents=rng.uniform(0.3, 2, 3) * s, pose=pose)
    if kind == "sphere":
        return solid_from_primitive("sphere", radius=rng.uniform(0.3, 1) * s, pose=pose)
    return solid_from_primitive(kind, radius=rng.uniform(0.1, 0.5) * s, height=rng.uniform(0.3, 2) * s,
                                pose=pose)


def _grazing_scene(seed):
    """A body point (a vertex of the inscribed mesh: a true body point) at a random time is put
    just inside (``pen``) or just outside an obstacle that touches the body from outside."""
    rng = np.random.default_rng(seed)
    s = 10 ** rng.uniform(-3, 4)
    off = rng.normal(size=3) * 10 ** rng.uniform(0, 4) * (rng.random() < 0.5)
    body = _primitive(rng.choice(["box", "sphere", "capsule", "cylinder"]), rng, s)
    n = int(rng.integers(2, 4))
    poses = np.c_[off + rng.uniform(-3 * s, 3 * s, (n, 3)), Rotation.random(n, random_state=rng).as_quat()]
    motion = interpolate_spatial(poses).motion
    tstar = float(rng.uniform(0, 1))
    M = motion.matrices(np.array([tstar]))[0]
    u = rng.normal(size=3)
    u /= np.linalg.norm(u)
    bw = np.asarray(body.mesh.vertices) @ M[1:, 1:].T + M[1:, 0]
    x = bw[np.argmax(bw @ u)]
    ob0 = _primitive(rng.choice(["box", "sphere", "capsule"]), rng, s * 10 ** rng.uniform(-0.5, 0.5))
    f = int(rng.integers(len(ob0.mesh.faces)))
    q = rng.dirichlet([1, 1, 1]) @ ob0.mesh.triangles[f]
    nout = ob0.mesh.face_normals[f]
    R = Rotation.from_rotvec(u * rng.uniform(0, 2 * np.pi)) * Rotation.align_vectors([-u], [nout])[0]
    pen = bool(rng.random() < 0.6)
    delta = 10 ** rng.uniform(-6, -2) * s
    T = x - R.apply(q + (-delta if pen else delta) * nout)
    p = ob0.params
    kw = {"extents": p["extents"]} if ob0.kind == "box" else (
        {"radius": p["radius"]} if ob0.kind == "sphere" else {"radius": p["radius"], "height": p["height"]})
    ob = solid_from_primitive(ob0.kind, pose=np.r_[T, R.as_quat()], **kw)
    hit = pen and _inside_closed_form(ob, x)
    return motion, body, [ob], tstar, hit


@settings(deadline=None, max_examples=10)
@given(seed=st.integers(0, 2**32 - 1))
def test_known_contact_is_never_certified(seed):
    motion, body, obstacles, tstar, hit = _grazing_scene(seed)
    cert = certify_spatial(motion, body, obstacles, max_items=600, max_depth=18)
    if hit:
        assert cert.verdict != "free", (seed, cert)
        assert cert.t_free is None or cert.t_free <= tstar, (seed, cert, tstar)
    if cert.verdict == "collision":
        assert cert.t_free is None or cert.t_free <= cert.t_hit
        assert cert.t_hit - (cert.t_free or 0.0) <= 1e-3 + 1e-12


@settings(deadline=None, max_examples=10)
@given(seed=st.integers(0, 2**32 - 1))
def test_prepared_and_pickled_inputs_agree_with_plain_solids(seed):
    motion, body, obstacles, _, _ = _grazing_scene(seed)
    kw = dict(max_items=600, max_depth=18)
    plain = certify_spatial(motion, body, obstacles, **kw)
    ps = pickle.loads(pickle.dumps(prepare_scene3d(obstacles)))
    pb = pickle.loads(pickle.dumps(prepare_body3d(body)))
    twin = solid_from_primitive(body.kind, pose=None, **{k: v for k, v in body.params.items()})
    assert prepare_body3d(twin) is prepare_body3d(body)  # equal geometry: one cache entry
    for o, b in ((ps, body), (ps, pb.solid), (obstacles, twin)):
        c = certify_spatial(motion, b, o, **kw)
        assert (c.verdict, c.t_hit, c.t_free, c.obstacle, c.min_distance) == \
            (plain.verdict, plain.t_hit, plain.t_free, plain.obstacle, plain.min_distance)


def _hull_excess(P, X):
    """How far points X lie outside hull(P) in exact rational arithmetic: the largest
    ``(n . x - d) / |n|`` over the planes through three points of P with every point of P on
    one side (the hull's facet planes when P spans a volume); None when P spans none."""
    from itertools import combinations

    Q = [[Fraction(float(v)) for v in p] for p in np.unique(np.asarray(P, float), axis=0)]
    Y = [[Fraction(float(v)) for v in x] for x in np.unique(np.asarray(X, float), axis=0)]

    def sub(a, b):
        return [a[0] - b[0], a[1] - b[1], a[2] - b[2]]

    def dot(a, b):
        return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]

    worst, planes = None, 0
    for a, b, c in combinations(Q, 3):
        u, v = sub(b, a), sub(c, a)
        n = [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]]
        if n == [0, 0, 0]:
            continue
        d = dot(n, a)
        side = [dot(n, q) - d for q in Q]
        if max(side) > 0 and min(side) < 0:
            continue
        if max(side) > 0:
            n, d = [-n[0], -n[1], -n[2]], -d
        if all(sv == 0 for sv in side):
            return None  # flat: no volume
        planes += 1
        e = max(dot(n, y) - d for y in Y) / Fraction(float(np.sqrt(float(dot(n, n)))))
        worst = e if worst is None else max(worst, e)
    return worst if planes >= 4 else None


def _lp_slacks(P, X):
    """Smallest L1 slacks s_k with X[k] - s_k in hull(P), all points in one LP (normalized
    coordinates)."""
    c0 = P.mean(axis=0)
    sc = np.abs(P - c0).max() + np.abs(X - c0).max() + 1e-300
    P, X = (P - c0) / sc, (X - c0) / sc
    m, k = len(P), len(X)
    w = m + 6
    A = np.zeros((4 * k, w * k))
    for i in range(k):
        r, c = 4 * i, w * i
        A[r:r + 3, c:c + m], A[r:r + 3, c + m:c + m + 3], A[r:r + 3, c + m + 3:c + w] = P.T, np.eye(3), -np.eye(3)
        A[r + 3, c:c + m] = 1
    b = np.c_[X, np.ones(k)].ravel()
    cost = np.tile(np.r_[np.zeros(m), np.ones(6)], k)
    res = linprog(cost, A_eq=A, b_eq=b, bounds=(0, None), method="highs")
    assert res.status == 0
    return res.x.reshape(k, w)[:, m:].sum(axis=1) * sc


@settings(deadline=None, max_examples=10)
@given(seed=st.integers(0, 2**32 - 1), T=st.sampled_from([1, 2, 3, 5, 6, 9, 13]),
       flat=st.booleans(), dup=st.booleans())
def test_surface_tree_covers_contain_their_triangles(seed, T, flat, dup):
    rng = np.random.default_rng(seed)
    c = rng.normal(size=(T, 1, 3)) * rng.uniform(0.1, 10, 3)
    tris = c + rng.normal(size=(T, 3, 3)) * 10 ** rng.uniform(-3, 0)
    if flat:
        tris[..., 2] = 0.0
    if dup:
        tris = np.concatenate([tris, tris[:2]])
    tris = tris * 10 ** rng.uniform(-3, 5) + rng.normal(size=3) * 10 ** rng.uniform(0, 6)
    pts, children = _surface_tree(tris)
    assert np.all(np.isfinite(pts))

    def leaves(i):
        return [i] if children[i, 0] < 0 else leaves(children[i, 0]) + leaves(children[i, 1])

    leaf_sets = [{tuple(v) for v in pts[j]} for j in leaves(0)]
    for t in tris:  # every triangle is a leaf of the root's subtree
        assert any(all(tuple(v) in ls for v in t) for ls in leaf_sets)
    for i in range(len(pts)):
        V = np.unique(np.concatenate([pts[j] for j in leaves(i)]), axis=0)
        size = np.abs(pts[i] - pts[i].mean(axis=0)).max()
        mag = np.abs(pts[i]).max()
        excess = _hull_excess(pts[i], V) if len(np.unique(pts[i], axis=0)) == 8 else None
        if excess is not None:  # a box: exactly, not within an LP's tolerances
            assert excess <= 0, (i, float(excess))
            continue
        slack = _lp_slacks(pts[i], V)
        assert np.all(slack <= 1e-9 * size + 1e-13 * mag), (i, slack.max())


@settings(deadline=None, max_examples=2)
@given(seed=st.integers(0, 2**32 - 1), sub=st.sampled_from([2, 3]), ring=st.booleans())
def test_lazy_covers_of_large_groups_contain_their_triangles(seed, sub, ring):
    """Groups larger than the frame sample (FRAME_SAMPLE points) choose their box frame on a
    subsample; their boxes must still contain every vertex of the group's triangles, in
    whatever order and batches the nodes are asked for."""
    rng = np.random.default_rng(seed)
    if ring:  # arcs of a tube: the principal variances tie
        mesh = trimesh.creation.torus(1.0, 0.25, 16 * sub, 16)
    else:  # a squashed, dented sphere of 320 or 1280 triangles
        mesh = trimesh.creation.icosphere(subdivisions=sub)
        mesh.vertices = mesh.vertices * rng.uniform(0.05, 3, 3) * rng.uniform(0.8, 1.2, (len(mesh.vertices), 1))
    mesh.vertices = mesh.vertices * 10 ** rng.uniform(-2, 3) + rng.normal(size=3) * 10 ** rng.uniform(0, 4)
    body = solid_from_mesh(mesh)
    pb = prepare_body3d(body)
    V = np.asarray(body.mesh.triangles, float)
    nodes = rng.permutation(min(31, len(pb.children)))
    got = {}
    for batch in np.array_split(nodes, 3):
        for i, cover in zip(batch, pb.covers(batch)[0]):
            got[int(i)] = cover
    ch = pb.children

    def subtree_vertices(i):
        if ch[i, 0] < 0:
            return pb.covers([i])[0][0]
        return np.concatenate([subtree_vertices(ch[i, 0]), subtree_vertices(ch[i, 1])])

    assert {tuple(v) for v in subtree_vertices(0)} >= {tuple(v) for v in V.reshape(-1, 3)}
    for i, cover in got.items():
        X = np.unique(subtree_vertices(i), axis=0)
        size = np.abs(cover - cover.mean(axis=0)).max()
        slack = _lp_slacks(cover, X)
        assert np.all(slack <= 1e-9 * size + 1e-13 * np.abs(cover).max()), (i, slack.max())


def test_broad_phase_by_size_classes_returns_every_part_within_reach():
    """A mesh of 400 small triangles and 8 large ones (as an apartment's floor and walls among
    its furniture): the parts are split into two size classes, and for random query boxes
    every part whose box lies within the query's distance (brute force over all part boxes)
    is among the pairs returned; the classes hold every part once."""
    from ratmotion.geometry.prepared3d import prepare_scene3d
    from ratmotion.geometry.solids import solid_from_mesh

    rng = np.random.default_rng(5)
    small = rng.uniform(-1, 1, (400, 1, 3)) + rng.normal(scale=0.01, size=(400, 3, 3))
    big = rng.uniform(-1, 1, (8, 1, 3)) + rng.normal(scale=0.8, size=(8, 3, 3))
    tris = np.concatenate([small, big])
    mesh = trimesh.Trimesh(tris.reshape(-1, 3), np.arange(3 * len(tris)).reshape(-1, 3), process=False)
    scene = prepare_scene3d([solid_from_mesh(mesh, solid=False)])
    assert len(scene.classes) == 2
    index = np.sort(np.concatenate([c[1] for c in scene.classes]))
    assert np.array_equal(index, np.arange(scene.field.n_parts))
    lo, hi = scene.field.lo, scene.field.hi
    for _ in range(30):
        c = rng.uniform(-1.2, 1.2, 3) / scene.scale
        h = rng.uniform(0, 0.05, 3) / scene.scale
        extra = float(np.linalg.norm(h)) + rng.uniform(0, 0.1) / scene.scale
        pi, pj = scene.near_pairs(np.array([7]), c[None], np.array([extra]))
        assert np.all(pi == 7)
        reach = extra - float(np.linalg.norm(h))  # what a part left out must be farther than
        gap = np.maximum(np.maximum(lo - (c + h), (c - h) - hi), 0.0)
        within = np.flatnonzero(np.linalg.norm(gap, axis=1) <= reach)
        assert set(within.tolist()) <= set(pj.tolist())
        assert scene.count_near(c[None], np.array([extra]))[0] == len(pj)
