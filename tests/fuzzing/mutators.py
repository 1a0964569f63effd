"""Structure-aware mutators: each takes a case (file name -> bytes) and a random.Random and
returns a changed case, editing at the level its reader parses, so that most of its examples
get past the format's outer checks and into the code behind them:

- PNG: one chunk's fields at a time with its CRC made right again: a tEXt/iTXt/zTXt value of a
  key the map reader parses, IHDR fields, IDAT scanlines (recompressed as valid zlib), chunk
  order and presence;
- glTF JSON: a value at a path picked from a walk of the document, the walk's paths grouped by
  what they belong to (accessors, sparse, bufferViews, images, samplers, textures, materials,
  extras.extrutool, extensions, ...) and the group picked first, so small groups are hit as
  often as large ones; plus the bytes of one bufferView (sparse indices, index data);
- GLB: the header and chunk table (lengths, types, order, padding);
- OBJ/MTL: one line's keyword or numbers (wrong counts, huge, negative and zero indices, NaN
  text) and the files the lines name;
- compressed geometry: the Draco or meshopt bytes inside their bufferView, and the
  extension's JSON.

An input that no longer parses at the mutator's level (a campaign's corpus holds such files)
gets byte edits instead. Every choice comes from ``rng``: the same seed gives the same case.
"""

from __future__ import annotations

import base64
import json
import math
import random
import struct
import zlib
from collections.abc import Callable

from ..formats import BIN_CHUNK, JSON_CHUNK, glb_bytes, glb_chunks, glb_parts, png_bytes, png_chunks
from .seeds import MAP_KEYS, Case

Mutator = Callable[[Case, random.Random], Case]


def _main(case: Case) -> tuple[str, bytes]:
    name = next(iter(case))
    return name, case[name]


def _with(case: Case, name: str, data: bytes) -> Case:
    return {**case, name: data}


def _edit_count(rng: random.Random) -> int:
    """How many edits one example gets: mostly one (so each reaches as far as one flaw lets
    it), sometimes a few together."""
    return rng.choices((1, 2, 3), weights=(85, 10, 5))[0]


# --- bytes ------------------------------------------------------------------------------------

INTERESTING_BYTES = (b"\x00", b"\xff", b"\x7f", b"\x80", b"\x00\x00\x00\x00", b"\xff\xff\xff\xff", b"\x00\x00\x00\x80")


def byte_edit(data: bytes, rng: random.Random) -> bytes:
    """One of: bit flip, byte overwrite, interesting bytes, insertion, deletion, cut, duplicated span."""
    out = bytearray(data)
    if not out:
        return bytes(rng.randbytes(rng.randint(1, 8)))
    at = rng.randrange(len(out))
    kind = rng.randrange(7)
    if kind == 0:
        out[at] ^= 1 << rng.randrange(8)
    elif kind == 1:
        out[at] = rng.randrange(256)
    elif kind == 2:
        value = rng.choice(INTERESTING_BYTES)
        out[at : at + len(value)] = value
    elif kind == 3:
        out[at:at] = rng.randbytes(rng.randint(1, 8))
    elif kind == 4:
        del out[at : at + rng.randint(1, 8)]
    elif kind == 5:
        del out[at:]
    else:
        end = min(len(out), at + rng.randint(1, 16))
        out[at:at] = out[at:end]
    return bytes(out)


def byte_mutator(case: Case, rng: random.Random) -> Case:
    name, data = _main(case)
    for _ in range(_edit_count(rng)):
        data = byte_edit(data, rng)
    return _with(case, name, data)


# --- numbers and text as a hostile file has them -------------------------------------------------


def odd_number(rng: random.Random, value: float | int | None = None) -> float | int:
    """A number near ``value``, or one a reader must not take at face value."""
    choices: list[float | int] = [0, -1, 1, 2**31 - 1, 2**31, 2**32, 2**53 + 1, -(2**63), 1e308, -0.0, 4.5, 1e-300]
    if isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value):
        choices += [value + 1, value - 1, value * 2, -value, value / 2, value + 0.5]
        if isinstance(value, int):
            choices += [value * 1000, value // 2, float(value)]
    return rng.choice(choices)


NUMBER_TEXTS = (
    "nan", "NaN", "inf", "-inf", "Infinity", "1e309", "-1", "0", "-0", "0.0", "1e-320", "2e9", "8,0", "0x10",
    "1_0", " 8 ", "8.0.0", "", " ", "８", "abc", "8e", "+8", "1e5", "\u0660", "99999999999999999999999",
)  # fmt: skip


def odd_text(rng: random.Random, value: str | None = None) -> str:
    choices = [*NUMBER_TEXTS, "true", "false", "TRUE", "yes", "\x00", "é" * 3, "x" * rng.choice((64, 300, 5000))]
    if value:
        choices += [value + value, value[:-1], value.upper(), value + "\0", " " + value]
    return rng.choice(choices)


# --- PNG ------------------------------------------------------------------------------------------

TEXT_CHUNKS = (b"tEXt", b"iTXt", b"zTXt")
#: Values of each metadata key worth trying, besides the odd texts every key gets.
KEY_VALUES = {
    "extrutool:version": ("1", "2", "0", "01", "1.0", "-1", "999"),
    "extrutool:maxDistance": ("8.0", "0.5", "1e-30", "64", "1e38", "65504.0"),
    "extrutool:tileable": ("true", "false", "True", "FALSE", "1"),
    "extrutool:distanceMethod": ("exact", "4sed", "subpixel", "EXACT", "8sed"),
    "extrutool:size": ("16x16", "16x17", "0x0", "x", "1x99999"),
    "extrutool:inverted": ("true", "false", "True", "maybe", "1"),
    "extrutool:atlas": ("true", "{}", "[]"),
}


#: maxDistance is the one value parsed as a number (the others are compared as text): tried most.
KEY_WEIGHTS = {"extrutool:maxDistance": 3}


def _text_chunk(kind: bytes, key: str, value: str) -> tuple[bytes, bytes]:
    raw_key, raw_value = key.encode("latin-1", "replace"), value.encode("utf-8")
    if kind == b"tEXt":
        return kind, raw_key + b"\0" + value.encode("latin-1", "replace")
    if kind == b"zTXt":
        return kind, raw_key + b"\0\0" + zlib.compress(value.encode("latin-1", "replace"))
    compressed = value.startswith("z")  # an iTXt compressed now and then
    text = zlib.compress(raw_value) if compressed else raw_value
    return kind, raw_key + b"\0" + bytes([compressed, 0]) + b"en\0\0" + text


def _text_key(data: bytes) -> str | None:
    key, separator, _ = data.partition(b"\0")
    return key.decode("latin-1") if separator else None


def png_text_edit(chunks: list[tuple[bytes, bytes]], rng: random.Random) -> None:
    """A metadata value the map reader parses: a known key's value replaced (in the chunk that
    holds it, or in a new chunk of any text type, or twice), or the key removed."""
    keys = list(KEY_VALUES)
    key = rng.choices(keys, weights=[KEY_WEIGHTS.get(key, 1) for key in keys])[0]
    where = [i for i, (kind, data) in enumerate(chunks) if kind in TEXT_CHUNKS and _text_key(data) == key]
    value = rng.choice(KEY_VALUES[key]) if rng.random() < 0.4 else odd_text(rng, MAP_KEYS.get(key))
    kind = rng.choices(TEXT_CHUNKS, weights=(70, 20, 10))[0]
    action = rng.random()
    if where and action < 0.15:
        del chunks[rng.choice(where)]
    elif where and action < 0.85:
        at = rng.choice(where)
        chunks[at] = _text_chunk(chunks[at][0] if rng.random() < 0.7 else kind, key, value)
    else:  # a new (or second) chunk for the key, before the image data
        at = next((i for i, (k, _) in enumerate(chunks) if k == b"IDAT"), len(chunks))
        chunks.insert(rng.randint(1, max(1, at)), _text_chunk(kind, key, value))


#: (offset, layout, field) of IHDR's fields: width, height, bit depth, colour type, and the
#: compression, filter and interlace methods.
IHDR_FIELDS = (
    (0, ">I", "width"),
    (4, ">I", "height"),
    (8, "B", "bits"),
    (9, "B", "colour"),
    (10, "B", ""),
    (11, "B", ""),
    (12, "B", ""),
)


def png_header_edit(chunks: list[tuple[bytes, bytes]], rng: random.Random) -> None:
    at = next((i for i, (kind, _) in enumerate(chunks) if kind == b"IHDR"), None)
    if at is None or len(chunks[at][1]) != 13:
        chunks.insert(0, (b"IHDR", struct.pack(">IIBBBBB", 16, 16, 8, 6, 0, 0, 0)))
        return
    header = bytearray(chunks[at][1])
    offset, layout, field = rng.choice(IHDR_FIELDS)
    if layout == ">I":
        (old,) = struct.unpack_from(">I", header, offset)
        new = rng.choice((0, 1, old - 1, old + 1, old * 2, 2**31 - 1, 2**31, 2**32 - 1, 16384, 16385, 65536))
        struct.pack_into(">I", header, offset, new % 2**32)
    else:
        options = {"bits": (1, 2, 4, 8, 16, 3, 0, 32), "colour": (0, 2, 3, 4, 6, 1, 5, 7)}.get(field, (0, 1, 2, 255))
        header[offset] = rng.choice(options)
    chunks[at] = (b"IHDR", bytes(header))


def png_data_edit(chunks: list[tuple[bytes, bytes]], rng: random.Random) -> None:
    """The image data: scanlines changed (filter bytes, samples, rows added or cut) and
    compressed again as valid zlib, or the compressed stream split over IDAT chunks."""
    where = [i for i, (kind, _) in enumerate(chunks) if kind == b"IDAT"]
    if not where:
        return
    stream = b"".join(chunks[i][1] for i in where)
    try:
        rows = bytearray(zlib.decompress(stream))
    except zlib.error:
        rows = bytearray(stream)
    kind = rng.randrange(6)
    if kind == 0 and rows:  # a filter byte (0-4 are defined)
        rows[rng.randrange(0, len(rows), max(1, len(rows) // 16))] = rng.choice((1, 2, 3, 4, 5, 255))
    elif kind == 1 and rows:
        for _ in range(rng.randint(1, 8)):
            rows[rng.randrange(len(rows))] = rng.randrange(256)
    elif kind == 2:
        del rows[rng.randrange(len(rows) + 1) :]
    elif kind == 3:
        rows += rng.randbytes(rng.randint(1, 64))
    elif kind == 4:
        rows = rows * rng.randint(2, 4)
    data = zlib.compress(bytes(rows), rng.choice((0, 1, 9)))
    if kind == 5 and len(data) > 2:  # the same stream in several chunks, which PNG allows
        cut = rng.randrange(1, len(data))
        pieces = [(b"IDAT", data[:cut]), (b"IDAT", data[cut:])]
    else:
        pieces = [(b"IDAT", data)]
    first = where[0]
    for i in reversed(where):
        del chunks[i]
    chunks[first:first] = pieces


EXTRA_CHUNKS = (
    (b"PLTE", bytes(range(48))),
    (b"tRNS", b"\x00\x10"),
    (b"gAMA", struct.pack(">I", 45455)),
    (b"sRGB", b"\x00"),
    (b"sBIT", b"\x08\x08\x08\x08"),
    (b"pHYs", struct.pack(">IIB", 2835, 2835, 1)),
    (b"iCCP", b"icc\0\0" + zlib.compress(b"not a profile")),
    (b"abCd", b"ancillary, unknown: to be skipped"),
    (b"ABCD", b"critical, unknown: to be refused"),
    (b"IEND", b""),
    (b"IHDR", struct.pack(">IIBBBBB", 16, 16, 8, 6, 0, 0, 0)),
)


def png_order_edit(chunks: list[tuple[bytes, bytes]], rng: random.Random) -> None:
    kind = rng.randrange(4)
    if kind == 0 and len(chunks) > 1:
        i, j = rng.sample(range(len(chunks)), 2)
        chunks[i], chunks[j] = chunks[j], chunks[i]
    elif kind == 1 and chunks:
        chunks.insert(rng.randrange(len(chunks) + 1), chunks[rng.randrange(len(chunks))])
    elif kind == 2 and chunks:
        del chunks[rng.randrange(len(chunks))]
    else:
        chunks.insert(rng.randrange(len(chunks) + 1), rng.choice(EXTRA_CHUNKS))


def png_mutator(text_weight: float) -> Mutator:
    """PNG edits, ``text_weight`` of them to the metadata a map carries."""
    edits = (png_text_edit, png_header_edit, png_data_edit, png_order_edit)
    rest = (1.0 - text_weight) / 3

    def mutate(case: Case, rng: random.Random) -> Case:
        name, data = _main(case)
        chunks = png_chunks(data)
        if chunks is None or rng.random() < 0.03:
            return byte_mutator(case, rng)
        for _ in range(_edit_count(rng)):
            rng.choices(edits, weights=(text_weight, rest, rest, rest))[0](chunks, rng)
        out = png_bytes(chunks)
        if rng.random() < 0.02:  # now and then a CRC that is wrong
            out = out[:-5] + bytes([out[-5] ^ 1]) + out[-4:]
        return _with(case, name, out)

    return mutate


# --- glTF JSON ----------------------------------------------------------------------------------


def json_paths(value: object, prefix: tuple = ()) -> list[tuple]:
    """Every path in a JSON document (to containers and to leaves), the root excluded."""
    found = []
    items = value.items() if isinstance(value, dict) else enumerate(value) if isinstance(value, list) else ()
    for key, child in items:
        found.append((*prefix, key))
        found.extend(json_paths(child, (*prefix, key)))
    return found


def path_group(path: tuple) -> str:
    """What a path belongs to, for picking groups evenly: the parts a reader treats apart."""
    words = {str(step) for step in path}
    if "extrutool" in words:
        return "extras.extrutool"
    if "sparse" in words:
        return "sparse"
    if any(word.startswith(("KHR_", "EXT_")) for word in words) or path[0] in ("extensionsUsed", "extensionsRequired"):
        return "extensions"
    if "extras" in words:
        return "extras"
    if path[0] == "meshes" and "targets" in words:
        return "morph targets"
    return str(path[0])


ENUM_TEXTS = (
    "SCALAR", "VEC2", "VEC3", "VEC4", "MAT2", "MAT4", "VEC5", "image/png", "image/jpeg", "image/webp", "OPAQUE",
    "MASK", "BLEND", "perspective", "orthographic", "exact", "4sed", "subpixel", "data:image/png;base64,AAAA",
    "missing.png", "../outside.bin", "http://127.0.0.1:9/x.bin", "/etc/passwd", "data:application/octet-stream,raw",
    "a%00b.bin", "2.0", "2.1", "1.0",
)  # fmt: skip


def _near_miss(rng: random.Random, old: object) -> object:
    """A value of the same JSON type that a reader must still check: an index past the end, a
    count too large or fractional, an enum's neighbour, a list a member short or long."""
    if isinstance(old, bool):
        return not old
    if isinstance(old, int):
        return rng.choice(
            (old + 1, old + 2, old + 4, old - 1, old * 2, old + 1000, 0, 1, 3, 2**31, 2**32 + old, old // 2)
        )
    if isinstance(old, float):
        return rng.choice((old * 2, -old, old + 1.0, 0.0, 1e-30, 1e30, 1e308, 5e-324, old / 3))
    if isinstance(old, str):
        return rng.choice((*ENUM_TEXTS, old + old, old[:-1], old.upper(), odd_text(rng, old)))
    if isinstance(old, list):
        changed = list(old)
        if changed and rng.random() < 0.5:
            del changed[rng.randrange(len(changed))]
        else:
            changed.append(changed[-1] if changed else 0)
        return changed
    if isinstance(old, dict):
        return {}
    return 0


#: How often each group is picked, against 1 for the rest: the data accessor decoding reads
#: (which load_scene reaches last, after the materials and textures) more often, so that the
#: deepest stage is reached by most examples and the early ones still by many.
GROUP_WEIGHTS = {"accessors": 4, "sparse": 6, "bufferViews": 3, "meshes": 2}


def _hostile_value(rng: random.Random, old: object) -> object:
    """A near miss of the same type (most often: what gets past the schema's type checks to the
    code behind them), or a value of another type, a fractional count, deep nesting."""
    kind = rng.random()
    if kind < 0.72 and old is not None:
        return _near_miss(rng, old)
    if kind < 0.8:
        return odd_number(rng, old if isinstance(old, (int, float)) and not isinstance(old, bool) else None)
    if kind < 0.85:
        return rng.choice((None, True, False, {}, [], [0], [-1, 2**40], {"index": 0}, "0", 4.5, -1))
    if kind < 0.95 and isinstance(old, (int, float)) and not isinstance(old, bool):
        return rng.choice((float(old), str(old), [old], -abs(old) - 1, old + 0.5))
    if kind < 0.97:  # deep nesting, near and over the readers' depth limit
        value: object = 0
        for _ in range(rng.choice((20, 99, 101, 150))):
            value = [value]
        return value
    return odd_text(rng, old if isinstance(old, str) else None)


#: Members a reader may meet where the seed has none.
ADDED_KEYS = ("extras", "extensions", "name", "byteOffset", "byteStride", "normalized", "sparse", "sampler", "texCoord",
              "count", "min", "max", "uri")  # fmt: skip


def _at(document: object, path: tuple) -> object:
    for step in path:
        document = document[step]
    return document


def _edit_json(document: dict, rng: random.Random) -> None:
    paths = json_paths(document)
    if not paths:
        document[rng.choice(("asset", "accessors", "scene"))] = _hostile_value(rng, None)
        return
    groups: dict[str, list[tuple]] = {}
    for path in paths:
        groups.setdefault(path_group(path), []).append(path)
    names = sorted(groups)
    group = groups[rng.choices(names, weights=[GROUP_WEIGHTS.get(name, 1) for name in names])[0]]
    # Leaves (numbers, strings) three times as often as containers: their near misses get past
    # the type checks to the bounds checks behind them.
    leaves = [path for path in group if not isinstance(_at(document, path), (dict, list))]
    path = rng.choice(leaves if leaves and rng.random() < 0.75 else group)
    *parents, key = path
    container = document
    for step in parents:
        container = container[step]
    action = rng.random()
    if action < 0.1:
        del container[key]
    elif action < 0.15 and isinstance(container, dict):
        container[rng.choice(ADDED_KEYS)] = _hostile_value(rng, None)
    elif action < 0.2 and isinstance(container, list):
        container.insert(rng.randrange(len(container) + 1), json.loads(json.dumps(container[key])))
    else:
        container[key] = _hostile_value(rng, container[key])


def _edit_view_bytes(document: dict, blob: bytearray, rng: random.Random) -> None:
    """Bytes of one bufferView held in the binary chunk changed: sparse indices, triangle
    indices, image data, compressed streams."""
    views = [
        view for view in document.get("bufferViews") or [] if isinstance(view, dict) and view.get("buffer", 0) == 0
    ]
    spans = []
    for view in views:
        start, length = view.get("byteOffset", 0), view.get("byteLength", 0)
        if isinstance(start, int) and isinstance(length, int) and 0 <= start < start + length <= len(blob):
            spans.append((start, length))
    if not spans:
        return
    start, length = rng.choice(spans)
    for _ in range(rng.randint(1, 4)):
        at = start + rng.randrange(length)
        if rng.random() < 0.5:
            blob[at] = rng.randrange(256)
        else:
            value = rng.choice(INTERESTING_BYTES)
            blob[at : at + len(value)] = value[: start + length - at]


DATA_URI = "data:application/octet-stream;base64,"


def _data_uri_blob(document: dict) -> bytes | None:
    """The bytes of a .gltf's first buffer when it is a base64 data URI (edited as a .glb's
    binary chunk is), else None."""
    buffers = document.get("buffers")
    uri = buffers[0].get("uri") if isinstance(buffers, list) and buffers and isinstance(buffers[0], dict) else None
    if not isinstance(uri, str) or not uri.startswith(DATA_URI):
        return None
    try:
        return base64.b64decode(uri[len(DATA_URI) :], validate=True)
    except ValueError:
        return None


def gltf_json_mutator(binary_weight: float = 0.45) -> Mutator:
    """glTF JSON edits (in a .glb's JSON chunk or a .gltf), and ``binary_weight`` of edits to the
    bytes of a bufferView in the .glb's binary chunk. The result is well-formed: the JSON chunk
    repacked, every length right."""

    def mutate(case: Case, rng: random.Random) -> Case:
        name, data = _main(case)
        binary = data[:4] == b"glTF"
        if binary:
            parts = glb_parts(data)
            if parts is None:
                return byte_mutator(case, rng)
            document, blob = parts
        else:
            try:
                document = json.loads(data)
            except (ValueError, RecursionError):
                return byte_mutator(case, rng)
            if not isinstance(document, dict):
                return byte_mutator(case, rng)
            blob = _data_uri_blob(document)
        blob = bytearray(blob) if blob is not None else None
        for _ in range(_edit_count(rng)):
            if blob and rng.random() < binary_weight:
                _edit_view_bytes(document, blob, rng)
            else:
                _edit_json(document, rng)
        if not binary:
            if blob is not None and _data_uri_blob(document) is not None:
                document["buffers"][0]["uri"] = DATA_URI + base64.b64encode(bytes(blob)).decode()
            return _with(case, name, json.dumps(document, separators=(",", ":")).encode())
        text = json.dumps(document, separators=(",", ":")).encode()
        chunks = [(JSON_CHUNK, text + b" " * (-len(text) % 4))]
        if blob is not None:
            chunks.append((BIN_CHUNK, bytes(blob)))
        return _with(case, name, glb_bytes(chunks))

    return mutate


# --- GLB chunk table --------------------------------------------------------------------------


def glb_table_mutator(case: Case, rng: random.Random) -> Case:
    """The GLB's header and chunk table: its length, version and magic; a chunk's length, type,
    presence, order, padding; chunks added after the binary one."""
    name, data = _main(case)
    chunks = glb_chunks(data)
    if chunks is None:
        return byte_mutator(case, rng)
    chunks = list(chunks)
    version, total = 2, None
    raw_lengths: dict[int, int] = {}  # chunk -> a length that is not its data's
    for _ in range(_edit_count(rng)):
        kind = rng.randrange(9)
        at = rng.randrange(len(chunks)) if chunks else 0
        if kind == 0:
            total = rng.choice((0, 12, len(data) - 1, len(data) + 1, len(data) + 4, len(data) - 4, 2**32 - 1))
        elif kind == 1:
            version = rng.choice((1, 3, 0, 2**32 - 1))
        elif kind == 2 and chunks:
            length = len(chunks[at][1])
            raw_lengths[at] = rng.choice((0, length - 1, length + 1, length + 4, length - 4, 2**31, 2**32 - 1)) % 2**32
        elif kind == 3 and chunks:
            chunks[at] = (rng.choice((b"JSON", b"BIN\0", b"BIN ", b"json", b"\0\0\0\0", b"XTRA")), chunks[at][1])
        elif kind == 4 and len(chunks) > 1:
            chunks.reverse()
        elif kind == 5 and chunks:
            chunks.insert(at, chunks[at])
        elif kind == 6 and chunks:
            del chunks[at]
        elif kind == 7 and chunks:  # padding: another byte, none, or more
            chunk_kind, content = chunks[at]
            pad = rng.choice((b"\0", b" ", b"\n", b"", b"\0" * 4, b"\t\t\t"))
            chunks[at] = (chunk_kind, content.rstrip(b" \0") + pad)
        else:  # an unknown chunk after the others, which readers must skip
            chunks.append((b"XTRA", rng.randbytes(rng.choice((0, 4, 8)))))
    body = b"".join(
        struct.pack("<I4s", raw_lengths.get(i, len(content)), kind) + content
        for i, (kind, content) in enumerate(chunks)
    )
    out = struct.pack("<4sII", b"glTF", version, 12 + len(body) if total is None else total) + body
    if raw_lengths and rng.random() < 0.5:  # the header agreeing with the file even so
        out = out[:8] + struct.pack("<I", len(out)) + out[12:]
    return _with(case, name, out)


# --- compressed geometry ----------------------------------------------------------------------


def _members(value: object, key: str) -> list:
    """``value[key]`` when ``value`` is an object and that is a list, else an empty list (an
    input mutated before may hold anything anywhere)."""
    found = value.get(key) if isinstance(value, dict) else None
    return found if isinstance(found, list) else []


def _extension(value: object, name: str) -> dict | None:
    extensions = value.get("extensions") if isinstance(value, dict) else None
    found = extensions.get(name) if isinstance(extensions, dict) else None
    return found if isinstance(found, dict) else None


def _span(value: object, offset: str, length: str) -> tuple[int, int] | None:
    start, size = (value.get(offset, 0), value.get(length, 0)) if isinstance(value, dict) else (None, None)
    good = all(isinstance(v, int) and not isinstance(v, bool) for v in (start, size))
    return (start, size) if good and start >= 0 and size > 0 else None


def _compressed_spans(document: dict) -> list[tuple[int, int]]:
    """(start, length) in the binary chunk of every Draco stream and meshopt stream."""
    spans = []
    views = _members(document, "bufferViews")
    for mesh in _members(document, "meshes"):
        for primitive in _members(mesh, "primitives"):
            draco = _extension(primitive, "KHR_draco_mesh_compression")
            index = draco.get("bufferView") if draco else None
            if isinstance(index, int) and 0 <= index < len(views):
                spans.append(_span(views[index], "byteOffset", "byteLength"))
    for view in views:
        for name in ("EXT_meshopt_compression", "KHR_meshopt_compression"):
            spec = _extension(view, name)
            if spec is not None:
                spans.append(_span(spec, "byteOffset", "byteLength"))
    return [span for span in spans if span is not None]


def _compression_paths(document: dict) -> list[tuple]:
    """Paths into the compression extensions' JSON and the accessors they fill."""
    return [
        path
        for path in json_paths(document)
        if any(str(step).endswith(("_compression",)) for step in path)
        or (path[0] == "accessors" and len(path) >= 3 and path[2] in ("count", "componentType", "type", "bufferView"))
    ]


def compressed_mutator(case: Case, rng: random.Random) -> Case:
    """The compressed streams' bytes (bits flipped, bytes set, a span zeroed, the stream cut by
    shortening its declared length), or the extension's JSON and its accessors' counts."""
    name, data = _main(case)
    parts = glb_parts(data)
    if parts is None or parts[1] is None:
        return byte_mutator(case, rng)
    document, blob = parts
    blob = bytearray(blob)
    for _ in range(_edit_count(rng)):
        spans = _compressed_spans(document)
        if spans and rng.random() < 0.6:
            start, length = rng.choice(spans)
            kind = rng.randrange(4)
            at = start + rng.randrange(length)
            if at >= len(blob):
                continue
            if kind == 0:
                blob[at] ^= 1 << rng.randrange(8)
            elif kind == 1:
                blob[at] = rng.choice((0, 0xFF, 0x7F, 0x80, rng.randrange(256)))
            elif kind == 2:
                end = min(start + length, at + rng.randint(1, 16), len(blob))
                blob[at:end] = bytes(end - at)
            else:
                blob[at : at + 4] = rng.randbytes(4)
        else:
            paths = _compression_paths(document)
            if not paths:
                _edit_json(document, rng)
                continue
            *parents, key = rng.choice(paths)
            container = document
            for step in parents:
                container = container[step]
            if rng.random() < 0.1:
                del container[key]
            else:
                container[key] = _hostile_value(rng, container[key])
    text = json.dumps(document, separators=(",", ":")).encode()
    return _with(case, name, glb_bytes([(JSON_CHUNK, text + b" " * (-len(text) % 4)), (BIN_CHUNK, bytes(blob))]))


# --- OBJ and MTL ----------------------------------------------------------------------------------

OBJ_KEYWORDS = ("v", "vt", "vn", "f", "usemtl", "mtllib", "o", "g", "s")
MTL_KEYWORDS = ("newmtl", "Kd", "Ka", "Ks", "Ns", "d", "Tr", "illum", "map_Kd")
FILE_NAMES = ("missing.png", "../outside.png", "/etc/hostname", "", "input.obj", "material.mtl", "texture.png",
              "sub/dir.png", "-s 1 1 1 texture.png", "texture.png extra", "TEXTURE.PNG", "texture.png\0")  # fmt: skip


def _odd_word(rng: random.Random, word: str) -> str:
    """A word of an OBJ line changed: its number nudged or replaced by one a parser must refuse."""
    if "/" in word and rng.random() < 0.5:  # one part of a v/vt/vn triple
        parts = word.split("/")
        part = rng.randrange(len(parts))
        parts[part] = _odd_word(rng, parts[part] or "1")
        return "/".join(parts)
    try:
        number = float(word)
    except ValueError:
        number = None
    options = ["nan", "-nan", "inf", "-inf", "1e309", "0", "-1", "-100", "4.5", "x", "", "2147483648",
               "99999999999", "1e5", "0x1", "1,5", "--1", "+1"]  # fmt: skip
    if number is not None and math.isfinite(number):
        options += [str(int(number) + 1), str(int(number) - 1), str(number * 1000), str(-number), f"{number}e400"]
    return rng.choice(options)


def line_edit(text: str, keywords: tuple[str, ...], rng: random.Random, names: tuple[str, ...]) -> str:
    """One line of an OBJ or MTL changed, added, repeated, moved or removed; its keyword picked
    first, among those present."""
    lines = text.splitlines()
    present = [k for k in keywords if any(line.split()[:1] == [k] for line in lines)]
    keyword = rng.choice(present or list(keywords))
    where = [i for i, line in enumerate(lines) if line.split()[:1] == [keyword]]
    kind = rng.randrange(10)
    if not where or kind == 0:  # a new line of the keyword
        words = [keyword] + [_odd_word(rng, "1") for _ in range(rng.choice((0, 1, 2, 3, 4, 5)))]
        if keyword in ("usemtl", "mtllib", "map_Kd", "newmtl"):
            words = [keyword, rng.choice(names)]
        lines.insert(rng.randrange(len(lines) + 1), " ".join(words))
        return "\n".join(lines) + "\n"
    at = rng.choice(where)
    words = lines[at].split()
    if kind == 1:
        del lines[at]
    elif kind == 2:
        lines.insert(rng.randrange(len(lines) + 1), lines[at])
    elif kind == 3 and len(words) > 1:  # a number too few
        lines[at] = " ".join(words[:-1])
    elif kind == 4:  # a number too many
        lines[at] = " ".join([*words, _odd_word(rng, words[-1])])
    elif kind == 5 and keyword == "f":  # another face format
        indices = [word.split("/")[0] for word in words[1:]]
        style = rng.choice(("{}", "{}//{}", "{}/{}", "{}/{}/{}", "{}/"))
        lines[at] = " ".join(["f", *(style.format(*[i] * style.count("{}")) for i in indices)])
    elif kind == 6 and keyword in ("usemtl", "mtllib", "map_Kd", "newmtl"):
        lines[at] = f"{keyword} {rng.choice(names)}"
    elif len(words) > 1:
        word = rng.randrange(1, len(words))
        words[word] = _odd_word(rng, words[word])
        lines[at] = " ".join(words)
    else:
        lines[at] = lines[at] + " " + _odd_word(rng, "1")
    return "\n".join(lines) + "\n"


def obj_mutator(case: Case, rng: random.Random) -> Case:
    """Lines of the OBJ (mostly) or of its MTL; now and then the texture's bytes, or the MTL or
    texture gone."""
    case = dict(case)
    names = (*FILE_NAMES, *case)
    for _ in range(_edit_count(rng)):
        choice = rng.random()
        if "material.mtl" in case and choice < 0.25:
            text = case["material.mtl"].decode("latin-1")
            case["material.mtl"] = line_edit(text, MTL_KEYWORDS, rng, names).encode("latin-1", "replace")
        elif "texture.png" in case and choice < 0.30:
            case["texture.png"] = byte_edit(case["texture.png"], rng)
        elif len(case) > 1 and choice < 0.33:
            del case[rng.choice([name for name in case if name != "input.obj"])]
        elif choice < 0.36:
            case["input.obj"] = byte_edit(case["input.obj"], rng)
        else:
            text = case["input.obj"].decode("latin-1")
            case["input.obj"] = line_edit(text, OBJ_KEYWORDS, rng, names).encode("latin-1", "replace")
    return case
