"""Weight positions F_i = E_i + E_{i+1} (Wagner, Figure 2) and the rotation centre of a planar
displacement (eqs. 4-5), against independent geometry: the fixed point of the matrix, the
division ratio of the control polygon's edges, similarity to the figure."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ratmotion.errors import InvalidInputError
from ratmotion.motions.interpolate import interpolate_poses
from ratmotion.motions.planar import (
    pose_rotation_centre,
    pose_to_image,
    pose_to_matrix,
    rotation_centre,
    translation_vector,
    weight_points,
    weight_positions,
)

coord = st.floats(-50, 50)


@settings(deadline=None, max_examples=20)
@given(coord, coord, st.floats(0.01, 2 * np.pi - 0.01))
def test_rotation_centre_is_the_fixed_point(x, y, phi):
    c = pose_rotation_centre([x, y, phi])
    m = pose_to_matrix([x, y, phi])
    image = m @ np.array([1.0, c[0], c[1]])
    assert np.allclose(image[1:], c, atol=1e-9 * (1 + np.abs(c).max()))
    # homogeneous form of eq. 4 for images scaled by any nonzero factor
    h = rotation_centre(-3.0 * pose_to_image([x, y, phi]))
    assert np.allclose(h[1:] / h[0], c, rtol=1e-12, atol=1e-9)


@settings(deadline=None, max_examples=15)
@given(coord, coord)
def test_translation_vector_and_centre_at_infinity(x, y):
    d = pose_to_image([x, y, 0.0])
    assert np.allclose(translation_vector(d), [x, y], atol=1e-12)
    assert np.all(np.isnan(pose_rotation_centre([x, y, 0.0])))
    h = rotation_centre(d)
    assert h[0] == 0.0 and abs(h[1:] @ [x, y]) < 1e-9  # perpendicular to the translation
    with pytest.raises(InvalidInputError, match="not a translation"):
        translation_vector(pose_to_image([x, y, 0.5]))


def test_weight_points_divide_control_edges_by_the_weight_ratio():
    poses = np.array([[0.0, 0.0, 0.0], [2.0, 1.0, 0.7], [4.0, -1.0, 1.5], [6.0, 0.5, 2.2], [8.0, 0.0, 2.5]])
    motion = interpolate_poses(poses, scheme="quartic").motion
    pts = np.array([[0.0, 0.0], [0.4, -0.2], [-0.3, 0.5]])
    f = weight_points(motion, pts)
    w = motion.weights
    assert f.shape == (len(w) - 1, 3, 2)
    for j, p in enumerate(pts):
        ctrl = motion.trajectory(p).points  # (n, 2) control points of the trajectory
        a, b = ctrl[:-1], ctrl[1:]
        # on the edge, at the fraction w_{i+1} / (w_i + w_{i+1}) from a
        lam = w[1:] / (w[:-1] + w[1:])
        assert np.allclose(f[:, j], a + lam[:, None] * (b - a), atol=1e-9)
    # the weight positions of a figure are similar to it: equal distance ratios
    d_body = np.linalg.norm(pts[1] - pts[0]) / np.linalg.norm(pts[2] - pts[0])
    d_w = np.linalg.norm(f[:, 1] - f[:, 0], axis=1) / np.linalg.norm(f[:, 2] - f[:, 0], axis=1)
    assert np.allclose(d_w, d_body, rtol=1e-9)
    assert weight_positions(motion.control).shape == (len(w) - 1, 3, 3)
    with pytest.raises(InvalidInputError, match="control"):
        weight_positions(np.eye(3)[None])


def test_show_draws_weight_positions_and_centres(tmp_path):
    import matplotlib.pyplot as plt

    from ratmotion.motions.motion_json import write_motion
    from ratmotion.cli.main import main
    from ratmotion.pictures.drawing import draw_weight_positions

    poses = np.array([[0.0, 0.0, 0.0], [2.0, 1.0, 0.7], [4.0, -1.0, 1.5], [6.0, 0.5, 2.2]])
    motion = interpolate_poses(poses, scheme="quartic").motion
    # the drawn weight points of the reference point are the edge points of the weight ratio
    fig, ax = plt.subplots()
    ts = np.linspace(*motion.t_range, 5)[1:]  # at t = 0 the pose (0, 0, 0) has no centre
    draw_weight_positions(ax, motion, np.array([[-0.3, -0.2], [0.3, -0.2], [0.0, 0.4]]), centres_at=ts)
    lines = {ln.get_label(): ln for ln in ax.get_lines()}
    ctrl, w = motion.trajectory([0.0, 0.0]).points, motion.weights
    want = (w[:-1, None] * ctrl[:-1] + w[1:, None] * ctrl[1:]) / (w[:-1] + w[1:])[:, None]
    assert np.allclose(np.c_[lines["weight points"].get_data()], want, atol=1e-9)
    centres = np.c_[lines["rotation centres"].get_data()]
    m = motion.matrices(ts)
    fixed = np.einsum("nij,nj->ni", m, np.c_[np.ones(len(centres)), centres])[:, 1:]
    assert np.allclose(fixed, centres, atol=1e-8)  # fixed points of the drawn positions
    plt.close(fig)
    f = tmp_path / "m.json"
    write_motion(motion, f)
    png = tmp_path / "w.png"
    assert main(["show", str(f), "--png", str(png), "--weights", "--centres"]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
