"""The memo that makes applying one map again cheap (extrutool.core.memo): what it serves is what
a process without it writes, byte for byte; content it has not seen (a map file rewritten at the
same path, a map changed in place) is computed afresh; and it holds no more than its budget."""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import extrutool
from extrutool.core import memo
from extrutool.core.errors import InputError
from extrutool.core.images import clear_caches, encode_png, png_bytes, read_image
from extrutool.extrude.apply import asset_to_glb
from tests import procedural
from tests.formats import png_bytes as png_file
from tests.formats import png_chunks

CRATE = Path(__file__).resolve().parents[1] / "assets" / "crate.obj"


@pytest.fixture(autouse=True)
def empty_memo(monkeypatch: pytest.MonkeyPatch):
    monkeypatch.delenv(memo.MEMO_ENV, raising=False)
    clear_caches()
    yield
    clear_caches()


def _shape(size: int, seed: int) -> np.ndarray:
    """Rectangles at random places: a shape with walls and corners everywhere on the map."""
    rng = np.random.default_rng(seed)
    shape = np.zeros((size, size), bool)
    for _ in range(6):
        x, y = rng.integers(0, size - 8, 2)
        w, h = rng.integers(4, size // 3, 2)
        shape[y : y + h, x : x + w] = True
    return shape


@pytest.fixture(scope="module")
def baked() -> extrutool.ExtrusionMap:
    return extrutool.bake(_shape(96, 1), max_distance=16.0)


def _glb(mesh, extrusion_map, **options) -> bytes:
    return asset_to_glb(extrutool.apply(mesh, extrusion_map, depth=0.05, **options))


def _without_memo(monkeypatch: pytest.MonkeyPatch, mesh, extrusion_map, **options) -> bytes:
    with monkeypatch.context() as patch:
        patch.setenv(memo.MEMO_ENV, "0")
        held = len(memo.MEMO)
        glb = _glb(mesh, extrusion_map, **options)
        assert len(memo.MEMO) == held  # off: nothing computed went into it
    return glb


def test_applying_one_map_again_gives_the_bytes_of_a_process_without_the_memo(
    tmp_path: Path, baked, monkeypatch: pytest.MonkeyPatch
) -> None:
    map_path = extrutool.save_map(baked, tmp_path / "map.png")
    first = _glb(CRATE, map_path)
    hits = memo.MEMO.hits
    again = [_glb(CRATE, map_path) for _ in range(2)]
    # The map file, its three images: served, not made again.
    assert memo.MEMO.hits - hits >= 2 * 4
    assert again == [first, first]
    assert _without_memo(monkeypatch, CRATE, map_path) == first
    # A fresh process, its memo off, writes the same file.
    out = tmp_path / "fresh.glb"
    script = "import sys, extrutool as e; e.save_asset(e.apply(sys.argv[1], sys.argv[2], depth=0.05), sys.argv[3])"
    env = {**os.environ, memo.MEMO_ENV: "0"}
    subprocess.run([sys.executable, "-c", script, str(CRATE), str(map_path), str(out)], check=True, env=env)
    assert out.read_bytes() == first


def test_an_atlas_applied_again_gives_the_bytes_it_gives_without_the_memo(
    tmp_path: Path, baked, monkeypatch: pytest.MonkeyPatch
) -> None:
    mesh = procedural.obj_quad(tmp_path / "quad.obj", "panel", "Kd 0.5 0.5 0.5")
    atlas_path = extrutool.save_atlas(
        extrutool.pack_atlas({"a": baked, "b": extrutool.bake(_shape(64, 2))}), tmp_path / "atlas.png"
    )
    options = {"materials": {"panel": "b"}}
    first = _glb(mesh, atlas_path, **options)
    assert _glb(mesh, atlas_path, **options) == first
    assert _without_memo(monkeypatch, mesh, atlas_path, **options) == first


def test_a_map_file_rewritten_at_the_same_path_is_read_again(tmp_path: Path, baked, monkeypatch) -> None:
    map_path = extrutool.save_map(baked, tmp_path / "map.png")
    before = _glb(CRATE, map_path)
    # The same length, the same modification time, other content: a cache keyed by the path, its
    # size or its time would serve the old map.
    stat = map_path.stat()
    chunks = png_chunks(map_path.read_bytes())
    old = b"extrutool:maxDistance\x0016.0"
    assert (b"tEXt", old) in chunks
    rewritten = png_file([(kind, b"extrutool:maxDistance\x0032.0" if data == old else data) for kind, data in chunks])
    assert len(rewritten) == stat.st_size
    map_path.write_bytes(rewritten)
    os.utime(map_path, ns=(stat.st_atime_ns, stat.st_mtime_ns))
    after = _glb(CRATE, map_path)
    assert after != before
    assert extrutool.load_map(map_path).max_distance == 32.0
    assert after == _without_memo(monkeypatch, CRATE, map_path)


def test_a_map_changed_in_place_between_applies_gives_the_new_result(monkeypatch: pytest.MonkeyPatch) -> None:
    emap = extrutool.bake(_shape(96, 3), max_distance=16.0)
    before = _glb(CRATE, emap)
    emap.distance[10:30, 10:30] *= 0.5  # the arrays of the very object applied before
    emap.shape[40:60, 40:60] = ~emap.shape[40:60, 40:60]
    after = _glb(CRATE, emap)
    assert after != before
    assert after == _without_memo(monkeypatch, CRATE, emap)
    # The same arrays with another field: another map.
    farther = dataclasses.replace(emap, max_distance=2 * emap.max_distance)
    assert _glb(CRATE, farther) == _without_memo(monkeypatch, CRATE, farther) != after


def test_a_map_read_from_a_file_is_the_callers_own(tmp_path: Path, baked) -> None:
    map_path = extrutool.save_map(baked, tmp_path / "map.png")
    first = extrutool.apply(CRATE, map_path, depth=0.05)
    expected = asset_to_glb(first)
    held = first.extrusion_map
    for array in (held.shape, held.distance, held.gradient, held.stored_rgba):
        array[...] = 0  # writable, and the caller's: the next apply reads the file's map
    assert _glb(CRATE, map_path) == expected


def test_an_unreadable_map_file_is_refused_as_without_the_memo(tmp_path: Path) -> None:
    bad = tmp_path / "map.png"
    bad.write_bytes(b"\x89PNG\r\n\x1a\n" + b"not an image" * 10)
    with pytest.raises(InputError) as direct:
        read_image(bad)
    with pytest.raises(InputError) as applied:
        extrutool.apply(CRATE, bad, depth=0.05)
    assert (applied.value.message, applied.value.path) == (direct.value.message, direct.value.path)
    assert len(memo.MEMO) == 0


def test_the_memo_holds_no_more_than_its_budget(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(memo.MEMO_ENV, "1")
    budget = 1 << 20
    assert memo.memo_budget() == budget
    rng = np.random.default_rng(4)
    images = [rng.integers(0, 256, (96, 96, 4), dtype=np.uint8) for _ in range(40)]  # ~37 KB each as PNG
    encoded = 0
    for pixels in images:
        data = encode_png(pixels)
        assert data == png_bytes(pixels)
        encoded += len(data)
        assert memo.MEMO.held_bytes <= budget
    assert encoded > 1.2 * budget
    assert 0 < len(memo.MEMO) < len(images)
    hits, misses = memo.MEMO.hits, memo.MEMO.misses
    encode_png(images[-1])  # the latest is held
    assert (memo.MEMO.hits, memo.MEMO.misses) == (hits + 1, misses)
    encode_png(images[0])  # the first made way
    assert (memo.MEMO.hits, memo.MEMO.misses) == (hits + 1, misses + 1)
    memo.MEMO.put(b"too large", b"", budget + 1)  # a value larger than the whole budget is not held
    assert memo.MEMO.get(b"too large") is None
    assert memo.MEMO.held_bytes <= budget
    clear_caches()
    assert (len(memo.MEMO), memo.MEMO.held_bytes) == (0, 0)


def test_png_encodings_are_told_apart_by_their_pixels_and_metadata() -> None:
    pixels = np.zeros((8, 8, 4), np.uint8)
    made = {}
    for name, (image, metadata) in {
        "plain": (pixels, None),
        "tagged": (pixels, {"extrutool:size": "8x8"}),
        "tagged otherwise": (pixels, {"extrutool:size": "9x9"}),
        "another dtype": (pixels.astype(np.uint16), None),
        "another shape": (pixels.reshape(4, 16, 4), None),
    }.items():
        made[name] = encode_png(image, metadata)
        assert made[name] == png_bytes(image, metadata), name
        assert encode_png(image, metadata) == made[name], name
    assert len(set(made.values())) == len(made)


def _resident_bytes() -> int:
    with open("/proc/self/statm") as statm:
        return int(statm.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


@pytest.mark.skipif(not Path("/proc/self/statm").exists(), reason="resident memory is read from /proc")
def test_many_applies_hold_no_more_memory_than_the_budget(
    tmp_path: Path, baked, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv(memo.MEMO_ENV, "4")
    budget = 4 << 20
    tiled = extrutool.ExtrusionMap(  # 288² texels: its decoded arrays take 1.7 MB
        shape=np.tile(baked.shape, (3, 3)),
        distance=np.tile(baked.distance, (3, 3)),
        gradient=np.tile(baked.gradient, (3, 3, 1)),
        max_distance=baked.max_distance,
    )
    map_path = extrutool.save_map(tiled, tmp_path / "map.png")
    chunks = png_chunks(map_path.read_bytes())
    mesh = [extrutool.surface_mesh(*_quad())]

    def apply_another_map_file(step: int) -> None:
        # Another file each time, the memo's worst case: every apply's decoded map is a
        # new entry. A text chunk extrutool does not read makes it another file of the same map,
        # whose images (and their encoding) the memo then serves.
        marked = [*chunks[:-1], (b"tEXt", f"test:step\x00{step}".encode("ascii")), chunks[-1]]
        map_path.write_bytes(png_file(marked))
        asset_to_glb(extrutool.apply(mesh, map_path, depth=0.05, floor=True, normal_map=False, charts="off"))
        assert memo.MEMO.held_bytes <= budget

    for step in range(10):  # the allocator's pools, and the memo filled to its budget
        apply_another_map_file(step)
    settled = _resident_bytes()
    for step in range(10, 50):
        apply_another_map_file(step)
    grown = _resident_bytes() - settled
    # Without the budget, these 40 applies would hold some 70 MB.
    assert grown < budget + (24 << 20), f"resident memory grew by {grown / (1 << 20):.1f} MiB"


def _quad() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    positions = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], np.float32)
    indices = np.array([[0, 1, 2], [0, 2, 3]], np.uint32)
    uvs = np.array([[0, 1], [1, 1], [1, 0], [0, 0]], np.float32)
    return positions, indices, uvs
