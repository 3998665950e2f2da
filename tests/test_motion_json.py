"""The motion JSON form: exact round trip, any valid knot vector, clear errors."""

import json

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from ratmotion.errors import MotionJSONError
from ratmotion.motions.interpolate import interpolate_poses
from ratmotion.motions.motion_json import (
    dumps_motion,
    is_motion_json,
    motion_from_json,
    motion_to_json,
    read_motion,
    write_motion,
)
from ratmotion.motions.planar import PlanarMotion, pose_to_matrix


@settings(deadline=None, max_examples=20)
@given(seed=st.integers(0, 10**6), n=st.integers(2, 7))
def test_round_trip_is_exact(seed, n, tmp_path_factory):
    rng = np.random.default_rng(seed)
    P = np.c_[rng.uniform(-9, 9, (n, 2)), np.cumsum(rng.uniform(-2, 2, n))]
    m = interpolate_poses(P, scheme="classical").motion
    back = motion_from_json(json.loads(json.dumps(motion_to_json(m))))
    assert np.array_equal(back.knots, m.knots) and np.array_equal(back.control, m.control)
    path = tmp_path_factory.mktemp("j") / "m.json"
    write_motion(m, path)
    again = read_motion(path)
    assert again == m
    assert dumps_motion(again) == dumps_motion(m)


def test_repeated_inner_and_unclamped_knots_accepted():
    C = pose_to_matrix([[0, 0, 0], [1, 0, 0.2], [2, 1, 0.4], [3, 1, 0.5], [4, 2, 0.3]])
    for knots in ([0, 0, 0, 0.5, 0.5, 1, 1, 1], [-2, -1, 0, 0.3, 0.6, 1, 2, 3]):
        obj = {"degree": 2, "knots": knots, "control": C.tolist()}  # no format: accepted
        assert is_motion_json(obj)
        m = motion_from_json(obj)
        assert m.knots.tolist() == [float(k) for k in knots]
        assert motion_to_json(m)["format"] == "ratmotion-motion/1"


@pytest.mark.parametrize(
    "patch, text",
    [
        ({"format": "ratmotion-motion/2"}, "format"),
        ({"knots": [0, 0, 1]}, "knots"),
        ({"control": [[[1, 0, 0], [0, 1, 0]]]}, r"control\[0\]"),
        ({"control": "x"}, "control"),
        ({"degree": 0}, "degree"),
        ({"degree": True}, "degree"),
        ({"space": "hyperbolic"}, "space"),
        ({"knots": [0, 0, "a", 1]}, r"knots\[2\]"),
        ({"extra": 1}, "unknown field"),
        ({"control": [np.diag([1.0, 2.0, 3.0]).tolist(), np.eye(3).tolist()]}, "equiform"),
    ],
)
def test_malformed_motions(patch, text):
    obj = {"format": "ratmotion-motion/1", "space": "planar", "degree": 1, "knots": [0, 0, 1, 1],
           "control": [np.eye(3).tolist(), np.eye(3).tolist()]}
    obj.update(patch)
    with pytest.raises(MotionJSONError, match=text):
        motion_from_json(obj, source="m.json")


def test_missing_fields_and_bad_files(tmp_path):
    with pytest.raises(MotionJSONError, match="knots: missing"):
        motion_from_json({"control": []})
    p = tmp_path / "bad.json"
    p.write_text("{not json")
    with pytest.raises(MotionJSONError, match="bad.json: not valid JSON"):
        read_motion(p)
    p.write_text('{"knots": [0], "knots": [1], "control": []}')
    with pytest.raises(MotionJSONError, match="duplicate key"):
        read_motion(p)
    with pytest.raises(MotionJSONError, match="cannot read"):
        read_motion(tmp_path / "missing.json")
