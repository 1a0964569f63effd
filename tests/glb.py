"""Reading and writing .glb files with nothing but json and struct, for tests that edit an
asset's JSON as another tool would write it (pygltflib would spell out its defaults)."""

from __future__ import annotations

import json
import struct
from pathlib import Path


def read_glb(path: Path) -> tuple[dict, bytes]:
    """The JSON chunk, parsed, and the binary chunk of a .glb."""
    data = Path(path).read_bytes()
    (length,) = struct.unpack_from("<I", data, 12)
    return json.loads(data[20 : 20 + length]), data[20 + length + 8 :]


def write_glb(path: Path, document: dict, blob: bytes) -> Path:
    """``document`` and ``blob`` as a .glb (chunks padded; the buffers' lengths are the caller's)."""
    text = json.dumps(document).encode()
    text += b" " * (-len(text) % 4)
    blob += b"\0" * (-len(blob) % 4)
    header = struct.pack("<4sII", b"glTF", 2, 12 + 8 + len(text) + 8 + len(blob))
    Path(path).write_bytes(
        header + struct.pack("<I4s", len(text), b"JSON") + text + struct.pack("<I4s", len(blob), b"BIN\0") + blob
    )
    return Path(path)


def image_bytes(document: dict, blob: bytes, image: int) -> bytes:
    """The encoded bytes of image ``image`` (held in a bufferView of the binary chunk)."""
    view = document["bufferViews"][document["images"][image]["bufferView"]]
    start = view.get("byteOffset", 0)
    return blob[start : start + view["byteLength"]]


def with_appended_image(document: dict, blob: bytes, data: bytes) -> tuple[int, bytes]:
    """Append ``data`` to ``blob`` as a new bufferView (buffer 0's length updated); returns the
    view's index and the new blob. ``document`` is changed in place."""
    padded = blob + b"\0" * (-len(blob) % 4)
    document["bufferViews"].append({"buffer": 0, "byteOffset": len(padded), "byteLength": len(data)})
    blob = padded + data + b"\0" * (-len(data) % 4)
    document["buffers"][0]["byteLength"] = len(blob)
    return len(document["bufferViews"]) - 1, blob
