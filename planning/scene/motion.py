"""The motion of a scene's ``[motion]`` section, interpolated or read from its file."""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ratmotion.motions.planar import PlanarMotion
    from ratmotion.motions.spatial import SphericalMotion, SpatialMotion
    from ratmotion.planning.scene.types import Scene

__all__ = ["scene_motion", "planar_scene_motion", "spatial_scene_motion"]


def planar_scene_motion(scene: Scene) -> tuple[PlanarMotion, dict | None]:
    """The motion of a planar scene's ``[motion]`` by the scheme of ``[motion] scheme``, with
    ``closed`` and ``lambda_rule`` (:func:`ratmotion.motions.interpolate.interpolate_poses`) and
    its interpolation summary, or the motion of ``[motion] file`` and None."""
    from ratmotion.motions.interpolate import interpolate_poses
    from ratmotion.motions.motion_json import read_motion

    sec = scene.motion
    if sec.file is not None:
        return read_motion(sec.file), None
    res = interpolate_poses(sec.poses, sec.times, scheme=sec.scheme, closed=sec.closed,
                            lambda_rule=sec.lambda_rule)
    return res.motion, res.as_dict()


def spatial_scene_motion(scene: Scene) -> tuple[SpatialMotion | SphericalMotion, dict | None]:
    """The motion of a spatial scene's ``[motion]`` by the C2 quaternion scheme
    (:func:`ratmotion.motions.spatial.interpolate_spatial`) and its interpolation summary, or
    the motion of ``[motion] file`` (which must hold a spatial or spherical motion) and None."""
    import numpy as np

    from ratmotion.errors import InvalidInputError
    from ratmotion.motions.motion_json import read_motion
    from ratmotion.motions.spatial import interpolate_spatial

    sec = scene.motion
    if sec.closed or sec.lambda_rule is not None:
        key = "closed" if sec.closed else "lambda_rule"
        raise InvalidInputError(f"{scene.path}: motion.{key}: only for planar scenes (the C2 "
                                "quaternion scheme interpolates open sequences)")
    if sec.file is not None:
        motion = read_motion(sec.file)
        control = getattr(motion, "control", None)
        if control is None or np.shape(control)[1:] != (4, 4):
            raise InvalidInputError(f"{scene.path}: motion.file: {sec.file} is not a spatial or "
                                    f"spherical motion")
        return motion, None
    res = interpolate_spatial(sec.poses, sec.times)
    return res.motion, res.as_dict()


#: The motion reader of each scene ``space`` (:data:`~ratmotion.planning.scene.types.SPACES`).
_SCENE_MOTIONS = {"planar": planar_scene_motion, "spatial": spatial_scene_motion}


def scene_motion(scene: Scene) -> tuple[PlanarMotion | SpatialMotion | SphericalMotion, dict | None]:
    """The motion of a scene's ``[motion]`` section and its interpolation summary (None when
    the motion comes from a file), by ``scene.space``: :func:`planar_scene_motion` or
    :func:`spatial_scene_motion`."""
    return _SCENE_MOTIONS[scene.space](scene)
