"""The motion of a scene's ``[motion]`` section, interpolated or read from its file."""

from __future__ import annotations

from typing import Any

__all__ = ["scene_motion"]


def scene_motion(scene: Any) -> tuple[Any, dict | None]:
    """The motion of a scene's ``[motion]`` section and its interpolation summary (None when
    the motion comes from a file): planar scenes by the scheme of ``[motion] scheme``
    (:func:`ratmotion.motions.interpolate.interpolate_poses`), spatial scenes by
    :func:`ratmotion.geometry.certify3d.scene_motion3d` (the C2 quaternion scheme)."""
    if scene.space == "spatial":
        from ratmotion.geometry.certify3d import scene_motion3d

        return scene_motion3d(scene)
    from ratmotion.motions.interpolate import interpolate_poses
    from ratmotion.motions.motion_json import read_motion

    sec = scene.motion
    if sec.file is not None:
        return read_motion(sec.file), None
    res = interpolate_poses(sec.poses, sec.times, scheme=sec.scheme)
    return res.motion, res.as_dict()
