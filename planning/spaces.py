"""The planar and the spatial case, chosen once.

A scene, a planning problem and a motion name their space by a string (the scene format's
``space = "planar"`` or ``"spatial"``); :func:`space_of` turns it into :data:`PLANAR` or
:data:`SPATIAL`, and whatever differs between the two sides is asked of that object:

======================  =======================================  ==========================================
                        :class:`PlanarSpace`                      :class:`SpatialSpace`
======================  =======================================  ==========================================
``dim``, ``pose_size``  2, 3: ``(x, y, phi)``                      3, 7: ``(x, y, z, qx, qy, qz, qw)``
``scene_geometry``      ``scene.convert.scene_figures``            ``scene.convert.scene_solids``
``convert``             ``planar_shape``, ``planar_obstacles``     ``solid``, ``solids``
``scene_motion``        ``planar_scene_motion``                    ``spatial_scene_motion``
``interpolate``         ``motions.interpolate.interpolate_poses``  ``motions.spatial.interpolate_spatial``
``certify``             ``geometry.certify.certify_planar``        ``geometry.certify3d.certify_spatial``
``sweep``               ``geometry.sweep.swept_area``              ``geometry.sweep3d.swept_volume``
``checker_class``       ``planner.validity.PlanarChecker``         ``planner.validity.SpatialChecker``
``pose_to_matrix``      ``motions.planar.pose_to_matrix``          ``motions.spatial.pose_to_matrix``
``pose_clearances``     shapely distances of placed figures        fcl distances of placed solids
``sampled_distances``   shapely distances along a motion           fcl distances along a motion
======================  =======================================  ==========================================

Both sides take one options type for a certified check, :class:`CheckOptions`.  Every method
imports what it calls when it is called, so importing this module imports nothing beyond the
standard library: the command line's start-up and a planar check (which imports no scipy) do
not pay for the other side.

The scene package sits below this module (:mod:`ratmotion.planning.scene` reads the format,
whose ``space`` values its own tables map); the planner, the tasks, the pictures and the
command line ask the space object.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

from ratmotion.errors import InvalidInputError

if TYPE_CHECKING:
    from collections.abc import Iterable

    from numpy.typing import ArrayLike, NDArray

    from ratmotion.geometry.certify import Certificate
    from ratmotion.geometry.figures import ObstacleSet, PlanarShape
    from ratmotion.geometry.prepared3d import PreparedBody3D, PreparedScene3D
    from ratmotion.geometry.solids import Solid
    from ratmotion.geometry.sweep import SweptArea
    from ratmotion.geometry.sweep3d import SweptVolume
    from ratmotion.motions.planar import PlanarMotion
    from ratmotion.motions.spatial import SphericalMotion, SpatialMotion
    from ratmotion.planning.planner.validity import PlanarChecker, SpatialChecker
    from ratmotion.planning.scene.convert import PlanarInput, SpatialInput
    from ratmotion.planning.scene.types import Scene

    #: A spatial motion of either kind.
    Motion3 = SpatialMotion | SphericalMotion

__all__ = [
    "CheckOptions",
    "Space",
    "PlanarSpace",
    "SpatialSpace",
    "PLANAR",
    "SPATIAL",
    "SPACES",
    "space_of",
]


@dataclass(frozen=True)
class CheckOptions:
    """The options of a certified check, one type for both spaces (:meth:`PlanarSpace.certify`,
    :meth:`SpatialSpace.certify`), checked on construction (messages name the field).

    Attributes
    ----------
    tolerance : float, optional
        Allowed ``t_hit - t_free`` as a fraction of the checked range, 0 < T < 1 (None: the
        check's own default).
    clearance : float
        Distance to prove to every obstacle, finite and >= 0.
    clearance_gap : float, optional
        Refine the certified clearance bound of a free motion to within this fraction of the
        true clearance, 0 < G < 1; only where :attr:`Space.refines_clearance` (planar).
    bound_clearance : bool
        Compute the certified clearance bound of a free motion (``min_distance``).  Without it
        a planar free certificate reports ``min_distance = clearance`` (still a lower bound)
        and saves a nearest-obstacle search; the spatial check bounds the clearance in the
        same pass as the verdict and reports its bound either way.
    t_range : (a, b), optional
        Sub-range to certify (default: the whole motion).
    time_limit : float, optional
        Time budget of the check in seconds (None: the check's own default).
    """

    tolerance: float | None = None
    clearance: float = 0.0
    clearance_gap: float | None = None
    bound_clearance: bool = True
    t_range: tuple[float, float] | None = None
    time_limit: float | None = None

    def __post_init__(self) -> None:
        if self.tolerance is not None:
            tolerance = float(self.tolerance)
            if not (0 < tolerance < 1):
                raise InvalidInputError(f"tolerance: must satisfy 0 < T < 1, got {tolerance!r}")
            object.__setattr__(self, "tolerance", tolerance)
        clearance = float(self.clearance)
        if not (clearance >= 0 and clearance != float("inf")):
            raise InvalidInputError(f"clearance: must be finite and >= 0, got {clearance!r}")
        object.__setattr__(self, "clearance", clearance)
        gap = self.clearance_gap
        if gap is not None and not (math.isfinite(gap) and 0 < gap < 1):
            raise InvalidInputError(f"clearance_gap: must satisfy 0 < G < 1, got {gap!r}")

    def keywords(self) -> dict[str, Any]:
        """The keyword options of the geometry's checks: ``clearance``, ``bound_clearance``,
        ``t_range`` and those of ``tolerance`` and ``clearance_gap`` that are given."""
        out: dict[str, Any] = {"clearance": self.clearance, "bound_clearance": self.bound_clearance,
                               "t_range": self.t_range}
        if self.tolerance is not None:
            out["tolerance"] = self.tolerance
        if self.clearance_gap is not None:
            out["clearance_gap"] = self.clearance_gap
        if self.time_limit is not None:
            out["time_limit"] = self.time_limit
        return out


class Space:
    """What the two spaces have in common: their names and sizes (constants of the class) and
    the operations that differ between them (methods of :class:`PlanarSpace` and
    :class:`SpatialSpace`).  A space holds no state (no instance attributes can be set), so
    :data:`PLANAR` and :data:`SPATIAL` are immutable values.

    Attributes
    ----------
    name : str
        The scene format's ``space``: ``"planar"`` or ``"spatial"``.
    dim : int
        Dimension of the workspace (2 or 3).
    pose_size : int
        Numbers of a pose: 3 ``(x, y, phi)`` or 7 ``(x, y, z, qx, qy, qz, qw)``.
    planar : bool
        The planar space (pictures and the command line draw the two sides differently).
    measure : str
        What a sweep bounds: ``"area"`` or ``"volume"``.
    refines_clearance : bool
        Whether :attr:`CheckOptions.clearance_gap` is taken (planar checks only).
    best_schemes : tuple of str
        The interpolation schemes that the keyframe search's ``scheme = "best"`` chooses
        between (one: no choice).
    max_distance_samples : int or None
        Cap on the sampled distances of a clearance bracket (the spatial distances are fcl
        queries, one per pose and obstacle); None: no cap.
    """

    __slots__ = ()

    name: ClassVar[str]
    dim: ClassVar[int]
    pose_size: ClassVar[int]
    planar: ClassVar[bool]
    measure: ClassVar[str]
    refines_clearance: ClassVar[bool]
    best_schemes: ClassVar[tuple[str, ...]]
    max_distance_samples: ClassVar[int | None]

    def __repr__(self) -> str:
        return self.name.upper()

    def scene_geometry(self, scene: Scene
                       ) -> tuple[PlanarShape, ObstacleSet] | tuple[Solid, list[Solid]]:
        """Body and obstacles of a scene of this space (messages prefixed with its path).

        Raises
        ------
        SceneError
            The scene has no ``[body]``.
        InvalidInputError
            A shape that does not convert.
        """
        scene.require("body")
        return self._scene_geometry(scene)

    def _scene_geometry(self, scene: Scene
                        ) -> tuple[PlanarShape, ObstacleSet] | tuple[Solid, list[Solid]]:
        raise NotImplementedError


class PlanarSpace(Space):
    """The planar side: shapely figures, :class:`~ratmotion.motions.planar.PlanarMotion`, poses
    ``(x, y, phi)``."""

    __slots__ = ()

    name = "planar"
    dim = 2
    pose_size = 3
    planar = True
    measure = "area"
    refines_clearance = True
    best_schemes = ("classical", "auto")
    max_distance_samples = None

    def _scene_geometry(self, scene: Scene) -> tuple[PlanarShape, ObstacleSet]:
        from ratmotion.planning.scene.convert import scene_figures

        return scene_figures(scene)

    def convert(self, body: PlanarInput, obstacles: Iterable[PlanarInput] | PlanarInput
                ) -> tuple[PlanarShape, ObstacleSet]:
        """Body and obstacles as the planar checks take them
        (:func:`~ratmotion.planning.scene.convert.planar_shape`,
        :func:`~ratmotion.planning.scene.convert.planar_obstacles`)."""
        from ratmotion.planning.scene import convert

        return convert.planar_shape(body), convert.planar_obstacles(obstacles)

    def scene_motion(self, scene: Scene) -> tuple[PlanarMotion, dict | None]:
        """The motion of the scene's ``[motion]`` and its interpolation summary
        (:func:`~ratmotion.planning.scene.motion.planar_scene_motion`)."""
        from ratmotion.planning.scene.motion import planar_scene_motion

        return planar_scene_motion(scene)

    def interpolate(self, poses: ArrayLike, times: ArrayLike, scheme: str = "classical"
                    ) -> tuple[PlanarMotion, str]:
        """``(motion, scheme used)`` interpolating poses ``(k, 3)`` at ``times`` by ``scheme``
        (:func:`~ratmotion.motions.interpolate.interpolate_poses`)."""
        from ratmotion.motions.interpolate import interpolate_poses

        res = interpolate_poses(poses, times, scheme=scheme)
        return res.motion, res.scheme

    def prepare(self, body: PlanarShape, obstacles: ObstacleSet) -> tuple[PlanarShape, ObstacleSet]:
        """Body and obstacles for repeated checks (planar ones are used as they are)."""
        return body, obstacles

    def certify(self, motion: PlanarMotion, body: PlanarShape | PlanarInput,
                obstacles: ObstacleSet | Iterable[PlanarInput],
                options: CheckOptions | None = None) -> Certificate:
        """Certified check (:func:`~ratmotion.geometry.certify.certify_planar`) with
        ``options`` (default :class:`CheckOptions`)."""
        from ratmotion.geometry.certify import certify_planar

        options = CheckOptions() if options is None else options
        return certify_planar(motion, body, obstacles, **options.keywords())

    def sweep(self, motion: PlanarMotion, body: PlanarShape | PlanarInput, *,
              rel_gap: float = 0.01, **options: Any) -> SweptArea:
        """Two-sided bound on the swept area (:func:`~ratmotion.geometry.sweep.swept_area`,
        whose other keyword options pass through)."""
        from ratmotion.geometry.sweep import swept_area

        return swept_area(motion, body, rel_gap=rel_gap, **options)

    def require_sweepable(self, body: PlanarShape, where: str) -> None:
        """Nothing: every planar figure has an area."""

    @property
    def checker_class(self) -> type[PlanarChecker]:
        """The planner's pose and segment checker of the grown body."""
        from ratmotion.planning.planner.validity import PlanarChecker

        return PlanarChecker

    def pose_to_matrix(self, poses: ArrayLike) -> NDArray:
        """Matrices ``(..., 3, 3)`` (weight 1) of poses ``(..., 3)``
        (:func:`~ratmotion.motions.planar.pose_to_matrix`)."""
        from ratmotion.motions.planar import pose_to_matrix

        return pose_to_matrix(poses)

    def pose_clearances(self, body: PlanarShape, obstacles: ObstacleSet, poses: NDArray
                        ) -> tuple[NDArray, NDArray, float, float]:
        """``(clearances, first obstacle hit or -1, body diameter, body radius)`` of the body
        at ``poses`` (k, 3): exact shapely distances, 0 where the body touches an obstacle."""
        import numpy as np
        import shapely

        from ratmotion.geometry.figures import place_shape
        from ratmotion.planning.scene.convert import body_radius

        k = len(poses)
        clear = np.full(k, np.inf)
        hit = np.full(k, -1)
        if len(obstacles):
            geoms, rad = place_shape(body, self.pose_to_matrix(poses))
            n = len(obstacles)
            gi = np.repeat(np.arange(k), n)
            oj = np.tile(np.arange(n), k)
            d = shapely.distance(geoms[gi], obstacles.cores[oj]) - rad[gi] - obstacles.radii[oj]
            inter = shapely.intersects(geoms[gi], obstacles.cores[oj]) if not body.is_circle else d <= 0
            d = np.where(inter | (d <= 0), 0.0, d).reshape(k, n)
            clear = d.min(axis=1)
            touching = d <= 0
            hit = np.where(touching.any(axis=1), np.argmax(touching, axis=1), -1)
        return clear, hit, body.diameter, body_radius(body)

    def sampled_distances(self, motion: PlanarMotion, body: PlanarShape, obstacles: ObstacleSet,
                          ts: ArrayLike) -> NDArray:
        """Distances ``(len(ts), n_obstacles)`` from the body at ``motion(ts)`` to each
        obstacle: exact for polygons, inscribed 64-gons for circles (so never below the true
        distance); vectorized over ``ts`` (one ``shapely.transform`` over copies of the body,
        one ``shapely.distance`` call)."""
        import numpy as np
        import shapely

        region = body.region(kind="inner", sides=64)
        n = len(shapely.get_coordinates(region))
        M = motion.matrices(np.asarray(ts, float))  # (T, 3, 3), weight 1

        def place(xy: NDArray) -> NDArray:
            p = xy.reshape(len(M), n, 2)
            out = np.einsum("tij,tnj->tni", M[:, 1:, 1:], p) + M[:, None, 1:, 0]
            return out.reshape(-1, 2)

        placed = shapely.transform(np.full(len(M), region, dtype=object), place)
        obs = np.array([s.region(kind="inner", sides=64) for s in obstacles.shapes], dtype=object)
        if obs.size == 0:
            return np.full((len(M), 0), np.inf)
        return shapely.distance(placed[:, None], obs[None, :])


class SpatialSpace(Space):
    """The spatial side: solids (python-fcl), spatial and spherical motions, poses
    ``(x, y, z, qx, qy, qz, qw)`` (scalar-last unit quaternions)."""

    __slots__ = ()

    name = "spatial"
    dim = 3
    pose_size = 7
    planar = False
    measure = "volume"
    refines_clearance = False
    best_schemes = ("classical",)
    max_distance_samples = 501

    def _scene_geometry(self, scene: Scene) -> tuple[Solid, list[Solid]]:
        from ratmotion.planning.scene.convert import scene_solids

        return scene_solids(scene)

    def convert(self, body: SpatialInput, obstacles: Iterable[SpatialInput] | SpatialInput
                ) -> tuple[Solid, list[Solid]]:
        """Body and obstacles as the spatial checks take them
        (:func:`~ratmotion.planning.scene.convert.solid`,
        :func:`~ratmotion.planning.scene.convert.solids`; obstacle meshes must be
        watertight)."""
        from ratmotion.planning.scene import convert

        return convert.solid(body), convert.solids(obstacles)

    def scene_motion(self, scene: Scene) -> tuple[Motion3, dict | None]:
        """The motion of the scene's ``[motion]`` and its interpolation summary
        (:func:`~ratmotion.planning.scene.motion.spatial_scene_motion`)."""
        from ratmotion.planning.scene.motion import spatial_scene_motion

        return spatial_scene_motion(scene)

    def interpolate(self, poses: ArrayLike, times: ArrayLike, scheme: str = "classical"
                    ) -> tuple[SpatialMotion, str]:
        """``(motion, "classical")`` interpolating poses ``(k, 7)`` at ``times`` by the C2
        quaternion scheme (:func:`~ratmotion.motions.spatial.interpolate_spatial`; the only
        spatial scheme, whatever ``scheme`` says)."""
        from ratmotion.motions.spatial import interpolate_spatial

        return interpolate_spatial(poses, times).motion, "classical"

    def prepare(self, body: Solid, obstacles: list[Solid]) -> tuple[PreparedBody3D, PreparedScene3D]:
        """Body and obstacles prepared once for repeated checks
        (:func:`~ratmotion.geometry.prepared3d.prepare_body3d`,
        :func:`~ratmotion.geometry.prepared3d.prepare_scene3d`)."""
        from ratmotion.geometry.prepared3d import prepare_body3d, prepare_scene3d

        scene = prepare_scene3d(obstacles)
        return prepare_body3d(body), scene

    def certify(self, motion: Motion3, body: Solid | PreparedBody3D,
                obstacles: list[Solid] | PreparedScene3D,
                options: CheckOptions | None = None) -> Certificate:
        """Certified check (:func:`~ratmotion.geometry.certify3d.certify_spatial`) with
        ``options`` (default :class:`CheckOptions`; ``bound_clearance`` changes nothing: the
        spatial check reports its clearance bound in the same pass).

        Raises
        ------
        InvalidInputError
            A ``clearance_gap`` (the spatial check does not refine its clearance bound).
        """
        from ratmotion.geometry.certify3d import certify_spatial

        options = CheckOptions() if options is None else options
        if options.clearance_gap is not None:
            raise InvalidInputError("clearance_gap: planar checks only (the spatial check does "
                                    "not refine its clearance bound)")
        kw = options.keywords()
        del kw["bound_clearance"]
        return certify_spatial(motion, body, obstacles, **kw)

    def sweep(self, motion: Motion3, body: Solid | PreparedBody3D, *, rel_gap: float = 0.01,
              **options: Any) -> SweptVolume:
        """Two-sided bound on the swept volume (:func:`~ratmotion.geometry.sweep3d.swept_volume`,
        whose other keyword options pass through)."""
        from ratmotion.geometry.sweep3d import swept_volume

        return swept_volume(motion, body, rel_gap=rel_gap, **options)

    def require_sweepable(self, body: Solid, where: str) -> None:
        """Refuse a body mesh that is not watertight (it has no volume to sweep); the message
        starts with ``where``."""
        if not body.watertight:
            raise InvalidInputError(f"{where}.mesh: mesh is not watertight, so it has no volume "
                                    f"to sweep")

    @property
    def checker_class(self) -> type[SpatialChecker]:
        """The planner's pose and segment checker of the grown body."""
        from ratmotion.planning.planner.validity import SpatialChecker

        return SpatialChecker

    def pose_to_matrix(self, poses: ArrayLike) -> NDArray:
        """Weight-first matrices ``(..., 4, 4)`` (weight 1) of poses ``(..., 7)``
        (:func:`~ratmotion.motions.spatial.pose_to_matrix`)."""
        from ratmotion.motions.spatial import pose_to_matrix

        return pose_to_matrix(poses)

    def pose_clearances(self, body: Solid, obstacles: list[Solid], poses: NDArray
                        ) -> tuple[NDArray, NDArray, float, float]:
        """``(clearances, first obstacle hit or -1, body diameter, body radius)`` of the body
        at ``poses`` (k, 7): fcl's distances of the exact solids, 0 where the body touches an
        obstacle."""
        import numpy as np

        from ratmotion.geometry.exact_scene import ExactScene
        from ratmotion.planning.scene.convert import body_radius

        ex = ExactScene(body, obstacles)
        k = len(poses)
        clear = np.full(k, np.inf)
        hit = np.full(k, -1)
        for i, m in enumerate(self.pose_to_matrix(poses)):
            h = ex.hits(m)
            if h:
                hit[i] = h[0]
                clear[i] = 0.0
            elif obstacles:
                clear[i] = ex.min_distance(m)
        return clear, hit, body.diameter, body_radius(body)

    def sampled_distances(self, motion: Motion3, body: Solid, obstacles: list[Solid],
                          ts: ArrayLike) -> NDArray:
        """Distances ``(len(ts), n_obstacles)`` from the body at ``motion(ts)`` to each
        obstacle: fcl's distances of the exact solids (an estimate: fcl may overestimate in
        symmetric poses)."""
        import numpy as np

        from ratmotion.geometry.exact_scene import ExactScene

        exact = ExactScene(body, obstacles)
        Ms = motion(np.asarray(ts, float))
        return np.array([[exact.distance_one(i, m) for i in range(len(obstacles))] for m in Ms],
                        dtype=float).reshape(len(Ms), len(obstacles))


#: The planar space.
PLANAR = PlanarSpace()
#: The spatial space.
SPATIAL = SpatialSpace()
#: Both spaces, planar first.
SPACES = (PLANAR, SPATIAL)
#: The space of each ``space`` string: the scene format's two, and a motion's ``"spherical"``
#: (rotations about the origin, checked and swept as spatial motions).
_BY_NAME = {"planar": PLANAR, "spatial": SPATIAL, "spherical": SPATIAL}


def space_of(value: object) -> PlanarSpace | SpatialSpace:
    """The space named by ``value``: a space name (``"planar"``, ``"spatial"``; a motion's
    ``"spherical"`` is spatial), a space (returned as it is), or anything with a ``space``
    name: a :class:`~ratmotion.planning.scene.types.Scene`, a
    :class:`~ratmotion.planning.planner.keyframes.PlanProblem` or a motion.

    Raises
    ------
    InvalidInputError
        Any other value or name (the message names the field ``space``).
    """
    if isinstance(value, Space):
        return value  # type: ignore[return-value]
    name = value if isinstance(value, str) else getattr(value, "space", None)
    if isinstance(name, Space):
        return name  # type: ignore[return-value]
    found = _BY_NAME.get(name) if isinstance(name, str) else None
    if found is None:
        got = repr(name) if isinstance(name, str) else f"a {type(value).__name__}"
        raise InvalidInputError(f"space: expected 'planar' or 'spatial' (or a scene, problem or "
                                f"motion naming one), got {got}")
    return found
