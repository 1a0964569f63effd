"""Compressed geometry, decoded on read: ``KHR_draco_mesh_compression`` primitives (through
DracoPy, Google's Draco decoder) and ``EXT_meshopt_compression`` / ``KHR_meshopt_compression``
buffer views (through meshopt, meshoptimizer's own C++ decoder).

Both decoders are native code fed untrusted bytes, so nothing reaches them unchecked. Before a
byte is decoded:

- everything the JSON declares must agree: a meshopt view's ``count`` times ``byteStride`` is
  its bufferView's length, a Draco primitive's accessors hold one count of vertices and a count
  of indices divisible by three, and the compressed bytes lie inside their buffer;
- the asset's decoded total, from those declarations, is within the file-size limit (what an
  uncompressed asset may hold), and the triangle budget has been checked by the caller;
- a Draco stream's own header (its face count, and its vertex count where it states one) must
  match the accessors, since the decoder sizes its tables from the header, not from the JSON.

After decoding, what came out must be what was declared (the face and vertex counts, each
attribute's width and component type); a truncated or lying stream is one :class:`InputError`
naming the primitive or bufferView, and an exception of a decoder never escapes as one of its
own. Decoded data is kept by the :class:`~extrutool.gltf.reader.GltfReader`, which serves it as
any accessor's. :func:`decompressed` rewrites a whole asset plain, for ``apply`` and ``unwrap``,
which write what they decoded uncompressed.
"""

from __future__ import annotations

import warnings
from typing import TYPE_CHECKING

import numpy as np
import pygltflib

from extrutool.core import limits
from extrutool.core.errors import ExtrutoolWarning, InputError, refusal_or_internal
from extrutool.gltf.constants import (
    ACCESSOR_WIDTHS,
    ARRAY_BUFFER,
    COMPONENT_DTYPES,
    COMPRESSION_EXTENSIONS,
    DRACO_MESH_COMPRESSION,
    ELEMENT_ARRAY_BUFFER,
    EXT_MESHOPT_COMPRESSION,
    KHR_MESHOPT_COMPRESSION,
    TRIANGLE_MODES,
    VIEW_FREE_EXTENSIONS,
)

if TYPE_CHECKING:
    from extrutool.gltf.reader import GltfReader

MESHOPT_EXTENSIONS = (EXT_MESHOPT_COMPRESSION, KHR_MESHOPT_COMPRESSION)
_MESHOPT_MODES = ("ATTRIBUTES", "TRIANGLES", "INDICES")
#: The filters each meshopt extension defines (KHR's adds COLOR, with codec version 1, which
#: meshoptimizer's decoder reads from the stream's own header).
_MESHOPT_FILTERS = {
    EXT_MESHOPT_COMPRESSION: ("NONE", "OCTAHEDRAL", "QUATERNION", "EXPONENTIAL"),
    KHR_MESHOPT_COMPRESSION: ("NONE", "OCTAHEDRAL", "QUATERNION", "EXPONENTIAL", "COLOR"),
}
#: With only these in use (the compression ones included), :func:`decompressed` may drop the
#: Draco streams' views and renumber the rest.
_VIEW_FREE_EXTENSIONS = VIEW_FREE_EXTENSIONS | {DRACO_MESH_COMPRESSION, *MESHOPT_EXTENSIONS}


def _is_count(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0


# --- meshopt ----------------------------------------------------------------------------------


def meshopt_extension(holder: object) -> tuple[str, object] | None:
    """(extension name, its JSON) when a bufferView or buffer carries a meshopt extension."""
    extensions = getattr(holder, "extensions", None)
    if not isinstance(extensions, dict):
        return None
    for name in MESHOPT_EXTENSIONS:
        if name in extensions:
            return name, extensions[name]
    return None


def is_fallback_buffer(buffer: pygltflib.Buffer) -> bool:
    """Whether a buffer is meshopt's placeholder for uncompressed data it does not hold."""
    found = meshopt_extension(buffer)
    return found is not None and isinstance(found[1], dict) and found[1].get("fallback") is True


def _meshopt_layout(reader: GltfReader, index: int, view: pygltflib.BufferView, name: str, spec: object) -> dict:
    """The extension's fields, checked against its rules and against the bufferView."""
    what = f"bufferView {index}: {name}"
    if not isinstance(spec, dict):
        raise reader.fail(f"{what} must be an object")
    layout = {"byteOffset": 0, "filter": "NONE", **spec}
    for key in ("buffer", "byteOffset", "byteLength", "byteStride", "count"):
        if not _is_count(layout.get(key)):
            raise reader.fail(f"{what}.{key} must be a non-negative integer, not {layout.get(key)!r}")
    mode, kind, stride, count = layout.get("mode"), layout["filter"], layout["byteStride"], layout["count"]
    if mode not in _MESHOPT_MODES:
        raise reader.fail(f"{what}.mode must be one of {', '.join(_MESHOPT_MODES)}, not {mode!r}")
    if kind not in _MESHOPT_FILTERS[name]:
        raise reader.fail(f"{what}.filter must be one of {', '.join(_MESHOPT_FILTERS[name])}, not {kind!r}")
    problem = None
    if mode == "ATTRIBUTES" and (stride % 4 or not 4 <= stride <= 256):
        problem = f"byteStride {stride} must be a multiple of 4 from 4 to 256 for ATTRIBUTES"
    elif mode != "ATTRIBUTES" and (stride not in (2, 4) or kind != "NONE"):
        problem = f"{mode} needs a byteStride of 2 or 4 and no filter"
    elif mode == "TRIANGLES" and count % 3:
        problem = f"TRIANGLES needs a count divisible by 3, not {count}"
    elif (kind in ("OCTAHEDRAL", "COLOR") and stride not in (4, 8)) or (kind == "QUATERNION" and stride != 8):
        problem = f"the {kind} filter cannot have a byteStride of {stride}"
    elif view.byteLength != count * stride:
        problem = (
            f"declares {count} elements of {stride} bytes ({count * stride} bytes), but the bufferView "
            f"holds {view.byteLength}"
        )
    if problem:
        raise reader.fail(f"{what} {problem}")
    return layout


def decode_meshopt_view(reader: GltfReader, index: int, view: pygltflib.BufferView) -> bytes:
    """The decoded bytes of a meshopt-compressed bufferView: exactly ``byteLength`` of them."""
    name, spec = meshopt_extension(view)
    layout = _meshopt_layout(reader, index, view, name, spec)
    check_decoded_size(reader)
    if is_fallback_buffer(reader.item(reader.gltf.buffers, layout["buffer"], "buffer")):
        raise reader.fail(
            f"bufferView {index}: {name} reads its data from buffer {layout['buffer']}, a fallback that holds none"
        )
    source = reader.buffer(layout["buffer"])
    start, length = layout["byteOffset"], layout["byteLength"]
    if start + length > len(source):
        raise reader.fail(
            f"bufferView {index}: {name} data ({length} bytes at {start}) runs past the end of buffer "
            f"{layout['buffer']} ({len(source)} bytes): the file is truncated"
        )
    meshopt = _import("meshopt", name)
    try:
        decoded = meshopt.decode_gltf_buffer(
            bytes(source[start : start + length]),
            layout["count"],
            layout["byteStride"],
            layout["mode"],
            layout["filter"],
        )
        data = np.ascontiguousarray(decoded).tobytes()
    except Exception as error:  # a native decoder's failure, whatever its type: the data is bad
        message = f"bufferView {index}: {name} data does not decode ({_reason(error)})"
        raise refusal_or_internal(error, message, reader.origin) from None
    if len(data) != view.byteLength:
        raise reader.fail(f"bufferView {index}: {name} data decodes to {len(data)} bytes, not {view.byteLength}")
    return data


# --- Draco ------------------------------------------------------------------------------------


def draco_extension(primitive: pygltflib.Primitive) -> object | None:
    """The primitive's KHR_draco_mesh_compression JSON, or None."""
    extensions = getattr(primitive, "extensions", None)
    return extensions.get(DRACO_MESH_COMPRESSION) if isinstance(extensions, dict) else None


def _draco_layout(reader: GltfReader, primitive: pygltflib.Primitive, name: str) -> tuple[int, dict[str, int]]:
    """The Draco extension's bufferView and its attributes (semantic -> Draco attribute id), checked."""
    spec = draco_extension(primitive)
    what = f"primitive {name}: {DRACO_MESH_COMPRESSION}"
    if (
        not isinstance(spec, dict)
        or not _is_count(spec.get("bufferView"))
        or not isinstance(spec.get("attributes"), dict)
    ):
        raise reader.fail(f"{what} must name a bufferView and an attributes object")
    attributes = spec["attributes"]
    for semantic, ident in attributes.items():
        if not _is_count(ident):
            raise reader.fail(f"{what}: attribute {semantic} must be a Draco attribute id, not {ident!r}")
        if getattr(primitive.attributes, semantic, None) is None:
            raise reader.fail(f"{what} compresses {semantic}, which the primitive's attributes do not name")
    if "POSITION" not in attributes:
        raise reader.fail(f"{what} does not compress POSITION")
    if primitive.mode not in TRIANGLE_MODES:
        raise reader.fail(f"{what}: only triangle lists are read, not mode {primitive.mode}")
    if primitive.indices is None:
        raise reader.fail(f"{what}: a compressed triangle mesh must have indices")
    return spec["bufferView"], attributes


def decode_draco(reader: GltfReader, primitive: pygltflib.Primitive, name: str) -> None:
    """Decode a Draco primitive's indices and compressed attributes into the reader, which then
    serves them as those accessors' values. Nothing happens for a primitive without Draco."""
    if draco_extension(primitive) is None:
        return
    view_index, attributes = _draco_layout(reader, primitive, name)
    targets = {semantic: getattr(primitive.attributes, semantic) for semantic in attributes}
    if all(accessor in reader.decoded_accessors for accessor in (*targets.values(), primitive.indices)):
        return  # decoded already (a mesh drawn by several nodes)
    accessors = {semantic: reader.item(reader.gltf.accessors, index, "accessor") for semantic, index in targets.items()}
    indices = reader.item(reader.gltf.accessors, primitive.indices, "accessor")
    if not all(_is_count(accessor.count) for accessor in (*accessors.values(), indices)):
        raise reader.fail(f"primitive {name}: its Draco accessors must each declare a count")
    counts = {accessor.count for accessor in accessors.values()}
    if len(counts) != 1 or indices.count % 3:
        raise reader.fail(
            f"primitive {name}: its Draco accessors declare {sorted(counts)} vertices and {indices.count} indices; "
            "they need one vertex count and whole triangles"
        )
    (vertices,) = counts
    check_decoded_size(reader)
    data, _ = reader.view_bytes(view_index)
    stream = bytes(data)
    header = _draco_header(stream)
    if isinstance(header, str):
        raise reader.fail(f"primitive {name}: Draco data in bufferView {view_index} {header}")
    faces, points = header
    if faces * 3 != indices.count or (points is not None and points != vertices):
        stated = f"{faces} triangles" + ("" if points is None else f" of {points} vertices")
        raise reader.fail(
            f"primitive {name}: Draco data in bufferView {view_index} holds {stated}, but its accessors declare "
            f"{indices.count // 3} triangles of {vertices} vertices"
        )
    draco = _import("DracoPy", DRACO_MESH_COMPRESSION)
    try:
        mesh = draco.decode(stream)
        triangles = None if getattr(mesh, "faces", None) is None else np.asarray(mesh.faces)
        decoded = {int(entry["unique_id"]): np.asarray(entry["data"]) for entry in mesh.attributes}
    except Exception as error:  # a native decoder's failure, whatever its type: the data is bad
        # DracoPy reports every failure as "not draco encoded"; only other errors say more.
        detail = "" if type(error).__name__ == "FileTypeException" else f" ({_reason(error)})"
        message = (
            f"primitive {name}: Draco data in bufferView {view_index} does not decode{detail}: "
            "it is truncated or corrupt"
        )
        raise refusal_or_internal(error, message, reader.origin) from None
    if triangles is None or triangles.size != indices.count:
        raise reader.fail(
            f"primitive {name}: Draco data in bufferView {view_index} decodes to "
            f"{0 if triangles is None else triangles.size // 3} triangles, but indices accessor "
            f"{primitive.indices} declares {indices.count // 3}"
        )
    values: dict[int, np.ndarray] = {}
    for semantic, ident in attributes.items():
        accessor = accessors[semantic]
        if ident not in decoded:
            raise reader.fail(f"primitive {name}: Draco data has no attribute {ident} for {semantic}")
        values[targets[semantic]] = _accessor_values(reader, decoded[ident], accessor, vertices, name, semantic)
    values[primitive.indices] = _accessor_values(
        reader, triangles.reshape(-1, 1), indices, indices.count, name, "indices"
    )
    if int(triangles.max(initial=0)) >= vertices:
        raise reader.fail(f"primitive {name}: Draco data has indices outside its {vertices} vertices")
    reader.decoded_accessors.update(values)


def _accessor_values(
    reader: GltfReader, values: np.ndarray, accessor: pygltflib.Accessor, count: int, name: str, semantic: str
) -> np.ndarray:
    """Decoded values as the accessor stores them: (count, width) of its component type."""
    dtype = COMPONENT_DTYPES.get(accessor.componentType)
    width = ACCESSOR_WIDTHS.get(accessor.type)
    if dtype is None or width is None:
        raise reader.fail(f"primitive {name}: {semantic} accessor has type {accessor.type} of {accessor.componentType}")
    if values.size != count * width or (values.ndim == 2 and len(values) != count):
        shape = "x".join(str(n) for n in values.shape)
        raise reader.fail(
            f"primitive {name}: Draco {semantic} decodes to {shape} values, but its accessor declares "
            f"{count} {accessor.type}"
        )
    values = values.reshape(count, width)
    target = np.dtype(dtype)
    if values.dtype == target:
        return values
    if np.issubdtype(values.dtype, np.integer) and np.issubdtype(target, np.integer):
        bounds = np.iinfo(target)
        if values.size and (values.min() < bounds.min or values.max() > bounds.max):
            raise reader.fail(f"primitive {name}: Draco {semantic} values do not fit its accessor's {target.name}")
    elif not np.issubdtype(target, np.floating):
        raise reader.fail(
            f"primitive {name}: Draco {semantic} decodes to {values.dtype.name} values, but its accessor "
            f"holds {target.name}"
        )
    return values.astype(target)


def _varint(data: bytes, at: int) -> tuple[int, int]:
    """Draco's unsigned LEB128 (at most 5 bytes for 32 bits): (value, next position)."""
    value = 0
    for shift in range(5):
        if at >= len(data):
            raise IndexError
        byte = data[at]
        at += 1
        value |= (byte & 0x7F) << (7 * shift)
        if not byte & 0x80:
            return value, at
    raise ValueError


def _draco_header(data: bytes) -> tuple[int, int | None] | str:
    """(triangles, vertices) as a Draco mesh stream's header states them (vertices only where the
    sequential coding states them; edgebreaker's follow from its traversal), or what is wrong.
    The decoder sizes its tables from these numbers, so they are checked before it runs."""

    def u32(at: int) -> tuple[int, int]:
        if at + 4 > len(data):
            raise IndexError
        return int.from_bytes(data[at : at + 4], "little"), at + 4

    if data[:5] != b"DRACO"[: len(data)] or not data:
        return "is not a Draco stream"
    if len(data) < 11:
        return "ends inside its header: it is truncated"
    major, minor, geometry, method = data[5], data[6], data[7], data[8]
    version = (major, minor)
    if geometry != 1:  # 0 is a point cloud
        return f"is not a Draco triangle mesh (its geometry type is {geometry})"
    if not (1, 0) <= version <= (2, 2) or method not in (0, 1):
        return f"has an unknown Draco version or method ({major}.{minor}, method {method})"
    flags = int.from_bytes(data[9:11], "little")
    count = _varint if version >= (2, 0) else u32
    try:
        at = 11
        if version >= (1, 3) and flags & 0x8000:
            at = _skip_draco_metadata(data, at)
        if method == 0:  # sequential: faces, then points
            faces, at = (_varint if version >= (2, 2) else u32)(data, at)
            points, at = (_varint if version >= (2, 2) else u32)(data, at)
            return faces, points
        at += 1  # the edgebreaker traversal's kind
        if version < (2, 2):
            _, at = count(data, at)  # new vertices, a field of older streams
        _, at = count(data, at)  # encoded vertices
        faces, at = count(data, at)
        return faces, None
    except (IndexError, ValueError):
        return "ends inside its header: it is truncated or corrupt"


def _skip_draco_metadata(data: bytes, at: int) -> int:
    """The position after a Draco stream's metadata: one element per attribute (after its id),
    then the geometry's. Each element is entries and a count of named sub-elements, read depth
    first; all share one layout, so a count of those still to read is all the skip needs."""

    def element_body(at: int) -> tuple[int, int]:
        entries, at = _varint(data, at)
        for _ in range(entries):
            at += 1 + data[at]  # the entry's name
            size, at = _varint(data, at)
            at += size
        children, at = _varint(data, at)
        if children > len(data) - at:
            raise ValueError
        return at, children

    def element(at: int) -> int:
        at, pending = element_body(at)
        while pending:
            at += 1 + data[at]  # a sub-element's name
            at, children = element_body(at)
            pending += children - 1
        return at

    attributes, at = _varint(data, at)
    for _ in range(attributes):
        _, at = _varint(data, at)  # the attribute's unique id
        at = element(at)
    at = element(at)
    if at > len(data):
        raise IndexError
    return at


# --- The whole asset --------------------------------------------------------------------------


def _declared_bytes(accessor: pygltflib.Accessor) -> int:
    dtype = COMPONENT_DTYPES.get(accessor.componentType, np.float32)
    return (accessor.count or 0) * ACCESSOR_WIDTHS.get(accessor.type, 16) * np.dtype(dtype).itemsize


def check_decoded_size(reader: GltfReader) -> None:
    """Refuse, once per asset and before anything is decoded, compressed data that would decode
    to more than an uncompressed file may hold (the file-size limit), from what the JSON
    declares: each meshopt bufferView's length, and each Draco primitive's accessors."""
    if reader.compressed_size_checked:
        return
    gltf = reader.gltf
    total = sum(view.byteLength or 0 for view in gltf.bufferViews or [] if meshopt_extension(view) is not None)
    counted: set[int] = set()
    for mesh in gltf.meshes or []:
        for primitive in mesh.primitives or []:
            spec = draco_extension(primitive)
            if not isinstance(spec, dict) or not isinstance(spec.get("attributes"), dict):
                continue
            named = [getattr(primitive.attributes, semantic, None) for semantic in spec["attributes"]]
            for index in [*named, primitive.indices]:
                if _is_count(index) and index < len(gltf.accessors or []) and index not in counted:
                    counted.add(index)
                    total += _declared_bytes(gltf.accessors[index])
    allowed = limits.current().file_bytes
    if total > allowed:
        raise reader.fail(
            f"compressed geometry declares {limits.mebibytes(total)} decoded, over the limit of "
            f"{limits.mebibytes(allowed)} an uncompressed asset may hold (raise it with --max-file-mb)"
        )
    reader.compressed_size_checked = True


def uses_compression(gltf: pygltflib.GLTF2) -> bool:
    """Whether any primitive is Draco-compressed or any bufferView meshopt-compressed."""
    return any(meshopt_extension(view) is not None for view in gltf.bufferViews or []) or any(
        draco_extension(primitive) is not None for mesh in gltf.meshes or [] for primitive in mesh.primitives or []
    )


def decompressed(reader: GltfReader) -> tuple[pygltflib.GLTF2, bytes] | None:
    """The reader's asset rewritten plain, for commands that write it back (None when nothing
    in it is compressed): every bufferView, meshopt ones decoded, copied into one new buffer;
    each Draco primitive's accessors given views of their decoded values; the compression
    extensions, the Draco streams and meshopt's placeholder buffers gone; bounds recomputed
    where a lossy codec or filter made the declared ones stale. Warns once. ``reader.gltf`` is
    changed in place (and returned)."""
    gltf = reader.gltf
    if not uses_compression(gltf):
        return None
    views = gltf.bufferViews or []
    draco_views = _decode_every_draco_primitive(reader)
    meshopt_views = {index for index, view in enumerate(views) if meshopt_extension(view) is not None}
    dropped = _views_only_draco_read(gltf, draco_views, set(reader.decoded_accessors))
    # Decoded now, before anything changes: the meshopt views no check so far read (animations,
    # skins), and the stored values of accessors whose declared bounds a lossy step made stale.
    plain_data = {index: reader.view_bytes(index)[0] for index in range(len(views)) if index not in dropped}
    _check_view_overlap(reader, dropped)
    filtered = {index for index in meshopt_views if meshopt_extension(views[index])[1].get("filter", "NONE") != "NONE"}
    positions = {p.attributes.POSITION for mesh in gltf.meshes or [] for p in mesh.primitives or [] if p.attributes}
    stale = {
        index: _stored_values(reader, index)
        for index, accessor in enumerate(gltf.accessors or [])
        if (index in reader.decoded_accessors and (accessor.min is not None or index in positions))
        or (accessor.bufferView in filtered and index not in reader.decoded_accessors and accessor.min is not None)
    }

    blob = bytearray()
    plain: list[pygltflib.BufferView] = []

    def append(data: bytes | memoryview, view: pygltflib.BufferView) -> int:
        blob.extend(b"\0" * (-len(blob) % 4))
        view.buffer, view.byteOffset, view.byteLength = 0, len(blob), len(data)
        view.extensions = _without(view.extensions, MESHOPT_EXTENSIONS)
        blob.extend(data)
        plain.append(view)
        return len(plain) - 1

    number_of = {index: append(data, views[index]) for index, data in plain_data.items()}
    for accessor in gltf.accessors or []:
        if accessor.bufferView in number_of:
            accessor.bufferView = number_of[accessor.bufferView]
        if accessor.sparse is not None:
            accessor.sparse.indices.bufferView = number_of[accessor.sparse.indices.bufferView]
            accessor.sparse.values.bufferView = number_of[accessor.sparse.values.bufferView]
    for image in gltf.images or []:
        if image.bufferView is not None:
            image.bufferView = number_of[image.bufferView]
    index_accessors = {p.indices for mesh in gltf.meshes or [] for p in mesh.primitives or []}
    for index, values in sorted(reader.decoded_accessors.items()):
        data, view = _vertex_layout(values, ELEMENT_ARRAY_BUFFER if index in index_accessors else ARRAY_BUFFER)
        gltf.accessors[index].bufferView, gltf.accessors[index].byteOffset = append(data, view), None
    for index, values in stale.items():
        _set_bounds(gltf.accessors[index], values)
    for mesh in gltf.meshes or []:
        for primitive in mesh.primitives or []:
            primitive.extensions = _without(primitive.extensions, (DRACO_MESH_COMPRESSION,))
    gltf.bufferViews = plain
    gltf.buffers = [pygltflib.Buffer(byteLength=len(blob))]
    for name in ("extensionsUsed", "extensionsRequired"):
        setattr(gltf, name, [used for used in getattr(gltf, name) or [] if used not in COMPRESSION_EXTENSIONS])
    kinds = " and ".join(kind for kind, found in (("Draco", draco_views), ("meshopt", meshopt_views)) if found)
    warnings.warn(
        f"{reader.origin}: decoded {kinds}-compressed geometry; writing it uncompressed", ExtrutoolWarning, stacklevel=4
    )
    return gltf, bytes(blob)


def _decode_every_draco_primitive(reader: GltfReader) -> set[int]:
    """Decode every Draco primitive of every mesh (drawn or not); the bufferViews of their streams."""
    streams = set()
    for mesh_index, mesh in enumerate(reader.gltf.meshes or []):
        for number, primitive in enumerate(mesh.primitives or []):
            if draco_extension(primitive) is not None:
                name = f"{mesh.name or mesh_index}/{number}"
                decode_draco(reader, primitive, name)
                streams.add(_draco_layout(reader, primitive, name)[0])
    return streams


def _views_only_draco_read(gltf: pygltflib.GLTF2, streams: set[int], decoded: set[int]) -> set[int]:
    """The bufferViews only Draco needed (its streams, and the uncompressed fallbacks of the
    accessors it decoded) that nothing else refers to: dropped from the output, unless an
    extension in use might refer to a bufferView this cannot see (then all are kept)."""
    if set(gltf.extensionsUsed or []) - _VIEW_FREE_EXTENSIONS:
        return set()
    accessors = gltf.accessors or []
    fallbacks = {accessors[index].bufferView for index in decoded} - {None}
    referenced = {a.bufferView for index, a in enumerate(accessors) if index not in decoded}
    for accessor in accessors:
        if accessor.sparse is not None:
            referenced |= {accessor.sparse.indices.bufferView, accessor.sparse.values.bufferView}
    referenced |= {image.bufferView for image in gltf.images or []}
    return (streams | fallbacks) - referenced


def _vertex_layout(values: np.ndarray, target: int) -> tuple[bytes, pygltflib.BufferView]:
    """Decoded values as a new bufferView's bytes: a vertex attribute's elements padded to start
    on 4-byte boundaries, as glTF requires."""
    view = pygltflib.BufferView(target=target)
    element = values.shape[1] * values.dtype.itemsize
    if target != ARRAY_BUFFER or not element % 4:
        return np.ascontiguousarray(values).tobytes(), view
    view.byteStride = element + (-element % 4)
    padded = np.zeros((len(values), view.byteStride), np.uint8)
    padded[:, :element] = np.ascontiguousarray(values).view(np.uint8).reshape(len(values), element)
    return padded.tobytes(), view


def _without(extensions: object, names: tuple[str, ...]) -> dict | None:
    """An object's extensions less ``names`` (None when nothing is left)."""
    if not isinstance(extensions, dict):
        return extensions
    return {name: value for name, value in extensions.items() if name not in names} or None


def _stored_values(reader: GltfReader, index: int) -> np.ndarray:
    """Accessor ``index`` as stored (normalised integers left as they are)."""
    accessor = reader.gltf.accessors[index]
    normalized, accessor.normalized = accessor.normalized, False
    try:
        return reader.accessor(index, tuple(ACCESSOR_WIDTHS))
    finally:
        accessor.normalized = normalized


def _check_view_overlap(reader: GltfReader, dropped: set[int]) -> None:
    """The rule :mod:`~extrutool.gltf.document` keeps for plain assets, kept here before the copy
    (which would hide it): views may overlap, but each is copied, so the plain views may cover
    the buffers they read at most 4 times over. A meshopt view's size is its decoded one, already
    bounded by :func:`check_decoded_size`; its own buffer is a placeholder and not counted."""
    covered, buffers = 0, set()
    for index, view in enumerate(reader.gltf.bufferViews or []):
        if (found := meshopt_extension(view)) is not None:
            buffers.add(found[1]["buffer"])
        elif index not in dropped:
            covered += len(reader.view_bytes(index)[0])
            buffers.add(view.buffer)
    held = sum(len(reader.buffer(index)) for index in buffers)
    if covered > 4 * held + (1 << 20):
        raise reader.fail(f"bufferViews cover {covered:,} bytes, more than 4x their buffers' {held:,}")


def _set_bounds(accessor: pygltflib.Accessor, values: np.ndarray) -> None:
    """min and max from the values themselves: a lossy codec's output is not its input's."""
    if not len(values):
        return
    cast = float if np.issubdtype(values.dtype, np.floating) else int
    accessor.min = [cast(v) for v in values.min(axis=0)]
    accessor.max = [cast(v) for v in values.max(axis=0)]


# --- Helpers ----------------------------------------------------------------------------------


def _import(module: str, extension: str):
    """A decoder module, or one line saying how to install it (a dependency of extrutool, so
    only a broken installation lacks it)."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:
        raise InputError(
            f"decoding {extension} needs the Python package {module!r}, which is missing "
            f"(pip install {module}; it is a dependency of extrutool)"
        ) from None


def _reason(error: BaseException) -> str:
    text = str(error).strip().splitlines()
    return text[0][:160] if text else type(error).__name__
