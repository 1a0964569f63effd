"""Per-vertex texture-space frames that keep the real world-per-UV scale.

The march needs, at each point, how far the surface moves in the world per unit of u and of v:
the derivatives dP/du and dP/dv, *not* unit tangents. With them the view ray is expressed in
(u, v, depth) units exactly, so a 2 m quad with a 0.1 m depth looks like real 0.1 m extrusions
whatever its UV scale, and mirrored UVs give the mirror image (the derivatives point whichever
way the UVs run; no handedness bit is needed).
"""

from __future__ import annotations

import numpy as np


def split_at_mirror_seams(uvs: np.ndarray, indices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(the source vertex of each output vertex, the faces re-indexed): every vertex shared by
    faces whose UVs run opposite ways, as the seam vertices of a mirrored (symmetric) model are,
    is split in two, one per side.

    Averaged across such a seam, dP/du from one side cancels the other's (exactly, for a
    symmetric seam), and the frames there would be degenerate or wildly wrong; split, each side
    keeps its own. Faces with degenerate UVs keep their vertices. Vertices no seam touches come
    first, in their order, so a mesh without mirror seams is returned unchanged.
    """
    t = uvs[indices].astype(np.float64)
    duv1, duv2 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
    side = np.sign(duv1[:, 0] * duv2[:, 1] - duv2[:, 0] * duv1[:, 1])
    count = len(uvs)
    on_side = np.zeros((2, count), bool)
    on_side[0, indices[side > 0].ravel()] = True
    on_side[1, indices[side < 0].ravel()] = True
    seam = np.flatnonzero(on_side[0] & on_side[1])
    copy_of = np.full(count, -1)
    copy_of[seam] = count + np.arange(len(seam))
    faces = indices.copy()
    mirrored = (side < 0)[:, None] & (copy_of[indices] >= 0)
    faces[mirrored] = copy_of[indices[mirrored]]
    return np.concatenate([np.arange(count), seam]), faces


def uv_derivatives(positions: np.ndarray, uvs: np.ndarray, indices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """dP/du and dP/dv per vertex (N x 3 each, float32), area-weighted over adjacent faces.

    Each triangle's affine map from UV to position gives its exact derivatives (Lengyel's
    construction, without normalising). Faces with degenerate UVs (zero UV area) contribute
    nothing; a vertex touching only such faces gets zero vectors, which the renderer treats as
    "no extrusion here" instead of dividing by zero.
    """
    p = positions[indices].astype(np.float64)
    t = uvs[indices].astype(np.float64)
    edge1, edge2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    duv1, duv2 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
    det = duv1[:, 0] * duv2[:, 1] - duv2[:, 0] * duv1[:, 1]
    uv_scale = np.maximum(np.abs(duv1).max(axis=1), np.abs(duv2).max(axis=1))
    valid = np.abs(det) > 1e-12 * np.maximum(uv_scale * uv_scale, 1e-30)
    safe_det = np.where(valid, det, 1.0)
    dpdu = (edge1 * duv2[:, 1:2] - edge2 * duv1[:, 1:2]) / safe_det[:, None]
    dpdv = (edge2 * duv1[:, 0:1] - edge1 * duv2[:, 0:1]) / safe_det[:, None]
    area = 0.5 * np.linalg.norm(np.cross(edge1, edge2), axis=1)
    weight = np.where(valid, area, 0.0)

    count = len(positions)
    sum_u, sum_v, sum_w = np.zeros((count, 3)), np.zeros((count, 3)), np.zeros(count)
    for corner in range(3):
        vertex = indices[:, corner]
        np.add.at(sum_u, vertex, dpdu * weight[:, None])
        np.add.at(sum_v, vertex, dpdv * weight[:, None])
        np.add.at(sum_w, vertex, weight)
    has_frame = sum_w > 0
    scale = np.where(has_frame, 1.0 / np.where(has_frame, sum_w, 1.0), 0.0)[:, None]
    return (sum_u * scale).astype(np.float32), (sum_v * scale).astype(np.float32)


def vertex_tangents(positions: np.ndarray, normals: np.ndarray, uvs: np.ndarray, indices: np.ndarray) -> np.ndarray:
    """glTF TANGENT per vertex (N x 4, float32): xyz a unit vector along +u, orthogonal to the
    normal; w = +1 or -1 so that cross(normal, xyz) * w points up the texture image (-v, since
    glTF's v runs down the image), the convention of glTF normal maps.

    The per-triangle derivatives MikkTSpace also starts from, area-weighted per vertex (this is
    not MikkTSpace's exact splitting at seams). Vertices without a usable UV frame get any unit
    vector orthogonal to the normal, with w = +1.
    """
    dpdu, dpdv = uv_derivatives(positions, uvs, indices)
    n = normals.astype(np.float64)
    tangent = dpdu.astype(np.float64) - n * np.sum(dpdu * n, axis=1, keepdims=True)
    length = np.linalg.norm(tangent, axis=1, keepdims=True)
    fallback = np.cross(n, np.where(np.abs(n[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]]))
    fallback /= np.maximum(np.linalg.norm(fallback, axis=1, keepdims=True), 1e-30)
    usable = length[:, 0] > 1e-12
    tangent = np.where(usable[:, None], tangent / np.maximum(length, 1e-30), fallback)
    handed = np.sum(np.cross(n, tangent) * -dpdv, axis=1)
    w = np.where(handed < 0.0, -1.0, 1.0)
    return np.column_stack([tangent, w]).astype(np.float32)
