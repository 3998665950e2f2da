"""Frame-independent synthesis of spherical four-bars (ASME 1998, problem 2): the linkage found
for displacements given in rotated fixed and body frames is the rotated linkage, more starts
never give a worse linkage, and noise-free positions give the linkage back.

The full sweep (20 random linkages, noisy and noise-free, several start counts) is
``benchmarks/bench_fourbar_frames.py``; these tests run a few of its cases (the same generator,
:func:`random_cases`)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from ratmotion.errors import InvalidInputError
from ratmotion.motions.fourbar import SphericalFourBar, dyad_distance, representative_angles
from ratmotion.motions.fourbar_synthesis import canonical_frames, fit_dyads, synthesize_fourbar

__all__ = ["random_cases", "link_angles_match", "rotate_body", "rotate_world"]


def _rand_quat(rng):
    q = rng.standard_normal(4)
    return q / np.linalg.norm(q)


def random_cases(n: int = 20, seed: int = 0, sigma: float = 1e-3, positions: int = 10):
    """``n`` random linkages with displacements: link angles uniform in [5, 85] degrees (drawn
    again until the linkage assembles), random fixed and body frames; ``positions`` positions
    on the first branch piece of loop 0 (loop parameter uniform in [0.02, 0.45] of the
    period), each moved by exactly ``sigma`` in image space (a rotation by ``2 sigma`` about a
    random axis).  Returns a list of ``(linkage, exact quats, noisy quats, body rotation,
    world rotation)`` with random rotations for the frame changes."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        while True:
            a, b, c, g = rng.uniform(np.radians(5.0), np.radians(85.0), 4)
            try:
                lk = SphericalFourBar.from_link_angles(a, b, c, g, world=_rand_quat(rng), body=_rand_quat(rng))
                break
            except InvalidInputError:
                continue
        lp = lk.loops()[0]
        u = np.sort(rng.uniform(0.02, 0.45 * lp.period, positions))
        q = lk.loop_positions(lp, u)
        v = rng.standard_normal((positions, 3))
        v *= 2.0 * sigma / np.linalg.norm(v, axis=1, keepdims=True)
        qn = (Rotation.from_rotvec(v) * Rotation.from_quat(q)).as_quat()
        body = Rotation.from_quat(_rand_quat(rng))
        world = Rotation.from_quat(_rand_quat(rng))
        out.append((lk, q, qn, body, world))
    return out


def rotate_body(q, body):
    """Displacements of a body frame rotated by ``body``: ``R_i V`` (body coordinates
    ``p' = V^T p``)."""
    return (Rotation.from_quat(q) * body).as_quat()


def rotate_world(q, world):
    """Displacements in a fixed frame rotated by ``world``: ``W R_i``."""
    return (world * Rotation.from_quat(q)).as_quat()


def link_angles_match(got, want, rtol: float) -> bool:
    """Representative link angles (degrees) equal within ``rtol``, driving and driven either
    way round."""
    got = np.asarray(got)
    ref = np.degrees(representative_angles(*want.link_angles)[0])
    alt = np.degrees(representative_angles(*want.swapped().link_angles)[0])
    return bool(np.allclose(got, ref, rtol=rtol, atol=0) or np.allclose(got, alt, rtol=rtol, atol=0))


_CASES = random_cases(20, seed=0)


@pytest.mark.parametrize("i", [4, 18])
def test_linkage_rotates_with_the_body_and_fixed_frames(i):
    """Noisy displacements, given in the original frames and in randomly rotated body and
    fixed frames: the same link angles to 1e-6 relative, and pivots that are the rotated ones.
    (Cases 4 and 18 are two of the three of the 20 whose linkage changed with the body frame
    before the fit was made frame-independent; the benchmark runs all 20.)"""
    lk, _, qn, body, world = _CASES[i]
    res = synthesize_fourbar(qn, seed=0)
    moved = synthesize_fourbar(rotate_world(rotate_body(qn, body), world), seed=0)
    assert np.allclose(moved.link_angles_deg, res.link_angles_deg, rtol=1e-6, atol=0)
    v, w = body.as_matrix(), world.as_matrix()
    # the same linkage up to the frame change: world pivots W m, body pivots V^T p (or the
    # labels swapped, which the label-free orientation does not do here)
    for name, f in (("m1", w), ("m2", w), ("p1", v.T), ("p2", v.T)):
        assert np.allclose(getattr(moved.linkage, name), f @ getattr(res.linkage, name), atol=1e-6), name
    assert abs(moved.average_error_rad - res.average_error_rad) <= 1e-7 * res.average_error_rad
    # the error of the original linkage in the moved frames, independently
    assert res.average_error_rad <= lk.average_error(qn) * (1 + 1e-9) or res.average_error_rad < 1e-3


def test_canonical_frames_are_covariant():
    """A (W, V) frame change of the data changes the canonical frames to (A W^T, V^T B): the
    canonical displacements A R_i B do not change."""
    _, _, qn, body, world = _CASES[0]
    a, b = canonical_frames(qn)
    a2, b2 = canonical_frames(rotate_world(rotate_body(qn, body), world))
    assert np.allclose(a2, a @ world.as_matrix().T, atol=1e-9)
    assert np.allclose(b2, body.as_matrix().T @ b, atol=1e-9)
    for m in (a, b):
        assert np.allclose(m @ m.T, np.eye(3), atol=1e-12) and abs(np.linalg.det(m) - 1) < 1e-12


@pytest.mark.parametrize("i", [0, 15])
def test_noise_free_positions_give_the_linkage_back(i):
    lk, q, _, _, _ = _CASES[i]
    res = synthesize_fourbar(q, seed=0)
    assert link_angles_match(res.link_angles_deg, lk, 1e-6)
    assert res.average_error_rad < 1e-9


def test_more_starts_never_give_a_worse_linkage():
    """The dyads found with n starts are among those found with more (the start sequences are
    prefixes of each other, every start runs on its own), so the chosen pair's error cannot
    grow.  (Case 1 needs 8 starts; before, case 4 got worse from 16 to 128 starts.)"""
    _, _, qn, _, _ = _CASES[1]
    dyads = {n: fit_dyads(qn, starts=n) for n in (4, 8, 24)}
    for n, m in ((4, 8), (8, 24)):
        for d, _ in dyads[n]:
            dist = [dyad_distance((d.fixed_pivot, d.moving_pivot, d.link_angle),
                                  (e.fixed_pivot, e.moving_pivot, e.link_angle)) for e, _ in dyads[m]]
            assert min(dist) < 1e-12
    errs = [synthesize_fourbar(qn, starts=n).average_error_rad for n in (4, 8, 24)]
    assert errs[1] <= errs[0] * (1 + 1e-12) and errs[2] <= errs[1] * (1 + 1e-12)
    assert errs[1] < 0.5 * errs[0]  # the case is one where more starts help
