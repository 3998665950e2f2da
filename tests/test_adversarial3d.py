"""Adversarial tests of the spatial certified check (a ``free`` verdict is a proof).

Two defects are targeted:

- nearly rigid motion matrices (accepted by the motion class within its rigidity tolerance, or
  given raw as Bezier pieces) at large scale: the check must bound the body under the matrices
  AS GIVEN (a stretched sphere reaches farther than its radius);
- scenes at extreme scales, where python-fcl's absolute tolerances make ``fcl.distance`` (its
  signed-distance EPA) run for minutes: the answer must come in seconds.

Oracle (independent of ratmotion's evaluation and of fcl): the motion is evaluated densely
with scipy's ``BSpline`` on the control matrices as given, the body (sphere, capsule or box)
is sampled at every time (surface directions plus the exact support point towards the
obstacle; box vertices and face grids) and the samples are tested against the obstacle in
closed form (ball, or box in its own frame).  A sample inside the obstacle is a true
collision, and a sampled distance is an upper bound of the true one.

``RATMOTION_ADVERSARIAL=1`` runs the property tests with many more examples.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.interpolate import BSpline
from scipy.spatial.transform import Rotation

from ratmotion.geometry.certify3d import certify_spatial
from ratmotion.geometry.solids import solid_from_primitive
from ratmotion.errors import InvalidInputError
from ratmotion.motions.spatial import SpatialMotion, interpolate_spatial

HEAVY = os.environ.get("RATMOTION_ADVERSARIAL") == "1"
EXAMPLES = 400 if HEAVY else 20
N_TIMES = 4000 if HEAVY else 1500

# ---------------------------------------------------------------------------------------------
# oracle


def matrices_as_given(knots, control, degree, t):
    """M(t) / w(t) of the B-spline of the control matrices (scipy, not ratmotion)."""
    spl = BSpline(np.asarray(knots, float), np.asarray(control, float).reshape(len(control), 16),
                  degree, extrapolate=False)
    m = spl(np.clip(t, knots[degree], knots[-degree - 1])).reshape(-1, 4, 4)
    return m / m[:, :1, :1]


def _fibonacci(n):
    i = np.arange(n) + 0.5
    phi = np.arccos(1 - 2 * i / n)
    th = np.pi * (1 + 5**0.5) * i
    return np.c_[np.cos(th) * np.sin(phi), np.sin(th) * np.sin(phi), np.cos(phi)]


UNIT = _fibonacci(96)


def body_samples(kind, dims, M, toward):
    """(T, m, 3) world points of the body at normalized matrices M (T, 4, 4), including the
    point of the body extreme in the direction of ``toward`` (T, 3) for round bodies."""
    L, c = M[:, 1:, 1:], M[:, 1:, 0]
    if kind == "box":
        g = np.linspace(-0.5, 0.5, 5)
        face = np.array([[x, y] for x in g for y in g])
        pts = []
        for ax in range(3):
            for sgn in (-0.5, 0.5):
                p = np.insert(face, ax, sgn, axis=1)
                pts.append(p)
        local = np.unique(np.vstack(pts), axis=0) * dims["extents"]
        return c[:, None, :] + np.einsum("tij,mj->tmi", L, local)
    r = dims["radius"]
    h = dims.get("height", 0.0)
    axis_pts = np.c_[np.zeros((5, 2)), np.linspace(-h / 2, h / 2, 5)] if h else np.zeros((1, 3))
    n = toward / np.maximum(np.linalg.norm(toward, axis=1, keepdims=True), 1e-300)
    lt = np.einsum("tji,tj->ti", L, n)  # L^T n
    ustar = lt / np.maximum(np.linalg.norm(lt, axis=1, keepdims=True), 1e-300)
    U = np.concatenate([np.broadcast_to(UNIT, (len(M),) + UNIT.shape), ustar[:, None]], axis=1)
    pts = axis_pts[None, :, None, :] + r * U[:, None, :, :]  # (T, a, u, 3) body frame
    pts = pts.reshape(len(M), -1, 3)
    return c[:, None, :] + np.einsum("tij,tmj->tmi", L, pts)


def obstacle_distance(kind, ob, P):
    """Closed-form signed distance (<= 0 inside) of points P (..., 3) to the obstacle."""
    if kind == "sphere":
        return np.linalg.norm(P - ob["centre"], axis=-1) - ob["radius"]
    local = (P - ob["centre"]) @ ob["R"]  # R^T (p - c)
    q = np.abs(local) - ob["extents"] / 2
    out = np.linalg.norm(np.maximum(q, 0.0), axis=-1)
    inside = np.minimum(q.max(axis=-1), 0.0)
    return out + inside


# ---------------------------------------------------------------------------------------------
# generated scenes


def stretched(A, factor, direction, side):
    """A (n, 3, 3) times the stretch I + (factor - 1) n n^T on the body side or world side."""
    S = np.eye(3) + (factor - 1.0) * np.outer(direction, direction)
    return A @ S if side == "body" else S @ A


def make_case(seed):
    rng = np.random.default_rng(seed)
    size = 10 ** rng.uniform(-3, 8)
    offset = rng.normal(size=3) * 10 ** rng.uniform(0, 9) * (rng.uniform() < 0.8)
    kind = ["sphere", "capsule", "box"][rng.integers(3)]
    if kind == "sphere":
        dims = {"radius": size / 2}
    elif kind == "capsule":
        dims = {"radius": size / 4, "height": size / 2}
    else:
        dims = {"extents": size * rng.uniform(0.2, 1.0, 3)}
    n = int(rng.integers(2, 4))
    spread = size * 10 ** rng.uniform(-0.5, 1.5)
    pos = offset + rng.uniform(-1, 1, (n, 3)) * spread
    rot = Rotation.random(n, random_state=rng.integers(2**31)).as_quat()
    if rng.uniform() < 0.4:
        rot[:] = rot[0]
        rot[1:, :3] += rng.normal(size=(n - 1, 3)) * 1e-3
        rot /= np.linalg.norm(rot, axis=1, keepdims=True)
    rigid = interpolate_spatial(np.c_[pos, rot]).motion.with_positive_weights()
    sign = rng.choice([-1.0, 1.0])
    factor = 1.0 + sign * 10 ** rng.uniform(-12, -7)
    direction = rng.normal(size=3)
    direction /= np.linalg.norm(direction)
    ctrl = np.array(rigid.control)
    ctrl[:, 1:, 1:] = stretched(ctrl[:, 1:, 1:], factor, direction,
                                "body" if rng.uniform() < 0.5 else "world")
    knots, degree = np.array(rigid.knots), rigid.degree
    # the obstacle: near the body's real extreme point at a random time
    ts = float(rng.uniform(knots[degree], knots[-degree - 1]))
    M = matrices_as_given(knots, ctrl, degree, np.array([ts]))
    nvec = rng.normal(size=3)
    nvec /= np.linalg.norm(nvec)
    h = float(((body_samples(kind, dims, M, nvec[None])[0] - M[0, 1:, 0]) @ nvec).max())
    scale = np.abs(ctrl[:, 1:, 0] / ctrl[:, :1, 0]).max() + 2 * size
    g = max(abs(factor - 1.0) * size, 3e-10 * scale)
    gap = g * rng.uniform(-1.5, 3.0)
    okind = "sphere" if rng.uniform() < 0.5 else "box"
    osize = size * 10 ** rng.uniform(-1, 0.5)
    if okind == "sphere":
        ob = {"radius": osize / 2}
        ob["centre"] = M[0, 1:, 0] + nvec * (h + gap + ob["radius"])
        obstacle = solid_from_primitive("sphere", radius=ob["radius"],
                                        pose=np.r_[ob["centre"], 0, 0, 0, 1])
    else:
        # a box with one face normal along nvec
        z = np.array([0.0, 0.0, 1.0])
        R = Rotation.align_vectors([nvec], [z])[0]
        R = R * Rotation.from_euler("z", rng.uniform(0, 2 * np.pi))
        ext = osize * rng.uniform(0.3, 1.0, 3)
        ob = {"extents": ext, "R": R.as_matrix()}
        ob["centre"] = M[0, 1:, 0] + nvec * (h + gap + ext[2] / 2)
        obstacle = solid_from_primitive("box", extents=ext, pose=np.r_[ob["centre"], R.as_quat()])
    body_kw = ({"extents": dims["extents"]} if kind == "box" else dict(dims))
    body = solid_from_primitive(kind, **body_kw)
    return dict(kind=kind, dims=dims, body=body, knots=knots, degree=degree, ctrl=ctrl,
                okind=okind, ob=ob, obstacle=obstacle, ts=ts, factor=factor)


def oracle_min_distance(case, n_times):
    a, b = case["knots"][case["degree"]], case["knots"][-case["degree"] - 1]
    t = np.sort(np.r_[np.linspace(a, b, n_times), case["ts"]])
    M = matrices_as_given(case["knots"], case["ctrl"], case["degree"], t)
    toward = case["ob"]["centre"] - M[:, 1:, 0]
    P = body_samples(case["kind"], case["dims"], M, toward)
    return float(obstacle_distance(case["okind"], case["ob"], P).min())


@settings(deadline=None, max_examples=EXAMPLES)
@given(seed=st.integers(0, 2**32 - 1))
def test_near_rigid_motion_free_is_never_wrong(seed):
    """Near-rigid control matrices (stretch 1 +- 1e-12 .. 1e-7 in a random direction, on the
    body or the world side), offsets up to 1e9, bodies 1e-3 .. 1e8, an obstacle placed at
    about the stretch's reach from the real body: ``free`` never meets a sampled collision
    and its clearance bound never exceeds a sampled distance.  Motions the class rejects
    raise InvalidInputError naming the control positions; their Bezier pieces, given raw,
    are still checked soundly."""
    case = make_case(seed)
    try:
        motion = SpatialMotion(case["degree"], case["knots"], case["ctrl"])
        checked = motion
    except InvalidInputError as error:
        assert "control[" in str(error) and "rigid" in str(error)
        assert abs(case["factor"] - 1) > 1e-9  # only stretches beyond the tolerance
        from ratmotion.motions import bspline as bs

        checked = bs.bezier_segments(case["knots"], case["ctrl"], case["degree"])
    cert = certify_spatial(checked, case["body"], [case["obstacle"]], max_items=4000)
    d = oracle_min_distance(case, N_TIMES)
    if cert.verdict == "free":
        assert d > 0, (seed, d, cert)
        assert cert.min_distance <= d + 1e-12 * (1 + abs(d)), (seed, d, cert.min_distance)
    elif cert.verdict == "collision":
        assert cert.t_hit is not None


def stretched_sphere_case():
    """A sphere of radius 1e8 stretched along z by 1 + 4.9e-9 (accepted by the motion class:
    orthogonality defect 9.8e-9 < 1e-8) translating along x through x = 0 under a small box
    whose bottom lies 0.2 above the rigid sphere's top and 0.29 below the stretched top."""
    s = 1 + 4.9e-9
    ctrl = np.zeros((2, 4, 4))
    ctrl[:, 0, 0] = 1.0
    ctrl[:, 1:, 1:] = np.diag([1.0, 1.0, s])
    ctrl[0, 1, 0], ctrl[1, 1, 0] = -2e4, 2e4
    motion = SpatialMotion(1, np.array([0.0, 0.0, 1.0, 1.0]), ctrl)
    r = 1e8
    body = solid_from_primitive("sphere", radius=r)
    box = solid_from_primitive("box", extents=[0.2, 0.2, 0.2],
                               pose=[0.0, 0.0, r + 0.3, 0.0, 0.0, 0.0, 1.0])
    return motion, body, box, r, s


def test_stretched_sphere_is_not_free():
    """Fails without the stretch term in the certified margin (checked): the rigid sphere
    clears the box by 0.2 all along, the sphere under the matrices as given does not."""
    motion, body, box, r, s = stretched_sphere_case()
    # closed form: at t = 1/2 the top of the ellipsoid, (0, 0, r s), lies inside the box
    top = motion.matrices(0.5) @ np.array([1.0, 0.0, 0.0, r])
    assert top[3] > r + 0.2 + 0.28  # the box spans z in [r + 0.2, r + 0.4]
    cert = certify_spatial(motion, body, [box], tolerance=0.02)
    assert cert.verdict != "free"

    def overlap(t):  # closed form: height of the ellipsoid over the box's nearest column
        dx = max(abs(float(motion.matrices(t)[1, 0])) - 0.1, 0.0)
        q = dx / r
        return r * (s - 1) - s * dx * q / (1 + np.sqrt(1 - q * q)) - 0.2

    assert overlap(0.5) > 0.28
    if cert.verdict == "collision":  # a true contact, and a truly free prefix
        assert overlap(cert.t_hit) >= 0
        if cert.t_free is not None:
            assert overlap(cert.t_free) < 0


def test_projective_first_row_is_rejected_naming_the_entry():
    motion, body, box, r, s = stretched_sphere_case()
    ctrl = np.array(motion.control)
    ctrl[1, 0, 2] = 1e-300
    with pytest.raises(InvalidInputError, match=r"control\[1\]: entry \[0, 2\]"):
        SpatialMotion(1, motion.knots, ctrl)
    with pytest.raises(InvalidInputError, match=r"control\[0\]\[1\]: entry \[0, 2\]"):
        certify_spatial((np.array([0.0, 1.0]), ctrl[None]), body, [box])


def test_motion_file_outside_the_class_is_one_line_exit_2(tmp_path):
    import json

    motion, *_ = stretched_sphere_case()
    ctrl = np.array(motion.control)
    ctrl[:, 1:, 1:] = np.diag([1.0, 1.0, 1 + 1e-7])  # beyond the rigidity tolerance
    doc = {"format": "ratmotion-motion/1", "space": "spatial", "degree": 1,
           "knots": [0, 0, 1, 1], "control": ctrl.tolist()}
    (tmp_path / "m.json").write_text(json.dumps(doc))
    scene = tmp_path / "s.toml"
    scene.write_text(SCENE_HEAD + '[body]\nsphere = 1.0\n[[obstacles]]\nbox = [1.0, 1.0, 1.0]\n'
                     'pose = [0.0, 0.0, 10.0, 0.0, 0.0, 0.0, 1.0]\n[motion]\nfile = "m.json"\n')
    proc = subprocess.run([sys.executable, "-m", "ratmotion.cli", "check", str(scene)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in proc.stderr
    assert str(scene) in lines[0] and "control[0..1]" in lines[0] and "rigid" in lines[0]


# ---------------------------------------------------------------------------------------------
# scenes where fcl's signed distance hangs

SCENE_HEAD = 'format = "ratmotion-scene/1"\nname = "adv"\nspace = "spatial"\n'


def hang_scene(k=1.0):
    """A box body 8.6e5 across sliding just above a slightly rotated box obstacle: fcl's
    signed distance of the first hull ran for minutes (> 120 s) at this scale."""
    body = np.array([860000.0, 400000.0, 300000.0]) * k
    obst = np.array([2000000.0, 1000000.0, 1000000.0]) * k
    opose = [-750109.2460712862 * k, 221547.64870148923 * k, -370064.1213208472 * k,
             0.0, 0.0, 0.004829121834092508, 0.9999883397231747]
    poses = [[-3750109.246071286 * k, 926896.2288160877 * k, -370064.1213208472 * k, 0, 0, 0, 1],
             [-683502.230513081 * k, 927253.6895623768 * k, -370064.1213208472 * k, 0, 0, 0, 1],
             [2249890.753928714 * k, 926896.2288160877 * k, -370064.1213208472 * k, 0, 0, 0, 1]]
    return body, obst, np.array(opose), np.array(poses, float)


def _toml(k):
    body, obst, opose, poses = hang_scene(k)
    f = lambda a: "[" + ", ".join(repr(float(x)) for x in a) + "]"  # noqa: E731
    q = opose[3:] / np.linalg.norm(opose[3:])
    return (SCENE_HEAD + f"[body]\nbox = {f(body)}\n[[obstacles]]\nbox = {f(obst)}\n"
            f"pose = {f(np.r_[opose[:3], q])}\n[motion]\nposes = [{', '.join(f(p) for p in poses)}]\n")


def test_hang_scene_answers_in_seconds_with_a_true_witness(tmp_path):
    import json

    path = tmp_path / "hang.toml"
    path.write_text(_toml(1.0))
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "ratmotion.cli", "check", str(path),
                           "--clearance", "100", "--json"],
                          capture_output=True, text=True, timeout=60)
    elapsed = time.perf_counter() - t0
    assert proc.returncode in (0, 1, 3), proc.stderr
    assert elapsed < 60
    out = json.loads(proc.stdout)
    # independent verdict: dense sampling of the body's boundary against the obstacle box
    body, obst, opose, poses = hang_scene(1.0)
    motion = interpolate_spatial(poses).motion
    t = np.linspace(0, 1, 4001)
    M = matrices_as_given(motion.knots, motion.control, motion.degree, t)
    R = Rotation.from_quat(opose[3:] / np.linalg.norm(opose[3:])).as_matrix()
    ob = {"centre": opose[:3], "R": R, "extents": obst}
    P = body_samples("box", {"extents": body}, M, None)
    d = obstacle_distance("box", ob, P).min(axis=1)
    assert d.min() <= 100  # the rotated obstacle's corner rises into the clearance
    assert out["verdict"] != "free"
    if out["verdict"] == "collision":
        # the witness: some sampled body point within the clearance near t_hit, and the
        # certified prefix before it has every sample farther than the clearance
        th, tf = out["t_hit"], out["t_free"]
        Mh = matrices_as_given(motion.knots, motion.control, motion.degree,
                               np.linspace(th - 1e-9, th, 3))
        dh = obstacle_distance("box", ob, body_samples("box", {"extents": body}, Mh, None)).min()
        assert dh <= 100 * (1 + 1e-9) + 1e-3
        if tf is not None:
            assert d[t < tf].min() > 100


def test_hang_scene_frame_is_scale_invariant():
    """The same scene scaled by 1e-6 (where fcl is fast) gives the same verdict and
    contact time: the check works in one frame scaled by the scene's extent."""
    out = []
    for k in (1.0, 1e-6):
        body, obst, opose, poses = hang_scene(k)
        q = opose[3:] / np.linalg.norm(opose[3:])
        b = solid_from_primitive("box", extents=body)
        o = solid_from_primitive("box", extents=obst, pose=np.r_[opose[:3], q])
        cert = certify_spatial(interpolate_spatial(poses).motion, b, [o], clearance=100 * k)
        out.append(cert)
    assert out[0].verdict == out[1].verdict
    if out[0].t_hit is not None:
        assert abs(out[0].t_hit - out[1].t_hit) <= 2e-3


@pytest.mark.parametrize("k", [1e-6, 1.0, 1e3])
def test_extreme_scale_scenes_answer_quickly_and_soundly(k):
    """Near-parallel box faces at clearance just above the gap, at scales 1e-6 .. 1e9."""
    rng = np.random.default_rng(int(np.log10(k) + 10))
    for _ in range(4):
        e = np.array([8.6e5, 4e5, 3e5]) * k
        ext = np.array([2e6, 1e6, 1e6]) * k
        oc = rng.uniform(-1, 1, 3) * 1e6 * k
        q = Rotation.from_euler("z", rng.uniform(0, 0.01)).as_quat()
        g = 10 ** rng.uniform(2, 4) * k
        y = oc[1] + ext[1] / 2 + e[1] / 2 + g
        poses = np.array([[oc[0] - 3e6 * k, y, oc[2], 0, 0, 0, 1],
                          [oc[0], y + 500 * k, oc[2], 0, 0, 0, 1],
                          [oc[0] + 3e6 * k, y, oc[2], 0, 0, 0, 1]])
        motion = interpolate_spatial(poses).motion
        body = solid_from_primitive("box", extents=e)
        obst = solid_from_primitive("box", extents=ext, pose=np.r_[oc, q])
        t0 = time.perf_counter()
        cert = certify_spatial(motion, body, [obst], clearance=100 * k)
        assert time.perf_counter() - t0 < 30
        t = np.linspace(0, 1, 3001)
        M = matrices_as_given(motion.knots, motion.control, motion.degree, t)
        ob = {"centre": oc, "R": Rotation.from_quat(q).as_matrix(), "extents": ext}
        d = obstacle_distance("box", ob, body_samples("box", {"extents": e}, M, None)).min()
        if cert.verdict == "free":
            assert d > 100 * k and cert.min_distance <= d * (1 + 1e-12)


@settings(deadline=None, max_examples=EXAMPLES)
@given(seed=st.integers(0, 2**32 - 1))
def test_stretch_bound_dominates_dense_defect(seed):
    """``stretch_bounds`` of raw Bezier pieces (rigid pieces perturbed by up to 1e-3, any
    weights > 0) is at least ``||A A^T / w^2 - I||_2`` at 2001 times of each piece, and
    rounding-small for rigid pieces."""
    from ratmotion.geometry.certify3d import stretch_bounds
    from ratmotion.motions import bspline as bs

    rng = np.random.default_rng(seed)
    poses = np.c_[rng.normal(size=(3, 3)) * 10 ** rng.uniform(-3, 9),
                  Rotation.random(3, random_state=rng.integers(2**31)).as_quat()]
    rigid = interpolate_spatial(poses).motion.with_positive_weights()
    br, ctrl = bs.bezier_segments(rigid.knots, rigid.control, rigid.degree)
    assert np.all(stretch_bounds(ctrl) < 1e-11)
    noisy = ctrl.copy()
    noisy[:, :, 1:, 1:] *= 1 + rng.normal(size=noisy[:, :, 1:, 1:].shape) * 10 ** rng.uniform(-12, -3)
    eps = stretch_bounds(noisy)
    k = ctrl.shape[1] - 1
    u = np.linspace(0, 1, 2001)
    from math import comb

    B = np.array([comb(k, j) * u**j * (1 - u) ** (k - j) for j in range(k + 1)]).T
    M = np.einsum("tj,sjab->stab", B, noisy)
    L = M[..., 1:, 1:] / M[..., :1, :1]
    D = np.linalg.norm(L @ np.swapaxes(L, -1, -2) - np.eye(3), ord=2, axis=(-2, -1))
    assert np.all(D.max(axis=1) <= eps), (D.max(axis=1), eps)
