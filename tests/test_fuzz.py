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
import warnings
from collections.abc import Callable
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from extrutool.document import load_document
from extrutool.errors import ExtrutoolError
from extrutool.extrusion_map import load_map
from extrutool.gltf_io import load_scene
from extrutool.images import read_image
from extrutool.mesh import load_mesh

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
READERS: dict[str, tuple[str, bytes, Callable[[Path], object]]] = {
    # name: (file suffix, the valid seed, the reader)
    "image-png": (".png", (CORPUS / "good" / "shape.png").read_bytes(), read_image),
    "map-png": (".png", (CORPUS / "good" / "map.png").read_bytes(), load_map),
    "scene-glb": (".glb", GOOD_GLB, load_scene),
    "scene-gltf": (".gltf", _gltf_with_data_uris(GOOD_GLB), load_scene),
    "document-glb": (".glb", GOOD_GLB, load_document),
    "document-obj": (".obj", (CORPUS / "good" / "quad.obj").read_bytes(), load_document),
    "mesh-obj": (".obj", (CORPUS / "good" / "quad.obj").read_bytes(), load_mesh),
}

edits = st.lists(
    st.tuples(
        st.sampled_from(["overwrite", "insert", "delete"]),
        st.floats(0.0, 1.0, allow_nan=False),
        st.binary(min_size=1, max_size=8),
    ),
    min_size=1,
    max_size=6,
)


def mutate(seed: bytes, changes: list[tuple[str, float, bytes]], cut: float | None) -> bytes:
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
    suffix, seed, reader = READERS[name]
    folder = tmp_path_factory.mktemp(f"fuzz-{name}")

    @settings(
        max_examples=RUNS,
        derandomize=not CAMPAIGN,
        deadline=None,
        database=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    )
    @given(changes=edits, cut=st.none() | st.floats(0.0, 1.0, allow_nan=False))
    def check(changes, cut):
        data = mutate(seed, changes, cut)
        path = deliberately_invalid(folder / f"input{suffix}")
        path.write_bytes(data)
        try:
            read_or_refuse(reader, path)
        except Exception:
            crashes.append(data)
            raise

    crashes: list[bytes] = []
    try:
        check()
    except Exception as error:
        # Hypothesis runs the shrunk example last: that one is kept.
        saved = _save_crash(name, crashes[-1], suffix) if crashes else None
        raise AssertionError(f"{name} crashed ({type(error).__name__}: {error}); kept as {saved}") from error


def _saved_cases() -> list[Path]:
    return sorted(p for p in SAVED.rglob("*") if p.is_file()) if SAVED.is_dir() else []


@pytest.mark.parametrize("case", _saved_cases(), ids=lambda p: f"{p.parent.name}/{p.name}")
def test_saved_fuzz_cases_stay_fixed(case, tmp_path):
    _, _, reader = READERS[case.parent.name]
    copy = deliberately_invalid(tmp_path / f"input{case.suffix}")
    copy.write_bytes(case.read_bytes())
    read_or_refuse(reader, copy)


def test_there_are_saved_cases_to_replay():
    """The replay above is not vacuous: the crashes fuzzing found while the readers were written."""
    assert _saved_cases()
