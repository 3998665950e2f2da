"""Tests of ratmotion.geometry.inputs: every check and sweep takes shapely and trimesh input
alike, one obstacle or many, and refuses anything else with the project's error naming the
argument.

Verdicts are compared with dense sampling of the motion (shapely / trimesh distances at 2001
parameters), and a single obstacle, a collection or a trimesh.Scene with the same obstacles
given as a list.
"""

from __future__ import annotations

import numpy as np
import pytest
import shapely
import trimesh
from shapely.affinity import affine_transform
from shapely.geometry import GeometryCollection, Point, box

from ratmotion.geometry import certify_planar, swept_area
from ratmotion.geometry.certify import certify_bezier
from ratmotion.geometry.certify3d import certify_spatial
from ratmotion.geometry.sweep import hull_levels, sweep_bezier
from ratmotion.geometry.sweep3d import swept_volume
from ratmotion.errors import InvalidInputError
from ratmotion.motions.interpolate import interpolate_poses
from ratmotion.motions.spatial import interpolate_spatial
from ratmotion.planning.scene.convert import planar_obstacles, solid, solids

BODY = box(-0.5, -0.2, 0.5, 0.2)
T = np.linspace(0.0, 1.0, 2001)


@pytest.fixture(scope="module")
def planar():
    return interpolate_poses([[0, 0, 0], [2, 0.3, 0.8], [4, 0, 1.6]], [0, 0.5, 1]).motion


@pytest.fixture(scope="module")
def spatial():
    yaw = np.array([0.0, 0.4, 0.8])
    poses = np.column_stack([[0.0, 1.0, 2.0], np.zeros((3, 3)), np.zeros(3), np.sin(yaw / 2),
                             np.cos(yaw / 2)])
    return interpolate_spatial(poses, np.array([0.0, 0.5, 1.0])).motion


def sampled_planar_hit(motion, body, obstacles) -> float | None:
    """First sampled parameter at which the placed body meets an obstacle (None: none)."""
    poses = motion.poses(T)
    for t, (x, y, phi) in zip(T, poses):
        c, s = np.cos(phi), np.sin(phi)
        placed = affine_transform(body, [c, -s, s, c, x, y])
        if any(placed.intersects(o) for o in obstacles):
            return float(t)
    return None


def sampled_spatial_hit(motion, body, obstacles) -> float | None:
    mats = motion.matrices(T) if hasattr(motion, "matrices") else None
    assert mats is not None
    query = [trimesh.proximity.ProximityQuery(o) for o in obstacles]
    for t, M in zip(T[::20], mats[::20]):
        M = M / M[0, 0]
        pts = body.vertices @ M[1:, 1:].T + M[1:, 0]
        if any(np.any(q.signed_distance(pts) > 0) for q in query):
            return float(t)
    return None


# ---- planar ----------------------------------------------------------------------------------

def test_one_obstacle_a_collection_and_a_list_give_the_same_verdict(planar):
    hit = box(1.8, -0.1, 2.4, 0.6)  # on the path near t = 0.5
    far = Point(1.0, -3.0).buffer(0.4)
    t_sample = sampled_planar_hit(planar, BODY, [hit])
    assert t_sample is not None and 0.3 < t_sample < 0.7
    as_list = certify_planar(planar, BODY, [hit, far])
    assert as_list.verdict == "collision" and as_list.obstacle == 0
    assert as_list.t_free <= t_sample <= as_list.t_hit + 1e-3
    single = certify_planar(planar, BODY, hit)
    coll = certify_planar(planar, BODY, GeometryCollection([hit, far]))
    for c in (single, coll):
        assert (c.verdict, c.obstacle) == ("collision", 0)
        assert c.t_hit == pytest.approx(as_list.t_hit, abs=1e-9)
    free = certify_planar(planar, BODY, far)
    assert free.verdict == "free" and sampled_planar_hit(planar, BODY, [far]) is None
    assert len(planar_obstacles(hit)) == 1 and len(planar_obstacles(GeometryCollection([hit, far]))) == 2


def test_the_bezier_cores_take_shapely_geometries(planar):
    hit = box(1.8, -0.1, 2.4, 0.6)
    br, C = planar.with_positive_weights().bezier_segments()
    a = certify_bezier(br, C, BODY, [hit])
    b = certify_planar(planar, BODY, [hit])
    assert (a.verdict, a.obstacle) == (b.verdict, b.obstacle) == ("collision", 0)
    s = sweep_bezier(br, C, BODY, rel_gap=0.05)
    # independent: the union of densely sampled positions lies between the bounds' areas
    poses = planar.poses(T[::10])
    placed = [affine_transform(BODY, [np.cos(p), -np.sin(p), np.sin(p), np.cos(p), x, y])
              for x, y, p in poses]
    sampled = shapely.union_all(placed).area
    assert s.lower <= sampled * (1 + 1e-9) and sampled <= s.upper * (1 + 1e-9)
    assert set(hull_levels(planar, BODY, levels=(0, 1))) == {0, 1}


@pytest.mark.parametrize("figure, what", [
    (trimesh.creation.box(), "Trimesh"),
    (None, "NoneType"),
    (shapely.LineString([(0, 0), (1, 0)]), "LineString"),
    ("box", "str"),
])
def test_planar_entry_points_refuse_other_bodies_by_name(planar, figure, what):
    for call in (lambda: certify_planar(planar, figure, [box(5, 5, 6, 6)]),
                 lambda: swept_area(planar, figure)):
        with pytest.raises(InvalidInputError, match=rf"^figure: expected .*{what}"):
            call()


@pytest.mark.parametrize("obstacles, where, what", [
    ([box(5, 5, 6, 6), None], r"obstacles\[1\]", "NoneType"),
    ([trimesh.creation.box()], r"obstacles\[0\]", "Trimesh"),
    (3.0, "obstacles", "float"),
    ("box", "obstacles", "str"),
    ({"a": box(5, 5, 6, 6)}, "obstacles", "dict"),
])
def test_planar_obstacles_are_refused_by_index(planar, obstacles, where, what):
    with pytest.raises(InvalidInputError, match=rf"^{where}: expected .*{what}"):
        certify_planar(planar, BODY, obstacles)


def test_a_spatial_motion_is_refused_by_the_planar_entry_points(spatial):
    for call in (lambda: certify_planar(spatial, BODY, [box(5, 5, 6, 6)]),
                 lambda: swept_area(spatial, BODY),
                 lambda: hull_levels(spatial, BODY)):
        with pytest.raises(InvalidInputError, match=r"^motion: expected a planar motion"):
            call()


# ---- spatial ---------------------------------------------------------------------------------

def test_spatial_one_obstacle_a_scene_and_a_list_agree_with_sampling(spatial):
    body = trimesh.creation.box(extents=[0.4, 0.2, 0.1])
    wall = trimesh.creation.box(extents=[0.1, 2.0, 2.0])
    wall.apply_translation([1.0, 0.0, 0.0])  # across the path
    far = trimesh.creation.icosphere(radius=0.3)
    far.apply_translation([1.0, 5.0, 0.0])
    t_sample = sampled_spatial_hit(spatial, body, [wall])
    assert t_sample is not None
    as_list = certify_spatial(spatial, body, [wall, far])
    assert as_list.verdict == "collision" and as_list.obstacle == 0
    assert as_list.t_free <= t_sample + 1e-9
    single = certify_spatial(spatial, body, wall)
    scene = certify_spatial(spatial, trimesh.Scene([body]), trimesh.Scene([wall, far]))
    for c in (single, scene):
        assert (c.verdict, c.obstacle) == ("collision", 0)
        assert c.t_hit == pytest.approx(as_list.t_hit, abs=1e-6)
    free = certify_spatial(spatial, body, far)
    assert free.verdict == "free" and sampled_spatial_hit(spatial, body, [far]) is None
    assert len(solids(wall)) == 1 and solid(trimesh.Scene([wall])).kind == "mesh"


@pytest.mark.parametrize("obstacles, where, what", [
    ([box(5, 5, 6, 6)], r"obstacles\[0\]", "Polygon"),
    (box(5, 5, 6, 6), r"obstacles\[0\]", "Polygon"),
    ([trimesh.creation.box(), None], r"obstacles\[1\]", "NoneType"),
    ([trimesh.PointCloud(np.eye(3))], r"obstacles\[0\]", "PointCloud"),
    (trimesh.PointCloud(np.eye(3)), r"obstacles\[0\]", "PointCloud"),
    ({"wall": trimesh.creation.box()}, "obstacles", "dict"),
    (7, "obstacles", "int"),
])
def test_spatial_obstacles_are_refused_by_index(spatial, obstacles, where, what):
    with pytest.raises(InvalidInputError, match=rf"^{where}: expected .*{what}"):
        certify_spatial(spatial, trimesh.creation.box(extents=[0.4, 0.2, 0.1]), obstacles)


@pytest.mark.parametrize("body, what", [(BODY, "Polygon"), (None, "NoneType"),
                                        (trimesh.Scene(), "no mesh")])
def test_spatial_bodies_are_refused_by_name(spatial, body, what):
    wall = trimesh.creation.box(extents=[0.1, 2.0, 2.0])
    with pytest.raises(InvalidInputError, match=rf"^body: .*{what}"):
        certify_spatial(spatial, body, [wall])
    with pytest.raises(InvalidInputError, match=rf"^body: .*{what}"):
        swept_volume(spatial, body)


# ---- motions and control arrays of the wrong kind --------------------------------------------

@pytest.mark.parametrize("motion", [None, "abc", {"a": 1}, [1, 2], box(0, 0, 1, 1)])
def test_spatial_entry_points_refuse_non_motions_by_name(motion):
    body = trimesh.creation.box(extents=[0.4, 0.2, 0.1])
    for call in (lambda: certify_spatial(motion, body, [body]), lambda: swept_volume(motion, body)):
        with pytest.raises(InvalidInputError, match=r"^motion: expected a spatial"):
            call()


def test_a_planar_motion_or_a_short_tuple_is_refused_by_the_spatial_entry_points(planar, spatial):
    body = trimesh.creation.box(extents=[0.4, 0.2, 0.1])
    br, C = spatial.with_positive_weights().bezier_segments()
    for motion in (planar, (br,), (br, C, C)):
        for call in (lambda: certify_spatial(motion, body, [body]),
                     lambda: swept_volume(motion, body)):
            with pytest.raises(InvalidInputError, match=r"^motion: expected a spatial"):
                call()


def test_the_bezier_cores_refuse_bad_control_by_name(planar, spatial):
    sbr, sC = spatial.with_positive_weights().bezier_segments()
    for call in (lambda: sweep_bezier(sbr, sC, BODY), lambda: sweep_bezier(None, None, BODY),
                 lambda: certify_bezier("a", "b", BODY, [BODY]),
                 lambda: swept_volume(("a", "b"), trimesh.creation.box())):
        with pytest.raises(InvalidInputError, match=r"^control: expected"):
            call()


def test_a_polygon_with_z_is_its_plane_projection(planar):
    flat = box(1.8, -0.1, 2.4, 0.6)
    with_z = shapely.force_3d(flat, 7.0)
    a = certify_planar(planar, shapely.force_3d(BODY, 1.0), [with_z])
    b = certify_planar(planar, BODY, [flat])
    assert (a.verdict, a.obstacle, a.t_hit) == (b.verdict, b.obstacle, b.t_hit)
    s3, s2 = swept_area(planar, shapely.force_3d(BODY, 1.0)), swept_area(planar, BODY)
    assert (s3.lower, s3.upper) == (s2.lower, s2.upper)


def test_degenerate_and_inside_out_meshes_are_refused_by_name(spatial):
    wall = trimesh.creation.box(extents=[0.1, 2.0, 2.0])
    flat = trimesh.Trimesh(vertices=[[0, 0, 0]] * 3, faces=[[0, 1, 2]], process=False)
    bad_index = trimesh.Trimesh(vertices=[[0, 0, 0], [1, 0, 0], [0, 1, 0]], faces=[[0, 1, 5]],
                                process=False, validate=False)
    for body, what in ((flat, "zero area"), (bad_index, "out of range")):
        with pytest.raises(InvalidInputError, match=rf"^body: .*{what}"):
            certify_spatial(spatial, body, [wall])
    inverted = trimesh.creation.box(extents=[0.4, 0.2, 0.1])
    inverted.invert()
    assert inverted.is_watertight and inverted.volume < 0
    with pytest.raises(InvalidInputError, match=r"^body: mesh is inside out"):
        swept_volume(spatial, inverted)


@pytest.mark.parametrize("option, value", [("tolerance", "x"), ("clearance", None),
                                           ("tolerance", True)])
def test_check_options_that_are_not_numbers_are_refused_by_name(planar, spatial, option, value):
    body = trimesh.creation.box(extents=[0.4, 0.2, 0.1])
    for call in (lambda: certify_planar(planar, BODY, [box(5, 5, 6, 6)], **{option: value}),
                 lambda: certify_spatial(spatial, body, [body], **{option: value})):
        with pytest.raises(InvalidInputError, match=rf"^{option}: expected a number"):
            call()


def test_a_prepared_body_sweeps_as_its_solid(spatial):
    from ratmotion.geometry.prepared3d import prepare_body3d

    body = trimesh.creation.box(extents=[0.4, 0.2, 0.1])
    a = swept_volume(spatial, prepare_body3d(body), rel_gap=0.3)
    b = swept_volume(spatial, body, rel_gap=0.3)
    assert (a.lower, a.upper) == (b.lower, b.upper) and a.lower <= a.upper
