"""Surface meshes: triangles with normals and glTF-convention UVs, flattened to world space.

``load_mesh`` reads .glb, .gltf and .obj through trimesh and applies node transforms, so each
:class:`SurfaceMesh` is ready to write as one glTF primitive. UVs follow glTF (origin at the
top-left of the image, v down); trimesh keeps OBJ's bottom-left origin, hence the flip.
"""

from __future__ import annotations

import io
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from extrutool.core import limits
from extrutool.core.errors import InputError, UsageError, refusal_or_internal
from extrutool.core.fileio import misnamed, readable_file

if TYPE_CHECKING:
    import trimesh

MESH_SUFFIXES = (".glb", ".gltf", ".obj")
_TEXT_MESH_SUFFIXES = (".obj", ".ply", ".stl")  # files trimesh parses itself (not glTF): checked for misnaming


@dataclass(frozen=True)
class SurfaceMesh:
    """A triangle mesh in world space: float32 positions, unit normals, UVs; uint32 indices.

    ``uvs`` is the UV set the extrusion marches in (its frames come from it). The rest is what
    the surface's glTF material reads: ``uv_sets``, every TEXCOORD_n the primitive has (n from 0,
    up to :data:`~extrutool.gltf.materials.MAX_UV_SETS`), (N, 2) in glTF's convention (v down);
    ``colors``, COLOR_0 as (N, 4) linear RGBA; ``tangents``, TANGENT as (N, 4): unit xyz and a
    handedness w of +1 or -1, the bitangent being ``w * cross(normal, xyz)``.
    """

    positions: np.ndarray
    normals: np.ndarray
    uvs: np.ndarray
    indices: np.ndarray
    name: str = "mesh"
    uv_sets: tuple[np.ndarray, ...] = ()
    colors: np.ndarray | None = None
    tangents: np.ndarray | None = None

    def __post_init__(self) -> None:
        count = len(self.positions)
        if self.positions.shape != (count, 3) or self.normals.shape != (count, 3) or self.uvs.shape != (count, 2):
            raise ValueError("positions, normals and uvs must be (N,3), (N,3) and (N,2)")
        if self.indices.ndim != 2 or self.indices.shape[1] != 3:
            raise ValueError("indices must be (M, 3)")
        if not isinstance(self.uv_sets, tuple) or any(np.shape(uv) != (count, 2) for uv in self.uv_sets):
            raise ValueError("uv_sets must be a tuple of (N,2) arrays")
        if self.colors is not None and np.shape(self.colors) != (count, 4):
            raise ValueError("colors must be (N,4)")
        if self.tangents is not None and np.shape(self.tangents) != (count, 4):
            raise ValueError("tangents must be (N,4)")

    @property
    def bounds(self) -> np.ndarray:
        """2 x 3 array: minimum and maximum corner."""
        return np.stack([self.positions.min(axis=0), self.positions.max(axis=0)])

    def transformed(self, matrix: np.ndarray) -> SurfaceMesh:
        """A copy moved by a 4x4 affine ``matrix`` (normals by its inverse transpose, tangents by
        its linear part; colours and UVs as they are).

        A mirroring matrix (negative determinant) negates the tangents' w: the bitangent, dP/dv,
        moves with the matrix like any direction, but ``cross(normal, tangent)`` of the moved
        vectors turns round (cross(M a, M b) = det(M) M^-T cross(a, b)), so w must flip for
        ``w * cross(normal, tangent)`` to keep pointing along dP/dv."""
        linear = matrix[:3, :3].astype(np.float64)
        positions = self.positions @ linear.T + matrix[:3, 3]
        normals = self.normals @ np.linalg.inv(linear)
        normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
        mirrored = np.linalg.det(linear) < 0
        indices = self.indices[:, ::-1] if mirrored else self.indices
        tangents = None
        if self.tangents is not None:
            directions = self.tangents[:, :3].astype(np.float64) @ linear.T
            directions /= np.maximum(np.linalg.norm(directions, axis=1, keepdims=True), 1e-12)
            signs = -self.tangents[:, 3:] if mirrored else self.tangents[:, 3:]
            tangents = np.hstack([directions, signs]).astype(np.float32)
        return SurfaceMesh(
            positions.astype(np.float32),
            normals.astype(np.float32),
            self.uvs,
            np.ascontiguousarray(indices),
            self.name,
            self.uv_sets,
            self.colors,
            tangents,
        )


def vertex_normals(positions: np.ndarray, indices: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals; a vertex touching only degenerate faces gets +Z."""
    corners = positions[indices].astype(np.float64)
    face_normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    normals = np.zeros((len(positions), 3))
    for k in range(3):
        np.add.at(normals, indices[:, k], face_normals)
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    normals = np.where(length > 1e-20, normals / np.maximum(length, 1e-30), [0.0, 0.0, 1.0])
    return normals.astype(np.float32)


def surface_mesh(
    positions: np.ndarray,
    indices: np.ndarray,
    uvs: np.ndarray,
    normals: np.ndarray | None = None,
    name: str = "mesh",
    *,
    uv_sets: Sequence[np.ndarray] = (),
    colors: np.ndarray | None = None,
    tangents: np.ndarray | None = None,
) -> SurfaceMesh:
    """Build a checked :class:`SurfaceMesh` from arrays (UVs in glTF convention). ``colors``
    may be RGB (alpha 1 is added) or RGBA; ``tangents`` are made unit with a w of +-1
    (:func:`unit_tangents`)."""
    positions = np.ascontiguousarray(positions, np.float32)
    indices = np.ascontiguousarray(indices, np.uint32).reshape(-1, 3)
    uvs = np.ascontiguousarray(uvs, np.float32)
    if normals is None:
        normals = vertex_normals(positions, indices)
    else:
        normals = np.asarray(normals, np.float64)
        length = np.linalg.norm(normals, axis=1, keepdims=True)
        normals = np.where(length > 1e-12, normals / np.maximum(length, 1e-30), 0.0)
        bad = length[:, 0] <= 1e-12
        if bad.any():
            normals[bad] = vertex_normals(positions, indices)[bad]
        normals = normals.astype(np.float32)
    if colors is not None:
        colors = np.asarray(colors, np.float32)
        if colors.ndim == 2 and colors.shape[1] == 3:
            colors = np.hstack([colors, np.ones((len(colors), 1), np.float32)])
        colors = np.ascontiguousarray(colors)
    return SurfaceMesh(
        positions,
        normals,
        uvs,
        indices,
        name,
        tuple(np.ascontiguousarray(uv, np.float32) for uv in uv_sets),
        colors,
        None if tangents is None else unit_tangents(tangents, normals),
    )


def unit_tangents(tangents: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """glTF TANGENTs (N, 4) made exact: xyz unit, w the sign of the given w (+1 where it is 0).
    A zero xyz, which gives no direction, becomes a unit vector perpendicular to the vertex's
    normal. Non-finite values are refused (ValueError): readers check them first."""
    tangents = np.asarray(tangents, np.float64)
    if tangents.ndim != 2 or tangents.shape[1] != 4:
        raise ValueError("tangents must be (N,4)")
    if not np.isfinite(tangents).all():
        raise ValueError("tangents must be finite")
    directions = tangents[:, :3]
    length = np.linalg.norm(directions, axis=1, keepdims=True)
    directions = directions / np.maximum(length, 1e-30)
    degenerate = length[:, 0] <= 1e-12
    if degenerate.any():
        normal = np.asarray(normals, np.float64)[degenerate]
        # Cross with the axis least along the normal: never parallel to it.
        axis = np.eye(3)[np.argmin(np.abs(normal), axis=1)]
        fallback = np.cross(normal, axis)
        directions[degenerate] = fallback / np.maximum(np.linalg.norm(fallback, axis=1, keepdims=True), 1e-30)
    signs = np.where(tangents[:, 3:] < 0, -1.0, 1.0)
    return np.ascontiguousarray(np.hstack([directions, signs]), np.float32)


def load_mesh(path: str | os.PathLike[str]) -> list[SurfaceMesh]:
    """Read a .glb, .gltf or .obj file with TEXCOORD_0 into world-space meshes (one per node).
    A glTF with Draco or meshopt compression is read by extrutool's checked reader, which
    decodes it within the input limits (trimesh reads no meshopt, and Draco unchecked)."""
    import trimesh

    p = readable_file(path)
    suffix = p.suffix.lower()
    if suffix not in MESH_SUFFIXES:
        raise UsageError(f"unsupported mesh type {suffix or '(none)'}: use one of {', '.join(MESH_SUFFIXES)}", p)
    if suffix != ".obj" and (decoded := _compressed_gltf_meshes(p)) is not None:
        return decoded
    scene = load_trimesh_scene(p)
    meshes: list[SurfaceMesh] = []
    for node in scene.graph.nodes_geometry:
        matrix, geometry_name = scene.graph[node]
        geometry = scene.geometry[geometry_name]
        if not isinstance(geometry, trimesh.Trimesh) or len(geometry.faces) == 0:
            continue
        meshes.append(_from_trimesh(geometry, np.asarray(matrix, np.float64), str(node), p))
    if not meshes:
        raise InputError("mesh has no triangles", p)
    return meshes


def _compressed_gltf_meshes(path: Path) -> list[SurfaceMesh] | None:
    """A compressed glTF's triangle primitives in world space, as :func:`load_mesh` gives them
    (one per primitive of each node, TEXCOORD_0 required); None for an uncompressed one."""
    from extrutool.gltf.checks import check_triangle_budget  # they import this module
    from extrutool.gltf.compression import uses_compression
    from extrutool.gltf.constants import TRIANGLE_MODES
    from extrutool.gltf.nodes import primitive_mesh, scene_nodes
    from extrutool.gltf.reader import GltfReader, read_gltf_file

    gltf, blob = read_gltf_file(path)
    if not uses_compression(gltf):
        return None
    reader = GltfReader(gltf, path, blob)
    placed = [
        (node.mesh, reader.item(gltf.meshes, node.mesh, "mesh"), matrix)
        for _, node, matrix in scene_nodes(reader)
        if node.mesh is not None
    ]
    check_triangle_budget(reader, [primitive for _, mesh, _ in placed for primitive in mesh.primitives])
    meshes = []
    for mesh_index, mesh, matrix in placed:
        for number, primitive in enumerate(mesh.primitives):
            if primitive.mode not in TRIANGLE_MODES:
                continue
            name = f"{mesh.name or mesh_index}/{number}"
            if primitive.attributes is None or primitive.attributes.TEXCOORD_0 is None:
                raise InputError(f"mesh {name!r} has no texture coordinates (TEXCOORD_0); unwrap it first", path)
            meshes.append(primitive_mesh(reader, primitive, None, name).transformed(matrix))
    if not meshes:
        raise InputError("mesh has no triangles", path)
    return meshes


def load_trimesh_scene(path: Path) -> trimesh.Scene:
    """``path`` (a checked, readable file) read by trimesh as a scene, without processing; any
    failure becomes one :class:`InputError` naming the file.

    An OBJ (and the MTL files it names) is decoded here, not by trimesh: trimesh tries UTF-8 and
    then imports charset_normalizer, which nothing declares, to guess again, so a non-UTF-8 file
    gave a different result (or an import error) depending on what else was installed."""
    import trimesh

    suffix = path.suffix.lower()
    if suffix in _TEXT_MESH_SUFFIXES and (kind := misnamed(path, ())):
        raise InputError(f"not a readable {suffix[1:]} mesh{kind}", path)  # a PNG read as OBJ has no faces
    ascii_stl = check_mesh_file_counts(path, suffix)
    try:
        if suffix == ".obj":
            scene = trimesh.load(
                io.StringIO(decode_mesh_text(path.read_bytes())),
                file_type="obj",
                resolver=_decoding_resolver(path),  # the MTL files, relative to the OBJ's folder
                force="scene",
                process=False,
            )
        elif ascii_stl:
            # Decoded here, as an OBJ is: trimesh would import charset_normalizer to guess a
            # non-UTF-8 file's encoding (an import error where it is not installed).
            text = decode_mesh_text(path.read_bytes()).encode("utf-8")
            scene = trimesh.load(io.BytesIO(text), file_type="stl", force="scene", process=False)
        else:
            scene = trimesh.load(str(path), force="scene", process=False)
    except Exception as error:  # trimesh raises many types for malformed files
        reason = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        raise refusal_or_internal(error, f"not a readable {suffix[1:]} mesh ({reason[:200]})", path) from None
    return scene


#: What trimesh's parsers take, measured with trimesh 5.2 (peak resident memory of a load):
#: bytes per OBJ line of each kind, per PLY or STL element, and per byte of the file (read,
#: decoded and split). The estimate is on the high side, by up to about a third.
_OBJ_LINE_BYTES = {b"v": 250, b"vt": 250, b"vn": 250, b"f": 350}
_ELEMENT_BYTES = 200
_FILE_BYTE_COST = {".obj": 4, ".ply": 2, ".stl": 2}
_SCAN_CHUNK = 16 << 20
_STL_TEXT_HEAD = 1024  # where an ASCII STL's "solid" must be


def check_mesh_file_counts(path: Path, suffix: str) -> bool:
    """Refuse an OBJ, PLY or STL file whose own counts (OBJ lines, PLY header elements, STL
    triangles) are over the triangle limit, lie about the file's length, or would make trimesh's
    parse take more memory than the limit allows, before trimesh builds any array. Returns
    whether the file is an ASCII STL (which trimesh is then given as decoded text)."""
    size = path.stat().st_size
    if suffix == ".obj":
        counts = _obj_line_counts(path)
        faces = counts[b"f"]
        estimate = sum(_OBJ_LINE_BYTES[kind] * count for kind, count in counts.items())
        what = f"{counts[b'v']:,} vertex and {faces:,} face lines"
        ascii_stl = False
    elif suffix == ".ply":
        vertices, faces = _ply_counts(path, size)
        estimate, what, ascii_stl = (
            _ELEMENT_BYTES * (vertices + faces),
            f"{vertices:,} vertices and {faces:,} faces",
            False,
        )
    elif suffix == ".stl":
        faces, ascii_stl = _stl_triangles(path, size)
        estimate, what = _ELEMENT_BYTES * faces, f"{faces:,} triangles"
    else:
        return False
    allowed = limits.current()
    if faces > allowed.triangles:  # each face is at least one triangle
        raise InputError(
            f"mesh declares {faces:,} faces, over the limit of {allowed.triangles:,} triangles "
            "(raise it with --max-triangles)",
            path,
        )
    estimate += _FILE_BYTE_COST[suffix] * size
    if estimate > allowed.mesh_parse_bytes:
        raise InputError(
            f"mesh of {what} would take about {limits.mebibytes(estimate)} to parse, over the limit of "
            f"{limits.mebibytes(allowed.mesh_parse_bytes)} (raise it with --max-mesh-parse-mb)",
            path,
        )
    return ascii_stl


def _obj_line_counts(path: Path) -> dict[bytes, int]:
    """How many lines of each kind that costs trimesh memory (v, vt, vn, f) an OBJ holds, by a
    scan of its bytes in chunks (a refusal costs no more memory than a chunk)."""
    patterns = [(kind, b"\n" + kind + gap) for kind in _OBJ_LINE_BYTES for gap in (b" ", b"\t")]
    counts = dict.fromkeys(_OBJ_LINE_BYTES, 0)
    pending = b"\n"  # the first line starts as if after a newline
    with path.open("rb") as stream:
        while True:
            chunk = stream.read(_SCAN_CHUNK)
            window = pending + chunk
            # Only whole lines are counted: a pattern holds one newline, at its start, so none
            # that starts before the window's last newline runs past it.
            last = window.rfind(b"\n") if chunk else len(window)
            if last <= 0:  # no line ends in this chunk: only its start can begin a pattern
                pending = window[:8]
                continue
            for kind, pattern in patterns:
                counts[kind] += window.count(pattern, 0, last)
            if not chunk:
                return counts
            pending = window[last:]


#: PLY's scalar types and their sizes in a binary file.
_PLY_SIZES = {
    **dict.fromkeys(("char", "uchar", "int8", "uint8"), 1),
    **dict.fromkeys(("short", "ushort", "int16", "uint16"), 2),
    **dict.fromkeys(("int", "uint", "float", "int32", "uint32", "float32"), 4),
    **dict.fromkeys(("double", "float64"), 8),
}


def _ply_counts(path: Path, size: int) -> tuple[int, int]:
    """A PLY file's declared vertex and face counts, checked against what its length can hold
    (each row at least its fixed-size properties, or two bytes of text). A header extrutool
    cannot follow is left for trimesh to refuse: (0, 0)."""
    with path.open("rb") as stream:
        head = stream.read(1 << 16)
    end = head.find(b"end_header")
    newline = head.find(b"\n", end)
    if not head.startswith(b"ply") or end < 0 or newline < 0:
        return 0, 0
    body = size - (newline + 1)
    binary, elements, current = False, [], None
    for line in head[:end].decode("latin-1").splitlines():
        words = line.split()
        if len(words) >= 2 and words[0] == "format":
            binary = words[1].startswith("binary")
        elif len(words) >= 3 and words[0] == "element":
            try:
                current = [words[1], int(words[2]), 0]
            except ValueError:
                return 0, 0
            elements.append(current)
        elif len(words) >= 3 and words[0] == "property" and current is not None:
            # a list's row holds at least its count; a scalar its size
            current[2] += _PLY_SIZES.get(words[2] if words[1] == "list" else words[1], 1)
    declared = {name: count for name, count, _ in elements}
    least = sum(count * (row if binary else 2) for _, count, row in elements)
    if any(count < 0 for count in declared.values()) or least > body:
        listed = ", ".join(f"{count:,} {name!r} elements" for name, count, _ in elements)
        raise InputError(f"PLY header declares {listed}, more than its {body:,} bytes of data can hold", path)
    return declared.get("vertex", 0), declared.get("face", 0)


def _stl_triangles(path: Path, size: int) -> tuple[int, bool]:
    """An STL file's triangle count (a binary file's header, or an ASCII file's facets) and
    whether it is ASCII. A file that is neither (a binary header that does not match the file's
    length, and no ``solid`` at its start) is refused saying so."""
    with path.open("rb") as stream:
        head = stream.read(_STL_TEXT_HEAD)
    if len(head) >= 84 and 84 + 50 * int.from_bytes(head[80:84], "little") == size:
        return int.from_bytes(head[80:84], "little"), False
    # trimesh takes a file holding "solid" near its start as text (a byte-order mark or a comment
    # line may come first), in any case, as writers spell it both ways.
    if b"solid" in head.lower():
        facets, carried = 0, b""
        with path.open("rb") as stream:
            while chunk := stream.read(_SCAN_CHUNK):
                window = carried + chunk.lower()
                facets += window.count(b"endfacet")
                carried = window[-7:]  # "endfacet" less one byte: a match split over two chunks
        return facets, True
    declared = int.from_bytes(head[80:84], "little") if len(head) >= 84 else 0
    raise InputError(
        f"not a readable stl mesh: not ASCII (no 'solid' near its start), and not binary (its header "
        f"declares {declared:,} triangles, {84 + 50 * declared:,} bytes, but the file is {size:,})",
        path,
    )


def decode_mesh_text(data: bytes) -> str:
    """The text of an OBJ or MTL file: UTF-8 (a byte-order mark dropped), else latin-1. Latin-1
    maps every byte, so this never fails, and OBJ's keywords and numbers are ASCII, which it
    keeps; only names and comments in another encoding come out as other characters."""
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError:
        return data.decode("latin-1")


def _decoding_resolver(path: Path) -> trimesh.resolvers.FilePathResolver:
    """trimesh's resolver for files beside ``path`` (nothing outside its folder), giving MTL
    files as text decoded by :func:`decode_mesh_text` and everything else (textures) as bytes."""
    import trimesh

    class DecodingResolver(trimesh.resolvers.FilePathResolver):
        def get(self, name: str) -> bytes | str:
            data = super().get(name)
            if isinstance(data, bytes) and name.strip().lower().endswith(".mtl"):
                return decode_mesh_text(data)
            return data

    return DecodingResolver(str(path))


def checked_arrays(geometry: object, name: str, origin: Path) -> tuple[np.ndarray, np.ndarray]:
    """A trimesh geometry's vertices (float64) and faces (int64), checked: finite, in range."""
    vertices = np.asarray(geometry.vertices, np.float64)
    faces = np.asarray(geometry.faces, np.int64)
    if vertices.ndim != 2 or vertices.shape[1] != 3:  # an OBJ "v" line with two numbers
        raise InputError(f"mesh {name!r} has vertices without 3 coordinates", origin)
    if faces.ndim != 2 or faces.shape[1] != 3:
        raise InputError(f"mesh {name!r} has faces that are not triangles", origin)
    if not np.isfinite(vertices).all():
        raise InputError(f"mesh {name!r} has NaN or infinite vertex positions", origin)
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise InputError(f"mesh {name!r} has face indices outside its {len(vertices)} vertices", origin)
    return vertices, faces


def given_normals(geometry: object, count: int, name: str, origin: Path) -> np.ndarray | None:
    """The vertex normals a file gave (None when it gave none), checked: one finite 3-vector
    per vertex. A malformed "vn" line can leave trimesh with fewer, or with other shapes."""
    if not ("vertex_normals" in geometry._cache or getattr(geometry, "_vertex_normals_given", False)):
        return None
    try:
        normals = np.asarray(geometry.vertex_normals, np.float64)
    except (ValueError, TypeError, IndexError):
        normals = np.empty((0,))
    if normals.shape != (count, 3) or not np.isfinite(normals).all():
        raise InputError(f"mesh {name!r} has normals that do not fit its {count} vertices", origin)
    return normals


def _from_trimesh(geometry: object, matrix: np.ndarray, name: str, origin: Path) -> SurfaceMesh:
    vertices, faces = checked_arrays(geometry, name, origin)
    uv = getattr(geometry.visual, "uv", None)
    if uv is None or len(uv) != len(vertices):
        raise InputError(f"mesh {name!r} has no texture coordinates (TEXCOORD_0); unwrap it first", origin)
    uv = np.asarray(uv, np.float64)
    if uv.ndim != 2 or uv.shape[1] < 2:  # an OBJ "vt" line with one number
        raise InputError(f"mesh {name!r} has texture coordinates with fewer than 2 components", origin)
    if not np.isfinite(uv).all():
        raise InputError(f"mesh {name!r} has NaN or infinite texture coordinates", origin)
    # trimesh stores UVs with OBJ's bottom-left origin for every format; glTF's is top-left.
    uv_gltf = np.column_stack([uv[:, 0], 1.0 - uv[:, 1]])
    mesh = surface_mesh(vertices, faces, uv_gltf, given_normals(geometry, len(vertices), name, origin), name)
    if np.allclose(matrix, np.eye(4)):
        return mesh
    if not np.isfinite(matrix).all() or abs(np.linalg.det(matrix[:3, :3])) < 1e-30:
        raise InputError(f"mesh {name!r} has a singular or non-finite node transform", origin)
    return mesh.transformed(matrix)
