"""The space objects of ratmotion.planning.spaces against independent computations.

Each space's ``pose_to_matrix`` against the closed form (planar rotation by phi; the
quaternion rotation matrix written out), its ``certify`` and ``sweep`` against the geometry
functions called directly and against closed-form sweeps of translated boxes, its pose
clearances and sampled distances against the distances of circles and spheres, ``space_of`` on
the bundled planar and spatial scenes, and the refusal of unknown names and bad options (a
RatmotionError naming the field).
"""

from __future__ import annotations

import json
import subprocess
import sys
import warnings
from pathlib import Path

import common
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import Point, box

from ratmotion.errors import InvalidInputError, RatmotionError
from ratmotion.geometry.certify import certify_planar
from ratmotion.geometry.figures import PlanarShape
from ratmotion.motions.planar import PlanarMotion
from ratmotion.planning.scene.loader import load_scene
from ratmotion.planning.spaces import PLANAR, SPACES, SPATIAL, CheckOptions, space_of

ROOT = Path(__file__).resolve().parent.parent
SCENES = ROOT / "scenes"

finite = st.floats(-50, 50, allow_nan=False)


def planar_translation(p0, p1) -> PlanarMotion:
    """Degree-1 planar motion from position p0 to p1 (no rotation), control matrices written
    out by hand: [[1, 0, 0], [x, 1, 0], [y, 0, 1]]."""
    E = np.zeros((2, 3, 3))
    for j, (x, y) in enumerate((p0, p1)):
        E[j] = [[1.0, 0.0, 0.0], [x, 1.0, 0.0], [y, 0.0, 1.0]]
    return PlanarMotion(1, np.array([0.0, 0.0, 1.0, 1.0]), E)


@settings(deadline=None, max_examples=40)
@given(finite, finite, st.floats(-10, 10))
def test_planar_pose_to_matrix_is_the_rotation_then_translation(x, y, phi):
    m = PLANAR.pose_to_matrix(np.array([x, y, phi]))
    c, s = np.cos(phi), np.sin(phi)
    assert np.allclose(m, [[1, 0, 0], [x, c, -s], [y, s, c]], rtol=0, atol=1e-12)
    # the matrix maps a body point p to R p + (x, y)
    p = np.array([0.3, -1.7])
    assert np.allclose(m[1:, 1:] @ p + m[1:, 0], [x + c * p[0] - s * p[1], y + s * p[0] + c * p[1]])


@settings(deadline=None, max_examples=40)
@given(st.tuples(finite, finite, finite),
       st.tuples(*[st.floats(-1, 1) for _ in range(4)]).filter(lambda q: np.linalg.norm(q) > 0.1))
def test_spatial_pose_to_matrix_is_the_quaternion_rotation(p, q):
    q = np.asarray(q) / np.linalg.norm(q)
    x, y, z, w = q  # scalar last
    R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                  [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                  [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    m = SPATIAL.pose_to_matrix(np.concatenate([p, q]))
    assert m.shape == (4, 4)
    assert np.allclose(m[0], [1, 0, 0, 0], atol=0)
    assert np.allclose(m[1:, 0], p, atol=1e-12)
    assert np.allclose(m[1:, 1:], R, atol=1e-12)


def test_sizes_match_the_scene_format():
    planar, spatial = load_scene(SCENES / "free.toml"), load_scene(SCENES / "spatial_hollow.toml")
    for scene, space in ((planar, PLANAR), (spatial, SPATIAL)):
        assert space.dim == scene.dim == scene.bounds.shape[1]
        assert space.pose_size == scene.motion.poses.shape[1]
        assert space.name == scene.space
    assert (PLANAR.planar, SPATIAL.planar) == (True, False)
    assert (PLANAR.measure, SPATIAL.measure) == ("area", "volume")
    assert SPACES == (PLANAR, SPATIAL)


def test_space_of_the_bundled_scenes_and_their_motions():
    for path in sorted(SCENES.glob("*.toml")):
        scene = load_scene(path)
        space = space_of(scene)
        assert space is (SPATIAL if scene.space == "spatial" else PLANAR), path.name
        assert space_of(scene.space) is space and space_of(space) is space
        if scene.motion is not None:
            motion, _ = space.scene_motion(scene)
            # the motion's own space: planar, or spatial / spherical for 4x4 control matrices
            assert space_of(motion) is space
            assert np.shape(motion.control)[1:] == (space.dim + 1, space.dim + 1)


@pytest.mark.parametrize("bad", ["Planar", "3d", "", "spatial "])
def test_an_unknown_space_name_is_refused_by_field(bad):
    with pytest.raises(RatmotionError, match=r"^space: expected 'planar' or 'spatial'") as info:
        space_of(bad)
    assert isinstance(info.value, InvalidInputError) and repr(bad) in str(info.value)


@pytest.mark.parametrize("bad", [None, 3, object(), {"space": "planar"}])
def test_a_value_without_a_space_is_refused_by_field(bad):
    with pytest.raises(InvalidInputError, match=r"^space: "):
        space_of(bad)


@pytest.mark.parametrize("kw, field", [({"tolerance": 0.0}, "tolerance"), ({"tolerance": 1.5}, "tolerance"),
                                       ({"clearance": -1.0}, "clearance"),
                                       ({"clearance": float("inf")}, "clearance"),
                                       ({"clearance": float("nan")}, "clearance"),
                                       ({"clearance_gap": 1.0}, "clearance_gap"),
                                       ({"clearance_gap": float("nan")}, "clearance_gap")])
def test_check_options_name_the_bad_field(kw, field):
    with pytest.raises(InvalidInputError, match=rf"^{field}: must"):
        CheckOptions(**kw)


@pytest.mark.parametrize("name, opts", [
    ("free.toml", CheckOptions(tolerance=1e-3)),
    ("collision.toml", CheckOptions(tolerance=1e-3)),
    ("near_contact.toml", CheckOptions(tolerance=1e-2, clearance=0.05)),
    ("ring.toml", CheckOptions(clearance_gap=0.05)),
    ("free.toml", CheckOptions(bound_clearance=False, clearance=0.1, t_range=(0.2, 0.6))),
])
def test_planar_certify_is_certify_planar(name, opts):
    scene = load_scene(SCENES / name)
    body, obstacles = PLANAR.scene_geometry(scene)
    motion, _ = PLANAR.scene_motion(scene)
    got = PLANAR.certify(motion, body, obstacles, opts)
    kw = {"clearance": opts.clearance, "bound_clearance": opts.bound_clearance,
          "t_range": opts.t_range}
    kw.update({k: v for k, v in (("tolerance", opts.tolerance),
                                  ("clearance_gap", opts.clearance_gap)) if v is not None})
    want = certify_planar(motion, scene.body, list(scene.obstacles), **kw)
    assert (got.verdict, got.t_free, got.t_hit, got.obstacle, got.min_distance, got.t_range) == (
        want.verdict, want.t_free, want.t_hit, want.obstacle, want.min_distance, want.t_range)
    assert got.stats.as_dict() == want.stats.as_dict()


def test_spatial_certify_is_certify_spatial_and_refuses_a_clearance_gap():
    from ratmotion.geometry.certify3d import certify_spatial

    scene = load_scene(SCENES / "spatial_ring_rod.toml")
    body, obstacles = SPATIAL.scene_geometry(scene)
    motion, _ = SPATIAL.scene_motion(scene)
    for opts in (CheckOptions(), CheckOptions(tolerance=1e-2, clearance=1e-4, bound_clearance=False)):
        got = SPATIAL.certify(motion, *SPATIAL.prepare(body, obstacles), opts)
        kw = {"clearance": opts.clearance}
        if opts.tolerance is not None:
            kw["tolerance"] = opts.tolerance
        want = certify_spatial(motion, body, obstacles, **kw)
        assert (got.verdict, got.t_free, got.t_hit, got.obstacle, got.min_distance) == (
            want.verdict, want.t_free, want.t_hit, want.obstacle, want.min_distance)
    with pytest.raises(InvalidInputError, match=r"^clearance_gap: planar checks only"):
        SPATIAL.certify(motion, body, obstacles, CheckOptions(clearance_gap=0.1))


def test_certify_on_a_translated_box_against_the_gap():
    # a 1 x 0.5 box translates by 3 along x below a box obstacle at height g above it: free
    # with every clearance below g, a collision with a clearance above g (the distance is g)
    body = box(-0.5, -0.25, 0.5, 0.25)
    g = 0.4
    obstacle = box(1.0, 0.25 + g, 2.0, 1.0)
    motion = planar_translation((0.0, 0.0), (3.0, 0.0))
    free = PLANAR.certify(motion, body, [obstacle], CheckOptions(clearance=0.9 * g))
    assert free.verdict == "free" and free.min_distance <= g + 1e-9
    hit = PLANAR.certify(motion, body, [obstacle], CheckOptions(clearance=1.1 * g))
    assert hit.verdict == "collision" and hit.obstacle == 0


@settings(deadline=None, max_examples=10)
@given(st.floats(0.2, 2.0), st.floats(0.2, 2.0), st.floats(0.5, 4.0))
def test_planar_sweep_brackets_the_translated_rectangle(w, h, d):
    # a w x h rectangle translated by d along x sweeps a (w + d) x h rectangle
    motion = planar_translation((0.0, 0.0), (d, 0.0))
    body = box(-w / 2, -h / 2, w / 2, h / 2)
    res = PLANAR.sweep(motion, body, rel_gap=0.05)
    area = (w + d) * h
    assert res.lower <= area * (1 + 1e-9) and area <= res.upper * (1 + 1e-9)
    assert res.converged and (res.upper - res.lower) <= 0.05 * res.upper


def test_sweep_dispatch_is_the_geometry_sweep():
    from ratmotion.geometry.solids import solid_from_primitive
    from ratmotion.geometry.sweep import swept_area
    from ratmotion.geometry.sweep3d import swept_volume

    scene = load_scene(SCENES / "free.toml")
    body, _ = PLANAR.scene_geometry(scene)
    motion, _ = PLANAR.scene_motion(scene)
    got, want = PLANAR.sweep(motion, body, rel_gap=0.05), swept_area(motion, scene.body, rel_gap=0.05)
    assert (got.lower, got.upper, got.pieces) == (want.lower, want.upper, want.pieces)
    # a unit cube translated by 2 along x sweeps a 3 x 1 x 1 box
    cube = solid_from_primitive("box", extents=[1, 1, 1])
    motion3 = common.translation([0, 0, 0], [2, 0, 0])
    got3 = SPATIAL.sweep(motion3, cube, rel_gap=0.05)
    want3 = swept_volume(motion3, cube, rel_gap=0.05)
    assert (got3.lower, got3.upper) == (want3.lower, want3.upper)
    assert got3.lower <= 3.0 + 1e-9 <= got3.upper + 2e-9


def test_sweep_takes_rel_gap_by_keyword_only():
    from ratmotion.geometry.solids import solid_from_primitive
    from ratmotion.geometry.sweep import swept_area
    from ratmotion.geometry.sweep3d import swept_volume

    motion = planar_translation((0.0, 0.0), (1.0, 0.0))
    with pytest.raises(TypeError, match="positional"):
        swept_area(motion, box(0, 0, 1, 1), 0.01)
    with pytest.raises(TypeError, match="positional"):
        swept_volume(common.translation([0, 0, 0], [1, 0, 0]),
                     solid_from_primitive("box", extents=[1, 1, 1]), 0.01)
    with pytest.raises(InvalidInputError, match=r"^rel_gap: "):
        PLANAR.sweep(motion, box(0, 0, 1, 1), rel_gap=0.0)


def test_a_spatial_body_that_is_not_watertight_is_not_swept():
    import trimesh

    from ratmotion.geometry.solids import as_solid

    m = trimesh.creation.box()
    m.update_faces(np.arange(len(m.faces)) > 0)
    with warnings.catch_warnings():  # an open mesh may be taken as a surface, with a warning
        warnings.simplefilter("ignore")
        body = as_solid(m)
    with pytest.raises(InvalidInputError, match=r"^s\.toml: body\.mesh: mesh is not watertight"):
        SPATIAL.require_sweepable(body, "s.toml: body")
    PLANAR.require_sweepable(PlanarShape.from_shape(box(0, 0, 1, 1)), "s.toml: body")


def test_pose_clearances_of_circles_and_spheres():
    from ratmotion.geometry.solids import solid_from_primitive

    r_body, r_obs, centre = 0.5, 1.0, np.array([4.0, 1.0])
    poses = np.array([[0.0, 0.0, 0.0], [4.0, 2.0, 1.0], [1.0, 1.0, 3.0]])
    body, obstacles = PLANAR.convert(Point(0, 0).buffer(r_body, 256),
                                     [PlanarShape.from_circle(tuple(centre), r_obs)])
    clear, hit, diam, radius = PLANAR.pose_clearances(body, obstacles, poses)
    d = np.linalg.norm(poses[:, :2] - centre, axis=1) - r_body - r_obs  # circles (256-gon body)
    assert hit.tolist() == [-1, 0, -1]
    assert clear[1] == 0.0
    assert np.allclose(clear[[0, 2]], d[[0, 2]], atol=1e-4)
    # the circumradius about the reference point; the diameter circumscribes the body
    assert radius == pytest.approx(r_body, abs=1e-4) and diam >= 2 * r_body - 1e-4

    sbody = solid_from_primitive("sphere", radius=r_body)
    sobs = [solid_from_primitive("sphere", radius=r_obs, pose=[4, 1, 0, 0, 0, 0, 1])]
    poses3 = np.array([[0, 0, 0, 0, 0, 0, 1], [4, 2, 0, 0, 0, 0, 1], [1, 1, 2, 0, 0, 0.6, 0.8]], float)
    clear3, hit3, _, radius3 = SPATIAL.pose_clearances(sbody, sobs, poses3)
    d3 = np.linalg.norm(poses3[:, :3] - [4, 1, 0], axis=1) - r_body - r_obs
    assert hit3.tolist() == [-1, 0, -1]
    assert np.allclose(clear3[[0, 2]], d3[[0, 2]], rtol=1e-3, atol=1e-3)
    assert radius3 == pytest.approx(r_body, rel=1e-6)


def test_sampled_distances_along_a_translation():
    from ratmotion.geometry.solids import solid_from_primitive

    # a circle of radius 0.5 moves from (0, 0) to (4, 0) under a circle of radius 1 at (2, 3):
    # distance |(4 t - 2, -3)| - 1.5 (inscribed 64-gons: never below, within 0.2 % of it)
    motion = planar_translation((0.0, 0.0), (4.0, 0.0))
    body, obstacles = PLANAR.convert(PlanarShape.from_circle((0.0, 0.0), 0.5),
                                     [PlanarShape.from_circle((2.0, 3.0), 1.0)])
    ts = np.linspace(0, 1, 11)
    d = PLANAR.sampled_distances(motion, body, obstacles, ts)
    want = np.hypot(4 * ts - 2, 3.0) - 1.5
    assert d.shape == (11, 1)
    assert np.all(d[:, 0] >= want - 1e-12) and np.allclose(d[:, 0], want, rtol=0, atol=2e-3 * 1.5)
    # the same with spheres (fcl's sphere distance)
    motion3 = common.translation([0, 0, 0], [4, 0, 0])
    from ratmotion.motions.spatial import SpatialMotion

    m3 = SpatialMotion.from_bezier_segments(*motion3)
    d3 = SPATIAL.sampled_distances(m3, solid_from_primitive("sphere", radius=0.5),
                                   [solid_from_primitive("sphere", radius=1.0, pose=[2, 3, 0, 0, 0, 0, 1])],
                                   ts)
    assert d3.shape == (11, 1) and np.allclose(d3[:, 0], want, rtol=1e-3, atol=1e-3)
    empty = SPATIAL.sampled_distances(m3, solid_from_primitive("sphere", radius=0.5), [], ts)
    assert empty.shape == (11, 0)


def test_checker_classes_and_interpolation():
    from ratmotion.motions.interpolate import interpolate_poses
    from ratmotion.motions.spatial import interpolate_spatial
    from ratmotion.planning.planner import validity

    assert PLANAR.checker_class is validity.PlanarChecker
    assert SPATIAL.checker_class is validity.SpatialChecker
    P = np.array([[0, 0, 0], [1, 0.5, 0.3], [2, 0, 0.6]], float)
    t = np.array([0.0, 0.4, 1.0])
    m, scheme = PLANAR.interpolate(P, t, "classical")
    want = interpolate_poses(P, t, scheme="classical")
    assert scheme == want.scheme and np.array_equal(m.control, want.motion.control)
    Q = np.array([[0, 0, 0, 0, 0, 0, 1], [1, 0, 0, 0, 0, np.sin(0.3), np.cos(0.3)],
                  [2, 1, 0, 0, np.sin(0.2), 0, np.cos(0.2)]], float)
    m3, scheme3 = SPATIAL.interpolate(Q, t)
    assert scheme3 == "classical"
    assert np.array_equal(m3.control, interpolate_spatial(Q, t).motion.control)
    # the interpolants pass through the poses (independent: the pose matrices)
    assert np.allclose(m.matrices(t), PLANAR.pose_to_matrix(P), atol=1e-9)
    M3 = m3(t)
    assert np.allclose(M3 / M3[:, :1, :1], SPATIAL.pose_to_matrix(Q), atol=1e-9)


def test_importing_the_spaces_imports_no_numpy():
    code = ("import json, sys; import ratmotion.planning.spaces; "
            "print(json.dumps(sorted(m for m in sys.modules if m.split('.')[0] in "
            "('numpy', 'scipy', 'shapely', 'trimesh', 'fcl'))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert json.loads(out.stdout) == []
