"""The one converter of bodies and obstacles (ratmotion.planning.scene.convert): scene shapes, shapely
geometries and trimesh meshes give the same geometry, bad input names its argument."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import shapely
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import MultiPolygon, Point, Polygon, box

from ratmotion.geometry.figures import ObstacleSet, PlanarShape
from ratmotion.geometry.solids import Solid, solid_from_primitive
from ratmotion.errors import InvalidInputError
from ratmotion.planning.scene import convert
from ratmotion.planning.scene.loader import load_scene

ROOT = Path(__file__).resolve().parents[1]


def test_planar_shapely_and_scene_shapes_agree():
    scene = load_scene(ROOT / "scenes" / "plan_cluttered.toml")
    body, obstacles = convert.scene_geometry(scene)
    assert isinstance(body, PlanarShape) and isinstance(obstacles, ObstacleSet)
    assert len(obstacles) == len(scene.obstacles)
    # the same shapes given as shapely geometries (circles as exact circles stay circles)
    again = convert.planar_obstacles([s.to_shapely() if s.kind == "polygon" else s
                                      for s in scene.obstacles])
    for a, b in zip(obstacles.shapes, again.shapes):
        assert a.kind == b.kind
        assert shapely.equals(a.geometry, b.geometry)
    b2 = convert.planar_shape(scene.body.to_shapely())
    assert shapely.equals(b2.geometry, body.geometry)


def test_planar_single_obstacle_and_multipolygon():
    mp = MultiPolygon([box(0, 0, 1, 1), box(2, 0, 3, 1)])
    obs = convert.planar_obstacles(mp)
    assert len(obs) == 1 and obs.shapes[0].geometry.area == pytest.approx(2.0)
    assert convert.planar_obstacles(obs) is obs
    shape = convert.planar_shape(box(0, 0, 1, 2))
    assert convert.planar_shape(shape) is shape


@pytest.mark.parametrize("bad, what", [
    (Point(0, 0), "Point"),
    (np.zeros((3, 2)), "ndarray"),
    (trimesh.creation.box(), "Trimesh"),
])
def test_planar_refuses_with_the_argument_named(bad, what):
    with pytest.raises(InvalidInputError, match=rf"^body: .*{what}"):
        convert.planar_shape(bad)
    with pytest.raises(InvalidInputError, match=rf"^obstacles\[1\]: .*{what}"):
        convert.planar_obstacles([box(0, 0, 1, 1), bad])


def test_planar_invalid_polygon_named():
    bowtie = Polygon([(0, 0), (1, 1), (1, 0), (0, 1)])
    with pytest.raises(InvalidInputError, match=r"^obstacles\[0\]: invalid polygon"):
        convert.planar_obstacles([bowtie])


def test_spatial_mesh_and_primitive():
    mesh = trimesh.creation.box(extents=[1.0, 2.0, 3.0])
    s = convert.solid(mesh)
    assert isinstance(s, Solid) and s.kind == "mesh" and s.convex and s.watertight
    # the hull's vertices are the box corners
    corners = np.array([[i, j, k] for i in (-0.5, 0.5) for j in (-1, 1) for k in (-1.5, 1.5)])
    got = {tuple(np.round(p, 12)) for p in s.core}
    assert got == {tuple(p) for p in corners}
    prim = solid_from_primitive("sphere", radius=0.5)
    assert convert.solid(prim) is prim
    assert convert.solids(mesh)[0].kind == "mesh"
    assert [o.kind for o in convert.solids([prim, mesh])] == ["sphere", "mesh"]


def test_spatial_refusals_name_the_argument():
    open_mesh = trimesh.creation.box()
    open_mesh.update_faces(np.arange(len(open_mesh.faces)) > 0)  # one face removed
    assert not open_mesh.is_watertight
    with pytest.warns(UserWarning, match=r"^obstacles\[1\]\.mesh: the mesh is not closed"):
        out = convert.solids([solid_from_primitive("sphere", radius=1.0), open_mesh])
    assert not out[1].is_solid  # a surface (a triangle soup)
    convert.solid(open_mesh)  # a body may be open (the check bounds its surface)
    with pytest.raises(InvalidInputError, match=r"^body: expected a trimesh.Trimesh.*Polygon"):
        convert.solid(box(0, 0, 1, 1))
    nan = trimesh.Trimesh(vertices=[[0, 0, 0], [1, 0, 0], [np.nan, 1, 0]], faces=[[0, 1, 2]],
                          process=False)
    with pytest.raises(InvalidInputError, match=r"^obstacles\[0\]: mesh .*non-finite"):
        convert.solids([nan])


def test_scene_geometry_spatial_matches_the_scene_meshes():
    scene = load_scene(ROOT / "scenes" / "spatial_hollow.toml")
    body, obstacles = convert.scene_geometry(scene)
    assert isinstance(body, Solid) and len(obstacles) == len(scene.obstacles)
    from scipy.spatial.transform import Rotation

    meshes = 0
    for shape, o in zip((scene.body,) + tuple(scene.obstacles), [body] + obstacles):
        if shape.kind == "mesh":  # the file's vertices, placed by the shape's pose
            meshes += 1
            raw = np.asarray(trimesh.load(str(shape.mesh_path), force="mesh").vertices)
            want = Rotation.from_quat(shape.pose[3:]).apply(raw) + shape.pose[:3]
            assert np.allclose(o.mesh.vertices, want, atol=1e-12)
    assert meshes >= 1


def test_scene_messages_prefixed_with_the_path(tmp_path):
    from ratmotion.planning.scene.loader import parse_scene

    doc = {"format": "ratmotion-scene/1", "space": "spatial",
           "body": {"box": [1, 1, 1]},
           "obstacles": [{"mesh": str(tmp_path / "open.stl")}]}
    m = trimesh.creation.box()
    m.update_faces(np.arange(len(m.faces)) > 0)
    m.export(tmp_path / "open.stl")
    doc["obstacles"][0]["solid"] = True
    scene = parse_scene(doc, tmp_path / "s.toml")
    with pytest.raises(InvalidInputError, match=r"s\.toml: obstacles\[0\]\.mesh \(open\.stl\): solid = true, but"):
        convert.scene_geometry(scene)


@settings(deadline=None, max_examples=25)
@given(st.lists(st.tuples(st.floats(-5, 5), st.floats(-5, 5)), min_size=3, max_size=12, unique=True),
       st.floats(0.1, 3.0))
def test_body_radius_is_the_largest_vertex_distance(points, r):
    hull = shapely.MultiPoint(points).convex_hull
    if hull.geom_type != "Polygon" or hull.area < 1e-6:
        return
    shape = convert.planar_shape(hull)
    want = max(np.hypot(x, y) for x, y in hull.exterior.coords)
    assert convert.body_radius(shape) == pytest.approx(want, rel=1e-12)
    circle = PlanarShape.from_circle((points[0][0], points[0][1]), r)
    assert convert.body_radius(circle) == pytest.approx(np.hypot(*points[0]) + r, rel=1e-12)
    sphere = solid_from_primitive("sphere", radius=r, pose=[points[0][0], points[0][1], 0, 0, 0, 0, 1])
    assert convert.body_radius(sphere) == pytest.approx(np.hypot(*points[0]) + r, rel=1e-12)
