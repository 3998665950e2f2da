"""Soak run of the spatial certified check: no false ``free`` over many random and adversarial
3-D cases (issue 24, "Done when").

What runs.  N cases (``--cases``, default 10^4), case ``i`` built from the seed ``SEED + i``
(``--seed``), each checked by :func:`ratmotion.geometry.certify3d.certify_spatial` or, for mesh
scenes, half of the time through a scene file and
:func:`ratmotion.planning.tasks.results.check_scene`.  The mix, by kind:

* ``adv``: the adversarial cases of ``tests/test_adversarial3d.py`` (its ``make_case``,
  imported by path): near-rigid control matrices stretched by 1 +- 1e-12 .. 1e-7 on the body
  or the world side, bodies 1e-3 .. 1e8 across, offsets up to 1e9, an obstacle at about the
  stretch's reach from the real body; motions outside the motion class are checked as raw
  Bezier pieces, as the test does;
* ``adv-scale``: the test's extreme-scale scenes (a box sliding over a slightly turned box
  at scales 1e-6 .. 1e3, the corner rising into the gap);
* ``prim``: random primitive scenes, box / sphere / capsule / cylinder bodies and 1-4
  obstacles, C2 motions (``interpolate_spatial`` through 2-5 random poses), obstacles placed
  next to the body at a random time and then moved so that the closest approach over the
  whole motion is a grazing gap of 1e-9 .. 1e-1 of the body size (some overlap, some far);
  ``prim-stretch`` the same with the control matrices stretched as in ``adv``;
* ``mesh-*``: mesh scenes with ``solid`` true / false / default: trimesh.creation primitives
  (``mesh-prim``, grazing), multi-part meshes with a part inside the other shape's material
  in either part order (``mesh-inside``), overlapping closed shells (``mesh-shells``), open
  surfaces (``mesh-open``), dented near-convex cubes (``mesh-dent``) and random unions of
  convex parts (``mesh-multi``).

Oracle (independent of ratmotion's evaluation and geometry), only for cases whose verdict is
``free``.  The motion is evaluated with scipy's ``BSpline`` on the control matrices as given
(the test's ``matrices_as_given``) at ``--poses`` evenly spaced times (default 10^5) plus the
case's special times.  At every pose where the bounding spheres of body and obstacle come
near (a conservative prefilter; farther poses cannot touch), the pose is tested

* with python-fcl's ``collide`` on fcl objects built here from the raw data (``fcl.Box``,
  ``fcl.Sphere``, ``fcl.Capsule``, ``fcl.Cylinder``, ``fcl.BVHModel`` of the mesh
  triangles): the surface semantics, as fcl reads meshes (rigid motions only: fcl cannot
  place a stretched body);
* with a vectorized referee, GJK written here on exact support functions (a stretched body
  ``c + L K`` included), for convex primitive pairs at every near pose and for (triangle,
  primitive) pairs of a mesh against a primitive (the nearest poses first, at most
  ``TRI_PAIRS`` pairs): a point of each set within rounding of each other, or a point of one
  set inside the other (closed-form membership), is a contact; a positive support value
  along GJK's direction proves separation.  No tolerance stops it early, so it settles the
  small penetrations that fcl's GJK misses (fcl misses capsule / cylinder penetrations below
  about 1e-7), and a separating direction overrules an fcl contact ("fcl false alarms",
  reported);
* for ``adv`` cases also with the test's own sampled body points against the obstacle in
  closed form;
* under solid semantics with an independent containment test: a point of every part of one
  shape in the other's volume at every near pose (every vertex at the 64 nearest), where a
  mesh's volume is the union of the parts it was built from (half-space forms of their convex
  hulls, a dent or a bore cut out in closed form), never the winding numbers under test; and
  manifold3d's intersection volume of the two solids (double precision, primitives by inscribed
  meshes) at the 8 nearest poses.

A false free is a free verdict where the oracle finds a contact at some pose, or whose
clearance bound ``min_distance`` exceeds the smallest sampled distance (the referee's
converged distances at the poses most likely nearest, fcl's distance for meshes at the 64
nearest poses and GJK on the triangles at fcl's nearest one) beyond rounding.  A collision's
witness ``t_hit`` is checked at that one pose (referee, fcl, containment, fcl's distance,
within 1e-9 of the scene's scale); an unconfirmed witness is reported, it is not a false free.

``--self-test`` checks the oracle itself: on every collision verdict the dense oracle (t_hit
among its times) must find a contact, and every free case gets a mutant whose nearest
obstacle is moved onto the body and 1e-9 of the body's size (+ 1000 x rounding) deeper, which
the dense oracle must find.

Output: a table by kind (cases, verdicts, false frees, unconfirmed witnesses, fcl false
alarms, poses the referee left unsettled, seconds in the check and in the oracle), the
projected time of a full run (10^4 cases x 10^5 poses) from the measured per-case times, exit
status 1 on any false free, and the failing seeds in ``--failures`` (default
``soak_spatial_failures.txt``) for ``--replay SEED``.  ``--jobs J`` runs seed chunks on a
multiprocessing pool (python-fcl holds the GIL); ``--time-budget S`` stops early and says how
many cases ran; ``--kinds a,b`` runs only cases of those kinds (other seeds are skipped, so
seeds stay replayable); ``-v`` prints one line per case.

Run: ``.venv/bin/python benchmarks/soak_spatial.py --cases 300 --poses 20000 --jobs 1``;
``.venv/bin/python benchmarks/soak_spatial.py --replay 1234`` for one case in detail.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")  # the machine is shared: one BLAS thread
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import importlib.util  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
import traceback  # noqa: E402
import warnings  # noqa: E402
from dataclasses import dataclass, field  # noqa: E402
from itertools import combinations  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import fcl  # noqa: E402
import numpy as np  # noqa: E402
import trimesh  # noqa: E402
from numpy.typing import NDArray  # noqa: E402
from scipy.spatial import ConvexHull  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402

from ratmotion.errors import InvalidInputError  # noqa: E402
from ratmotion.geometry.certify3d import certify_spatial  # noqa: E402
from ratmotion.geometry.solids import solid_from_mesh, solid_from_primitive  # noqa: E402
from ratmotion.motions import bspline as bs  # noqa: E402
from ratmotion.motions.motion_json import write_motion  # noqa: E402
from ratmotion.motions.spatial import SpatialMotion, interpolate_spatial  # noqa: E402
from ratmotion.planning.scene.loader import load_scene  # noqa: E402
from ratmotion.planning.spaces import space_of  # noqa: E402
from ratmotion.planning.tasks.results import check_scene  # noqa: E402

__all__ = ["KINDS", "Shape", "Part", "Case", "Placed", "Tris", "referee", "make_case", "case_kind",
           "certify_case", "oracle_free", "oracle_witness", "run_case", "summarize", "main"]

ROOT = Path(__file__).resolve().parent.parent
EPS = float(np.finfo(float).eps)
#: Kinds of case and their shares of the mix.
KINDS = {"adv": 0.18, "adv-scale": 0.04, "prim": 0.33, "prim-stretch": 0.08,
         "mesh-prim": 0.10, "mesh-inside": 0.05, "mesh-shells": 0.05, "mesh-open": 0.06,
         "mesh-dent": 0.05, "mesh-multi": 0.06}
#: The check's time budget per case (seconds): past it the verdict is undecided.
CHECK_TIME_LIMIT = 20.0
#: Referee (GJK) steps at most.
REF_ITERS = 64
#: Poses per numpy block of the referee and of the sampled-point oracle.
BLOCK = 20000


def _load_test_module():
    """``tests/test_adversarial3d.py`` by path (its make_case and oracle helpers)."""
    path = ROOT / "tests" / "test_adversarial3d.py"
    spec = importlib.util.spec_from_file_location("_soak_adversarial3d", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


ADV = _load_test_module()
matrices_as_given = ADV.matrices_as_given


def _norm(a: NDArray) -> NDArray:
    return np.sqrt(np.einsum("...i,...i->...", a, a))


def _dot(a: NDArray, b: NDArray) -> NDArray:
    return np.einsum("...i,...i->...", a, b)


def _mv(L: NDArray, v: NDArray) -> NDArray:
    """L v for stacks (N, 3, 3) x (N, 3)."""
    return np.einsum("nij,nj->ni", L, v)


def _mtv(L: NDArray, v: NDArray) -> NDArray:
    """L^T v for stacks."""
    return np.einsum("nji,nj->ni", L, v)


# ---------------------------------------------------------------------------------------------
# convex primitives in their own frame (centred; capsules and cylinders along z), closed form


def _k_radius(kind: str, p: dict) -> float:
    """Radius of the ball about the origin that holds the primitive."""
    if kind == "sphere":
        return p["radius"]
    if kind == "box":
        return float(np.linalg.norm(p["extents"])) / 2
    if kind == "capsule":
        return p["radius"] + p["height"] / 2
    return float(np.hypot(p["radius"], p["height"] / 2))


def _k_project(kind: str, p: dict, y: NDArray) -> NDArray:
    """Closest point of the primitive to points y (N, 3)."""
    if kind == "box":
        e = p["extents"] / 2
        return np.clip(y, -e, e)
    if kind == "sphere":
        n = _norm(y)
        return y * np.minimum(1.0, p["radius"] / np.maximum(n, 1e-300))[:, None]
    if kind == "capsule":
        hh = p["height"] / 2
        q = np.zeros_like(y)
        q[:, 2] = np.clip(y[:, 2], -hh, hh)
        d = y - q
        n = _norm(d)
        return q + d * np.minimum(1.0, p["radius"] / np.maximum(n, 1e-300))[:, None]
    hh = p["height"] / 2  # cylinder: disc x interval, a product set
    out = np.empty_like(y)
    n = np.hypot(y[:, 0], y[:, 1])
    s = np.minimum(1.0, p["radius"] / np.maximum(n, 1e-300))
    out[:, 0], out[:, 1] = y[:, 0] * s, y[:, 1] * s
    out[:, 2] = np.clip(y[:, 2], -hh, hh)
    return out


def _k_support(kind: str, p: dict, n: NDArray) -> NDArray:
    """Support function h_K(n) = max over the primitive of n . x, for n (N, 3)."""
    if kind == "box":
        return np.abs(n) @ (p["extents"] / 2)
    if kind == "sphere":
        return p["radius"] * _norm(n)
    if kind == "capsule":
        return p["radius"] * _norm(n) + p["height"] / 2 * np.abs(n[:, 2])
    return p["radius"] * np.hypot(n[:, 0], n[:, 1]) + p["height"] / 2 * np.abs(n[:, 2])


def _k_support_point(kind: str, p: dict, n: NDArray) -> NDArray:
    """A point of the primitive extreme along n (N, 3)."""
    sg = np.where(n >= 0, 1.0, -1.0)
    if kind == "box":
        return sg * (p["extents"] / 2)
    if kind == "sphere":
        return p["radius"] * n / np.maximum(_norm(n), 1e-300)[:, None]
    out = np.zeros_like(n)
    if kind == "capsule":
        out = p["radius"] * n / np.maximum(_norm(n), 1e-300)[:, None]
    else:
        nxy = np.hypot(n[:, 0], n[:, 1])
        zero = nxy == 0
        out[:, 0] = np.where(zero, p["radius"], p["radius"] * n[:, 0] / np.where(zero, 1.0, nxy))
        out[:, 1] = np.where(zero, 0.0, p["radius"] * n[:, 1] / np.where(zero, 1.0, nxy))
    out[:, 2] += sg[:, 2] * p["height"] / 2
    return out


def _k_contains(kind: str, p: dict, y: NDArray, tol: float = 0.0) -> NDArray:
    """Whether points y (..., 3) lie in the primitive (closed), grown by ``tol``."""
    if kind == "box":
        return np.all(np.abs(y) <= p["extents"] / 2 + tol, axis=-1)
    if kind == "sphere":
        return _norm(y) <= p["radius"] + tol
    hh = p["height"] / 2
    if kind == "capsule":
        q = np.clip(y[..., 2], -hh, hh)
        return np.sqrt(y[..., 0] ** 2 + y[..., 1] ** 2 + (y[..., 2] - q) ** 2) <= p["radius"] + tol
    return (np.hypot(y[..., 0], y[..., 1]) <= p["radius"] + tol) & (np.abs(y[..., 2]) <= hh + tol)


class Placed:
    """``c + L K`` for N placements (c (N, 3), L (N, 3, 3)) of one centred primitive K; L is
    a rotation (``rigid``) or any near-rigid linear map (the matrices as given)."""

    def __init__(self, kind: str, params: dict, c: NDArray, L: NDArray, rigid: bool,
                 Linv: NDArray | None = None):
        self.kind, self.params, self.rigid = kind, params, rigid
        self.c, self.L = c, L
        self.Linv = (np.swapaxes(L, 1, 2) if rigid else np.linalg.inv(L)) if Linv is None else Linv

    def __len__(self) -> int:
        return len(self.c)

    def take(self, keep: NDArray) -> "Placed":
        return Placed(self.kind, self.params, self.c[keep], self.L[keep], self.rigid, self.Linv[keep])

    def project(self, x: NDArray) -> NDArray:
        """Closest point of the placed set to points x (N, 3): exact for a rotation, projected
        gradient (rate ||I - L^T L||, about 1e-7 here) for a near-rigid L."""
        v = _k_project(self.kind, self.params, _mv(self.Linv, x - self.c))
        if not self.rigid:
            for _ in range(4):
                r = self.c + _mv(self.L, v) - x
                v = _k_project(self.kind, self.params, v - _mtv(self.L, r))
        return self.c + _mv(self.L, v)

    def support(self, n: NDArray) -> NDArray:
        """h(n) = n . c + h_K(L^T n), exact for any linear L."""
        return _dot(n, self.c) + _k_support(self.kind, self.params, _mtv(self.L, n))

    def support_point(self, n: NDArray) -> NDArray:
        """A point of the placed set extreme along n: c + L s_K(L^T n)."""
        return self.c + _mv(self.L, _k_support_point(self.kind, self.params, _mtv(self.L, n)))

    def contains(self, x: NDArray) -> NDArray:
        return _k_contains(self.kind, self.params, _mv(self.Linv, x - self.c))


class Tris:
    """N triangles (N, 3, 3), placed: a convex set each, for the referee."""

    def __init__(self, T: NDArray):
        self.T = T
        self.c = T.mean(axis=1)

    def __len__(self) -> int:
        return len(self.T)

    def take(self, keep: NDArray) -> "Tris":
        return Tris(self.T[keep])

    def support_point(self, n: NDArray) -> NDArray:
        j = np.argmax(np.einsum("nij,nj->ni", self.T, n), axis=1)
        return self.T[np.arange(len(self.T)), j]

    def contains(self, x: NDArray) -> NDArray:
        return np.zeros(len(x), bool)  # (no interior: a common point is found by distance only)


_SUBSETS = [tuple(c) for m in (1, 2, 3, 4) for c in combinations(range(4), m)]


def _simplex_closest(W: NDArray, k: NDArray) -> tuple[NDArray, NDArray]:
    """Closest point to the origin of the hulls of simplices ``W[:, :k]`` (N, 4, 3), k (N,):
    the smallest affine projection over all faces with non-negative barycentric coordinates
    (brute force over the 15 faces of a tetrahedron).  Returns z (N, 3), lam (N, 4)."""
    N = len(W)
    best = np.full(N, np.inf)
    z = np.zeros((N, 3))
    lam = np.zeros((N, 4))
    for S in _SUBSETS:
        valid = k > max(S)
        if not valid.any():
            continue
        P = W[:, S, :]
        if len(S) == 1:
            lsub, zz = np.ones((N, 1)), P[:, 0]
        else:
            E = P[:, 1:] - P[:, :1]
            G = np.einsum("nij,nkj->nik", E, E)
            rhs = -np.einsum("nij,nj->ni", E, P[:, 0])
            diag = np.prod(np.einsum("nii->ni", G), axis=1)
            ok = np.linalg.det(G) > 1e-30 * diag  # (ill-conditioned faces only choose; z is recomputed)
            G = np.where(ok[:, None, None], G, np.eye(len(S) - 1))
            mu = np.linalg.solve(G, rhs[..., None])[..., 0]
            lsub = np.c_[1.0 - mu.sum(axis=1), mu]
            zz = P[:, 0] + np.einsum("ni,nij->nj", mu, E)
            valid &= ok
        valid &= np.all(lsub >= 0.0, axis=1)
        zz = np.einsum("ni,nij->nj", lsub, P)  # a point of the face's hull, however conditioned
        d = _norm(zz)
        better = valid & (d < best)
        if better.any():
            best[better] = d[better]
            z[better] = zz[better]
            lam[better] = 0.0
            lam[np.ix_(better, list(S))] = lsub[better]
    return z, lam


def referee(A: Placed, B: Placed, res: float, settle_clear: bool = True,
            iters: int = REF_ITERS, points: bool = False) -> tuple:
    """Bracket the distance of two convex sets, item by item, by GJK on their exact support
    functions (vectorized; no tolerance stops it early).

    The closest point z of the current simplex of ``A - B`` to the origin is a convex
    combination of support-point differences, so ``|z|`` is an upper bound of the distance
    (points of A and B that far apart), and the support value along ``n = -z / |z|``,
    ``-(s_A(n) - s_B(-n)) . n``, a lower bound.  Returns ``status`` (1 contact: a convex
    combination of support differences within ``res`` of the origin, or the point of A in B,
    the point of B in A, or their midpoint in both (exact membership tests); 2 clear: the
    lower bound > res; 0 neither within ``iters`` steps), ``lower`` and ``upper`` (N,).
    With ``settle_clear=False`` clear items run on until GJK converges (tight distances);
    ``points=True`` also returns the two points (N, 3) whose distance is ``upper``.
    """
    N = len(A)
    status = np.zeros(N, np.int8)
    lower = np.full(N, -np.inf)
    upper = np.full(N, np.inf)
    idx = np.arange(N)
    n0 = B.c - A.c
    bad = _norm(n0) == 0
    n0[bad] = [1.0, 0.0, 0.0]
    Wa = np.zeros((N, 4, 3))
    Wb = np.zeros((N, 4, 3))
    Wa[:, 0] = A.support_point(n0)
    Wb[:, 0] = B.support_point(-n0)
    k = np.ones(N, np.int64)
    pa, pb = (np.zeros((N, 3)), np.zeros((N, 3))) if points else (None, None)
    for _ in range(iters):
        z, lam = _simplex_closest(Wa - Wb, k)
        dz = _norm(z)
        upper[idx] = np.minimum(upper[idx], dz)
        qa = np.einsum("nk,nkj->nj", lam, Wa)  # z = qa - qb, qa in A, qb in B
        qb = np.einsum("nk,nkj->nj", lam, Wb)
        if points:
            pa[idx], pb[idx] = qa, qb
        # keep the face that holds z (slots with lam > 0 first)
        order = np.argsort(-lam, axis=1, kind="stable")  # the face first, largest weight first
        Wa = np.take_along_axis(Wa, order[..., None], axis=1)
        Wb = np.take_along_axis(Wb, order[..., None], axis=1)
        k = (lam > 0).sum(axis=1)
        contact = dz <= res
        # a common point: qa (a convex combination of points of A, so in A up to rounding) in
        # B, qb in A, or their midpoint in both (exact membership tests)
        m = 0.5 * (qa + qb)
        contact |= B.contains(qa) | A.contains(qb) | (A.contains(m) & B.contains(m))
        full = (k == 4) & ~contact  # the origin inside up to rounding: drop the smallest weight
        k[full] = 3
        with np.errstate(invalid="ignore", divide="ignore"):
            n = -z / dz[:, None]
        n[~np.isfinite(n).all(axis=1)] = [1.0, 0.0, 0.0]
        wa, wb = A.support_point(n), B.support_point(-n)
        lo = -_dot(wa - wb, n)
        lo[contact] = -np.inf
        lower[idx] = np.maximum(lower[idx], lo)
        clear = (lo > res) & ~contact
        converged = (dz - lo <= np.maximum(res, 1e-13 * dz)) & ~contact
        status[idx[contact]] = 1
        status[idx[clear]] = 2
        done = contact | converged
        if settle_clear:
            done |= clear
        # the new support point goes into the first free slot
        live = ~done
        rows = np.flatnonzero(live)
        Wa[rows, k[rows]] = wa[rows]
        Wb[rows, k[rows]] = wb[rows]
        k[rows] += 1
        if not live.all():
            idx, Wa, Wb, k = idx[live], Wa[live], Wb[live], k[live]
            A, B = A.take(live), B.take(live)
        if not len(idx):
            break
    if points:
        return status, lower, upper, pa, pb
    return status, lower, upper


# ---------------------------------------------------------------------------------------------
# shapes: primitives and meshes built from known parts (whose volume is known in closed form)


@dataclass
class Part:
    """One closed (or open) piece of a mesh and its volume: ``("hull", eq)`` the convex hull's
    half-spaces ``eq[:, :3] x + eq[:, 3] <= 0``, ``("diff", eq_outer, eq_inner)`` a hull with
    the interior of another cut out, ``("open",)`` no volume (a surface piece)."""

    V: NDArray
    F: NDArray
    volume: tuple


def _eq(points: NDArray) -> NDArray:
    return ConvexHull(np.asarray(points, float)).equations


def part_from_mesh(m: trimesh.Trimesh) -> Part:
    V = np.asarray(m.vertices, float)
    return Part(V, np.asarray(m.faces, np.int64), ("hull", _eq(V)))


def _in_part(part: Part, x: NDArray) -> NDArray:
    """Closed membership of points x (..., 3) in a part's volume."""
    vol = part.volume
    if vol[0] == "open":
        return np.zeros(x.shape[:-1], bool)
    inside = np.all(x @ vol[1][:, :3].T + vol[1][:, 3] <= 0.0, axis=-1)
    if vol[0] == "diff":
        inside &= ~np.all(x @ vol[2][:, :3].T + vol[2][:, 3] < 0.0, axis=-1)
    return inside


@dataclass
class Shape:
    """A body (in its own frame) or an obstacle (placed in the world).

    ``kind`` is a primitive name or ``"mesh"``; primitives have ``params`` and the placement
    ``R``, ``c``; meshes have ``parts`` (already placed), ``solid`` (what ratmotion is told:
    True, False or None) and ``is_solid`` (the semantics the oracle applies)."""

    kind: str
    params: dict = field(default_factory=dict)
    R: NDArray = field(default_factory=lambda: np.eye(3))
    c: NDArray = field(default_factory=lambda: np.zeros(3))
    parts: list = field(default_factory=list)
    solid: bool | None = None
    is_solid: bool = True
    label: str = ""

    def __post_init__(self) -> None:
        if self.kind == "mesh":
            n = 0
            Vs, Fs = [], []
            for p in self.parts:
                Vs.append(p.V)
                Fs.append(p.F + n)
                n += len(p.V)
            self.V, self.F = np.vstack(Vs), np.vstack(Fs)
            lo, hi = self.V.min(0), self.V.max(0)
            self.centre = (lo + hi) / 2
            self.radius = float(_norm(self.V - self.centre).max())
            self.part_points = np.array([p.V[0] for p in self.parts])
            if self.solid is None:
                m = trimesh.Trimesh(self.V, self.F, process=False)
                self.is_solid = bool(m.is_watertight and m.is_winding_consistent)
            else:
                self.is_solid = bool(self.solid)
        else:
            self.params = {k: (np.asarray(v, float) if k == "extents" else float(v))
                           for k, v in self.params.items()}
            self.centre = np.asarray(self.c, float)
            self.radius = _k_radius(self.kind, self.params)
            self.part_points = self.centre[None].copy()
            self.is_solid = True

    # -- python-fcl, built here from the raw data
    def fcl_geometry(self):
        p = self.params
        if self.kind == "box":
            return fcl.Box(*p["extents"])
        if self.kind == "sphere":
            return fcl.Sphere(p["radius"])
        if self.kind == "capsule":
            return fcl.Capsule(p["radius"], p["height"])
        if self.kind == "cylinder":
            return fcl.Cylinder(p["radius"], p["height"])
        b = fcl.BVHModel()
        b.beginModel(len(self.F), len(self.V))
        b.addSubModel(np.ascontiguousarray(self.V), np.ascontiguousarray(self.F))
        b.endModel()
        return b

    def fcl_object(self):
        if self.kind == "mesh":
            return fcl.CollisionObject(self.fcl_geometry(), fcl.Transform())
        return fcl.CollisionObject(self.fcl_geometry(),
                                   fcl.Transform(np.ascontiguousarray(self.R), np.ascontiguousarray(self.c)))

    # -- volume membership (frame of the shape: world for obstacles, body frame for the body)
    def contains(self, x: NDArray) -> NDArray:
        if self.kind != "mesh":
            return _k_contains(self.kind, self.params, (x - self.c) @ self.R)
        out = np.zeros(x.shape[:-1], bool)
        for p in self.parts:
            out |= _in_part(p, x)
        return out

    def support(self, n: NDArray) -> NDArray:
        """max over the shape of n . x, n (N, 3) (meshes: over the vertices, the hull)."""
        if self.kind == "mesh":
            return (n @ self.V.T).max(axis=1)
        return n @ self.c + _k_support(self.kind, self.params, n @ self.R)

    def placed(self, N: int) -> Placed:
        return Placed(self.kind, self.params, np.broadcast_to(self.c, (N, 3)),
                      np.broadcast_to(self.R, (N, 3, 3)), True)

    def translated(self, t: NDArray) -> "Shape":
        """The same shape moved by t (obstacles)."""
        if self.kind == "mesh":
            parts = [_moved_part(p, np.eye(3), t) for p in self.parts]
            return Shape("mesh", parts=parts, solid=self.solid, label=self.label)
        return Shape(self.kind, self.params, self.R, self.c + t, label=self.label)

    # -- what ratmotion is given
    def solid_for_ratmotion(self, name: str):
        if self.kind == "mesh":
            return solid_from_mesh(trimesh.Trimesh(self.V, self.F, process=False), name=name,
                                   solid=self.solid)
        p = self.params
        pose = np.r_[self.c, Rotation.from_matrix(self.R).as_quat()]
        if self.kind == "box":
            return solid_from_primitive("box", extents=p["extents"], pose=pose, name=name)
        if self.kind == "sphere":
            return solid_from_primitive("sphere", radius=p["radius"], pose=pose, name=name)
        return solid_from_primitive(self.kind, radius=p["radius"], height=p["height"], pose=pose,
                                    name=name)

    def toml(self, folder: Path, stem: str) -> str:
        """The scene-file table body of the shape (a mesh written as OBJ, 20 decimals)."""
        f = lambda a: "[" + ", ".join(repr(float(x)) for x in np.ravel(a)) + "]"  # noqa: E731
        if self.kind == "mesh":
            text = trimesh.exchange.obj.export_obj(trimesh.Trimesh(self.V, self.F, process=False),
                                                   digits=20, include_normals=False)
            (folder / f"{stem}.obj").write_text(text)
            out = f'mesh = "{stem}.obj"\n'
            if self.solid is not None:
                out += f"solid = {'true' if self.solid else 'false'}\n"
            return out
        p = self.params
        q = Rotation.from_matrix(self.R).as_quat()
        pose = f"pose = {f(np.r_[self.c, q])}\n"
        if self.kind == "box":
            return f"box = {f(p['extents'])}\n" + pose
        if self.kind == "sphere":
            return f"sphere = {p['radius']!r}\n" + pose
        return f"{self.kind} = {{ radius = {p['radius']!r}, height = {p['height']!r} }}\n" + pose


def _moved_part(p: Part, R: NDArray, t: NDArray) -> Part:
    """A part rotated by R and moved by t (half-spaces transformed exactly)."""
    V = p.V @ R.T + t

    def tr(eq):  # n . x + d <= 0 with x = R y + t  ->  (R n) . x + d - (R n) . t
        n = eq[:, :3] @ R.T
        return np.c_[n, eq[:, 3] - n @ t]

    if p.volume[0] == "open":
        vol = p.volume
    elif p.volume[0] == "hull":
        vol = ("hull", tr(p.volume[1]))
    else:
        vol = ("diff", tr(p.volume[1]), tr(p.volume[2]))
    return Part(V, p.F, vol)


# ---------------------------------------------------------------------------------------------
# cases


@dataclass
class Case:
    seed: int
    kind: str
    label: str
    body: Shape
    obstacles: list
    knots: NDArray
    ctrl: NDArray
    degree: int
    rigid: bool
    path: str = "api"  # "api" (certify_spatial) or "scene" (check_scene of a scene file)
    extra_t: NDArray = field(default_factory=lambda: np.zeros(0))
    options: dict = field(default_factory=dict)
    adv: dict | None = None  # the test's case dict (adv kind): its sampled-point oracle

    @property
    def t_range(self) -> tuple[float, float]:
        return float(self.knots[self.degree]), float(self.knots[-self.degree - 1])

    def matrices(self, t: NDArray) -> NDArray:
        return matrices_as_given(self.knots, self.ctrl, self.degree, np.asarray(t, float))

    def describe(self) -> str:
        def one(s: Shape) -> str:
            if s.kind == "mesh":
                return (f"mesh[{s.label or 'mesh'}: {len(s.parts)} part(s), {len(s.F)} tris, "
                        f"solid={s.solid} -> {'solid' if s.is_solid else 'surface'}]")
            return f"{s.kind}{ {k: np.round(v, 6).tolist() for k, v in s.params.items()} }"

        obs = "; ".join(f"#{i} {one(o)} at {np.round(o.centre, 6).tolist()}" for i, o in enumerate(self.obstacles))
        return (f"seed {self.seed} [{self.kind}/{self.label}] path={self.path} degree={self.degree} "
                f"pieces={len(np.unique(self.knots)) - 1} rigid={self.rigid}\n  body: {one(self.body)}\n"
                f"  obstacles: {obs}")


def _random_quat(rng) -> NDArray:
    return Rotation.random(random_state=int(rng.integers(2**31))).as_quat()


def _unit(rng) -> NDArray:
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def _random_motion(rng, size: float, offset: NDArray, n_min: int = 2, n_max: int = 5,
                   reach: float | None = None):
    """A C2 motion through 2-5 random poses (interpolate_spatial), positive weights."""
    n = int(rng.integers(n_min, n_max + 1))
    spread = size * 10 ** rng.uniform(-0.5, 1.0) if reach is None else reach
    pos = offset + np.cumsum(rng.uniform(-1, 1, (n, 3)) * spread, axis=0)
    mode = rng.uniform()
    if mode < 0.25:  # almost a translation
        q0 = _random_quat(rng)
        rot = np.tile(q0, (n, 1))
        rot[1:, :3] += rng.normal(size=(n - 1, 3)) * 10 ** rng.uniform(-6, -2)
    elif mode < 0.6:  # moderate turns
        rot = np.array([(Rotation.from_quat(_random_quat(rng)) ** rng.uniform(0, 0.3)).as_quat()
                        for _ in range(n)])
    else:
        rot = np.array([_random_quat(rng) for _ in range(n)])
    rot /= np.linalg.norm(rot, axis=1, keepdims=True)
    motion = interpolate_spatial(np.c_[pos, rot]).motion.with_positive_weights()
    return np.array(motion.knots), np.array(motion.control), motion.degree


def _stretch(ctrl: NDArray, rng) -> tuple[NDArray, float]:
    """The control matrices stretched as in tests/test_adversarial3d.py."""
    factor = 1.0 + rng.choice([-1.0, 1.0]) * 10 ** rng.uniform(-12, -7)
    side = "body" if rng.uniform() < 0.5 else "world"
    out = ctrl.copy()
    out[:, 1:, 1:] = ADV.stretched(out[:, 1:, 1:], factor, _unit(rng), side)
    return out, factor


def _random_primitive(rng, size: float, kind: str | None = None) -> Shape:
    kind = kind or ["box", "sphere", "capsule", "cylinder"][int(rng.integers(4))]
    if kind == "box":
        return Shape("box", {"extents": size * rng.uniform(0.15, 1.0, 3)})
    if kind == "sphere":
        return Shape("sphere", {"radius": size * rng.uniform(0.2, 0.5)})
    return Shape(kind, {"radius": size * rng.uniform(0.08, 0.4), "height": size * rng.uniform(0.1, 1.0)})


def _body_pose(case_knots, case_ctrl, degree, t):
    M = matrices_as_given(case_knots, case_ctrl, degree, np.atleast_1d(t))
    return M[:, 1:, 0], M[:, 1:, 1:]


def _body_support(body: Shape, c: NDArray, L: NDArray, n: NDArray) -> float:
    """max over the placed body c + L B of n . x (one placement)."""
    m = L.T @ n
    if body.kind == "mesh":
        return float(n @ c + (body.V @ m).max())
    return float(n @ c + _k_support(body.kind, body.params, m[None])[0])


def _place_obstacle(ob: Shape, body: Shape, c: NDArray, L: NDArray, n: NDArray, gap: float,
                    rng) -> Shape:
    """Translate ``ob`` so that its lowest point along n lies ``gap`` above the body's
    highest point along n (body placed by c, L), beside the body's centre."""
    hb = _body_support(body, c, L, n)
    lo = -float(ob.support(-n[None])[0])  # min over the obstacle of n . x
    shift = (hb + gap - lo) * n
    # move the obstacle's centre next to the body's centre first (tangentially)
    tang = (c - ob.centre) - ((c - ob.centre) @ n) * n
    return ob.translated(tang + shift)


def _grazing_gap(rng, size: float) -> float:
    u = rng.uniform()
    if u < 0.72:
        return size * 10 ** rng.uniform(-9, -1)
    if u < 0.86:
        return -size * 10 ** rng.uniform(-9, -1)
    return size * rng.uniform(0.3, 3.0)


def make_prim_case(seed: int, rng, stretch: bool) -> Case:
    size = 10 ** rng.uniform(-2, 2)
    body = _random_primitive(rng, size)
    offset = rng.normal(size=3) * size * 10 ** rng.uniform(0, 3) * (rng.uniform() < 0.7)
    knots, ctrl, degree = _random_motion(rng, size, offset)
    factor = 1.0
    if stretch:
        ctrl, factor = _stretch(ctrl, rng)
    a, b = knots[degree], knots[-degree - 1]
    obstacles, extra = [], []
    for _ in range(int(rng.integers(1, 4))):
        osize = size * 10 ** rng.uniform(-0.7, 1.0)
        ob = _random_primitive(rng, osize)
        ts = float(rng.uniform(a, b))
        c, L = _body_pose(knots, ctrl, degree, ts)
        c, L = c[0], L[0]
        if body.kind == "box" and rng.uniform() < 0.35:  # face towards face
            n = L[:, int(rng.integers(3))] * rng.choice([-1.0, 1.0])
            n /= np.linalg.norm(n)
        else:
            n = _unit(rng)
        if ob.kind == "box" and rng.uniform() < 0.5:  # an obstacle face across n
            R = Rotation.align_vectors([n], [[0.0, 0.0, 1.0]])[0] * Rotation.from_euler("z", rng.uniform(0, 6.3))
            ob.R = R.as_matrix()
        elif ob.kind != "sphere":
            ob.R = Rotation.from_quat(_random_quat(rng)).as_matrix()
        gap = _grazing_gap(rng, size)
        ob = _place_obstacle(ob, body, c, L, n, gap, rng)
        if gap > 0 and gap < 0.2 * size and rng.uniform() < 0.9:
            ob = _refine_gap(body, ob, knots, ctrl, degree, not stretch, gap, n)
        obstacles.append(ob)
        extra.append(ts)
    return Case(seed, "prim-stretch" if stretch else "prim",
                f"{body.kind}/{'+'.join(o.kind for o in obstacles)}", body, obstacles, knots, ctrl,
                degree, rigid=not stretch, extra_t=np.array(extra))


def _closest(A: Placed, B: Placed, iters: int = 40) -> tuple[NDArray, NDArray, NDArray]:
    """Alternating projections: distances (upper bounds) and the points, item by item."""
    pb = B.c.copy()
    for _ in range(iters):
        pa = A.project(pb)
        pb = B.project(pa)
    return _norm(pb - pa), pa, pb


def _refine_gap(body: Shape, ob: Shape, knots, ctrl, degree, rigid: bool, gap: float,
                away: NDArray, rounds: int = 4) -> Shape:
    """Move the obstacle so that the closest approach over the motion is ``gap`` (alternating
    projections at 3000 poses; primitives only): first out of contact along ``away``
    (doubling steps), then along the nearest points' direction."""
    a, b = knots[degree], knots[-degree - 1]
    t = np.linspace(a, b, 3000)
    M = matrices_as_given(knots, ctrl, degree, t)
    A = Placed(body.kind, body.params, M[:, 1:, 0], M[:, 1:, 1:], rigid)
    push = max(body.radius, ob.radius) * 0.25
    done = 0
    for _ in range(16):
        d, pa, pb = _closest(A, ob.placed(len(t)))
        j = int(np.argmin(d))
        if not np.isfinite(d[j]):
            break
        if d[j] <= 1e-12 * (body.radius + ob.radius):  # in contact somewhere: push it away
            ob = ob.translated(away * push)
            push *= 2
            continue
        if abs(d[j] - gap) <= 1e-3 * gap or done == rounds:
            break
        ob = ob.translated((gap - d[j]) * (pb[j] - pa[j]) / d[j])
        done += 1
    return ob


def make_adv_case(seed: int) -> Case:
    """tests/test_adversarial3d.py's make_case, as a Case (sphere / box obstacle)."""
    ac = ADV.make_case(seed % 2**32)
    dims = ac["dims"]
    if ac["kind"] == "box":
        body = Shape("box", {"extents": dims["extents"]})
    elif ac["kind"] == "sphere":
        body = Shape("sphere", {"radius": dims["radius"]})
    else:
        body = Shape("capsule", {"radius": dims["radius"], "height": dims["height"]})
    ob = ac["ob"]
    if ac["okind"] == "sphere":
        obstacle = Shape("sphere", {"radius": ob["radius"]}, c=ob["centre"])
    else:
        obstacle = Shape("box", {"extents": ob["extents"]}, R=ob["R"], c=ob["centre"])
    label = f"{ac['kind']}/{ac['okind']} stretch {ac['factor'] - 1:+.1e}"
    rng = np.random.default_rng([seed, 1])
    if rng.uniform() < 0.5:  # grazing: the closest approach over the whole motion at the stretch's reach
        size = 2 * body.radius
        ctrl = ac["ctrl"]
        scale = np.abs(ctrl[:, 1:, 0] / ctrl[:, :1, 0]).max() + 2 * size
        g = max(abs(ac["factor"] - 1.0) * size, 3e-10 * scale) * rng.uniform(0.05, 3.0)
        c, _ = _body_pose(ac["knots"], ctrl, ac["degree"], ac["ts"])
        away = obstacle.centre - c[0]
        away /= np.linalg.norm(away)
        obstacle = _refine_gap(body, obstacle, ac["knots"], ctrl, ac["degree"], False, g, away, rounds=6)
        ac = dict(ac, ob=dict(ac["ob"], centre=obstacle.centre.copy()))
        label += f" grazing {g / size:.1e}"
    return Case(seed, "adv", label, body, [obstacle], ac["knots"], ac["ctrl"], ac["degree"], rigid=False,
                extra_t=np.array([ac["ts"]]), options={"max_items": 4000}, adv=ac)


def make_adv_scale_case(seed: int, rng) -> Case:
    """The test's extreme-scale scenes: a box over a slightly turned box, scales 1e-6 .. 1e3."""
    k = 10 ** rng.uniform(-6, 3)
    e = np.array([8.6e5, 4e5, 3e5]) * k
    ext = np.array([2e6, 1e6, 1e6]) * k
    oc = rng.uniform(-1, 1, 3) * 1e6 * k
    ang = rng.uniform(0, 0.01)
    q = Rotation.from_euler("z", ang).as_quat()
    g = 10 ** rng.uniform(-3, 4.5) * k
    y = oc[1] + ext[1] / 2 + e[1] / 2 + g
    poses = np.array([[oc[0] - 3e6 * k, y, oc[2], 0, 0, 0, 1],
                      [oc[0], y + rng.uniform(-1, 1) * 500 * k, oc[2], 0, 0, 0, 1],
                      [oc[0] + 3e6 * k, y, oc[2], 0, 0, 0, 1]])
    motion = interpolate_spatial(poses).motion.with_positive_weights()
    body = Shape("box", {"extents": e})
    obstacle = Shape("box", {"extents": ext}, R=Rotation.from_quat(q).as_matrix(), c=oc)
    return Case(seed, "adv-scale", f"k={k:.1e} gap={g / k:.1e}k", body, [obstacle],
                np.array(motion.knots), np.array(motion.control), motion.degree, rigid=True)


# -- meshes


def _mesh_shape(parts: list, solid, label: str) -> Shape:
    return Shape("mesh", parts=parts, solid=solid, label=label)


def _creation_part(rng, size: float) -> tuple[Part, str]:
    """A trimesh.creation primitive as a part (closed; annulus non-convex)."""
    k = int(rng.integers(6))
    if k == 0:
        return part_from_mesh(trimesh.creation.box(extents=size * rng.uniform(0.3, 1.0, 3))), "box"
    if k == 1:
        return part_from_mesh(trimesh.creation.icosphere(subdivisions=int(rng.integers(1, 3)),
                                                         radius=size / 2)), "icosphere"
    if k == 2:
        return part_from_mesh(trimesh.creation.cylinder(radius=size * rng.uniform(0.2, 0.5),
                                                        height=size * rng.uniform(0.3, 1.0),
                                                        sections=int(rng.integers(6, 25)))), "cylinder"
    if k == 3:
        m = trimesh.creation.capsule(height=size * rng.uniform(0.2, 0.6), radius=size * rng.uniform(0.15, 0.3),
                                     count=[8, 8])
        return part_from_mesh(trimesh.convex.convex_hull(m.vertices)), "capsule"
    if k == 4:
        m = trimesh.creation.cone(radius=size * rng.uniform(0.2, 0.5), height=size * rng.uniform(0.3, 1.0),
                                  sections=int(rng.integers(6, 20)))
        return part_from_mesh(m), "cone"
    r_out = size * rng.uniform(0.3, 0.5)
    r_in = r_out * rng.uniform(0.3, 0.8)
    h = size * rng.uniform(0.2, 0.8)
    m = trimesh.creation.annulus(r_min=r_in, r_max=r_out, height=h, sections=int(rng.integers(8, 25)))
    V = np.asarray(m.vertices, float)
    rho = np.hypot(V[:, 0], V[:, 1])
    outer, inner = V[rho > (r_in + r_out) / 2], V[rho < (r_in + r_out) / 2]
    return Part(V, np.asarray(m.faces, np.int64), ("diff", _eq(outer), _eq(inner))), "annulus"


def _rot_part(p: Part, rng, centre: NDArray) -> Part:
    return _moved_part(p, Rotation.from_quat(_random_quat(rng)).as_matrix(), centre)


def _box_part(ext, centre=(0.0, 0.0, 0.0), R=None) -> Part:
    p = part_from_mesh(trimesh.creation.box(extents=np.asarray(ext, float)))
    return _moved_part(p, np.eye(3) if R is None else R, np.asarray(centre, float))


def _open_part(rng, size: float) -> tuple[list, str]:
    """Open surfaces: a box with 1-2 triangles missing, a wall of tiles, a quad, a tube."""
    k = int(rng.integers(4))
    if k == 0:
        m = trimesh.creation.box(extents=size * rng.uniform(0.5, 1.0, 3))
        drop = rng.choice(len(m.faces), size=int(rng.integers(1, 3)), replace=False)
        F = np.delete(np.asarray(m.faces), drop, axis=0)
        return [Part(np.asarray(m.vertices, float), F, ("open",))], "open-box"
    if k == 1:
        n, gap = int(rng.integers(2, 6)), size * rng.uniform(0.01, 0.1)
        step = size / n
        parts = []
        for i in range(n):
            for j in range(n):
                y0, z0 = -size / 2 + i * step, -size / 2 + j * step
                x = rng.uniform(-0.01, 0.01) * size
                q = np.array([[x, y0, z0], [x, y0 + step - gap, z0],
                              [x, y0 + step - gap, z0 + step - gap], [x, y0, z0 + step - gap]])
                parts.append(Part(q, np.array([[0, 1, 2], [0, 2, 3]]), ("open",)))
        return parts, "tiles"
    if k == 2:
        s = size * rng.uniform(0.5, 1.5)
        q = np.array([[0, -s, -s], [0, s, -s], [0, s, s], [0, -s, s]]) / 2
        return [Part(q, np.array([[0, 1, 2], [0, 2, 3]]), ("open",))], "quad"
    m = trimesh.creation.cylinder(radius=size * rng.uniform(0.2, 0.5), height=size, sections=int(rng.integers(6, 20)))
    keep = np.abs(np.asarray(m.face_normals)[:, 2]) < 0.5
    return [Part(np.asarray(m.vertices, float), np.asarray(m.faces)[keep], ("open",))], "tube"


def _place_parts(parts: list, R: NDArray, t: NDArray) -> list:
    return [_moved_part(p, R, t) for p in parts]


def _dented_cube(size: float, depth: float) -> Part:
    """A cube of side ``size`` whose top face is a fan of four triangles around its centre,
    pushed down by ``depth`` (tests/test_mesh_semantics.py's dented cube, scaled): the cube's
    hull with the open pyramid of the dent cut out."""
    full = trimesh.creation.box(extents=[size] * 3)
    V, F = np.asarray(full.vertices, float), np.asarray(full.faces)
    top = np.all(np.isclose(V[F][:, :, 2], size / 2), axis=1)
    ring = [i for i in range(8) if np.isclose(V[i, 2], size / 2)]
    ring = [ring[i] for i in np.argsort(np.arctan2(V[ring, 1], V[ring, 0]))]
    fan = [[ring[i], ring[(i + 1) % 4], 8] for i in range(4)]
    apex = np.array([0.0, 0.0, size / 2 - depth])
    V2 = np.vstack([V, apex])
    pyramid = np.vstack([V[ring], apex])
    return Part(V2, np.vstack([F[~top], fan]).astype(np.int64), ("diff", _eq(V), _eq(pyramid)))


def make_mesh_case(seed: int, rng, kind: str) -> Case:
    size = 10 ** rng.uniform(-1, 1)
    solid_choice = lambda: [True, False, None][int(rng.integers(3))]  # noqa: E731
    extra: list = []
    if kind == "mesh-prim":
        if rng.uniform() < 0.6:
            p, lab = _creation_part(rng, size)
            body = _mesh_shape([p], solid_choice(), lab)
        else:
            body = _random_primitive(rng, size)
        knots, ctrl, degree = _random_motion(rng, size, rng.normal(size=3) * size)
        a, b = knots[degree], knots[-degree - 1]
        obstacles = []
        for _ in range(int(rng.integers(1, 4))):
            u = rng.uniform()
            osize = size * 10 ** rng.uniform(-0.5, 0.7)
            if u < 0.45:
                p, lab = _creation_part(rng, osize)
                ob = _mesh_shape([_rot_part(p, rng, np.zeros(3))], solid_choice(), lab)
            elif u < 0.7:
                parts, lab = _open_part(rng, osize)
                R = Rotation.from_quat(_random_quat(rng)).as_matrix()
                ob = _mesh_shape(_place_parts(parts, R, np.zeros(3)), rng.choice([False, None]), lab)
            else:
                ob = _random_primitive(rng, osize)
                if ob.kind != "sphere":
                    ob.R = Rotation.from_quat(_random_quat(rng)).as_matrix()
            ts = float(rng.uniform(a, b))
            c, L = _body_pose(knots, ctrl, degree, ts)
            gap, n = _grazing_gap(rng, size), _unit(rng)
            ob = _place_obstacle(ob, body, c[0], L[0], n, gap, rng)
            if 0 < gap < 0.2 * size and rng.uniform() < 0.85:
                ob = _refine_gap_fcl(body, ob, knots, ctrl, degree, gap, n)
            obstacles.append(ob)
            extra.append(ts)
        label = f"{body.label or body.kind}/" + "+".join(o.label or o.kind for o in obstacles)
    elif kind == "mesh-inside":
        # one shape of two parts, one of them in the other shape's material; either order
        host_p, lab = (_creation_part(rng, size) if rng.uniform() < 0.5
                       else (_box_part(size * rng.uniform(0.6, 1.0, 3)), "box"))
        host_p = _rot_part(host_p, rng, np.zeros(3))
        inner_point = _interior_point(host_p, rng)
        small = size * 10 ** rng.uniform(-3, -1.3)
        inner = _moved_part(part_from_mesh(trimesh.creation.icosphere(subdivisions=1, radius=small)),
                            np.eye(3), inner_point) if rng.uniform() < 0.5 else \
            _box_part([small] * 3, inner_point, Rotation.from_quat(_random_quat(rng)).as_matrix())
        far = _box_part(size * rng.uniform(0.2, 0.5, 3), _unit(rng) * size * rng.uniform(3, 6))
        two = [far, inner] if rng.uniform() < 0.5 else [inner, far]
        travel = small * rng.uniform(0.0, 0.3)
        if rng.uniform() < 0.5:  # the host is the body, the two-part mesh the obstacle
            body = _mesh_shape([host_p], rng.choice([True, None, False]), lab)
            obstacles = [_mesh_shape(two, rng.choice([True, False, None]), "far+inner")]
        else:
            body = _mesh_shape(two, rng.choice([True, False, None]), "far+inner")
            obstacles = [_mesh_shape([host_p], rng.choice([True, None, False]), lab)]
        knots, ctrl, degree = _small_motion(rng, travel, small)
        label = f"{'host-body' if body.label != 'far+inner' else 'host-obstacle'} {lab}"
    elif kind == "mesh-shells":
        n_sh = int(rng.integers(2, 4))
        parts = [_box_part(size * rng.uniform(0.5, 1.2, 3), rng.uniform(-0.3, 0.3, 3) * size,
                           Rotation.from_quat(_random_quat(rng)).as_matrix() if rng.uniform() < 0.4 else None)
                 for _ in range(n_sh)]
        shells = _mesh_shape(parts, solid_choice(), f"{n_sh} shells")
        small = size * 10 ** rng.uniform(-2, -0.7)
        body = (_random_primitive(rng, small) if rng.uniform() < 0.6
                else _mesh_shape([_creation_part(rng, small)[0]], rng.choice([True, None]), "small"))
        if rng.uniform() < 0.5:  # start inside the union
            start = _interior_point(parts[int(rng.integers(n_sh))], rng)
            knots, ctrl, degree = _small_motion(rng, small * rng.uniform(0, 1), small, start)
            obstacles = [shells]
        else:  # pass beside it, grazing
            knots, ctrl, degree = _random_motion(rng, small, _unit(rng) * size * 1.5, reach=size * 0.3)
            ts = float(rng.uniform(knots[degree], knots[-degree - 1]))
            c, L = _body_pose(knots, ctrl, degree, ts)
            gap, n = _grazing_gap(rng, small), _unit(rng)
            ob = _place_obstacle(shells, body, c[0], L[0], n, gap, rng)
            if 0 < gap < 0.2 * small:
                ob = _refine_gap_fcl(body, ob, knots, ctrl, degree, gap, n)
            obstacles = [ob]
            extra.append(ts)
        label = f"{n_sh} shells, body {body.kind}"
    elif kind == "mesh-open":
        parts, lab = _open_part(rng, size)
        R = Rotation.from_quat(_random_quat(rng)).as_matrix()
        wall = _mesh_shape(_place_parts(parts, R, np.zeros(3)), rng.choice([False, None]), lab)
        small = size * 10 ** rng.uniform(-1.5, -0.5)
        body = (_random_primitive(rng, small) if rng.uniform() < 0.5
                else _mesh_shape([_creation_part(rng, small)[0]], rng.choice([True, False, None]), "small"))
        if rng.uniform() < 0.35:  # inside the open surface's region (no triangle met: free)
            knots, ctrl, degree = _small_motion(rng, small * 0.3, small, rng.uniform(-0.1, 0.1, 3) * size)
            obstacles = [wall]
        else:
            knots, ctrl, degree = _random_motion(rng, small, rng.normal(size=3) * size * 0.5, reach=size * 0.5)
            ts = float(rng.uniform(knots[degree], knots[-degree - 1]))
            c, L = _body_pose(knots, ctrl, degree, ts)
            gap, n = _grazing_gap(rng, small), _unit(rng)
            ob = _place_obstacle(wall, body, c[0], L[0], n, gap, rng)
            if 0 < gap < 0.2 * small:
                ob = _refine_gap_fcl(body, ob, knots, ctrl, degree, gap, n)
            obstacles = [ob]
            extra.append(ts)
        label = f"{lab}, body {body.label or body.kind}"
    elif kind == "mesh-dent":
        depth = size * 10 ** rng.uniform(-9, -3)
        dent = _dented_cube(size, depth)
        r = size * 10 ** rng.uniform(-2.5, -1)
        h = depth * rng.choice([-0.5, 0.25, 0.5, 0.9, 1.5, 3.0])  # of the ball's bottom above the dent's bottom
        z0 = size / 2 - depth + h + r
        ball = Shape("sphere", {"radius": r}) if rng.uniform() < 0.7 else \
            _mesh_shape([part_from_mesh(trimesh.creation.icosphere(subdivisions=2, radius=r))], True, "ball")
        drift = rng.uniform(-1, 1, 3) * np.array([r, r, 0]) * rng.uniform(0, 1)
        lift = abs(rng.normal()) * r
        if rng.uniform() < 0.6:  # the ball over the dent moves, the dented cube is fixed
            body = ball
            obstacles = [_mesh_shape([dent], rng.choice([True, None]), "dented cube")]
            knots, ctrl, degree = _line_motion(np.array([0.0, 0.0, z0]), np.array([0.0, 0.0, z0 + lift]) + drift)
        else:  # the dented cube moves under a fixed ball
            body = _mesh_shape([dent], rng.choice([True, None]), "dented cube")
            ob = (ball.translated(np.array([0.0, 0.0, z0])))
            obstacles = [ob]
            knots, ctrl, degree = _line_motion(np.zeros(3), -np.array([0.0, 0.0, lift]) - drift)
        label = f"depth {depth / size:.0e} h {h / depth:+.2f} depth, body {body.label or body.kind}"
    else:  # mesh-multi: random unions of convex parts (tests/test_mesh_semantics.py style)
        sub = ["inside", "around", "across"][int(rng.integers(3))]
        bparts, oparts, knots, ctrl, degree = _multipart_case(rng, sub, size)
        body = _mesh_shape(bparts, solid_choice(), f"{len(bparts)} parts")
        obstacles = [_mesh_shape(oparts, solid_choice(), f"{len(oparts)} parts")]
        label = f"{sub}: {len(bparts)} body parts, {len(oparts)} obstacle parts"
    path = "scene" if rng.uniform() < 0.5 else "api"
    return Case(seed, kind, label, body, obstacles, knots, ctrl, degree, rigid=True, path=path,
                extra_t=np.array(extra))


def _interior_point(p: Part, rng) -> NDArray:
    """A point well inside a part's volume (rejection sampling in its box, then the deepest)."""
    lo, hi = p.V.min(0), p.V.max(0)
    x = rng.uniform(lo, hi, (400, 3))
    inside = _in_part(p, x)
    if not inside.any():
        return p.V.mean(0)
    x = x[inside]
    eq = p.volume[1]
    depth = -(x @ eq[:, :3].T + eq[:, 3]).max(axis=1)
    if p.volume[0] == "diff":
        depth = np.minimum(depth, (x @ p.volume[2][:, :3].T + p.volume[2][:, 3]).max(axis=1))
    return x[int(np.argmax(depth))]


def _line_motion(p0: NDArray, p1: NDArray):
    """A C2 motion (interpolate_spatial) along the segment p0 -> p1, fixed orientation."""
    q = np.array([0.0, 0.0, 0.0, 1.0])
    if np.allclose(p0, p1):
        p1 = p0 + 1e-6 * max(1.0, float(np.abs(p0).max()))
    poses = np.array([np.r_[p0, q], np.r_[(p0 + p1) / 2, q], np.r_[p1, q]])
    motion = interpolate_spatial(poses).motion.with_positive_weights()
    return np.array(motion.knots), np.array(motion.control), motion.degree


def _small_motion(rng, travel: float, size: float, start: NDArray | None = None):
    start = np.zeros(3) if start is None else start
    n = int(rng.integers(2, 4))
    pos = start + np.r_[np.zeros((1, 3)), rng.uniform(-1, 1, (n - 1, 3)) * max(travel, 1e-6 * size)]
    q0 = _random_quat(rng)
    rot = np.array([(Rotation.from_quat(q0) * Rotation.from_rotvec(rng.normal(size=3) * 0.05 * i)).as_quat()
                    for i in range(n)])
    motion = interpolate_spatial(np.c_[pos, rot]).motion.with_positive_weights()
    return np.array(motion.knots), np.array(motion.control), motion.degree


def _multipart_case(rng, sub: str, s: float):
    def rpart(centre, sz):
        k = rng.integers(3)
        if k == 0:
            m = trimesh.creation.box(extents=rng.uniform(0.4, 1.0, 3) * sz)
        elif k == 1:
            m = trimesh.creation.icosphere(subdivisions=1, radius=0.5 * sz)
        else:
            m = trimesh.convex.convex_hull(rng.normal(size=(12, 3)) * 0.4 * sz)
        return _rot_part(part_from_mesh(m), rng, centre)

    def many(centre, spread, sz, n):
        return [rpart(centre + rng.uniform(-spread, spread, 3), sz) for _ in range(n)]

    if sub == "inside":
        oparts = [_box_part(rng.uniform(1.2, 1.6, 3) * s)] + many(np.zeros(3), 1.5 * s, 0.5 * s, int(rng.integers(1, 3)))
        bparts = many(np.zeros(3), 0.1 * s, 0.2 * s, int(rng.integers(1, 3)))
        start, travel = rng.uniform(-0.2, 0.2, 3) * s, 0.3 * s
    elif sub == "around":
        bparts = [_box_part(rng.uniform(1.0, 1.4, 3) * s)] + many(np.zeros(3), 0.6 * s, 0.3 * s, 1)
        oparts = [rpart(rng.uniform(-0.15, 0.15, 3) * s, 0.2 * s)] + many(np.zeros(3), 2.0 * s, 0.4 * s, int(rng.integers(1, 3)))
        start, travel = np.zeros(3), 0.2 * s
    else:
        bparts = many(np.zeros(3), 0.25 * s, 0.35 * s, int(rng.integers(1, 4)))
        oparts = many(np.zeros(3), 0.6 * s, 0.5 * s, int(rng.integers(2, 5)))
        start, travel = 1.8 * s * _unit(rng), 0.6 * s
    n = int(rng.integers(2, 4))
    end = rng.uniform(-travel, travel, 3) - (2 * start if sub == "across" else 0.0)
    pos = start + np.linspace(0, 1, n)[:, None] * end + np.r_[np.zeros((1, 3)), rng.normal(size=(n - 1, 3)) * 0.05 * s]
    rot = np.array([_random_quat(rng) for _ in range(n)]) if rng.uniform() < 0.5 else \
        np.array([(Rotation.from_rotvec(rng.normal(size=3) * 0.3 * i)).as_quat() for i in range(n)])
    motion = interpolate_spatial(np.c_[pos, rot]).motion.with_positive_weights()
    return bparts, oparts, np.array(motion.knots), np.array(motion.control), motion.degree


def _refine_gap_fcl(body: Shape, ob: Shape, knots, ctrl, degree, gap: float, away: NDArray,
                    rounds: int = 3) -> Shape:
    """As :func:`_refine_gap` with fcl's distance at 400 poses (meshes)."""
    if body.kind != "mesh" and ob.kind != "mesh":
        return _refine_gap(body, ob, knots, ctrl, degree, True, gap, away)
    t = np.linspace(knots[degree], knots[-degree - 1], 400)
    M = matrices_as_given(knots, ctrl, degree, t)
    bo = fcl.CollisionObject(body.fcl_geometry(), fcl.Transform())
    push = max(body.radius, ob.radius) * 0.25
    done = 0
    for _ in range(14):
        oo = ob.fcl_object()
        best = (np.inf, None)
        for k in range(len(t)):
            bo.setTransform(fcl.Transform(np.ascontiguousarray(M[k, 1:, 1:]), np.ascontiguousarray(M[k, 1:, 0])))
            if fcl.collide(bo, oo, fcl.CollisionRequest(), fcl.CollisionResult()):
                best = (0.0, None)
                break
            res = fcl.DistanceResult()
            d = fcl.distance(bo, oo, fcl.DistanceRequest(enable_nearest_points=True), res)
            if d < best[0]:
                best = (d, (np.array(res.nearest_points[0]), np.array(res.nearest_points[1])))
        d, pts = best
        if not np.isfinite(d):
            break
        if d <= 0 or pts is None:
            ob = ob.translated(away * push)
            push *= 2
            continue
        u = pts[1] - pts[0]
        if np.linalg.norm(u) <= 0 or abs(d - gap) <= 1e-3 * gap or done == rounds:
            break
        ob = ob.translated((gap - d) * u / np.linalg.norm(u))
        done += 1
    return ob


def _draw_kind(rng) -> str:
    names = list(KINDS)
    return names[int(rng.choice(len(names), p=np.array(list(KINDS.values())) / sum(KINDS.values())))]


def case_kind(seed: int) -> str:
    """The kind of the case of ``seed`` (without building it)."""
    return _draw_kind(np.random.default_rng(seed))


def make_case(seed: int) -> Case:
    """The case of ``seed`` (its kind drawn from :data:`KINDS` by the seed's own generator)."""
    rng = np.random.default_rng(seed)
    kind = _draw_kind(rng)
    if kind == "adv":
        return make_adv_case(seed)
    if kind == "adv-scale":
        return make_adv_scale_case(seed, rng)
    if kind.startswith("prim"):
        return make_prim_case(seed, rng, stretch=kind == "prim-stretch")
    return make_mesh_case(seed, rng, kind)


# ---------------------------------------------------------------------------------------------
# the check under test


def certify_case(case: Case, tmp: Path):
    """The verdict of ratmotion for the case: certify_spatial, or check_scene on a scene file."""
    options = {"time_limit": CHECK_TIME_LIMIT, **case.options}
    if case.path == "scene":
        folder = Path(tempfile.mkdtemp(dir=tmp))
        motion = SpatialMotion(case.degree, case.knots, case.ctrl)
        write_motion(motion, folder / "motion.json")
        text = 'format = "ratmotion-scene/1"\nname = "soak"\nspace = "spatial"\n\n[body]\n'
        text += case.body.toml(folder, "body")
        for i, ob in enumerate(case.obstacles):
            text += "\n[[obstacles]]\n" + ob.toml(folder, f"obstacle{i}")
        text += '\n[motion]\nfile = "motion.json"\n'
        (folder / "scene.toml").write_text(text)
        _check_written_meshes(case, folder)
        scene = load_scene(folder / "scene.toml")
        body, obstacles = space_of(scene).scene_geometry(scene)
        _check_semantics(case, body, obstacles)
        return check_scene(scene, time_limit=CHECK_TIME_LIMIT).certificate
    body = case.body.solid_for_ratmotion("body")
    obstacles = [ob.solid_for_ratmotion(f"obstacles[{i}]") for i, ob in enumerate(case.obstacles)]
    _check_semantics(case, body, obstacles)
    try:
        motion = SpatialMotion(case.degree, case.knots, case.ctrl)
    except InvalidInputError:
        if case.rigid:
            raise
        motion = bs.bezier_segments(case.knots, case.ctrl, case.degree)  # raw pieces, as given
    return certify_spatial(motion, body, obstacles, **options)


class SemanticsMismatch(RuntimeError):
    """ratmotion reads a mesh with other semantics (solid / surface) than the oracle."""


def _check_semantics(case: Case, body, obstacles) -> None:
    for name, mine, theirs in [("body", case.body, body)] + [
            (f"obstacles[{i}]", o, t) for i, (o, t) in enumerate(zip(case.obstacles, obstacles))]:
        if bool(theirs.is_solid) != mine.is_solid:
            raise SemanticsMismatch(f"{name}: ratmotion reads a {'solid' if theirs.is_solid else 'surface'}, "
                                    f"the oracle a {'solid' if mine.is_solid else 'surface'}")


def _check_written_meshes(case: Case, folder: Path) -> None:
    """The OBJ files hold the oracle's triangles exactly (as trimesh reads them back)."""
    for stem, s in [("body", case.body)] + [(f"obstacle{i}", o) for i, o in enumerate(case.obstacles)]:
        if s.kind != "mesh":
            continue
        m = trimesh.load(str(folder / f"{stem}.obj"), force="mesh")
        a = np.sort(np.sort(np.asarray(m.triangles).reshape(-1, 9), axis=1), axis=0)
        b = np.sort(np.sort(s.V[s.F].reshape(-1, 9), axis=1), axis=0)
        if a.shape != b.shape or np.abs(a - b).max() > 1e-15 * (1 + np.abs(b).max()):
            raise RuntimeError(f"{stem}.obj does not hold the oracle's triangles")


# ---------------------------------------------------------------------------------------------
# the oracle


@dataclass
class PairReport:
    contact_t: float | None = None  # first sampled time with a contact
    source: str = ""  # which oracle saw it
    detail: str = ""
    min_upper: float = np.inf  # smallest sampled distance (an upper bound of the true minimum)
    fcl_false_alarms: int = 0
    unknown: int = 0
    near: int = 0  # poses past the bounding-sphere prefilter
    capped: bool = False  # the triangle referee stopped at TRI_PAIRS
    t_fixed: float = 0.0  # seconds spent on work that does not grow with the poses
    near_k: int | None = None  # the pose of the smallest sampled distance
    near_dir: NDArray | None = None  # unit vector from the body's nearest point to the obstacle's


def _sigma_max(L: NDArray) -> NDArray:
    return np.linalg.norm(L, ord=2, axis=(1, 2))


def _fcl_collide_poses(body_geom, obs_obj, L: NDArray, c: NDArray) -> NDArray:
    o = fcl.CollisionObject(body_geom, fcl.Transform())
    req = fcl.CollisionRequest()
    out = np.zeros(len(c), bool)
    for k in range(len(c)):
        o.setTransform(fcl.Transform(np.ascontiguousarray(L[k]), np.ascontiguousarray(c[k])))
        out[k] = fcl.collide(o, obs_obj, req, fcl.CollisionResult()) > 0
    return out


def _fcl_distance_poses(body_geom, obs_obj, L: NDArray, c: NDArray) -> NDArray:
    """fcl's distances at the placements (K,)."""
    o = fcl.CollisionObject(body_geom, fcl.Transform())
    out = np.empty(len(c))
    for k in range(len(c)):
        o.setTransform(fcl.Transform(np.ascontiguousarray(L[k]), np.ascontiguousarray(c[k])))
        out[k] = fcl.distance(o, obs_obj, fcl.DistanceRequest(), fcl.DistanceResult())
    return out


def _mesh_pair_nearest(body: Shape, ob: Shape, c: NDArray, L: NDArray, bound: float,
                       res: float) -> tuple[float, NDArray, NDArray]:
    """Distance and nearest points (body side, obstacle side) at one rigid placement, by GJK
    on the (triangle | primitive) pairs whose bounding spheres come within ``bound``."""
    def pieces(shape: Shape, placed: bool):
        if shape.kind != "mesh":
            ctr = (c + L @ shape.centre) if placed else shape.centre
            return None, ctr[None], np.array([shape.radius])
        T = shape.V[shape.F]
        if placed:
            T = c + T @ L.T
        tc = T.mean(axis=1)
        return T, tc, _norm(T - tc[:, None]).max(axis=1)

    TA, ca, ra = pieces(body, True)
    TB, cb, rb = pieces(ob, False)
    gap = _norm(ca[:, None] - cb[None]) - ra[:, None] - rb[None]
    ia, ib = np.nonzero(gap <= bound * (1 + 1e-9) + 4 * res)
    if not len(ia):
        return np.inf, np.zeros(3), np.zeros(3)
    A = Tris(TA[ia]) if TA is not None else Placed(body.kind, body.params, np.tile(c, (len(ia), 1)),
                                                   np.tile(L, (len(ia), 1, 1)), True)
    B = Tris(TB[ib]) if TB is not None else ob.placed(len(ib))
    _, _, up, pa, pb = referee(A, B, res, settle_clear=False, points=True, iters=4 * REF_ITERS)
    j = int(np.argmin(up))
    return float(up[j]), pa[j], pb[j]


def _containment(body: Shape, ob: Shape, c: NDArray, L: NDArray, all_vertices: bool = False) -> NDArray:
    """(K,) whether, at placements (c, L), a point of some part of one shape lies in the other's
    volume (solid semantics only; the shape that is a surface has no volume)."""
    out = np.zeros(len(c), bool)
    if ob.is_solid:  # body points in the obstacle's volume
        P = body.V if (all_vertices and body.kind == "mesh") else body.part_points
        W = c[:, None, :] + np.einsum("kij,mj->kmi", L, P)
        out |= ob.contains(W).any(axis=1)
    if body.is_solid:  # obstacle points in the body's volume (body frame)
        P = ob.V if (all_vertices and ob.kind == "mesh") else ob.part_points
        B = np.einsum("kij,kmj->kmi", np.linalg.inv(L), P[None] - c[:, None, :])
        out |= body.contains(B).any(axis=1)
    return out


#: Referee pairs of (pose, triangle) at most per obstacle (the nearest poses first).
TRI_PAIRS = 400000


def _triangle_referee(body: Shape, ob: Shape, c_all: NDArray, L_all: NDArray, near: NDArray,
                      gapc: NDArray, res: float, scale: float) -> tuple[NDArray, bool]:
    """(T,) contacts of a mesh's triangles with a primitive at the near poses: the pairs whose
    bounding spheres meet, nearest poses first, at most TRI_PAIRS of them."""
    mesh, prim = (body, ob) if body.kind == "mesh" else (ob, body)
    T = mesh.V[mesh.F]
    tc = T.mean(axis=1)
    tr = _norm(T - tc[:, None]).max(axis=1)
    margin = 1e-9 * scale + 4 * res
    poses, tris = [], []
    total = 0
    capped = False
    order = near[np.argsort(gapc[near], kind="stable")]
    step = max(1, 2_000_000 // len(T))
    for s in range(0, len(order), step):
        k = order[s:s + step]
        if body.kind == "mesh":  # body triangles placed, the obstacle primitive fixed
            w = c_all[k][:, None, :] + np.einsum("kij,mj->kmi", L_all[k], tc)
            d = _norm(w - ob.centre) - tr - prim.radius
        else:  # the body primitive placed, the obstacle's triangles fixed
            d = _norm(tc[None] - c_all[k][:, None, :]) - tr - prim.radius
        kk, mm = np.nonzero(d <= margin)
        poses.append(k[kk])
        tris.append(mm)
        total += len(kk)
        if total > TRI_PAIRS:
            capped = True
            break
    hit = np.zeros(len(c_all), bool)
    if not total:
        return hit, capped
    P, Mi = np.concatenate(poses)[:TRI_PAIRS], np.concatenate(tris)[:TRI_PAIRS]
    for s in range(0, len(P), BLOCK):
        p, m = P[s:s + BLOCK], Mi[s:s + BLOCK]
        if body.kind == "mesh":
            A = Tris(c_all[p][:, None, :] + np.einsum("kij,kmj->kmi", L_all[p], T[m]))
            B = ob.placed(len(p))
        else:
            A = Placed(body.kind, body.params, c_all[p], L_all[p], True)
            B = Tris(T[m])
        st, _, _ = referee(A, B, res)
        hit[p[st == 1]] = True
    return hit, capped


#: Poses (the nearest) at which manifold3d's intersection volume of two solids is computed.
MANIFOLD_POSES = 8


def _manifold(shape: Shape):
    """The solid as a manifold3d Manifold in its own frame (union of its parts; primitives by
    inscribed meshes, so a positive intersection volume is a true contact), None if manifold3d
    refuses it."""
    import manifold3d as m3

    if hasattr(shape, "_manifold"):
        return shape._manifold
    if shape.kind == "mesh":
        meshes = [(p.V, p.F) for p in shape.parts if p.volume[0] != "open"]
    else:
        p = shape.params
        if shape.kind == "box":
            tm = trimesh.creation.box(extents=p["extents"])
        elif shape.kind == "sphere":
            tm = trimesh.creation.icosphere(subdivisions=3, radius=p["radius"])
        elif shape.kind == "cylinder":
            tm = trimesh.creation.cylinder(radius=p["radius"], height=p["height"], sections=64)
        else:
            ico = np.asarray(trimesh.creation.icosphere(subdivisions=3, radius=p["radius"]).vertices)
            tm = trimesh.convex.convex_hull(np.vstack([ico + [0, 0, p["height"] / 2], ico - [0, 0, p["height"] / 2]]))
        V = np.asarray(tm.vertices, float) @ shape.R.T + shape.c
        meshes = [(V, np.asarray(tm.faces))]
    out = None
    for V, F in meshes:
        tm = trimesh.Trimesh(V, F, process=True)  # shared vertices, as manifold3d needs them
        M = m3.Manifold(m3.Mesh64(vert_properties=np.ascontiguousarray(tm.vertices, float),
                                  tri_verts=np.ascontiguousarray(tm.faces, np.uint64)))
        if M.status() != m3.Error.NoError or M.is_empty():
            out = None
            break
        out = M if out is None else out + M
    shape._manifold = out
    return out


def _manifold_contacts(body: Shape, ob: Shape, c: NDArray, L: NDArray) -> NDArray:
    """(K,) whether manifold3d's intersection volume of the placed body and the obstacle is
    positive (above 1e-12 of the smaller volume) at the placements (c, L)."""
    A, B = _manifold(body), _manifold(ob)
    out = np.zeros(len(c), bool)
    if A is None or B is None:
        return out
    tiny = 1e-12 * min(A.volume(), B.volume())
    for k in range(len(c)):
        T = np.c_[L[k], c[k]]
        out[k] = (A.transform(T) ^ B).volume() > tiny
    return out


def oracle_pair(case: Case, body: Shape, ob: Shape, t: NDArray, M: NDArray, res: float,
                scale: float, sig: NDArray) -> PairReport:
    """Dense test of the body against one obstacle at the times t (matrices M)."""
    rep = PairReport()
    c_all, L_all = M[:, 1:, 0], M[:, 1:, 1:]
    centre = c_all + _mv(L_all, np.broadcast_to(body.centre, c_all.shape))
    gapc = _norm(centre - ob.centre) - body.radius * sig - ob.radius
    near = np.flatnonzero(gapc <= 1e-9 * scale + 4 * res)
    rep.near = len(near)
    contact = np.zeros(len(t), bool)
    sources: dict[int, str] = {}
    prim_pair = body.kind != "mesh" and ob.kind != "mesh"
    dist: list = []  # (pose indices, distances, points on the body, points on the obstacle)
    first_pass = np.inf  # the smallest upper bound of the first referee pass
    # 1. the referee (convex primitive pairs, stretched bodies included)
    ref_status = np.zeros(len(t), np.int8)
    if prim_pair:
        lo_all = np.full(len(t), np.inf)
        up_all = np.full(len(t), np.inf)
        for s in range(0, len(near), BLOCK):
            idx = near[s:s + BLOCK]
            A = Placed(body.kind, body.params, c_all[idx], L_all[idx], case.rigid)
            st, lo, up = referee(A, ob.placed(len(idx)), res)
            ref_status[idx], lo_all[idx], up_all[idx] = st, lo, up
        hit = ref_status == 1
        for k in np.flatnonzero(hit & ~contact)[:1]:
            sources[int(k)] = "referee"
        contact |= hit
        rep.unknown = int(np.sum(ref_status[near] == 0))
        first_pass = float(up_all[near].min()) if len(near) else np.inf
        tf = time.perf_counter()
        # tight distances (GJK run to convergence) at the poses most likely nearest: smallest
        # bounding-sphere gap, lower and upper bound, and the neighbours of the best of them
        cand = np.unique(np.r_[np.argsort(gapc)[:64], near[np.argsort(lo_all[near])[:64]],
                               near[np.argsort(up_all[near])[:64]]])
        for _ in range(2):
            A = Placed(body.kind, body.params, c_all[cand], L_all[cand], case.rigid)
            _, _, up, pa, pb = referee(A, ob.placed(len(cand)), res, settle_clear=False, points=True)
            dist.append((cand, up, pa, pb))
            j = int(cand[np.argmin(up)])
            cand = np.setdiff1d(np.arange(max(j - 40, 0), min(j + 41, len(t))), cand)
            if not len(cand):
                break
        rep.t_fixed += time.perf_counter() - tf
    # 1b. the referee on (pose, triangle) pairs of a mesh against a primitive
    if (body.kind == "mesh") != (ob.kind == "mesh") and len(near):
        hit, capped = _triangle_referee(body, ob, c_all, L_all, near, gapc, res, scale)
        rep.capped = capped
        for k in np.flatnonzero(hit & ~contact)[:1]:
            sources[int(k)] = "referee (triangles)"
        contact |= hit
    # 2. python-fcl's collide at every near pose (rigid motions: fcl places rigid bodies)
    if case.rigid and len(near):
        hits = _fcl_collide_poses(body.fcl_geometry(), ob.fcl_object(), L_all[near], c_all[near])
        fhit = np.zeros(len(t), bool)
        fhit[near] = hits
        if prim_pair:  # a separating direction overrules fcl; a contact the referee could not settle stands
            alarms = fhit & (ref_status == 2)
            rep.fcl_false_alarms = int(alarms.sum())
            fhit &= ~alarms
        for k in np.flatnonzero(fhit & ~contact)[:1]:
            sources[int(k)] = "fcl"
        contact |= fhit
    # 3. the test's sampled body points (adv cases)
    if case.adv is not None and len(near):
        ac = case.adv
        for s in range(0, len(near), 2000):
            idx = near[s:s + 2000]
            Mi = M[idx]
            P = ADV.body_samples(ac["kind"], ac["dims"], Mi, ac["ob"]["centre"] - Mi[:, 1:, 0])
            d = ADV.obstacle_distance(ac["okind"], ac["ob"], P).min(axis=1)
            hit = d <= 0
            for k in idx[hit & ~contact[idx]][:1]:
                sources[int(k)] = f"test samples (d = {d[hit].min():.3e})"
            contact[idx] |= hit
    # 4. containment under solid semantics (a point per part at every near pose; every vertex
    #    at the 64 nearest), primitive pairs included (closed-form membership of the centres)
    if (body.is_solid or ob.is_solid) and len(near):
        inside = np.zeros(len(t), bool)
        for s in range(0, len(near), 5000):
            idx = near[s:s + 5000]
            inside[idx] = _containment(body, ob, c_all[idx], L_all[idx])
        order = near[np.argsort(gapc[near])[:64]]
        inside[order] |= _containment(body, ob, c_all[order], L_all[order], all_vertices=True)
        for k in np.flatnonzero(inside & ~contact)[:1]:
            sources[int(k)] = "containment"
        contact |= inside
        if body.is_solid and ob.is_solid:  # manifold3d's intersection volume at the nearest poses
            order = near[np.argsort(gapc[near])[:MANIFOLD_POSES]]
            vol = np.zeros(len(t), bool)
            vol[order] = _manifold_contacts(body, ob, c_all[order], L_all[order])
            for k in np.flatnonzero(vol & ~contact)[:1]:
                sources[int(k)] = "manifold3d volume"
            contact |= vol
    # 5. distances of meshes: fcl at the 64 nearest poses and 32 evenly spaced near ones
    if not prim_pair and case.rigid:
        tf = time.perf_counter()
        pick = np.argsort(gapc)[:64]
        if len(near):
            pick = np.union1d(pick, near[np.linspace(0, len(near) - 1, min(32, len(near))).astype(int)])
        d = _fcl_distance_poses(body.fcl_geometry(), ob.fcl_object(), L_all[pick], c_all[pick])
        rep.min_upper = float(np.maximum(d, 0.0).min())
        # fcl's nearest points of mixed pairs are not reliable (swapped, or in a local frame):
        # the nearest points at fcl's nearest pose come from GJK on the triangles
        k = int(pick[np.argmin(d)])
        if d.min() > 0:
            up, pa, pb = _mesh_pair_nearest(body, ob, c_all[k], L_all[k], float(d.min()), res)
            if np.isfinite(up):
                dist.append((np.array([k]), np.array([up]), pa[None], pb[None]))
        rep.t_fixed += time.perf_counter() - tf
    if dist:
        idx = np.concatenate([x[0] for x in dist])
        up = np.concatenate([x[1] for x in dist])
        j = int(np.argmin(up))
        rep.min_upper = min(rep.min_upper, float(up[j]))
        rep.near_k = int(idx[j])
        pa, pb = np.concatenate([x[2] for x in dist])[j], np.concatenate([x[3] for x in dist])[j]
        rep.near_dir = (pb - pa) / np.linalg.norm(pb - pa) if np.linalg.norm(pb - pa) > 0 else None
    rep.min_upper = min(rep.min_upper, first_pass)
    if contact.any():
        k = int(np.flatnonzero(contact)[0])
        rep.contact_t = float(t[k])
        src = sources.get(k, "")
        if not src:
            src = next(iter(sources.values()), "?")
        rep.source = src
        if prim_pair:
            A = Placed(body.kind, body.params, c_all[k:k + 1], L_all[k:k + 1], case.rigid)
            st, lo, up = referee(A, ob.placed(1), res, settle_clear=False)
            rep.detail = f"referee at the pose: status {int(st[0])}, distance in [{lo[0]:.3e}, {up[0]:.3e}]"
    return rep


def _scale(case: Case, M: NDArray) -> float:
    s = float(np.abs(M[:, 1:, 0]).max()) + 2 * case.body.radius
    for ob in case.obstacles:
        s = max(s, float(np.abs(ob.centre).max()) + 2 * ob.radius)
    return s


def oracle_free(case: Case, n_poses: int) -> dict:
    """Dense oracle of a free verdict: the first contact found (if any) and the smallest
    sampled distance, over every obstacle."""
    a, b = case.t_range
    t = np.unique(np.r_[np.linspace(a, b, n_poses), np.clip(case.extra_t, a, b)])
    M = case.matrices(t)
    sig = np.ones(len(t)) if case.rigid else _sigma_max(M[:, 1:, 1:])
    scale = _scale(case, M)
    res = 32 * EPS * scale
    out = {"contact": None, "min_upper": np.inf, "fcl_false_alarms": 0, "unknown": 0, "near": 0,
           "res": res, "scale": scale, "nearest": None, "t_fixed": 0.0}
    for i, ob in enumerate(case.obstacles):
        rep = oracle_pair(case, case.body, ob, t, M, res, scale, sig)
        if rep.min_upper < out["min_upper"]:
            out["nearest"] = (None if rep.near_k is None else
                              (i, rep.min_upper, rep.near_dir, float(t[rep.near_k])))
        out["min_upper"] = min(out["min_upper"], rep.min_upper)
        out["fcl_false_alarms"] += rep.fcl_false_alarms
        out["unknown"] += rep.unknown
        out["near"] += rep.near
        out["t_fixed"] += rep.t_fixed
        if rep.contact_t is not None and (out["contact"] is None or rep.contact_t < out["contact"]["t"]):
            out["contact"] = {"t": rep.contact_t, "obstacle": i, "source": rep.source, "detail": rep.detail}
    return out


def oracle_witness(case: Case, t_hit: float, i: int | None) -> tuple[bool, str]:
    """Whether the body at t_hit touches obstacle i (fcl, containment, referee), within 1e-9
    of the scene's scale."""
    M = case.matrices(np.array([t_hit]))
    scale = _scale(case, M)
    tol = 1e-9 * scale
    obs = range(len(case.obstacles)) if i is None else [i]
    c, L = M[:, 1:, 0], M[:, 1:, 1:]
    notes = []
    for j in obs:
        ob, body = case.obstacles[j], case.body
        if body.kind != "mesh" and ob.kind != "mesh":
            A = Placed(body.kind, body.params, c, L, case.rigid)
            st, lo, up = referee(A, ob.placed(1), tol, settle_clear=False)
            if st[0] == 1 or up[0] <= tol:
                return True, "referee"
            notes.append(f"#{j} referee distance in [{lo[0]:.3e}, {up[0]:.3e}]")
        if case.rigid:
            if _fcl_collide_poses(body.fcl_geometry(), ob.fcl_object(), L, c)[0]:
                return True, "fcl"
            if (body.is_solid or ob.is_solid) and _containment(body, ob, c, L, all_vertices=True)[0]:
                return True, "containment"
            d = float(_fcl_distance_poses(body.fcl_geometry(), ob.fcl_object(), L, c)[0])
            if d <= tol:
                return True, f"fcl distance {d:.3e}"
            notes.append(f"#{j} fcl distance {d:.3e}")
    return False, "; ".join(notes) + f" (tolerance {tol:.1e})"


# ---------------------------------------------------------------------------------------------
# one case, many cases


def run_case(seed: int, n_poses: int, verbose: bool = False, self_test: bool = False) -> dict:
    """Build, check and (free: dense; collision: at the witness) verify one case."""
    t0 = time.perf_counter()
    r: dict[str, Any] = {"seed": seed, "kind": "?", "verdict": "error", "false_free": False,
                         "why": "", "witness_ok": None, "fcl_false_alarms": 0, "unknown": 0,
                         "t_check": 0.0, "t_oracle": 0.0, "t_build": 0.0, "poses": n_poses}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            case = make_case(seed)
        except Exception as exc:  # a generator failure is reported, never hidden
            r.update(verdict="build-error", why=f"{type(exc).__name__}: {exc}")
            return r
        r["kind"], r["label"] = case.kind, case.label
        r["t_build"] = time.perf_counter() - t0
        if verbose:
            print(case.describe())
        t1 = time.perf_counter()
        with tempfile.TemporaryDirectory() as tmp:
            try:
                cert = certify_case(case, Path(tmp))
            except InvalidInputError as exc:
                r.update(verdict="refused", why=str(exc).splitlines()[0][:200], t_check=time.perf_counter() - t1)
                return r
            except Exception as exc:
                r.update(verdict="error", why=f"{type(exc).__name__}: {exc}",
                         t_check=time.perf_counter() - t1)
                if verbose:
                    traceback.print_exc()
                return r
        r["t_check"] = time.perf_counter() - t1
        r["verdict"] = cert.verdict
        r["min_distance"] = float(cert.min_distance)
        if verbose:
            print(f"  verdict {cert.verdict}: t_free {cert.t_free}, t_hit {cert.t_hit}, obstacle "
                  f"{cert.obstacle}, min_distance {cert.min_distance:.6e}, {cert.seconds:.2f} s")
        t2 = time.perf_counter()
        try:
            if cert.verdict == "free":
                o = oracle_free(case, n_poses)
                r.update(fcl_false_alarms=o["fcl_false_alarms"], unknown=o["unknown"], near=o["near"],
                         min_upper=o["min_upper"], t_fixed=o["t_fixed"])
                if o["contact"] is not None:
                    c = o["contact"]
                    r["false_free"] = True
                    r["why"] = (f"contact at t = {c['t']!r} with obstacle {c['obstacle']} ({c['source']}) "
                                f"{c['detail']}")
                tol = o["res"] + (1e-6 * o["min_upper"] if case.body.kind == "mesh" or
                                  any(ob.kind == "mesh" for ob in case.obstacles) else 1e-9 * o["min_upper"])
                if np.isfinite(o["min_upper"]) and cert.min_distance > o["min_upper"] + tol:
                    r["false_free"] = True
                    r["why"] += (f" clearance bound {cert.min_distance!r} above the sampled distance "
                                 f"{o['min_upper']!r}")
                if np.isfinite(o["min_upper"]) and o["min_upper"] > 0:
                    r["bound_ratio"] = float(cert.min_distance / o["min_upper"])
                if verbose:
                    print(f"  oracle: {o['near']} near poses, smallest sampled distance {o['min_upper']:.6e}, "
                          f"fcl false alarms {o['fcl_false_alarms']}, unsettled {o['unknown']}, "
                          f"resolution {o['res']:.1e}")
                if self_test and o["nearest"] is not None and o["nearest"][2] is not None \
                        and o["nearest"][1] > 0:
                    ts0 = time.perf_counter()
                    # a mutant that truly touches: the nearest obstacle moved onto the body and
                    # delta deeper; the dense oracle must see it
                    i, d, u, tk = o["nearest"]
                    delta = 1e-9 * 2 * case.body.radius + 1e3 * o["res"]
                    mut = Case(**{**case.__dict__, "obstacles": [ob.translated(-(d + delta) * u) if j == i else ob
                                                                 for j, ob in enumerate(case.obstacles)],
                                  "extra_t": np.r_[case.extra_t, tk]})
                    if mut.adv is not None:
                        mut.adv = dict(mut.adv, ob=dict(mut.adv["ob"], centre=mut.obstacles[0].centre.copy()))
                    m = oracle_free(mut, n_poses)
                    r["mutant"] = m["contact"]["source"] if m["contact"] is not None else ""
                    r["mutant_delta"] = delta / (2 * case.body.radius)
                    r["t_selftest"] = time.perf_counter() - ts0
                    if verbose:
                        print(f"  self-test: mutant {delta:.2e} deep at t = {tk}: "
                              f"{'found ' + str(m['contact']) if r['mutant'] else 'NOT found'}")
            elif cert.verdict == "collision":
                ok, how = oracle_witness(case, float(cert.t_hit), cert.obstacle)
                r["witness_ok"] = ok
                if not ok:
                    r["why"] = f"witness t_hit = {cert.t_hit!r} not confirmed: {how}"
                if verbose:
                    print(f"  witness: {'confirmed by ' + how if ok else 'NOT confirmed: ' + how}")
                if self_test:  # the dense oracle run on a known collision (t_hit sampled) must find a contact
                    ts0 = time.perf_counter()
                    o = oracle_free(Case(**{**case.__dict__, "extra_t": np.r_[case.extra_t, cert.t_hit]}), n_poses)
                    r["t_selftest"] = time.perf_counter() - ts0
                    r["sens"] = o["contact"]["source"] if o["contact"] is not None else ""
                    if verbose:
                        print(f"  self-test: dense oracle {'found ' + str(o['contact']) if r['sens'] else 'found NO contact'}")
        except Exception as exc:
            r["why"] = f"oracle error {type(exc).__name__}: {exc}"
            r["oracle_error"] = True
            if verbose:
                traceback.print_exc()
        r["t_oracle"] = time.perf_counter() - t2
        r["t_dense"] = r["t_oracle"] - r.get("t_fixed", 0.0) - r.get("t_selftest", 0.0)
    if verbose and r["why"]:
        print(f"  {'FALSE FREE: ' if r['false_free'] else ''}{r['why']}")
    return r


def _run_chunk(args: tuple) -> list:
    seeds, n_poses, self_test = args
    return [run_case(s, n_poses, self_test=self_test) for s in seeds]


def summarize(results: list, wall: float, requested: int, n_poses: int, full_cases: int = 10**4,
              full_poses: int = 10**5) -> str:
    kinds = list(KINDS) + sorted({r["kind"] for r in results} - set(KINDS))
    head = (f"{'kind':<13}{'cases':>6}{'free':>6}{'coll':>6}{'undec':>6}{'refus':>6}{'error':>6}"
            f"{'FALSE FREE':>11}{'wit?':>5}{'fclFA':>6}{'unset':>6}{'check s':>9}{'oracle s':>9}")
    lines = [head, "-" * len(head)]
    tot = {k: 0 for k in ("n", "free", "collision", "undecided", "refused", "error", "ff", "wit",
                          "fa", "un")}
    tc = to = 0.0
    for k in kinds:
        rs = [r for r in results if r["kind"] == k]
        if not rs:
            continue
        row = {"n": len(rs), "free": sum(r["verdict"] == "free" for r in rs),
               "collision": sum(r["verdict"] == "collision" for r in rs),
               "undecided": sum(r["verdict"] == "undecided" for r in rs),
               "refused": sum(r["verdict"] == "refused" for r in rs),
               "error": sum(r["verdict"] in ("error", "build-error") or bool(r.get("oracle_error")) for r in rs),
               "ff": sum(r["false_free"] for r in rs),
               "wit": sum(r["witness_ok"] is False for r in rs),
               "fa": sum(r["fcl_false_alarms"] for r in rs), "un": sum(r["unknown"] for r in rs)}
        c = sum(r["t_check"] + r["t_build"] for r in rs)
        o = sum(r["t_oracle"] for r in rs)
        tc, to = tc + c, to + o
        for key in tot:
            tot[key] += row[key]
        lines.append(f"{k:<13}{row['n']:>6}{row['free']:>6}{row['collision']:>6}{row['undecided']:>6}"
                     f"{row['refused']:>6}{row['error']:>6}{row['ff']:>11}{row['wit']:>5}{row['fa']:>6}"
                     f"{row['un']:>6}{c:>9.1f}{o:>9.1f}")
    lines.append("-" * len(head))
    lines.append(f"{'total':<13}{tot['n']:>6}{tot['free']:>6}{tot['collision']:>6}{tot['undecided']:>6}"
                 f"{tot['refused']:>6}{tot['error']:>6}{tot['ff']:>11}{tot['wit']:>5}{tot['fa']:>6}"
                 f"{tot['un']:>6}{tc:>9.1f}{to:>9.1f}")
    n = max(len(results), 1)
    ratios = [r["bound_ratio"] for r in results if "bound_ratio" in r]
    worst = max((r for r in results if "bound_ratio" in r), key=lambda r: r["bound_ratio"], default=None)
    lines.append("")
    lines.append(f"{len(results)} of {requested} cases ran in {wall:.1f} s wall at {n_poses} poses "
                 f"(free verdicts checked densely: {tot['free']}); false frees: {tot['ff']}")
    if ratios:
        lines.append(f"clearance bound / smallest sampled distance over free cases: median "
                     f"{np.median(ratios):.3f}, max {max(ratios):.12f} (seed {worst['seed']})")
    st = [r for r in results if "sens" in r]
    if st:
        found = [r for r in st if r["sens"]]
        by = {}
        for r in found:
            key = r["sens"].split(" ")[0]
            by[key] = by.get(key, 0) + 1
        lines.append(f"self-test: the dense oracle found a contact in {len(found)} of {len(st)} collision "
                     f"cases (first found by: {', '.join(f'{k} {v}' for k, v in sorted(by.items()))}); missed: "
                     f"{', '.join(str(r['seed']) for r in st if not r['sens'])[:300] or 'none'}")
    mt = [r for r in results if "mutant" in r]
    if mt:
        found = [r for r in mt if r["mutant"]]
        by = {}
        for r in found:
            key = r["mutant"].split(" (")[0]
            by[key] = by.get(key, 0) + 1
        lines.append(f"self-test: mutants of free cases moved onto the body and 1e-9 of its size (+ 1000 "
                     f"x rounding) deeper: the dense oracle found {len(found)} of {len(mt)} (first found by: "
                     f"{', '.join(f'{k} {v}' for k, v in sorted(by.items()))}); missed: "
                     f"{', '.join(str(r['seed']) for r in mt if not r['mutant'])[:300] or 'none'}")
    per_check = tc / n
    dense = sum(r.get("t_dense", 0.0) for r in results) / n
    fixed = sum(r.get("t_fixed", 0.0) for r in results) / n
    selft = sum(r.get("t_selftest", 0.0) for r in results) / n
    proj = full_cases * (per_check + fixed + dense * full_poses / n_poses)
    lines.append(f"per case: check {per_check:.3f} s, oracle {dense:.3f} s growing with the poses + "
                 f"{fixed:.3f} s fixed" + (f" (+ self-test {selft:.3f} s)" if selft else "") +
                 f"; projected full run ({full_cases} cases x {full_poses} poses, one process, "
                 f"the dense part scaled linearly, self-test off): {proj / 3600:.1f} h")
    lines.append("columns: wit? collision witnesses not confirmed; fclFA fcl contacts refuted by a separating "
                 "direction; unset poses the referee left unsettled (fcl decided them)")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cases", type=int, default=10**4)
    ap.add_argument("--poses", type=int, default=10**5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--time-budget", type=float, default=None, help="seconds; stop early")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--replay", type=int, action="append", default=None, metavar="SEED",
                    help="run one case (repeatable) in detail")
    ap.add_argument("-v", "--verbose", action="store_true", help="one line per case (stderr)")
    ap.add_argument("--kinds", default="", help="comma-separated kinds to run (the seeds of other kinds are "
                    "skipped; seeds stay replayable)")
    ap.add_argument("--self-test", action="store_true",
                    help="also run the dense oracle on collision verdicts: it must find their contacts")
    ap.add_argument("--failures", default="soak_spatial_failures.txt",
                    help="file for the failing seeds (written when there are any)")
    args = ap.parse_args(argv)
    if args.replay:
        bad = 0
        for s in args.replay:
            r = run_case(s, args.poses, verbose=True, self_test=args.self_test)
            bad += r["false_free"]
        return 1 if bad else 0
    if args.kinds:
        want = set(args.kinds.split(","))
        unknown = want - set(KINDS)
        if unknown:
            ap.error(f"--kinds: unknown {', '.join(sorted(unknown))} (known: {', '.join(KINDS)})")
        seeds, s = [], args.seed
        while len(seeds) < args.cases:
            if case_kind(s) in want:
                seeds.append(s)
            s += 1
    else:
        seeds = list(range(args.seed, args.seed + args.cases))
    t0 = time.perf_counter()
    results: list = []
    stopped = False
    chunk = 4
    chunks = [(seeds[i:i + chunk], args.poses, args.self_test) for i in range(0, len(seeds), chunk)]

    def over() -> bool:
        return args.time_budget is not None and time.perf_counter() - t0 > args.time_budget

    if args.jobs <= 1:
        for seeds_c, _, _ in chunks:
            for s in seeds_c:
                if over():
                    stopped = True
                    break
                results.append(run_case(s, args.poses, self_test=args.self_test))
                _progress(results, len(seeds), t0, args.verbose)
            if stopped:
                break
    else:
        from multiprocessing import get_context

        with get_context("fork").Pool(args.jobs) as pool:
            for part in pool.imap_unordered(_run_chunk, chunks):
                results.extend(part)
                _progress(results, len(seeds), t0, args.verbose, len(part))
                if over():
                    stopped = True
                    pool.terminate()
                    break
    wall = time.perf_counter() - t0
    results.sort(key=lambda r: r["seed"])
    print()
    if stopped:
        print(f"time budget of {args.time_budget:.0f} s reached: stopped after {len(results)} of "
              f"{len(seeds)} cases")
    print(summarize(results, wall, len(seeds), args.poses))
    bad = [r for r in results if r["false_free"]]
    notes = [r for r in results if r["witness_ok"] is False or r["verdict"] in ("error", "build-error")
             or r.get("oracle_error")]
    for r in notes[:20]:
        print(f"note: seed {r['seed']} [{r['kind']}] {r['verdict']}: {r['why']}")
    if bad:
        with open(args.failures, "w") as fh:
            for r in bad:
                fh.write(f"{r['seed']}\t{r['kind']}\t{r.get('label', '')}\t{r['why']}\n")
        for r in bad:
            print(f"FALSE FREE: seed {r['seed']} [{r['kind']} {r.get('label', '')}]: {r['why']}")
        print(f"failing seeds written to {args.failures} (replay: --replay SEED)")
        return 1
    return 0


def _progress(results: list, total: int, t0: float, verbose: bool = False, last: int = 1) -> None:
    n = len(results)
    if verbose:
        for r in results[n - last:]:
            print(f"    seed {r['seed']} {r['kind']:<12} {r['verdict']:<10} check {r['t_check']:.2f} s "
                  f"oracle {r['t_oracle']:.2f} s {r.get('label', '')} {r['why'][:120]}", file=sys.stderr,
                  flush=True)
    if n % 25 == 0 or n == total:
        ff = sum(r["false_free"] for r in results)
        print(f"  {n}/{total} cases, {time.perf_counter() - t0:.0f} s, false frees {ff}", file=sys.stderr,
              flush=True)


if __name__ == "__main__":
    sys.exit(main())
