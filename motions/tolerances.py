"""The accepted motion class and the numeric limits of ratmotion, in one place.

What a tolerance may and may not decide
---------------------------------------
A tolerance here only decides which inputs are *accepted as motions*; it never decides
whether a certificate is sound.  Every certified bound (planar hulls, circle radii, swept-area
brackets) is computed for the control matrices *as given*: a planar control position that is
only nearly equiform is bounded by its own first row and the largest singular value of its
linear block (see :mod:`ratmotion.geometry.hulls` and :mod:`ratmotion.geometry.certify`), so a
deviation inside the tolerance costs at most some clearance, never a false ``free``.

Planar control positions (Wagner 1995, eqs. 9-11) have the form
``[[w, 0, 0], [a1, b, -c], [a2, c, b]]``.  A 3x3 matrix is accepted when

* its linear block ``L = E[1:, 1:]`` is a rotation-scaling up to :data:`EQUIFORM_TOL`
  relative to the block's own size: ``max(|L11 - L22|, |L12 + L21|) <= EQUIFORM_TOL * max|L|``
  (never relative to the translation column, whose size says nothing about the block);
* its first row is ``(w, 0, 0)`` up to :data:`EQUIFORM_TOL`: the tail ``g = E[0, 1:]``
  satisfies ``|g| (1 + |a| / |w|) <= EQUIFORM_TOL * max(|w|, max|L|)`` with ``a = E[1:, 0]``
  (``g`` moves the image of a body point p by about ``|a / w| (g . p) / w``, against ``L p / w``);
* its dehomogenized entries ``E / w`` stay below :data:`COORD_LIMIT` (when ``w != 0``).

Motions must be continuous in position: an inner knot may have multiplicity ``degree + 1``
only where the two pieces meet (the same displacement on both sides, to
:data:`MEET_TOL` relative to the entries).

Coordinates (scene geometry, control positions, placed figures) are certified up to
:data:`COORD_LIMIT` in magnitude; squares of such numbers stay far from overflow in every
distance computation.

The rounding model
------------------
Rounding is bounded relative to the size of the coordinates involved, never by an absolute
number, so bounds stay valid at any ratio of coordinate size to body size below the limit
(tested up to 1e12).  One margin serves the planar and the spatial hulls:
:func:`rounding_margin` = ``eps * (ROUNDING_UNITS + depth * (degree + 1)) * scale``, where

* ``scale`` is the size of every coordinate that enters a distance: the largest absolute
  control-position coordinate times the pieces' weight ratio ``max w / min w`` (dehomogenizing
  amplifies the numerators' rounding by up to that ratio), plus the body's diameter and the
  obstacles' largest coordinate;
* :data:`ROUNDING_UNITS` (64) covers the control-position arithmetic (one matrix product and
  one division per position), the Bezier extraction, the positive-weight subdivision and the
  distance computation of the hull test;
* ``degree + 1`` per de Casteljau level covers the subdivision: each level forms convex
  combinations of ``degree + 1`` control matrices (Wagner 1995, Figure 3), ``depth`` levels
  below the Bezier segment;
* bounds from an iterative solver (the spatial check's Gilbert steps and fcl's GJK/EPA, which
  stop at a relative tolerance) add :data:`ITERATIVE_REL_MARGIN` times the scale
  (``iterative=True``).

A hull closer than the margin to an obstacle is not counted as disjoint.  Users:
:func:`ratmotion.geometry.hulls.rounding_margin` (planar hulls, the certified check and its
clearance refinement), the swept area (``depth`` = its deepest level plus two), the spatial check
(``rounding_margin(scale, degree=k, depth=max_depth, iterative=True)``).  Closed forms with their
own error analysis state their budgets beside the formula, in units of :data:`EPS`: the circle
radius bound (``certify._circle_offsets``), the shrunk inner figures and the shoelace area of the
swept area, the local frame's second-order term (``sweep.to_local``).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ratmotion.errors import InvalidInputError

__all__ = ["EQUIFORM_TOL", "COORD_LIMIT", "MEET_TOL", "CIRCLE_SIDES_INNER", "EPS", "ROUNDING_UNITS",
           "ITERATIVE_REL_MARGIN", "rounding_margin", "require_dehomogenizable", "require_in_range"]

#: Relative deviation of a planar control position from the equiform form that is accepted
#: (and then bounded as given).
EQUIFORM_TOL = 1e-9

#: Largest magnitude of a coordinate (scene, control position, placed figure) over which
#: bounds are certified; larger ones are refused.
COORD_LIMIT = 1e100

#: Relative tolerance with which the pieces on both sides of a knot of multiplicity
#: ``degree + 1`` must meet.
MEET_TOL = 1e-12

#: Sides of the inscribed polygon by which a circle body is placed under a matrix that is not
#: an exact similarity (an inner bound: a contact of the polygon is a contact of the body).
CIRCLE_SIDES_INNER = 64

#: Machine epsilon of binary64, the unit of every rounding budget.
EPS = float(np.finfo(float).eps)

#: Rounding budget, in units of ``EPS * scale``, of the control-position arithmetic, the Bezier
#: extraction, the positive-weight subdivision and the hull-obstacle distance (see the module
#: docstring); each de Casteljau level adds ``degree + 1`` units.
ROUNDING_UNITS = 64.0

#: Relative margin of bounds computed by iterative solvers (Gilbert steps, GJK/EPA), whose
#: termination leaves an error relative to the coordinates' size.
ITERATIVE_REL_MARGIN = 1e-10


def rounding_margin(scale: ArrayLike, *, degree: int, depth: ArrayLike, iterative: bool = False) -> NDArray:
    """Distance below which a hull and an obstacle are not counted as disjoint.

    ``EPS * (ROUNDING_UNITS + depth * (degree + 1)) * scale``, plus
    ``ITERATIVE_REL_MARGIN * scale`` with ``iterative``.

    Parameters
    ----------
    scale : float or array
        Size of the coordinates that enter the distance (see the module docstring): control
        positions times the weight ratio, plus body diameter and obstacle coordinates.
    degree : int
        Degree k of the Bezier pieces.
    depth : int or array
        de Casteljau levels below the Bezier segment (per piece, broadcasting with ``scale``).
    iterative : bool
        The distance comes from an iterative solver (adds :data:`ITERATIVE_REL_MARGIN`).
    """
    s = np.asarray(scale, dtype=float)
    margin = (EPS * (ROUNDING_UNITS + depth * (degree + 1))) * s
    if iterative:
        margin = margin + ITERATIVE_REL_MARGIN * s
    return margin


def require_dehomogenizable(control: ArrayLike) -> None:
    """Refuse weight-first control matrices (n, d, d) whose dehomogenized entries ``E / w``
    (where ``w != 0``) exceed :data:`COORD_LIMIT`, naming the first such ``control[i]``."""
    c = np.asarray(control, dtype=float)
    w = c[:, 0, 0]
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        deh = np.abs(c).max(axis=(1, 2)) / np.abs(w)
    bad = np.flatnonzero((w != 0) & ~(deh <= COORD_LIMIT))
    if bad.size:
        i = int(bad[0])
        raise InvalidInputError(
            f"control[{i}]: weight {w[i]:.6g} is too small for its entries: dehomogenized "
            f"coordinates reach {deh[i]:.3g}, beyond the certified range {COORD_LIMIT:g}"
        )


def require_in_range(magnitude: float) -> None:
    """Refuse control positions whose largest absolute coordinate ``magnitude`` exceeds
    :data:`COORD_LIMIT` (or is not a number): the checks' and sweeps' guard."""
    if not magnitude <= COORD_LIMIT:
        raise InvalidInputError(
            f"motion: control positions reach |x| = {magnitude:.3g} (weights too small for their "
            f"entries), beyond the certified range {COORD_LIMIT:g}"
        )
