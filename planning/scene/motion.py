"""The motion of a scene's ``[motion]`` section, interpolated or read from its file."""

from __future__ import annotations

from typing import Any

__all__ = ["scene_motion"]


def scene_motion(scene: Any) -> tuple[Any, dict | None]:
    """The motion of a scene's ``[motion]`` section and its interpolation summary (None when
    the motion comes from a file): planar scenes by the scheme of ``[motion] scheme``
    (:func:`ratmotion.motions.interpolate.interpolate_poses`), spatial scenes by
    :func:`ratmotion.motions.spatial.interpolate_spatial` (the C2 quaternion scheme;
    a motion file must then hold a spatial or spherical motion)."""
    if scene.space == "spatial":
        return _spatial_motion(scene)
    from ratmotion.motions.interpolate import interpolate_poses
    from ratmotion.motions.motion_json import read_motion

    sec = scene.motion
    if sec.file is not None:
        return read_motion(sec.file), None
    res = interpolate_poses(sec.poses, sec.times, scheme=sec.scheme)
    return res.motion, res.as_dict()


def _spatial_motion(scene: Any) -> tuple[Any, dict | None]:
    import numpy as np

    from ratmotion.errors import InvalidInputError
    from ratmotion.motions.motion_json import read_motion
    from ratmotion.motions.spatial import interpolate_spatial

    sec = scene.motion
    if sec.file is not None:
        motion = read_motion(sec.file)
        control = getattr(motion, "control", None)
        if control is None or np.shape(control)[1:] != (4, 4):
            raise InvalidInputError(f"{scene.path}: motion.file: {sec.file} is not a spatial or "
                                    f"spherical motion")
        return motion, None
    res = interpolate_spatial(sec.poses, sec.times)
    return res.motion, res.as_dict()
