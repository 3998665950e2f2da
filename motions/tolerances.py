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
distance computation.  Rounding is bounded relative to the coordinates' size
(:func:`ratmotion.geometry.hulls.rounding_margin`), so bounds stay valid at any ratio of
coordinate size to body size below the limit (tested up to 1e12).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .errors import InvalidInputError

__all__ = ["EQUIFORM_TOL", "COORD_LIMIT", "MEET_TOL", "CIRCLE_SIDES_INNER", "require_dehomogenizable",
           "require_in_range"]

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
