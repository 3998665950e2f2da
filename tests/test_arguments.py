"""One rule for the arguments of the geometry entry points.

``t_range`` is exactly two finite numbers ``a < b`` within the motion's range; numbers are
numbers (a string is refused, naming the argument); unknown keyword options are refused with
a did-you-mean; obstacles may be iterated whatever form they were given in (an ObstacleSet, a
list holding a GeometryCollection); extreme but valid values give an answer or a clear
refusal.  Every refusal is an :class:`~ratmotion.errors.InvalidInputError` whose message
starts with the argument's name.
"""

from __future__ import annotations

import math

import common
import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from shapely.geometry import GeometryCollection, box

from ratmotion.errors import InvalidInputError
from ratmotion.geometry.certify import certify_planar
from ratmotion.geometry.figures import ObstacleSet, PlanarShape
from ratmotion.geometry.inputs import check_keywords, check_number, check_t_range, planar_obstacles
from ratmotion.geometry.sweep import swept_area
from ratmotion.motions.interpolate import interpolate_poses

SQUARE = PlanarShape.from_polygon([[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]])


def slide(length: float = 10.0, scale: float = 1.0):
    """A unit square (times ``scale``) sliding along x from 0 to ``length`` (times ``scale``),
    no rotation."""
    poses = np.array([[0.0, 0.0, 0.0], [length / 2, 0.0, 0.0], [length, 0.0, 0.0]]) * [scale, scale, 1.0]
    return interpolate_poses(poses).motion


def square(scale: float = 1.0) -> PlanarShape:
    h = 0.5 * scale
    return PlanarShape.from_polygon([[-h, -h], [h, -h], [h, h], [-h, h]])


def refused(name: str):
    """pytest.raises for an InvalidInputError whose first line starts with ``name:``."""
    return pytest.raises(InvalidInputError, match=rf"^{name}[\[:]")


# ---- t_range ------------------------------------------------------------------------------------
def test_t_range_third_value_is_refused_not_ignored():
    m = slide()
    a, b = m.t_range
    mid = 0.5 * (a + b)
    # the square reaches x = 5 at the middle of the range; the wall at x = 8 is hit later only
    wall = [box(7.8, -1.0, 8.2, 1.0)]
    assert certify_planar(m, SQUARE, wall, t_range=(a, mid)).verdict == "free"
    assert certify_planar(m, SQUARE, wall).verdict == "collision"
    for bad in [(a, mid, b), (a,), [a, mid, b], "0 1", {"a": a, "b": b}, (a, math.nan), (b, a), (a, a),
                (a - 1.0, b), (a, b + 1.0), (a, "1")]:
        with refused("t_range"):
            certify_planar(m, SQUARE, wall, t_range=bad)
        with refused("t_range"):
            swept_area(m, SQUARE, t_range=bad)


def test_t_range_of_the_spatial_check_and_helper():
    from ratmotion.geometry.certify3d import certify_spatial
    from ratmotion.geometry.solids import solid_from_primitive

    ball = solid_from_primitive("sphere", radius=0.5)
    motion = common.translation([0, 0, 0], [10, 0, 0])
    with refused("t_range"):
        certify_spatial(motion, ball, [], t_range=(0.0, 0.5, 1.0))
    assert check_t_range(None, 0.0, 1.0) == (0.0, 1.0)
    assert check_t_range([np.float32(0.25), 1], 0.0, 1.0) == (0.25, 1.0)


# ---- numbers are numbers -----------------------------------------------------------------------
@pytest.mark.parametrize("name, value", [("rel_gap", "0.1"), ("samples_per_piece", "4"), ("max_pieces", 2.5),
                                         ("sides", "64"), ("time_limit", "5"), ("rel_gap", True),
                                         ("rel_gap", [0.1]), ("time_limit", -1.0), ("time_limit", math.nan)])
def test_sweep_numbers_are_numbers(name, value):
    with refused(name):
        swept_area(slide(), SQUARE, **{name: value})


@pytest.mark.parametrize("name, value", [("tolerance", "1e-3"), ("clearance", "0"), ("clearance_gap", "0.1"),
                                         ("max_depth", 4.0), ("max_pieces", "10"), ("time_limit", "1"),
                                         ("bound_clearance", "yes"), ("tolerance", None)])
def test_check_numbers_are_numbers(name, value):
    with refused(name):
        certify_planar(slide(), SQUARE, [box(20, 20, 21, 21)], **{name: value})


def test_spatial_numbers_are_numbers():
    from ratmotion.geometry.certify3d import certify_spatial
    from ratmotion.geometry.solids import solid_from_primitive
    from ratmotion.geometry.sweep3d import swept_volume

    ball = solid_from_primitive("sphere", radius=0.5)
    motion = common.translation([0, 0, 0], [1, 0, 0])
    with refused("tolerance"):
        certify_spatial(motion, ball, [], tolerance="1e-3")
    with refused("time_limit"):
        certify_spatial(motion, ball, [], time_limit="1")
    with refused("rel_gap"):
        swept_volume(motion, ball, rel_gap="0.1")
    with refused("max_level"):
        swept_volume(motion, ball, max_level=2.0)


def test_scene_tasks_refuse_strings(tmp_path):
    from ratmotion.planning.tasks.results import require_rel_gap

    with refused("rel_gap"):
        require_rel_gap("0.1")
    assert require_rel_gap(np.float64(0.1)) == 0.1


# ---- unknown keyword options -----------------------------------------------------------------
def test_unknown_keywords_have_a_did_you_mean():
    m = slide()
    with pytest.raises(InvalidInputError, match=r"^tolerence: unknown option of certify_planar \(did you mean tolerance\?\)"):
        certify_planar(m, SQUARE, [], tolerence=1e-3)
    with pytest.raises(InvalidInputError, match=r"^max_piece: unknown option of swept_area \(did you mean max_pieces\?\)"):
        swept_area(m, SQUARE, max_piece=10)
    with pytest.raises(InvalidInputError, match=r"^zzz: unknown option of swept_area \(known: "):
        swept_area(m, SQUARE, zzz=1)
    with pytest.raises(InvalidInputError) as info:
        check_keywords({"a": 1, "tim_limit": 2}, ["time_limit"], "f")
    assert len(info.value.problems) == 2  # one line per unknown option


def test_spatial_unknown_keyword():
    from ratmotion.geometry.certify3d import certify_spatial
    from ratmotion.geometry.solids import solid_from_primitive

    ball = solid_from_primitive("sphere", radius=0.5)
    with pytest.raises(InvalidInputError, match=r"^max_item: .*did you mean max_items"):
        certify_spatial(common.translation([0, 0, 0], [1, 0, 0]), ball, [], max_item=3)


# ---- obstacles in every form ------------------------------------------------------------------
def test_obstacle_set_iterates_and_collections_in_lists():
    shapes = [box(3, 3, 4, 4), box(6, 6, 7, 7)]
    obs = ObstacleSet.from_shapes(shapes)
    assert [s.geometry.equals(g) for s, g in zip(obs, shapes)] == [True, True]
    assert len(list(obs)) == 2
    # a collection inside a list stands for its members, as a bare collection does
    gc = GeometryCollection(shapes)
    assert len(planar_obstacles([gc, box(9, 9, 10, 10)])) == 3
    assert len(planar_obstacles(gc)) == 2
    m = slide()
    wall = box(7.8, -1.0, 8.2, 1.0)
    cert = certify_planar(m, SQUARE, [GeometryCollection([box(20, 20, 21, 21), wall])])
    assert cert.verdict == "collision" and cert.obstacle == 1


def test_scene_geometry_obstacles_iterate(tmp_path):
    from ratmotion.planning.scene.convert import scene_geometry
    from ratmotion.planning.scene.loader import load_scene

    from pathlib import Path

    _, obstacles = scene_geometry(load_scene(Path(__file__).parents[1] / "scenes" / "collision.toml"))
    items = list(obstacles)
    assert len(items) == len(obstacles) >= 2 and items[0].is_circle and items[0].radius == 0.4


# ---- extreme but valid values ------------------------------------------------------------------
def test_tiny_tolerance_gives_an_answer():
    m = slide()
    cert = certify_planar(m, SQUARE, [box(7.8, -1.0, 8.2, 1.0)], tolerance=1e-300, max_depth=30)
    assert cert.verdict in ("collision", "undecided")
    # the square's leading edge x + 0.5 reaches the wall (x = 7.8) at x = 7.3: nothing before
    # t_free may touch
    if cert.t_free is not None:
        x = float(m.matrices(np.array([cert.t_free]))[0, 1, 0] / m.matrices(np.array([cert.t_free]))[0, 0, 0])
        assert x <= 7.3 + 1e-9


@pytest.mark.parametrize("scale", [1e-9, 1e9])
def test_scenes_far_from_unit_size(scale):
    m = slide(scale=scale)
    body = square(scale)
    res = swept_area(m, body, rel_gap=0.05, time_limit=60.0)
    exact = scale * scale * (10.0 + 1.0)  # a unit square sliding 10 sweeps 11 x 1
    assert res.lower <= exact * (1 + 1e-9) and res.upper >= exact * (1 - 1e-9)
    wall = [box(7.8 * scale, -scale, 8.2 * scale, scale)]
    cert = certify_planar(m, body, wall)
    assert cert.verdict == "collision"
    assert certify_planar(m, body, [box(20 * scale, 20 * scale, 21 * scale, 21 * scale)]).verdict == "free"


def test_check_number_helper():
    assert check_number("x", np.int64(3)) == 3.0
    with refused("x"):
        check_number("x", math.inf)
    assert check_number("x", math.inf, finite=False) == math.inf
    with refused("x"):
        check_number("x", 0.0, low=0.0, low_open=True)


# ---- fuzz: random wrong values give an InvalidInputError naming an argument ---------------------
SWEEP_KEYS = ["rel_gap", "samples_per_piece", "max_pieces", "sides", "t_range", "time_limit"]
CHECK_KEYS = ["tolerance", "clearance", "max_depth", "max_pieces", "t_range", "bound_clearance",
              "clearance_gap", "time_limit"]
WRONG = st.one_of(st.text(max_size=4), st.none(), st.booleans(), st.floats(allow_nan=True, allow_infinity=True),
                  st.integers(-10**6, 0), st.lists(st.floats(-2, 2), max_size=3), st.dictionaries(st.text(max_size=2),
                  st.integers(), max_size=1), st.just(object()), st.complex_numbers(max_magnitude=2))


def _named(error: InvalidInputError, names) -> bool:
    head = error.problems[0].split(":", 1)[0].split("[", 1)[0]
    return head in names


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(key=st.sampled_from(SWEEP_KEYS + ["rel_gapp", "tolerance"]), value=WRONG)
def test_fuzz_swept_area_keywords(key, value):
    m = slide(length=2.0)
    try:
        res = swept_area(m, SQUARE, **{key: value}, max_pieces=64) if key != "max_pieces" else \
            swept_area(m, SQUARE, max_pieces=value)
    except InvalidInputError as error:
        assert _named(error, SWEEP_KEYS + ["rel_gapp", "tolerance"]), error.problems
    else:  # a value that happens to be valid: a valid bracket of 3 x 1
        assert res.lower <= 3.0 * (1 + 1e-9) and res.upper >= 3.0 * (1 - 1e-9)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(key=st.sampled_from(CHECK_KEYS + ["tolerence", "rel_gap"]), value=WRONG)
def test_fuzz_certify_planar_keywords(key, value):
    m = slide(length=2.0)
    try:
        cert = certify_planar(m, SQUARE, [box(20, 20, 21, 21)], **{key: value})
    except InvalidInputError as error:
        assert _named(error, CHECK_KEYS + ["tolerence", "rel_gap"]), error.problems
    else:
        # the square (x in [-0.5, 2.5], |y| <= 0.5) stays hypot(17.5, 19.5) = 26.2 from the box
        far = math.hypot(17.5, 19.5)
        assert cert.verdict in ("free", "undecided") or (key == "clearance" and value >= far * (1 - 1e-9))
        if cert.verdict == "free" and key == "clearance":
            assert value < far


# ---- command-line output paths ----------------------------------------------------------------
def _scene_file(tmp_path):
    from pathlib import Path

    return str(Path(__file__).parents[1] / "scenes" / "collision.toml")


@pytest.mark.parametrize("argv", [
    ["sweep", "{scene}", "--png", "{tmp}/nonexistent/dir/x.png"],
    ["sweep", "{scene}", "--png="],
    ["sweep", "{scene}", "--svg", "{tmp}"],
    ["sweep", "{scene}", "--png", "{tmp}/sub/"],
    ["interpolate", "{scene}", "-o", "{tmp}/none/m.json"],
    ["interpolate", "{scene}", "--png", ""],
    ["plan", "{scene}", "--out", ""],
    ["plan", "{scene}", "--export", "{tmp}/none/x.csv"],
    ["show", "{tmp}/m.json", "--png", "{tmp}/none/x.png"],
    ["import", "{tmp}/x.cfg", "-o", "{tmp}/none/s.toml"],
    ["examples", ""],
    ["examples", "", "--force"],
    ["examples", "{tmp}/file.txt"],
])
def test_cli_refuses_bad_output_paths_in_one_line(tmp_path, capsys, monkeypatch, argv):
    from ratmotion.cli.main import main

    monkeypatch.chdir(tmp_path)
    (tmp_path / "file.txt").write_text("x")
    before = sorted(p.name for p in tmp_path.iterdir())
    argv = [a.format(scene=_scene_file(tmp_path), tmp=tmp_path) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    flag = "DIR" if argv[0] == "examples" else argv[2]
    assert flag.split("=")[0] in err[0]
    # nothing was created (no folders for a file, no examples in the current folder)
    assert sorted(p.name for p in tmp_path.iterdir()) == before


def test_check_output_path_accepts_writable_targets(tmp_path):
    from ratmotion.cli.command import check_output_path

    check_output_path("--png", str(tmp_path / "x.png"))
    check_output_path("--png", None)
    (tmp_path / "old.png").write_bytes(b"")
    check_output_path("--png", tmp_path / "old.png")
    check_output_path("--out", str(tmp_path / "a" / "b"), folder=True)  # created by the command
    with pytest.raises(InvalidInputError, match="^--png: empty path"):
        check_output_path("--png", "  ")


def test_import_names_its_input(tmp_path, capsys):
    from ratmotion.cli.main import main

    cfg = tmp_path / "p.cfg"
    cfg.write_text("[problem]\nrobot = robot.dae\nworld = world.dae\n", encoding="utf-8")
    out = tmp_path / "s.toml"
    assert main(["import", str(cfg), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert str(out) not in err and (str(cfg) in err or "robot.dae" in err)
    assert not out.exists()


@pytest.mark.parametrize("scale", [1e-9, 1e9])
def test_spatial_scenes_far_from_unit_size(scale):
    from ratmotion.geometry.certify3d import certify_spatial
    from ratmotion.geometry.solids import solid_from_primitive
    from ratmotion.geometry.sweep3d import swept_volume

    ball = solid_from_primitive("sphere", radius=0.5 * scale)
    wall = solid_from_primitive("box", extents=[0.2 * scale, 4 * scale, 4 * scale], pose=[8 * scale, 0, 0, 0, 0, 0, 1])
    motion = common.translation([0, 0, 0], [10 * scale, 0, 0])
    cert = certify_spatial(motion, ball, [wall])
    # the ball's front (x = 10 t s + s / 2) reaches the wall's face (x = 7.9 s) at t = 0.74
    assert cert.verdict == "collision" and abs(cert.t_hit - 0.74) <= 1e-3 and cert.t_free <= 0.74
    assert certify_spatial(motion, ball, []).verdict == "free"
    sv = swept_volume(motion, ball, progress=False)
    capsule = (math.pi * 0.25 * 10.0 + 4.0 / 3.0 * math.pi * 0.125) * scale**3
    assert sv.lower <= capsule * (1 + 1e-9) and sv.upper >= capsule * (1 - 1e-9)
