"""Topology of a spherical four-bar's image curve from its pencil of quadrics (ASME 1998, §4).

The coupler motion of a four-bar is, in the image space ``Sigma = P^3``, the intersection of the
two dyad quadrics ``Q^T [F_1] Q = 0`` and ``Q^T [F_2] Q = 0`` (eqs. 17-18).  Every real point of
``P^3`` is a rotation, so the real points of this intersection are exactly the coupler's
positions.  The paper notes that the curve is a *quartic of the first kind* (the complete
intersection of two quadrics in ``P^3``) whose topology is the linkage type.  This module reads
the topology off the pencil ``F(lambda) = F_1 - lambda F_2``, not off the link angles' Grashof
inequalities:

* the roots of the binary quartic ``det(F_1 - lambda F_2)`` (the generalized eigenvalues of
  ``(F_1, F_2)``; ``F_2`` is invertible, its eigenvalues are ``+-1 - cos c``) are invariant under
  rotations of the fixed and of the body frame (they act on both matrices by one orthogonal
  congruence), so they depend on the link angles only;
* four distinct roots: the curve is smooth, of genus 1 (an elliptic quartic).  By Harnack's bound
  its real part has at most ``g + 1 = 2`` components (ovals).  With two real roots it has one
  oval; with none, two ovals; with four real roots, two ovals, or none if a member of the pencil
  between two roots is definite (then no real ``Q`` satisfies both equations: the linkage cannot
  be assembled);
* a repeated root: the curve is singular (genus 0, or reducible into conics or lines): its ovals
  meet in double points or shrink to a point.  For a four-bar this is the *change point*
  (foldable) linkage, whose four pivots can lie on one great circle.

For linkage types (:func:`ratmotion.motions.fourbar.grashof_type`): two ovals are the two
circuits of a Grashof linkage (crank-rocker, rocker-crank, double-crank, Grashof double rocker:
the two assembly branches of a crank, or the two mirror ranges of a rocker); one oval is the
single circuit of a non-Grashof double rocker (its input rocks through 0 or pi, and both
assembly branches join at its limit positions); singular is the change point.  The component
count is checked in the tests against a dense sampling of the curve by position analysis.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from ratmotion.errors import InvalidInputError

from .fourbar import SphericalFourBar, dyad_matrix

__all__ = [
    "IMAGE_CURVE_KINDS",
    "ROOT_GAP_TOL",
    "ImageCurveClass",
    "pencil_roots",
    "classify_pencil",
    "classify_image_curve",
    "linkage_image_curve",
]

#: The kinds of :class:`ImageCurveClass`.
IMAGE_CURVE_KINDS: tuple[str, ...] = ("empty", "one-oval", "two-ovals", "singular")

#: Two roots of the pencil's determinant closer than this (chordal distance on the projective
#: line ``|r - s| / sqrt((1 + |r|^2)(1 + |s|^2))``) make a repeated root, a singular curve.  A
#: change point's double root splits like the square root of the angle defect (a defect of
#: 1e-12 rad gives a gap of order 1e-6); rounding leaves an exact double root about 1e-8 apart.
ROOT_GAP_TOL = 1e-6


@dataclass(frozen=True, eq=False)
class ImageCurveClass:
    """Topology of the real image curve of a four-bar (:func:`classify_pencil`).

    Attributes
    ----------
    kind : str
        One of :data:`IMAGE_CURVE_KINDS`.
    components : int or None
        Connected components (ovals) of the real curve in ``P^3``, i.e. circuits of the coupler
        motion: 0, 1 or 2; None when the curve is singular (its ovals meet or shrink to points).
    real_roots : int
        Number of real roots of ``det(F_1 - lambda F_2)`` (counted with multiplicity).
    roots : ndarray, shape (4,), complex
        The roots, sorted by real then imaginary part (read-only).
    root_gap : float
        The smallest chordal distance between two roots (0 at a repeated root).
    """

    kind: str
    components: int | None
    real_roots: int
    roots: NDArray
    root_gap: float

    @property
    def singular(self) -> bool:
        """Whether the curve is singular (a change point)."""
        return self.kind == "singular"


def _chordal(r: NDArray, s: NDArray) -> NDArray:
    return np.abs(r - s) / np.sqrt((1.0 + np.abs(r) ** 2) * (1.0 + np.abs(s) ** 2))


def pencil_roots(f1: NDArray, f2: NDArray) -> NDArray:
    """The roots of ``det(F_1 - lambda F_2)`` (4,), complex, sorted: the generalized eigenvalues
    of the symmetric 4x4 matrices ``(F_1, F_2)`` (``F_2`` invertible)."""
    f1 = np.asarray(f1, dtype=float)
    f2 = np.asarray(f2, dtype=float)
    if f1.shape != (4, 4) or f2.shape != (4, 4):
        raise InvalidInputError(f"f1, f2: expected 4x4 matrices, got {f1.shape} and {f2.shape}")
    if not (np.all(np.isfinite(f1)) and np.all(np.isfinite(f2))):
        raise InvalidInputError("f1, f2: not finite")
    roots = scipy.linalg.eigvals(f1, f2)
    if not np.all(np.isfinite(roots)):
        raise InvalidInputError("f2: singular (the pencil has a root at infinity)")
    # the determinant is a real quartic: make conjugate pairs exact, so that the order (by real
    # part, then imaginary part) does not depend on rounding
    for i in np.flatnonzero(roots.imag > 0):
        j = int(np.argmin(np.abs(roots - np.conj(roots[i]))))
        if j != i:
            z = 0.5 * (roots[i] + np.conj(roots[j]))
            roots[i], roots[j] = z, np.conj(z)
    return roots[np.lexsort((roots.imag, roots.real))]


def classify_pencil(f1: NDArray, f2: NDArray, *, tol: float = ROOT_GAP_TOL) -> ImageCurveClass:
    """Topology of the real intersection of the quadrics ``Q^T F_1 Q = 0``, ``Q^T F_2 Q = 0``.

    Parameters
    ----------
    f1, f2 : ndarray, shape (4, 4)
        Symmetric quadric matrices (eq. 18, :func:`ratmotion.motions.fourbar.dyad_matrix`),
        ``F_2`` invertible.
    tol : float
        Roots closer than ``tol`` (chordal) are a repeated root (:data:`ROOT_GAP_TOL`).

    Returns
    -------
    ImageCurveClass
        Singular if two roots of ``det(F_1 - lambda F_2)`` coincide; otherwise one oval with two
        real roots, two ovals with none, and with four real roots two ovals unless a member
        ``F_1 - lambda F_2`` with ``lambda`` between consecutive roots is definite (empty).
        (The member at ``lambda = infinity``, ``F_2``, is a dyad's and indefinite.)
    """
    if not (float(tol) > 0.0):
        raise InvalidInputError(f"tol: {tol!r} must be > 0")
    f1 = np.asarray(f1, dtype=float)
    f2 = np.asarray(f2, dtype=float)
    roots = pencil_roots(f1, f2)
    i, j = np.triu_indices(4, 1)
    gap = float(np.min(_chordal(roots[i], roots[j])))
    # a root is real when it is within tol of its conjugate; a complex pair is at least the
    # root gap apart, so with gap > tol the count is unambiguous
    real = _chordal(roots, np.conj(roots)) <= tol
    n_real = int(np.sum(real))
    ro = np.array(roots)
    ro.setflags(write=False)
    if gap <= tol:
        return ImageCurveClass("singular", None, n_real, ro, gap)
    if n_real == 2:
        return ImageCurveClass("one-oval", 1, n_real, ro, gap)
    if n_real == 4:
        lam = np.sort(roots.real)
        for x in 0.5 * (lam[1:] + lam[:-1]):
            e = np.linalg.eigvalsh(f1 - x * f2)
            if np.all(e > 0) or np.all(e < 0):
                return ImageCurveClass("empty", 0, n_real, ro, gap)
    return ImageCurveClass("two-ovals", 2, n_real, ro, gap)


def classify_image_curve(a: float, b: float, c: float, g: float, *, tol: float = ROOT_GAP_TOL) -> ImageCurveClass:
    """Topology of the image curve of the four-bar with driving, coupler, driven and fixed link
    angles ``a, b, c, g`` (radians, in ``(0, pi)``), from its pencil of quadrics
    (:func:`classify_pencil`) with the pivots placed at ``m1 = p1 = e3``,
    ``m2 = (sin g, 0, cos g)``, ``p2 = (sin b, 0, cos b)`` (the roots do not depend on the
    placement)."""
    angles = {"a": a, "b": b, "c": c, "g": g}
    for name, x in angles.items():
        x = float(x)
        if not np.isfinite(x) or not (0.0 < x < np.pi):
            raise InvalidInputError(f"{name}: link angle {x!r} not in (0, pi)")
    e3 = np.array([0.0, 0.0, 1.0])
    m2 = np.array([np.sin(g), 0.0, np.cos(g)])
    p2 = np.array([np.sin(b), 0.0, np.cos(b)])
    return classify_pencil(dyad_matrix(e3, e3, float(a)), dyad_matrix(p2, m2, float(c)), tol=tol)


def linkage_image_curve(linkage: SphericalFourBar, *, tol: float = ROOT_GAP_TOL) -> ImageCurveClass:
    """Topology of a linkage's image curve from its own two quadrics (eq. 18 of its driving and
    driven dyads, in the linkage's frames)."""
    if not isinstance(linkage, SphericalFourBar):
        raise InvalidInputError(f"linkage: expected a SphericalFourBar, got {type(linkage).__name__}")
    return classify_pencil(linkage.driving.matrix(), linkage.driven.matrix(), tol=tol)
