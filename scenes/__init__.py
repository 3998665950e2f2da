"""The bundled example scenes and meshes (package data of ``ratmotion.examples``); copy them
out with ``ratmotion examples DIR``."""

__all__: list[str] = []
