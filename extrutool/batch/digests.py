"""Content digests for resuming a batch: what a job read, hashed, so an unchanged job is skipped.

A job is up to date when its outputs hold the bytes recorded for the same inputs, options and
extrutool version; time stamps play no part (a checkout, a copy or a restore changes them all).
An asset's digest covers the files it reads besides itself: a ``.gltf``'s buffers and images, a
``.glb``'s external ones, an OBJ's material libraries and their textures.
"""

from __future__ import annotations

import hashlib
import json
import os
import struct
from pathlib import Path
from urllib.parse import unquote

_CHUNK = 1 << 20
#: Texture statements of an MTL file (the file name is their last word).
_MTL_MAPS = ("map_", "bump", "disp", "decal", "refl", "norm")


def file_digest(path: str | os.PathLike[str]) -> str:
    """SHA-256 of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        while block := handle.read(_CHUNK):
            digest.update(block)
    return digest.hexdigest()


def referenced_files(path: Path) -> list[Path]:
    """The files beside ``path`` that reading it reads too (those that exist), in a stable order.
    A file that cannot be parsed references nothing: the job that reads it fails anyway."""
    suffix = path.suffix.lower()
    try:
        if suffix == ".gltf":
            return _existing(path, _gltf_uris(json.loads(path.read_bytes())))
        if suffix == ".glb":
            return _existing(path, _gltf_uris(_glb_json(path)))
        if suffix == ".obj":
            return _obj_files(path)
    except (OSError, ValueError, UnicodeDecodeError, struct.error):
        return []
    return []


def asset_digest(path: Path) -> dict[str, str]:
    """Digest of the asset and of each file it references, by path relative to its folder."""
    files = {path.name: file_digest(path)}
    for other in referenced_files(path):
        files[os.path.relpath(other, path.parent)] = file_digest(other)
    return files


def _glb_json(path: Path) -> object:
    with open(path, "rb") as handle:
        header = handle.read(20)
        if len(header) < 20 or header[:4] != b"glTF":
            return {}
        length, kind = struct.unpack_from("<II", header, 12)
        if kind != 0x4E4F534A:  # "JSON"
            return {}
        return json.loads(handle.read(min(length, 64 * _CHUNK)))


def _gltf_uris(document: object) -> list[str]:
    if not isinstance(document, dict):
        return []
    uris = []
    for key in ("buffers", "images"):
        for item in document.get(key) or []:
            uri = item.get("uri") if isinstance(item, dict) else None
            if isinstance(uri, str) and not uri.startswith("data:") and ":" not in uri.split("/")[0]:
                uris.append(unquote(uri))
    return uris


def _obj_files(path: Path) -> list[Path]:
    libraries = []
    with open(path, encoding="utf-8", errors="replace") as handle:
        for line in handle:
            if line.startswith("mtllib"):
                libraries += line.split()[1:]
    found = _existing(path, libraries)
    textures = []
    for library in found:
        for line in library.read_text(encoding="utf-8", errors="replace").splitlines():
            words = line.split()
            if words and words[0].lower().startswith(_MTL_MAPS) and len(words) > 1:
                textures.append((library, words[-1]))
    for library, name in textures:
        found += _existing(library, [name])
    return list(dict.fromkeys(found))


def _existing(beside: Path, names: list[str]) -> list[Path]:
    folder = beside.parent
    return [folder / name for name in dict.fromkeys(names) if (folder / name).is_file()]
