"""Bezier pieces of a motion as one immutable struct of arrays, planar or spatial.

A certified check or a sweep starts from a motion's rational Bezier segments (breaks
``t_0 < ... < t_s`` and control matrices, weight first), restricts them to the parameter
range asked for, and then subdivides: every piece is a sub-curve ``M([a_i, b_i])`` of one
segment with its own Bezier control matrices (de Casteljau; Wagner 1995, Figure 3).
:class:`BezierPieces` holds n such pieces as parallel arrays and returns new ones from
:meth:`~BezierPieces.keep`, :meth:`~BezierPieces.split` and :meth:`~BezierPieces.concat`,
so the verdict loops keep one value instead of several lists that must stay aligned.

Nothing here depends on the dimension: planar control matrices are (n, k+1, 3, 3), spatial
ones (n, k+1, 4, 4).  :func:`checked_segments` and :func:`checked_range` are the input checks
every functional core (``certify_bezier``, ``sweep_bezier``, their 3-D counterparts) makes on
``(breaks, control, t_range)``, and :func:`check_subdivision_options` those of the certified
checks' options, with messages naming the argument.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ratmotion.geometry.hulls import cut_pieces, split_uniform
from ratmotion.errors import InvalidInputError
from ratmotion.motions.rational import sorted_unique

__all__ = [
    "BezierPieces",
    "check_subdivision_options",
    "checked_segments",
    "checked_range",
    "split_ranges",
]


def check_subdivision_options(tolerance: float, clearance: float, max_depth: int) -> None:
    """Refuse options of a certified check that cannot work, naming the argument:
    ``0 < tolerance < 1``, a finite ``clearance >= 0``, an integer ``max_depth >= 0``."""
    for name, value in (("tolerance", tolerance), ("clearance", clearance)):
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
            raise InvalidInputError(f"{name}: expected a number, got {value!r}")
    if not (math.isfinite(tolerance) and 0 < tolerance < 1):
        raise InvalidInputError(f"tolerance: must satisfy 0 < tolerance < 1, got {tolerance!r}")
    if not (math.isfinite(clearance) and clearance >= 0):
        raise InvalidInputError(f"clearance: must be finite and >= 0, got {clearance!r}")
    if isinstance(max_depth, bool) or not isinstance(max_depth, (int, np.integer)) or max_depth < 0:
        raise InvalidInputError(f"max_depth: must be an integer >= 0, got {max_depth!r}")


def checked_segments(breaks: ArrayLike, control: ArrayLike, dim: int) -> tuple[NDArray, NDArray]:
    """``(breaks (s+1,), control (s, k+1, dim, dim))`` as float arrays, checked.

    Raises :class:`~ratmotion.errors.InvalidInputError` naming ``control`` when the
    shapes do not fit, when there is no segment, or when a control weight ``E_j[0, 0]`` is not
    positive (NaN included): the convex-hull property of the pieces needs positive weights
    (Wagner 1995, eq. 11).
    """
    try:
        br = np.asarray(breaks, dtype=float)
        C = np.asarray(control, dtype=float)
    except (TypeError, ValueError) as error:
        raise InvalidInputError(f"control: expected arrays of numbers (breaks (s+1,), control "
                                f"(s, k+1, {dim}, {dim})): {error}") from None
    if C.ndim != 4 or C.shape[2:] != (dim, dim) or br.shape != (C.shape[0] + 1,):
        raise InvalidInputError(f"control: expected shape (s, k+1, {dim}, {dim}) with breaks (s+1,), "
                                f"got {C.shape}, {br.shape}")
    if C.shape[0] == 0 or not C[:, :, 0, 0].min() > 0:  # (min > 0 is False for NaN too)
        raise InvalidInputError("control: all weights must be > 0 (use motion.with_positive_weights())")
    return br, C


def checked_range(breaks: NDArray, t_range: tuple[float, float] | None) -> tuple[float, float]:
    """The parameter range ``(a, b)`` to work on: ``t_range``, or the whole motion when None.

    Raises :class:`~ratmotion.errors.InvalidInputError` naming ``t_range`` unless
    ``breaks[0] <= a < b <= breaks[-1]``.
    """
    br = breaks
    ta, tb = (float(br[0]), float(br[-1])) if t_range is None else (float(t_range[0]), float(t_range[1]))
    if not (br[0] <= ta < tb <= br[-1]):
        raise InvalidInputError(f"t_range: must satisfy {br[0]} <= a < b <= {br[-1]}, got ({ta}, {tb})")
    return ta, tb


@lru_cache(maxsize=16)
def _fractions(rounds: int) -> NDArray:
    """``(0, 1, ..., 2^rounds) / 2^rounds`` (read-only)."""
    f = np.arange(2**rounds + 1) / 2**rounds
    f.setflags(write=False)
    return f


def split_ranges(a: NDArray, b: NDArray, rounds: int) -> tuple[NDArray, NDArray]:
    """Parameter ranges of the 2^rounds equal children of the pieces on ``[a_i, b_i]``, in
    the order of :func:`~ratmotion.geometry.hulls.split_uniform` (child c of piece i at row
    ``i * 2^rounds + c``), the outer ends kept exact."""
    edges = (b - a)[:, None] * _fractions(rounds)
    edges += a[:, None]
    edges[:, 0], edges[:, -1] = a, b
    return edges[:, :-1].ravel(), edges[:, 1:].ravel()


@dataclass(frozen=True, eq=False, slots=True)
class BezierPieces:
    """n rational Bezier pieces of one motion, as parallel arrays.

    Piece i is the motion on ``[a[i], b[i]]``, given by its own control matrices
    ``control[i]`` (de Casteljau sub-curve of one segment), ``depth[i]`` bisections below the
    segment it lies in.

    Attributes
    ----------
    control : (n, k+1, d, d) array
        Control matrices, weight first (d = 3 planar, 4 spatial).
    a, b : (n,) arrays
        Parameter ranges.
    depth : (n,) int array
        Subdivision levels below the Bezier segment (each :meth:`split` adds its ``rounds``).

    Build with :meth:`from_segments`; every method returns a new value.  The arrays are shared,
    not copied (the verdict loops build several values per level), and never written after
    construction: treat them as read-only.  Arrays a caller keeps per piece (say a body-part
    node in 3-D) follow with the same index as :meth:`keep`, and with
    ``np.repeat(x, 2**rounds)`` for the children of :meth:`split`.
    """

    control: NDArray
    a: NDArray
    b: NDArray
    depth: NDArray

    @classmethod
    def from_segments(cls, breaks: NDArray, control: NDArray,
                      t_range: tuple[float, float] | None = None) -> BezierPieces:
        """The pieces of the Bezier segments ``(breaks (s+1,), control (s, k+1, d, d))`` on
        ``t_range`` (checked by :func:`checked_range`), all at depth 0.

        ``t_range`` None: every segment as it is.  Otherwise the segments meeting the open
        range, cut to it by two de Casteljau splits
        (:func:`~ratmotion.geometry.hulls.cut_pieces`, with
        :func:`ratmotion.motions.bspline.de_casteljau_split`) where it ends inside
        them; when it ends at breaks the segments are taken as they are.
        """
        br = np.asarray(breaks, dtype=float)
        C = np.asarray(control, dtype=float)
        if t_range is None:
            ctrl, a, b = C, br[:-1], br[1:]
        else:
            ta, tb = t_range
            sel = np.flatnonzero((br[1:] > ta) & (br[:-1] < tb))
            h = br[sel + 1] - br[sel]
            u0 = np.clip((ta - br[sel]) / h, 0.0, 1.0)
            u1 = np.clip((tb - br[sel]) / h, 0.0, 1.0)
            ctrl = C[sel] if (u0 == 0).all() and (u1 == 1).all() else cut_pieces(C[sel], u0, u1)
            a = np.maximum(br[sel], ta)
            b = np.minimum(br[sel + 1], tb)
        return cls(ctrl, a, b, np.zeros(len(a), dtype=np.int64))

    def __len__(self) -> int:
        return len(self.a)

    @property
    def degree(self) -> int:
        """The pieces' degree k."""
        return self.control.shape[1] - 1

    def keep(self, index: NDArray) -> BezierPieces:
        """The pieces selected by ``index`` (a boolean mask (n,) or integer indices), in its
        order."""
        return BezierPieces(self.control[index], self.a[index], self.b[index], self.depth[index])

    def split(self, rounds: int = 1) -> BezierPieces:
        """Every piece cut into ``2^rounds`` equal parameter parts: child c of piece i at row
        ``i * 2^rounds + c``, one level deeper per round.

        The control matrices are those of ``rounds`` midpoint de Casteljau splits, applied as
        one product with the dyadic subdivision matrices
        (:func:`~ratmotion.geometry.hulls.split_uniform`); the children's ranges share the
        parents' outer ends exactly (:func:`split_ranges`).
        """
        a, b = split_ranges(self.a, self.b, rounds)
        control = split_uniform(self.control, rounds)
        return BezierPieces(control, a, b, (self.depth + rounds).repeat(2**rounds))

    @staticmethod
    def concat(pieces: Sequence[BezierPieces]) -> BezierPieces:
        """The pieces of ``pieces`` one after another (at least one value)."""
        if len(pieces) == 1:
            return pieces[0]
        return BezierPieces(np.concatenate([p.control for p in pieces]), np.concatenate([p.a for p in pieces]),
                            np.concatenate([p.b for p in pieces]), np.concatenate([p.depth for p in pieces]))

    def sample_times(self) -> NDArray:
        """The pieces' ends and midpoints, sorted, each once: where witnesses are sought."""
        a, b = self.a, self.b
        return sorted_unique(np.concatenate([a, 0.5 * (a + b), b]))
