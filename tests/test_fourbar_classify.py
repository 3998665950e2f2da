"""Image-curve classification of spherical four-bars (ASME 1998, §4: the intersection of the two
dyad quadrics, a quartic of the first kind), checked against the connected components of a dense
sample of the curve by a position analysis written here (sweeps of the input and of the output
angle), against the determinant it is read from, and under frame changes."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from ratmotion.errors import InvalidInputError
from ratmotion.motions.fourbar import SphericalFourBar, dyad_matrix, grashof_type
from ratmotion.motions.fourbar_classify import (
    classify_image_curve,
    classify_pencil,
    linkage_image_curve,
    pencil_roots,
)

_TWO_PI = 2.0 * np.pi


def _torus_sample(a, b, c, g, n=4000):
    """Points (theta, psi) of the image curve: the input link at azimuth theta about m1 = e3,
    the output link at azimuth psi about m2 = (sin g, 0, cos g), with P1 . P2 = cos b.  The
    coupler rotation is a continuous one-to-one function of (theta, psi) on the curve (P1 and
    P2 fix it, b in (0, pi)), so the curve on the torus has the image curve's topology.  Two
    sweeps, of theta (solving for psi, both roots) and of psi (solving for theta), so that the
    sample is dense near either link's limit positions; returns the points and the grid step."""
    m1 = np.array([0.0, 0.0, 1.0])
    m2 = np.array([np.sin(g), 0.0, np.cos(g)])
    u1, w1 = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    u2, w2 = np.array([np.cos(g), 0.0, -np.sin(g)]), np.array([0.0, 1.0, 0.0])
    ang = np.linspace(0.0, _TWO_PI, n, endpoint=False)
    out = []
    for sweep in (0, 1):
        (cen, rad, u, w), (cen2, rad2, uu, ww) = (((m1, a, u1, w1), (m2, c, u2, w2)) if sweep == 0
                                                 else ((m2, c, u2, w2), (m1, a, u1, w1)))
        x = np.cos(rad) * cen + np.sin(rad) * (np.cos(ang)[:, None] * u + np.sin(ang)[:, None] * w)
        # x . (cos rad2 cen2 + sin rad2 (cos phi uu + sin phi ww)) = cos b
        p, q = np.sin(rad2) * (x @ uu), np.sin(rad2) * (x @ ww)
        r = np.cos(b) - np.cos(rad2) * (x @ cen2)
        h = np.hypot(p, q)
        ok = np.abs(r) <= h
        base = np.arctan2(q, p)
        delta = np.arccos(np.clip(r / np.where(h > 0, h, 1.0), -1.0, 1.0))
        for s in (1.0, -1.0):
            phi = np.mod(base + s * delta, _TWO_PI)[ok]
            out.append(np.stack([ang[ok], phi], -1) if sweep == 0 else np.stack([phi, ang[ok]], -1))
    return np.concatenate(out), _TWO_PI / n


def _sampled_components(a, b, c, g, n=4000, link=4.0):
    """Connected components of the sample, points closer than ``link`` grid steps joined (on
    the torus, periodic in both angles)."""
    pts, h = _torus_sample(a, b, c, g, n)
    if len(pts) == 0:
        return 0
    tree = cKDTree(np.mod(pts, _TWO_PI), boxsize=_TWO_PI)
    pairs = tree.query_pairs(link * h, output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(pts),) * 2)
    return int(connected_components(graph, directed=False)[0])


def _change_point_defect(a, b, c, g):
    """Distance of the nearest a +- b +- c +- g to a multiple of 2 pi (0 at a change point)."""
    s = np.array([[1, s1, s2, s3] for s1 in (1, -1) for s2 in (1, -1) for s3 in (1, -1)])
    r = np.mod(s @ np.array([a, b, c, g]), _TWO_PI)
    return float(np.min(np.minimum(r, _TWO_PI - r)))


def _random_angles(rng, count, margin=0.05):
    out = []
    while len(out) < count:
        x = rng.uniform(0.05, np.pi - 0.05, 4)
        if _change_point_defect(*x) >= margin:
            out.append(x)
    return out


_ANGLES = _random_angles(np.random.default_rng(0), 48)


def test_components_match_dense_sampling():
    """Ovals of the pencil classification == connected components of the densely sampled
    curve, for random link angles away from change points (assemblable or not); and, where it
    assembles, the number of circuits the linkage's position analysis finds."""
    kinds = set()
    for a, b, c, g in _ANGLES:
        cls = classify_image_curve(a, b, c, g)
        kinds.add(cls.kind)
        assert cls.components == _sampled_components(a, b, c, g), (a, b, c, g, cls.kind)
        try:
            loops = SphericalFourBar.from_link_angles(a, b, c, g).loops()
        except InvalidInputError:
            loops = ()
        assert len(loops) == cls.components
    assert kinds == {"empty", "one-oval", "two-ovals"}


def test_ovals_and_grashof_types():
    """Two ovals for the Grashof types, one for the non-Grashof double rocker (the closed-form
    criterion of grashof_type, a different computation from the pencil's roots)."""
    for a, b, c, g in _ANGLES:
        cls = classify_image_curve(a, b, c, g)
        if cls.kind == "empty":
            continue
        t = grashof_type(a, b, c, g)
        assert (cls.kind == "one-oval") == (t == "non-grashof-double-rocker"), (t, cls.kind)


def test_roots_are_those_of_the_determinant():
    rng = np.random.default_rng(4)
    for a, b, c, g in _ANGLES[:10]:
        e3 = np.array([0.0, 0.0, 1.0])
        f1 = dyad_matrix(e3, e3, a)
        f2 = dyad_matrix([np.sin(b), 0, np.cos(b)], [np.sin(g), 0, np.cos(g)], c)
        r = pencil_roots(f1, f2)
        for x in r:
            # |det(F1 - x F2)| against the size of the terms: the determinant at a random
            # point of the same magnitude
            y = x + (1 + abs(x)) * 0.5 * np.exp(2j * np.pi * rng.uniform())
            assert abs(np.linalg.det(f1 - x * f2)) < 1e-9 * abs(np.linalg.det(f1 - y * f2))
        # the quartic's leading coefficient is det F2, its constant term det F1: the roots'
        # product is det F1 / det F2
        assert np.prod(r) == pytest.approx(np.linalg.det(f1) / np.linalg.det(f2), rel=1e-9)


def test_frame_changes_leave_the_class_unchanged():
    rng = np.random.default_rng(2)
    for a, b, c, g in _ANGLES[:12]:
        try:
            lk = SphericalFourBar.from_link_angles(a, b, c, g, world=Rotation.random(random_state=rng).as_quat(),
                                                  body=Rotation.random(random_state=rng).as_quat())
        except InvalidInputError:
            continue
        got, want = linkage_image_curve(lk), classify_image_curve(a, b, c, g)
        assert got.kind == want.kind
        assert np.allclose(got.roots, want.roots, rtol=1e-8, atol=1e-10)
        # the driven dyad as the input: the same curve (the pencil's other parametrisation)
        assert linkage_image_curve(lk.swapped()).kind == want.kind


def test_change_points_are_singular():
    """Link angles with s0 a + s1 b + s2 c + g = 2 pi k: a repeated root (singular), and the
    densely sampled curve has at most one component (the ovals meet at the folded position, or
    the linkage is rigid: a single isolated position, which a sample misses).  Moved off the
    change point by 1e-3 the curve is smooth again, with the sampled number of ovals."""
    rng = np.random.default_rng(6)
    done = 0
    while done < 8:
        a, b, c = rng.uniform(0.1, np.pi - 0.1, 3)
        s = rng.choice([-1, 1], 3)
        g = _TWO_PI * rng.integers(-1, 3) - (s[0] * a + s[1] * b + s[2] * c)
        if not (0.1 < g < np.pi - 0.1):
            continue
        done += 1
        cls = classify_image_curve(a, b, c, g)
        assert cls.singular and cls.components is None and cls.root_gap < 1e-6
        assert _sampled_components(a, b, c, g) <= 1
        for eps in (-1e-3, 1e-3):
            near = classify_image_curve(a, b, c, g + eps)
            assert not near.singular
            assert near.components == _sampled_components(a, b, c, g + eps, n=16000)


def test_bad_input_is_refused():
    with pytest.raises(InvalidInputError, match="g"):
        classify_image_curve(0.5, 0.5, 0.5, np.pi)
    with pytest.raises(InvalidInputError, match="f1"):
        classify_pencil(np.eye(3), np.eye(4))
    with pytest.raises(InvalidInputError, match="tol"):
        classify_image_curve(0.5, 0.6, 0.7, 0.8, tol=0.0)
    with pytest.raises(InvalidInputError, match="linkage"):
        linkage_image_curve("not a linkage")
