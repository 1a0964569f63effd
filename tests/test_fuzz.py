"""Fuzzing the readers: valid files (the corpus' good inputs) with bytes overwritten, inserted,
deleted or cut off, read by every reader a command uses. A reader may accept the file or refuse
it with an ExtrutoolError (one clean line at the CLI); anything else is a crash.

The runs are bounded and derandomised (the same examples on every run, in CI too). A crash is
saved under tests/corpus/fuzz/<reader>/ and the test fails asking for it to be committed; every
saved case is replayed by test_saved_fuzz_cases_stay_fixed.
"""

from __future__ import annotations

import base64
import contextlib
import hashlib
import json
import os
import struct
import warnings
import zlib
from collections.abc import Callable
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from extrutool.baking.extrusion_map import load_map
from extrutool.core.errors import ExtrutoolError
from extrutool.core.images import read_image
from extrutool.gltf.document import load_document
from extrutool.gltf.mesh import load_mesh
from extrutool.gltf.scene import load_scene

from .conftest import deliberately_invalid

CORPUS = Path(__file__).parent / "corpus"
SAVED = CORPUS / "fuzz"
# Examples per reader. A longer, random campaign: EXTRUTOOL_FUZZ_RUNS=5000 python -m pytest tests/test_fuzz.py
RUNS = int(os.environ.get("EXTRUTOOL_FUZZ_RUNS", "120"))
CAMPAIGN = "EXTRUTOOL_FUZZ_RUNS" in os.environ


def _gltf_with_data_uris(glb: bytes) -> bytes:
    """The .glb as a .gltf: its binary chunk becomes a base64 data URI."""
    import pygltflib

    gltf = pygltflib.GLTF2.load_from_bytes(glb)
    blob = gltf.binary_blob()
    gltf.buffers[0].uri = "data:application/octet-stream;base64," + base64.b64encode(blob).decode()
    gltf._glb_data = None
    return json.dumps(json.loads(gltf.to_json()), separators=(",", ":")).encode()


GOOD_GLB = (CORPUS / "good" / "quad.glb").read_bytes()
GOOD_MAP = (CORPUS / "good" / "map.png").read_bytes()

edits = st.lists(
    st.tuples(
        st.sampled_from(["overwrite", "insert", "delete"]),
        st.floats(0.0, 1.0, allow_nan=False),
        st.binary(min_size=1, max_size=8),
    ),
    min_size=1,
    max_size=6,
)
# Values a hostile or broken glTF puts where a valid one has something else.
json_values = st.one_of(
    st.integers(-(2**40), 2**40),
    st.floats(allow_nan=False, allow_infinity=False),
    st.text(max_size=6),
    st.none(),
    st.booleans(),
    st.lists(st.integers(-3, 70000), max_size=4),
    st.just({}),
)
DELETE = object()  # in json_edits: remove the key or element
json_edits = st.lists(
    st.tuples(st.floats(0.0, 1.0, allow_nan=False), json_values | st.just(DELETE)), min_size=1, max_size=5
)


def mutate(seed: bytes, changes: list[tuple[str, float, bytes]], cut: float | None) -> bytes:
    """Bytes overwritten, inserted or deleted, then the file cut off (or not)."""
    data = bytearray(seed)
    for kind, where, payload in changes:
        at = int(where * len(data))
        if kind == "overwrite":
            data[at : at + len(payload)] = payload
        elif kind == "insert":
            data[at:at] = payload
        else:
            del data[at : at + len(payload)]
    if cut is not None:
        del data[int(cut * len(data)) :]
    return bytes(data)


def _paths(value, prefix=()):
    """Every place in a JSON document: (container path, key or index)."""
    items = value.items() if isinstance(value, dict) else enumerate(value) if isinstance(value, list) else ()
    for key, child in items:
        yield (*prefix, key)
        yield from _paths(child, (*prefix, key))


def mutate_json(document: dict, changes) -> dict:
    """A well-formed document with values replaced or deleted: what reaches the validation
    behind the parser, which byte edits seldom get past."""
    document = json.loads(json.dumps(document))
    for where, value in changes:
        places = list(_paths(document))
        if not places:
            break
        *parents, key = places[int(where * (len(places) - 1))]
        container = document
        for step in parents:
            container = container[step]
        if value is DELETE:
            del container[key]
        else:
            container[key] = value
    return document


def glb_with_json(glb: bytes, document: dict) -> bytes:
    """The .glb with its JSON chunk replaced and every length repacked to match."""
    json_length = struct.unpack_from("<I", glb, 12)[0]
    rest = glb[20 + json_length :]
    text = json.dumps(document).encode()
    text += b" " * (-len(text) % 4)
    body = struct.pack("<I4s", len(text), b"JSON") + text + rest
    return struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body


def png_with_chunk_edits(png: bytes, changes: list[tuple[str, float, bytes]]) -> bytes:
    """Bytes changed inside one chunk's data (header, text, pixels), with its CRC made right
    again, so the decoder, not the checksum, meets them."""
    chunks, at = [], 8
    while at + 8 <= len(png):
        length, kind = struct.unpack_from(">I4s", png, at)
        chunks.append([kind, png[at + 8 : at + 8 + length]])
        at += 12 + length
    target = chunks[int(changes[0][1] * (len(chunks) - 1))]
    target[1] = mutate(target[1], changes, None)
    out = bytearray(png[:8])
    for kind, data in chunks:
        out += struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)
    return bytes(out)


GLB_JSON = json.loads(GOOD_GLB[20 : 20 + struct.unpack_from("<I", GOOD_GLB, 12)[0]])
GLTF_SEED = _gltf_with_data_uris(GOOD_GLB)


def _bytes_of(seed: bytes) -> st.SearchStrategy[bytes]:
    return st.builds(mutate, st.just(seed), edits, st.none() | st.floats(0.0, 1.0, allow_nan=False))


# name: (file suffix, the reader, a strategy for the bytes it reads)
READERS: dict[str, tuple[str, Callable[[Path], object], st.SearchStrategy[bytes]]] = {
    "image-png": (".png", read_image, _bytes_of((CORPUS / "good" / "shape.png").read_bytes())),
    "map-png": (".png", load_map, _bytes_of(GOOD_MAP)),
    "map-png-chunks": (".png", load_map, st.builds(png_with_chunk_edits, st.just(GOOD_MAP), edits)),
    "scene-glb": (".glb", load_scene, _bytes_of(GOOD_GLB)),
    "scene-glb-json": (
        ".glb",
        load_scene,
        st.builds(lambda c: glb_with_json(GOOD_GLB, mutate_json(GLB_JSON, c)), json_edits),
    ),
    "scene-gltf": (".gltf", load_scene, _bytes_of(GLTF_SEED)),
    "scene-gltf-json": (
        ".gltf",
        load_scene,
        st.builds(lambda c: json.dumps(mutate_json(json.loads(GLTF_SEED), c)).encode(), json_edits),
    ),
    "document-glb": (".glb", load_document, _bytes_of(GOOD_GLB)),
    "document-glb-json": (
        ".glb",
        load_document,
        st.builds(lambda c: glb_with_json(GOOD_GLB, mutate_json(GLB_JSON, c)), json_edits),
    ),
    "document-obj": (".obj", load_document, _bytes_of((CORPUS / "good" / "quad.obj").read_bytes())),
    "mesh-obj": (".obj", load_mesh, _bytes_of((CORPUS / "good" / "quad.obj").read_bytes())),
}


def read_or_refuse(reader: Callable[[Path], object], path: Path) -> None:
    """The reader's verdict on ``path``: fine, or an ExtrutoolError; anything else propagates."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a warning is a verdict too (e.g. a shape-less map)
        with contextlib.suppress(ExtrutoolError):
            reader(path)


def _save_crash(name: str, data: bytes, suffix: str) -> Path:
    folder = SAVED / name
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"crash-{hashlib.sha256(data).hexdigest()[:12]}{suffix}"
    path.write_bytes(data)
    return path


@pytest.mark.parametrize("name", sorted(READERS))
def test_readers_accept_or_refuse_mutated_files(name, tmp_path_factory):
    suffix, reader, inputs = READERS[name]
    folder = tmp_path_factory.mktemp(f"fuzz-{name}")
    crashes: list[bytes] = []

    @settings(
        max_examples=RUNS,
        derandomize=not CAMPAIGN,
        deadline=None,
        database=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    )
    @given(data=inputs)
    def check(data):
        path = deliberately_invalid(folder / f"input{suffix}")
        path.write_bytes(data)
        try:
            read_or_refuse(reader, path)
        except Exception:
            crashes.append(data)
            raise

    try:
        check()
    except Exception as error:
        # Hypothesis runs the shrunk example last: that one is kept, and printed, for CI logs.
        data = crashes[-1] if crashes else b""
        saved = _save_crash(name, data, suffix)
        shown = base64.b64encode(data[:4096]).decode()
        raise AssertionError(
            f"{name} crashed ({type(error).__name__}: {error}); kept as {saved}; base64 of its first 4 KiB: {shown}"
        ) from error


def _saved_cases() -> list[Path]:
    return sorted(p for p in SAVED.rglob("*") if p.is_file()) if SAVED.is_dir() else []


@pytest.mark.parametrize("case", _saved_cases(), ids=lambda p: f"{p.parent.name}/{p.name}")
def test_saved_fuzz_cases_stay_fixed(case, tmp_path):
    _, reader, _ = READERS[case.parent.name]
    copy = deliberately_invalid(tmp_path / f"input{case.suffix}")
    copy.write_bytes(case.read_bytes())
    read_or_refuse(reader, copy)


def test_there_are_saved_cases_to_replay():
    """The replay above is not vacuous: the crashes fuzzing found while the readers were written."""
    assert _saved_cases()
