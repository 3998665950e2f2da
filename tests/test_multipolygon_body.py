"""A planar body of several polygons (a shapely MultiPolygon; ``polygons = [...]`` in a scene's
``[body]``) is one rigid body for the certified check, the sweep, the planner's validity checks,
the motion validator and ``certify-path``.

The body is two unit squares with a gap of width 1 between them; a small post fits through the
gap (inside the body's convex hull, outside the body).  Every verdict is compared with dense
sampling: each part placed here with numpy (``R(yaw) p + (x, y)``) and tested with shapely.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import shapely
import shapely.affinity
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou
from shapely.geometry import MultiPolygon, Polygon, box

from ratmotion.cli.main import main
from ratmotion.errors import InvalidInputError
from ratmotion.geometry.certify import certify_planar
from ratmotion.geometry.figures import PlanarShape
from ratmotion.geometry.sweep import swept_area
from ratmotion.motions.interpolate import interpolate_poses
from ratmotion.planning.planner.certified_segments import certify_segment, segment_geometry
from ratmotion.planning.planner.motion_validator import (
    CertifiedMotionValidator,
    CertifiedStateValidityChecker,
    scene_state_space,
    state_values,
)
from ratmotion.planning.planner.validity import PlanarChecker
from ratmotion.planning.scene.convert import planar_obstacles, planar_shape, scene_geometry
from ratmotion.planning.scene.loader import load_scene, parse_scene
from ratmotion.planning.scene.ompl_path import format_ompl_path
from ratmotion.planning.scene.types import SceneError

ou.setLogLevel(ou.LOG_ERROR)

LEFT = [[-1.5, -0.5], [-0.5, -0.5], [-0.5, 0.5], [-1.5, 0.5]]
RIGHT = [[0.5, -0.5], [1.5, -0.5], [1.5, 0.5], [0.5, 0.5]]
PARTS = [np.array(LEFT), np.array(RIGHT)]
BODY = MultiPolygon([Polygon(LEFT), Polygon(RIGHT)])
POST = box(4.8, 4.8, 5.2, 5.2)  # 0.4 wide: fits through the gap (width 1)
THROUGH = np.array([[5.0, 2.0, 0.0], [5.02, 5.0, 0.03], [5.0, 8.0, 0.0]])  # the post in the gap
ONE_PART = np.array([[5.9, 2.0, 0.0], [5.9, 5.0, 0.02], [5.9, 8.0, 0.0]])  # LEFT hits, RIGHT misses


def part_contacts(poses, obstacle=POST):
    """(T, 2) bool: part j of the body at poses (T, 3) touches ``obstacle``."""
    P = np.asarray(poses, float).reshape(-1, 3)
    c, s = np.cos(P[:, 2])[:, None], np.sin(P[:, 2])[:, None]
    out = []
    for B in PARTS:
        ring = np.stack([P[:, :1] + c * B[:, 0] - s * B[:, 1],
                         P[:, 1:2] + s * B[:, 0] + c * B[:, 1]], axis=-1)
        out.append(shapely.intersects(obstacle, shapely.polygons(ring)))
    return np.stack(out, axis=1)


def scene_doc(body=None, obstacles=None):
    return {"format": "ratmotion-scene/1", "name": "two_parts", "space": "planar",
            "workspace": {"bounds": [[0.0, 0.0], [10.0, 10.0]]},
            "body": {"polygons": [LEFT, RIGHT]} if body is None else body,
            "obstacles": [{"polygon": np.asarray(POST.exterior.coords)[:-1].tolist()}]
            if obstacles is None else obstacles}


# ---------------------------------------------------------------------------------------------
# scene files


def test_scene_polygons_are_one_multipolygon_body_and_round_trip():
    scene = parse_scene(scene_doc(), "two.toml")
    body = scene.body.to_shapely()
    assert body.geom_type == "MultiPolygon" and body.symmetric_difference(BODY).area == 0
    assert scene.body.kind == "polygon" and len(scene.body.parts) == 2
    again = parse_scene(scene.to_dict(), "two.toml")
    assert again.body == scene.body
    assert planar_shape(scene.body).geometry.symmetric_difference(BODY).area == 0


def test_scene_holes_go_to_the_part_that_holds_them():
    big = [[2.0, -1.0], [5.0, -1.0], [5.0, 1.0], [2.0, 1.0]]
    hole = [[3.0, -0.5], [4.0, -0.5], [4.0, 0.5], [3.0, 0.5]]
    scene = parse_scene(scene_doc(body={"polygons": [LEFT, big], "holes": [hole]}), "h.toml")
    want = MultiPolygon([Polygon(LEFT), Polygon(big, [hole])])
    got = scene.body.to_shapely()
    assert got.symmetric_difference(want).area == 0 and got.area == pytest.approx(1 + 6 - 1)


@pytest.mark.parametrize("body, where, words", [
    ({"polygons": [LEFT, [[-1.0, 0.0], [0.0, 0.0], [0.0, 1.0]]]}, "body.polygons",
     "must not overlap"),
    ({"polygons": []}, "body.polygons", "non-empty array"),
    ({"polygons": [LEFT, [[0.0, 0.0], [1.0, 0.0]]]}, "body.polygons[1]", "at least 3"),
    ({"polygons": [LEFT], "polygon": RIGHT}, "body", "exactly one of polygon, polygons, circle"),
    ({"polygons": [LEFT, RIGHT], "holes": [[[5, 5], [6, 5], [6, 6]]]}, "body.polygons", "invalid"),
])
def test_bad_polygons_name_the_field(body, where, words):
    with pytest.raises(SceneError) as info:
        parse_scene(scene_doc(body=body), "bad.toml")
    text = str(info.value)
    assert f"{where}:" in text and words in text


def test_only_the_body_takes_polygons():
    with pytest.raises(SceneError) as info:
        parse_scene(scene_doc(obstacles=[{"polygons": [LEFT, RIGHT]}]), "bad.toml")
    assert "obstacles[0].polygons: only the body" in str(info.value)


# ---------------------------------------------------------------------------------------------
# the geometry: certify_planar and the sweep


def test_certify_planar_lets_the_post_through_the_gap_and_finds_the_one_part_hit():
    through = interpolate_poses(THROUGH).motion
    t = np.linspace(0.0, 1.0, 20_001)
    hits = part_contacts(through.poses(t))
    assert not hits.any()  # sampling: the post passes through the gap
    hull_there = shapely.affinity.translate(shapely.convex_hull(BODY), 5.0, 5.0)
    assert shapely.intersects(POST, hull_there)  # though the body's hull would hit it
    assert certify_planar(through, BODY, [POST]).verdict == "free"

    one = interpolate_poses(ONE_PART).motion
    hits = part_contacts(one.poses(t))
    assert hits[:, 0].any() and not hits[:, 1].any()  # only LEFT touches the post
    cert = certify_planar(one, BODY, [POST])
    assert cert.verdict == "collision"
    assert part_contacts(one.poses(np.array([cert.t_hit])))[0, 0]  # a real contact of LEFT
    first = t[np.argmax(hits[:, 0])]
    assert cert.t_free < first <= cert.t_hit + 1e-4  # the bracket holds the first contact
    assert not part_contacts(one.poses(np.linspace(0.0, cert.t_free, 2001))).any()


def test_the_swept_area_of_two_parts_leaves_the_channel_open():
    motion = interpolate_poses(THROUGH).motion
    sw = swept_area(motion, BODY, rel_gap=0.01)
    P = motion.poses(np.linspace(0.0, 1.0, 4001))
    c, s = np.cos(P[:, 2])[:, None], np.sin(P[:, 2])[:, None]
    placed = []
    for B in PARTS:
        ring = np.stack([P[:, :1] + c * B[:, 0] - s * B[:, 1],
                         P[:, 1:2] + s * B[:, 0] + c * B[:, 1]], axis=-1)
        placed.extend(shapely.polygons(ring))
    sampled = shapely.union_all(placed)
    assert shapely.covers(sw.upper_region.buffer(sw.margin + 1e-12), sampled)
    assert sw.lower <= sampled.area + 1e-6 * sampled.area and sw.upper >= sampled.area * (1 - 1e-9)
    assert not sw.upper_region.intersects(POST)  # the channel between the parts stays open
    assert len(shapely.get_parts(sw.upper_region)) >= 2


# ---------------------------------------------------------------------------------------------
# the planner: validity checks, the motion validator, certify-path


def test_planner_validity_checks_test_every_part():
    rng = np.random.default_rng(3)
    poses = np.column_stack([rng.uniform(3.0, 7.0, 400), rng.uniform(3.0, 7.0, 400),
                             rng.uniform(-math.pi, math.pi, 400)])
    poses[:20] = [5.0, 5.0, 0.0]  # the post in the gap
    truth = ~part_contacts(poses).any(axis=1)
    assert truth[:20].all() and truth.sum() > 20 and (~truth).sum() > 20
    body, obstacles = planar_shape(BODY), planar_obstacles([POST])
    assert np.array_equal(PlanarChecker(body, obstacles, 1e-9).valid(poses), truth)
    geometry = segment_geometry(BODY, [POST])
    assert np.array_equal(~geometry.hits(poses), truth)


def _ompl_samples(space, a, b, n=10_000):
    s1, s2, out = space.allocState(), space.allocState(), space.allocState()
    for s, v in ((s1, a), (s2, b)):
        s.setXY(float(v[0]), float(v[1]))
        s.setYaw(float(v[2]))
    rows = np.empty((n, 3))
    for i, t in enumerate(np.linspace(0.0, 1.0, n)):
        space.interpolate(s1, s2, float(t), out)
        rows[i] = state_values(out, 3)
    return s1, s2, rows


def test_motion_validator_certifies_the_body_of_two_parts():
    scene = parse_scene(scene_doc(), "two.toml")
    ss = og.SimpleSetup(scene_state_space(scene))
    si = ss.getSpaceInformation()
    ss.setStateValidityChecker(CertifiedStateValidityChecker(si, scene))
    mv = CertifiedMotionValidator(si, scene)
    si.setMotionValidator(mv)
    si.setup()
    space = ss.getStateSpace()
    cases = [((5.0, 2.0, 0.0), (5.05, 8.0, 0.05), False),   # through the gap
             ((4.1, 2.0, 0.0), (4.1, 8.0, 0.0), True),      # RIGHT hits, LEFT misses
             ((5.9, 2.0, 0.0), (5.9, 8.0, 0.0), True),      # LEFT hits, RIGHT misses
             ((2.0, 5.0, 0.3), (8.0, 5.0, -0.3), True)]     # sideways into the post
    for a, b, hit in cases:
        s1, s2, rows = _ompl_samples(space, a, b)
        contacts = part_contacts(rows)
        assert contacts.any() == hit
        assert si.checkMotion(s1, s2) is (not hit)
        if hit:
            assert contacts[:, 0].any() != contacts[:, 1].any() or a[1] == b[1]
    assert mv.counts[1] == 1


def test_certify_path_on_a_body_of_two_parts(tmp_path, capsys):
    (tmp_path / "two.toml").write_text(
        'format = "ratmotion-scene/1"\nspace = "planar"\n\n[workspace]\n'
        "bounds = [[0.0, 0.0], [10.0, 10.0]]\n\n[body]\n"
        f"polygons = [{LEFT}, {RIGHT}]\n\n[[obstacles]]\n"
        f"polygon = {np.asarray(POST.exterior.coords)[:-1].tolist()}\n")
    scene = load_scene(tmp_path / "two.toml")
    assert scene.body.to_shapely().symmetric_difference(BODY).area == 0
    states = np.array([[5.0, 1.0, 0.0], [5.02, 5.0, 0.02], [5.0, 9.0, 0.0], [4.1, 9.0, 0.0],
                       [4.1, 1.0, 0.0]])
    (tmp_path / "p.path").write_text(format_ompl_path(states))
    code = main(["certify-path", str(tmp_path / "two.toml"), str(tmp_path / "p.path"), "--json"])
    doc = json.loads(capsys.readouterr().out)
    assert code == 1
    body, obstacles = scene_geometry(scene)
    geometry = segment_geometry(body, obstacles)
    space = scene_state_space(scene)
    space.setup()
    for rec, a, b in zip(doc["segments"], states[:-1], states[1:]):
        _, _, rows = _ompl_samples(space, a, b)
        hit = part_contacts(rows).any()
        assert rec["verdict"] == ("collision" if hit else "free")
        assert certify_segment(geometry, a, b).verdict == rec["verdict"]
    assert [r["verdict"] for r in doc["segments"]] == ["free", "free", "free", "collision"]


def test_a_planar_shape_from_a_multipolygon_refuses_overlapping_parts():
    with pytest.raises(InvalidInputError, match="body: invalid polygon"):
        planar_shape(MultiPolygon([Polygon(LEFT), box(-1.0, 0.0, 0.0, 1.0)]))
    assert PlanarShape.from_geometry(BODY).geometry.area == pytest.approx(2.0)


def test_pictures_draw_every_part_of_the_body():
    """The planar pictures place every polygon of a body of several polygons: the filled body
    positions are n_positions x parts, each the part moved by the pose at its time (placed
    here by the rotation matrix of the pose, not by the motion's own transform)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Polygon as PatchPolygon

    from ratmotion.motions.interpolate import interpolate_poses
    from ratmotion.pictures.drawing import planar_motion_axes

    parts = [np.array([[-1.0, -0.2], [-0.6, -0.2], [-0.6, 0.2], [-1.0, 0.2]]),
             np.array([[0.6, -0.2], [1.0, -0.2], [1.0, 0.3], [0.7, 0.4], [0.6, 0.2]])]
    motion = interpolate_poses(np.array([[0.0, 0.0, 0.0], [3.0, 1.0, 1.2]])).motion
    fig, ax = plt.subplots()
    planar_motion_axes(ax, motion, parts, n_positions=5, control=False)
    filled = [p.get_xy()[:-1] for p in ax.patches if isinstance(p, PatchPolygon)]
    plt.close(fig)
    assert len(filled) == 5 * len(parts)
    a, b = motion.t_range
    for k, t in enumerate(np.linspace(a, b, 5)):
        x, y, phi = motion.poses(np.array([t]))[0]
        R = np.array([[np.cos(phi), -np.sin(phi)], [np.sin(phi), np.cos(phi)]])
        for j, part in enumerate(parts):
            assert np.allclose(filled[k * len(parts) + j], part @ R.T + [x, y], atol=1e-9)
