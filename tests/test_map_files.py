"""Map files: PNG 8/16-bit and EXR round trips, untouched shape channel, metadata, inputs."""

from __future__ import annotations

import numpy as np
import pytest

import extrutool
from extrutool.core.errors import InputError, UsageError
from extrutool.core.images import read_image, write_image


@pytest.fixture
def emap():
    mask = np.zeros((24, 40), bool)
    mask[5:15, 8:20] = True
    mask[20, 30:38] = True
    return extrutool.bake(mask, max_distance=16.0)


@pytest.mark.parametrize(("name", "bits"), [("map.png", 8), ("map16.png", 16), ("map.exr", 32)])
def test_round_trip(tmp_path, emap, name, bits):
    path = tmp_path / name
    extrutool.save_map(emap, path, None if bits == 32 else bits)
    loaded = extrutool.load_map(path)
    assert (loaded.shape == emap.shape).all()
    assert loaded.max_distance == emap.max_distance and loaded.size == emap.size
    quantum = 0.0 if bits == 32 else emap.max_distance / ((1 << bits) - 1)
    assert (loaded.distance <= emap.distance + 1e-4).all()
    assert (loaded.distance >= emap.distance - quantum - 1e-4).all()
    a, b = loaded.gradient.astype(np.float64), emap.gradient.astype(np.float64)
    angle = np.arctan2(np.abs(a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]), np.sum(a * b, axis=-1))
    assert np.degrees(angle).max() < (1.0 if bits == 8 else 0.01)


def test_stored_pixels_are_exactly_the_packed_ones(tmp_path, emap):
    """Alpha is data: where A = 0, R, G and B must survive (no premultiplication)."""
    path = tmp_path / "map.png"
    extrutool.save_map(emap, path)
    from PIL import Image  # an independent decoder, with no idea of extrutool's conventions

    with Image.open(path) as image:
        raw = np.asarray(image.convert("RGBA"))
    np.testing.assert_array_equal(raw, emap.to_rgba(8))
    assert (raw[..., 3] == 0).any() and (raw[raw[..., 3] == 0][:, 2] > 0).all()


def test_metadata_travels_in_the_file(tmp_path, emap):
    path = tmp_path / "map.png"
    extrutool.save_map(emap, path)
    metadata = read_image(path).metadata
    assert metadata["extrutool:maxDistance"] == "16.0"
    assert metadata["extrutool:tileable"] == "false"
    assert metadata["extrutool:distanceMethod"] == "exact"


def test_image_without_metadata_is_not_a_map(tmp_path):
    path = tmp_path / "plain.png"
    write_image(np.zeros((4, 4, 4), np.uint8), path)
    with pytest.raises(InputError, match="maxDistance"):
        extrutool.load_map(path)


def test_wrong_suffix_or_bits_is_a_usage_error(tmp_path, emap):
    with pytest.raises(UsageError):
        extrutool.save_map(emap, tmp_path / "map.jpg")
    with pytest.raises(UsageError):
        extrutool.save_map(emap, tmp_path / "map.png", bits=32)


@pytest.mark.parametrize(
    ("suffix", "dtype", "channels"),
    [
        (".png", np.uint8, 1),
        (".png", np.uint16, 2),
        (".png", np.uint8, 3),
        (".png", np.uint16, 4),
        (".tif", np.uint16, 1),
        (".exr", np.float32, 3),
        (".jpg", np.uint8, 3),
    ],
)
def test_inputs_of_every_kind_bake_the_same_shape(tmp_path, suffix, dtype, channels):
    mask = np.zeros((20, 33), bool)  # non-square
    mask[4:12, 6:25] = True
    top = 1.0 if dtype == np.float32 else np.iinfo(dtype).max
    pixels = np.repeat(np.where(mask, top, 0).astype(dtype)[..., None], channels, axis=2)
    if channels in (2, 4):
        pixels[..., -1] = top  # constant alpha: luminance decides
    path = tmp_path / f"shape{suffix}"
    write_image(pixels, path)
    assert (extrutool.bake(path).shape == mask).all()
