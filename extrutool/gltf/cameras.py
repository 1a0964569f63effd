"""The asset's own glTF cameras, as preview cameras (or the reason one cannot be looked through)."""

from __future__ import annotations

import math

import numpy as np
import pygltflib

from extrutool.core.camera import Camera
from extrutool.core.errors import UsageError
from extrutool.gltf.reader import GltfReader, finite_numbers


def node_camera(
    reader: GltfReader, node: pygltflib.Node, node_index: int, matrix: np.ndarray
) -> tuple[str, Camera | str]:
    """A node's camera as (name, Camera), or (name, why it cannot be used). glTF cameras look
    down their local -Z with +Y up."""
    camera = reader.item(reader.gltf.cameras, node.camera, "camera")
    name = node.name or camera.name or f"camera-{node_index}"
    if camera.type != "perspective" or camera.perspective is None:
        return name, f"is {camera.type or 'untyped'}; previews look through perspective cameras only"
    perspective = camera.perspective
    yfov = finite_numbers([perspective.yfov], 1)
    if yfov is None or not 0.0 < float(yfov[0]) < math.pi:
        return name, f"has yfov {perspective.yfov!r}: it must be an angle between 0 and pi radians"
    eye = matrix[:3, 3]
    forward, up = -matrix[:3, 2], matrix[:3, 1]
    if not (np.linalg.norm(forward) > 0.0 and np.linalg.norm(np.cross(forward, up)) > 0.0):
        return name, "has a node transform that collapses its view direction"
    near = finite_numbers([perspective.znear], 1) if perspective.znear is not None else None
    far = finite_numbers([perspective.zfar], 1) if perspective.zfar is not None else None
    try:
        view = Camera(
            tuple(map(float, eye)),
            tuple(map(float, eye + forward / np.linalg.norm(forward))),
            tuple(map(float, up)),
            math.degrees(float(yfov[0])),
            near=float(near[0]) if near is not None and near[0] > 0 else None,
            far=float(far[0]) if far is not None and near is not None and far[0] > near[0] else None,
        )
    except UsageError as error:
        return name, f"cannot be used ({error})"
    return name, view
