"""Built-in inputs, made by the project itself: an analytic shape sheet and low-poly meshes.

The shape sheet is defined by exact polygons (in UV units, v down), so the same definition
gives the rasterised shape image that ships in ``assets/`` and, in the tests, the real geometry
the renderer is checked against. ``python -m extrutool.demo.builtin DIR`` rewrites the assets.
"""

from __future__ import annotations

import math
import sys
from importlib import resources
from pathlib import Path

import numpy as np

from extrutool.gltf.mesh import SurfaceMesh, surface_mesh

#: A polygon: its outer ring followed by its holes, each an (N, 2) array of (u, v) points.
Polygon = list[np.ndarray]

SHAPE_SHEET_SIZE = 512


def _circle(centre: tuple[float, float], radius: float, segments: int, clockwise: bool = False) -> np.ndarray:
    angles = np.linspace(0.0, 2.0 * math.pi, segments, endpoint=False)
    if clockwise:
        angles = angles[::-1]
    return np.column_stack([centre[0] + radius * np.cos(angles), centre[1] + radius * np.sin(angles)])


def _bar(start: tuple[float, float], end: tuple[float, float], width: float) -> np.ndarray:
    a, b = np.asarray(start, float), np.asarray(end, float)
    along = (b - a) / np.linalg.norm(b - a)
    across = np.array([-along[1], along[0]]) * (width / 2.0)
    return np.array([a - across, b - across, b + across, a + across])


def shape_sheet() -> list[Polygon]:
    """The test and demo shapes: a ring with a hole, the letter A, thin and diagonal bars."""
    ring = [_circle((0.27, 0.27), 0.19, 160), _circle((0.27, 0.27), 0.09, 96, clockwise=True)]
    letter_a = [
        np.array(
            [
                (0.72, 0.08),
                (0.82, 0.08),
                (0.96, 0.46),
                (0.88, 0.46),
                (0.845, 0.36),
                (0.695, 0.36),
                (0.66, 0.46),
                (0.58, 0.46),
            ]
        ),
        np.array([(0.77, 0.155), (0.716, 0.30), (0.824, 0.30)]),
    ]
    # Vertical bars 2, 3, 5, 8 and 12 texels wide at 512 texels: hair-thin to solid.
    widths = (2, 3, 5, 8, 12)
    bars = []
    u = 0.60
    for width_texels in widths:
        width = width_texels / SHAPE_SHEET_SIZE
        bars.append([np.array([(u, 0.58), (u + width, 0.58), (u + width, 0.94), (u, 0.94)])])
        u += width + 0.06
    diagonal = [_bar((0.08, 0.62), (0.46, 0.94), 6 / SHAPE_SHEET_SIZE)]
    block = [_bar((0.08, 0.94), (0.22, 0.84), 0.05)]
    return [ring, letter_a, *bars, diagonal, block]


def rasterize(
    polygons: list[Polygon], width: int, height: int, window: tuple[int, int, int, int] | None = None
) -> np.ndarray:
    """Exact point-in-polygon at texel centres (even-odd rule over all rings): H x W bool.

    Texel (row i, column j) has its centre at u = (j + 0.5) / W, v = (i + 0.5) / H. With
    ``window = (row0, row1, col0, col1)`` only that part of the raster is computed and returned.
    """
    row0, row1, col0, col1 = window or (0, height, 0, width)
    columns = col1 - col0
    crossings = np.zeros((row1 - row0, columns + 1), np.int32)
    rows_v = (np.arange(row0, row1) + 0.5) / height
    for polygon in polygons:
        for ring in polygon:
            ring = np.asarray(ring, np.float64)
            starts, ends = ring, np.roll(ring, -1, axis=0)
            for (u0, v0), (u1, v1) in zip(starts, ends, strict=True):
                if v0 == v1:
                    continue
                lo, hi = min(v0, v1), max(v0, v1)
                rows = np.nonzero((rows_v >= lo) & (rows_v < hi))[0]
                if rows.size == 0:
                    continue
                u_cross = u0 + (rows_v[rows] - v0) * (u1 - u0) / (v1 - v0)
                # A texel centre right of the crossing is toggled: first column j with (j+0.5)/W > u.
                first = np.clip(np.floor(u_cross * width - 0.5).astype(np.int64) + 1 - col0, 0, columns)
                np.add.at(crossings, (rows, first), 1)
    return (np.cumsum(crossings, axis=1)[:, :columns] % 2).astype(bool)


def shape_sheet_image(size: int = SHAPE_SHEET_SIZE) -> np.ndarray:
    """The shape sheet as an 8-bit grey image (white is shape)."""
    return np.where(rasterize(shape_sheet(), size, size), 255, 0).astype(np.uint8)


def quad(width: float = 1.0, height: float = 1.0) -> SurfaceMesh:
    """A quad in the XY plane facing +Z, centred on the origin, UV (0, 0) at its top-left."""
    w, h = width / 2.0, height / 2.0
    positions = [(-w, h, 0.0), (w, h, 0.0), (w, -h, 0.0), (-w, -h, 0.0)]
    uvs = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]
    return surface_mesh(
        np.array(positions), np.array([(0, 3, 2), (0, 2, 1)]), np.array(uvs), np.tile((0.0, 0.0, 1.0), (4, 1)), "quad"
    )


def box(size: float = 1.0) -> SurfaceMesh:
    """A cube with split vertices and each face's UV square upright when seen from outside."""
    half = size / 2.0
    # (normal, right, up) per face: seen from outside, u runs right and v runs down.
    faces = [
        ((0, 0, 1), (1, 0, 0), (0, 1, 0)),
        ((0, 0, -1), (-1, 0, 0), (0, 1, 0)),
        ((1, 0, 0), (0, 0, -1), (0, 1, 0)),
        ((-1, 0, 0), (0, 0, 1), (0, 1, 0)),
        ((0, 1, 0), (1, 0, 0), (0, 0, -1)),
        ((0, -1, 0), (1, 0, 0), (0, 0, 1)),
    ]
    positions, normals, uvs, indices = [], [], [], []
    for normal, right, up in faces:
        n, r, t = (np.asarray(x, float) for x in (normal, right, up))
        base = len(positions)
        for du, dv in ((0, 0), (1, 0), (1, 1), (0, 1)):
            positions.append(half * (n + (2 * du - 1) * r - (2 * dv - 1) * t))
            normals.append(n)
            uvs.append((du, dv))
        indices += [(base, base + 3, base + 2), (base, base + 2, base + 1)]
    return surface_mesh(np.array(positions), np.array(indices), np.array(uvs), np.array(normals), "crate")


def write_obj(mesh: SurfaceMesh, path: Path) -> None:
    """Write ``mesh`` as Wavefront OBJ (UVs with OBJ's bottom-left origin)."""
    lines = ["# extrutool built-in mesh (generated by extrutool.demo.builtin; CC0)", f"o {mesh.name}"]
    lines += [f"v {x:.6g} {y:.6g} {z:.6g}" for x, y, z in mesh.positions]
    lines += [f"vt {u:.6g} {1.0 - v:.6g}" for u, v in mesh.uvs]
    lines += [f"vn {x:.6g} {y:.6g} {z:.6g}" for x, y, z in mesh.normals]
    lines += ["f " + " ".join(f"{i + 1}/{i + 1}/{i + 1}" for i in face) for face in mesh.indices]
    path.write_text("\n".join(lines) + "\n", encoding="ascii")


def asset_path(name: str) -> Path:
    """Path of a built-in asset shipped in the package (``shapes.png``, ``crate.obj``)."""
    return Path(str(resources.files("extrutool.assets").joinpath(name)))


def write_assets(folder: Path) -> list[Path]:
    """Regenerate the built-in assets into ``folder``."""
    from extrutool.core.images import write_image

    folder.mkdir(parents=True, exist_ok=True)
    shapes, crate = folder / "shapes.png", folder / "crate.obj"
    write_image(shape_sheet_image(), shapes)
    write_obj(box(), crate)
    return [shapes, crate]


if __name__ == "__main__":
    for written in write_assets(Path(sys.argv[1] if len(sys.argv) > 1 else "assets")):
        print(written)  # noqa: T201 - a script's report
