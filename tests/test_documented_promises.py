"""Promises the docs make that nothing else pins (issue 19, item 6), each checked against what
the test itself put in: the OBJ's MTL colours and textures (docs/cli.md, apply), morph targets
through ``unwrap``, ``validate``'s verdict on warnings alone and the validator it runs (never the
working directory's), a targeted material's own textures, and the 256-step limit of
``--max-steps``. The expected colours of the previews come from ``tests/brdf_reference.py``'s
numpy shading of the documented model, not from a render."""

from __future__ import annotations

import io
import json
import math
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pygltflib
import pytest
import trimesh
from PIL import Image

import extrutool
from extrutool.commands.main import main
from extrutool.core.errors import ExtrutoolWarning, InputError, UsageError
from extrutool.core.march import MAX_STEPS_LIMIT
from extrutool.demo import builtin
from extrutool.gltf.document import empty_document, load_document
from extrutool.gltf.extras import material_from_extras

from . import procedural
from .brdf_reference import MIN_ROUGHNESS, lit_color, srgb_decode, srgb_encode
from .conftest import deliberately_invalid
from .glb import image_bytes, read_glb, write_glb
from .test_docs_coverage import real_schema_fields

REPO = Path(__file__).resolve().parents[1]
DOCS = REPO / "docs"

# The preview's view of the quad (facing +Z, 1 x 1, centred): straight on, an odd size so that
# the centre pixel's ray runs exactly along the axis.
EYE = (0.0, 0.0, 3.0)
FOV_DEG = 35.0
PREVIEW_SIZE = 33
LIGHT = (0.3, 0.4, 1.0)
#: Levels the preview may differ from the numpy shading (8-bit rounding on both sides, float32).
COLOUR_TOLERANCE = 3


@pytest.fixture
def work(request, tmp_path_factory) -> Path:
    """The test's own folder. Not ``tmp_path``: the .glb files written here are validated with
    the session's shared folders, in one node call at its end (tests/conftest.py), rather than
    one call after each test."""
    return tmp_path_factory.mktemp(re.sub(r"\W+", "-", request.node.name)[:48])


def _run(argv: list[str], capfd) -> tuple[int, str, str]:
    status = main(argv)
    captured = capfd.readouterr()
    return status, captured.out, captured.err


def _extrusion_map(folder: Path) -> Path:
    """A map whose shape is the middle half of the UV square: the quad's centre is a top face."""
    mask = np.zeros((32, 32), bool)
    mask[8:24, 8:24] = True
    path = folder / "square-map.png"
    extrutool.save_map(extrutool.bake(mask, max_distance=8.0), path)
    return path


# --- OBJ files bring their MTL diffuse colours (Kd) and textures (map_Kd) ------------------------

KD = (0.6, 0.25, 0.1)
#: The texture's quadrants (top-left, top-right, bottom-left, bottom-right as the image shows them).
QUADRANTS = ((200, 40, 40), (40, 180, 60), (50, 70, 210), (150, 150, 150))


def _quadrant_texture(path: Path) -> np.ndarray:
    """A 4 x 4 RGB PNG of four 2 x 2 quadrants (row 0 at the top), written by PIL."""
    pixels = np.zeros((4, 4, 3), np.uint8)
    for number, colour in enumerate(QUADRANTS):
        row, col = divmod(number, 2)
        pixels[2 * row : 2 * row + 2, 2 * col : 2 * col + 2] = colour
    Image.fromarray(pixels).save(path)
    return pixels


def _base_colour_texture(path: Path) -> tuple[dict, np.ndarray, bytes]:
    """The first material of the .glb at ``path``, its base colour image decoded, and its bytes."""
    document, blob = read_glb(path)
    material = document["materials"][0]
    texture = document["textures"][material["pbrMetallicRoughness"]["baseColorTexture"]["index"]]
    data = image_bytes(document, blob, texture["source"])
    return material, np.asarray(Image.open(io.BytesIO(data)).convert("RGB")), data


def _pixel_of(point: tuple[float, float]) -> tuple[int, int]:
    """(row, column) of the pixel whose centre sees the quad's point (x, y, 0), by the pinhole
    model of the docs (eye on +Z looking at the origin, up +Y, vertical field of view)."""
    half_height = EYE[2] * math.tan(math.radians(FOV_DEG) / 2.0)
    column = (point[0] / half_height + 1.0) * PREVIEW_SIZE / 2.0 - 0.5
    row = (1.0 - point[1] / half_height) * PREVIEW_SIZE / 2.0 - 0.5
    return round(row), round(column)


def _expected_srgb(base_linear: tuple[float, float, float], point: tuple[float, float], material: dict) -> np.ndarray:
    """The 8-bit colour the documented model gives the quad at ``point`` (x, y, 0), lit by LIGHT."""
    pbr = material.get("pbrMetallicRoughness", {})
    position = np.array([point[0], point[1], 0.0])
    view = np.asarray(EYE) - position
    light = np.asarray(LIGHT) / np.linalg.norm(LIGHT)
    linear = lit_color(
        np.asarray([base_linear], np.float64),
        np.array([pbr.get("metallicFactor", 1.0)], np.float64),
        np.clip(np.array([pbr.get("roughnessFactor", 1.0)], np.float64), MIN_ROUGHNESS, 1.0),
        np.array([[0.0, 0.0, 1.0]]),
        (view / np.linalg.norm(view))[None],
        light[None],
    )
    return np.round(srgb_encode(np.clip(linear[0], 0.0, 1.0)) * 255.0)


def _preview(asset: Path, out: Path, capfd) -> np.ndarray:
    argv = ["preview", str(asset), "--output", str(out), "--size", f"{PREVIEW_SIZE}x{PREVIEW_SIZE}"]
    argv += ["--eye", ",".join(map(str, EYE)), "--target", "0,0,0", "--fov", str(FOV_DEG)]
    argv += ["--light", ",".join(map(str, LIGHT))]
    status, _, err = _run(argv, capfd)
    assert status == 0, err
    return np.asarray(Image.open(out).convert("RGBA"))


def test_obj_diffuse_colour_becomes_the_base_colour_factor_and_shows_in_the_preview(work, gl, capfd):
    """Kd is the glTF material's baseColorFactor, through unwrap and apply alike, and the preview
    shades the quad (and the extrusion's top face) in it."""
    obj = procedural.obj_quad(work / "painted.obj", "paint", f"Kd {KD[0]} {KD[1]} {KD[2]}")
    unwrapped, applied = work / "unwrapped.glb", work / "applied.glb"
    assert _run(["unwrap", str(obj), "--output", str(unwrapped), "--resolution", "64"], capfd)[0] == 0
    argv = ["apply", str(obj), "--map", str(_extrusion_map(work)), "-o", str(applied), "--depth", "0.05"]
    status, _, err = _run(argv, capfd)
    assert status == 0, err
    for asset in (unwrapped, applied):
        material = read_glb(asset)[0]["materials"][0]
        assert material["name"] == "paint"
        # trimesh keeps Kd as 8-bit levels: within one level of the file's numbers.
        assert material["pbrMetallicRoughness"]["baseColorFactor"] == pytest.approx([*KD, 1.0], abs=1 / 255)
        image = _preview(asset, work / f"{asset.stem}.png", capfd)
        row, column = _pixel_of((0.0, 0.0))
        expected = _expected_srgb(KD, (0.0, 0.0), material)
        assert image[row, column, 3] == 255
        assert np.abs(image[row, column, :3].astype(float) - expected).max() <= COLOUR_TOLERANCE, (
            asset.name,
            image[row, column],
            expected,
        )


def test_obj_texture_becomes_the_base_colour_texture_and_shows_in_the_preview(work, gl, capfd):
    """map_Kd's PNG is carried as the file's own bytes into baseColorTexture (unwrap and apply),
    and the preview shows each of its quadrants where the UVs put it."""
    pixels = _quadrant_texture(work / "quadrants.png")
    # The texture alone: Kd is not multiplied in.
    obj = procedural.obj_quad(work / "painted.obj", "paint", "Kd 0.5 0.5 0.5\nmap_Kd quadrants.png")
    unwrapped, applied = work / "unwrapped.glb", work / "applied.glb"
    assert _run(["unwrap", str(obj), "-o", str(unwrapped), "--resolution", "64"], capfd)[0] == 0
    status, _, err = _run(
        ["apply", str(obj), "-m", str(_extrusion_map(work)), "-o", str(applied), "--depth", "0.05"], capfd
    )
    assert status == 0, err
    for asset in (unwrapped, applied):
        material, decoded, data = _base_colour_texture(asset)
        assert material["pbrMetallicRoughness"]["baseColorFactor"] == [1.0, 1.0, 1.0, 1.0]
        assert data == (work / "quadrants.png").read_bytes()
        np.testing.assert_array_equal(decoded, pixels)
    material = read_glb(unwrapped)[0]["materials"][0]
    image = _preview(unwrapped, work / "unwrapped.png", capfd)
    # Quadrant centres: UV (0.25, 0.25) is the quad's top-left quarter, (-0.25, 0.25) in x, y.
    for number, colour in enumerate(QUADRANTS):
        row, col = divmod(number, 2)
        point = (-0.25 + 0.5 * col, 0.25 - 0.5 * row)
        base = tuple(srgb_decode(np.asarray(colour) / 255.0))
        expected = _expected_srgb(base, point, material)
        seen = image[_pixel_of(point)][:3].astype(float)
        assert np.abs(seen - expected).max() <= COLOUR_TOLERANCE, (number, seen, expected)


# --- unwrap copies morph targets -----------------------------------------------------------------


def _morphing_sphere(
    path: Path, *, spread: float = 0.05, targets: bool = True, morphed: bool = False
) -> tuple[np.ndarray, list[dict[str, np.ndarray]]]:
    """An icosphere (every vertex its own position) with two morph targets (weights 0.5 and
    0.25) of POSITION and NORMAL deltas unique to each vertex, up to ``spread``; without
    ``targets`` none, and ``morphed`` moves the positions by the weighted deltas instead.
    Returns the positions and the targets' deltas."""
    sphere = trimesh.creation.icosphere(subdivisions=1, radius=0.5)
    positions = np.asarray(sphere.vertices, np.float32)
    rng = np.random.default_rng(19)
    deltas = [
        {name: rng.uniform(-spread, spread, positions.shape).astype(np.float32) for name in ("POSITION", "NORMAL")}
        for _ in range(2)
    ]
    if morphed:
        positions = positions + 0.5 * deltas[0]["POSITION"] + 0.25 * deltas[1]["POSITION"]
    if not targets or morphed:
        deltas = []
    document = empty_document(path)
    gltf = document.gltf
    attributes = pygltflib.Attributes(
        POSITION=document.add_accessor(positions, bounds=True),
        NORMAL=document.add_accessor(np.asarray(sphere.vertex_normals, np.float32)),
    )
    targets = [
        {name: document.add_accessor(values, bounds=name == "POSITION") for name, values in target.items()}
        for target in deltas
    ]
    indices = document.add_accessor(np.asarray(sphere.faces, np.uint16).reshape(-1), target=34963)
    primitive = pygltflib.Primitive(attributes=attributes, indices=indices, targets=targets or None)
    weights = [0.5, 0.25] if deltas else None
    gltf.meshes.append(pygltflib.Mesh(name="morphing", primitives=[primitive], weights=weights))
    gltf.nodes.append(pygltflib.Node(mesh=0, name="morphing"))
    gltf.scenes[0].nodes.append(0)
    document.save(path)
    return positions, deltas


def test_unwrap_copies_morph_targets_to_the_split_vertices(work, capfd):
    """Each output vertex carries the deltas of the input vertex it was split from (found by its
    position, which is unique on the sphere): xatlas's vertex map, checked from the outside."""
    source, out = work / "morphing.glb", work / "morphing-uv.glb"
    positions, deltas = _morphing_sphere(source)
    status, _, err = _run(["unwrap", str(source), "-o", str(out), "--resolution", "128"], capfd)
    assert status == 0, err
    document = load_document(out)
    mesh = document.gltf.meshes[0]
    assert mesh.weights == [0.5, 0.25]
    (primitive,) = mesh.primitives
    written = document.read(primitive.attributes.POSITION)
    assert len(written) > len(positions), "no seam split a vertex: the test would not show the re-indexing"
    differences = np.linalg.norm(written[:, None, :] - positions[None, :, :], axis=2)
    origin = differences.argmin(axis=1)
    assert differences[np.arange(len(written)), origin].max() == 0.0
    assert primitive.targets is not None and len(primitive.targets) == len(deltas)
    for number, (target, expected) in enumerate(zip(primitive.targets, deltas, strict=True)):
        assert set(target) == set(expected), number
        for name, values in expected.items():
            np.testing.assert_array_equal(document.read(target[name]), values[origin], err_msg=f"{number} {name}")


def test_the_preview_draws_morph_targets_in_the_bind_pose(work, gl):
    """rendering.md: morph targets are drawn in the bind pose. Weights of 0.5 and 0.25 on deltas
    of up to 0.3 would move the silhouette by pixels; the render is the sphere without them."""
    paths = {name: work / f"{name}.glb" for name in ("morphing", "plain", "morphed")}
    _morphing_sphere(paths["morphing"], spread=0.3)
    _morphing_sphere(paths["plain"], targets=False)
    _morphing_sphere(paths["morphed"], spread=0.3, morphed=True)  # what drawing the weights would show
    camera = extrutool.Camera(eye=(0.0, 0.0, 3.0), target=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0), fov_deg=FOV_DEG)
    drawn = {name: extrutool.preview(path, size=(32, 32), camera=camera) for name, path in paths.items()}
    np.testing.assert_array_equal(drawn["morphing"], drawn["plain"])
    moved = (drawn["morphed"][..., 3] > 0) != (drawn["plain"][..., 3] > 0)
    assert moved.sum() >= 10, "the weighted deltas would not show: the comparison could not fail"


# --- validate: warnings alone fail it; the working directory's node_modules is never used -------


def _asset_with_a_warning(folder: Path, *, warning: bool = True) -> Path:
    """A plain quad whose material sets alphaCutoff without MASK: the Khronos validator's
    MATERIAL_ALPHA_CUTOFF_INVALID_MODE, a warning, with no error (without it: infos only)."""
    obj = folder / "quad.obj"
    builtin.write_obj(builtin.quad(), obj)
    plain = folder / "plain.glb"
    load_document(obj).save(plain)
    document, blob = read_glb(plain)
    document["materials"] = [{"name": "cut", "alphaCutoff": 0.3} if warning else {"name": "cut"}]
    document["meshes"][0]["primitives"][0]["material"] = 0
    path = folder / ("warned.glb" if warning else "clean.glb")
    return deliberately_invalid(write_glb(path, document, blob)) if warning else write_glb(path, document, blob)


def test_validate_fails_on_a_warning_alone(work, capfd, gltf_validator):
    warned, clean = _asset_with_a_warning(work), _asset_with_a_warning(work, warning=False)
    status, out, _ = _run(["validate", str(warned)], capfd)
    assert status == 1
    assert "warning: MATERIAL_ALPHA_CUTOFF_INVALID_MODE" in out and " 0 errors, 1 warnings" in out
    status, out, _ = _run(["validate", str(warned), "--json"], capfd)
    report = json.loads(out)
    assert status == 1 and report["ok"] is False and report["errors"] == 0 and report["warnings"] == 1
    # Infos alone pass: it is the warning that fails the asset.
    status, out, _ = _run(["validate", str(clean)], capfd)
    assert status == 0, out


_FAKE_VALIDATOR = """
const fs = require("fs");
const path = require("path");
fs.writeFileSync(path.join(__dirname, "..", "..", "fake-validator-ran"), "yes");
const clean = {numErrors: 0, numWarnings: 0, numInfos: 0, numHints: 0, messages: []};
module.exports = {validateBytes: async () => ({issues: clean})};
"""


def test_validate_never_runs_the_working_directorys_validator(work, gltf_validator):
    """An asset's folder may hold a node_modules of its own: ``validate`` run there uses the
    validator it found itself (EXTRUTOOL_NODE_MODULES, or a node_modules above the package), and
    with none of those it says so rather than run the folder's. The package is run from a copy
    with no node_modules above it, so that the folder's would be the only one node could find."""
    from extrutool.gltf.validate import find_node_modules

    real = find_node_modules()
    work, package = work / "work", work / "installed"
    fake = work / "node_modules" / "gltf-validator"
    fake.mkdir(parents=True)
    (fake / "package.json").write_text(json.dumps({"name": "gltf-validator", "version": "0.0.0", "main": "index.js"}))
    (fake / "index.js").write_text(_FAKE_VALIDATOR)
    asset = _asset_with_a_warning(work)
    marker = work / "fake-validator-ran"
    shutil.copytree(REPO / "extrutool", package / "extrutool", ignore=shutil.ignore_patterns("__pycache__"))
    assert not any((folder / "node_modules").exists() for folder in package.parents)

    # Control: the fake is a working validator for whatever resolves modules from the folder.
    node = shutil.which("node")
    probe = "require('gltf-validator').validateBytes().then(r => console.log(r.issues.numWarnings))"
    control = subprocess.run([node, "-e", probe], cwd=work, capture_output=True, text=True, timeout=60)
    assert control.stdout.strip() == "0" and marker.exists(), control.stderr
    marker.unlink()

    env = {key: value for key, value in os.environ.items() if key != "EXTRUTOOL_NODE_MODULES"}
    env["PYTHONPATH"] = str(package)
    command = [sys.executable, "-m", "extrutool", "validate", asset.name]
    ran = subprocess.run(command, cwd=work, env={**env, "EXTRUTOOL_NODE_MODULES": str(real)}, **_TEXT)
    assert ran.returncode == 1, ran.stdout + ran.stderr
    assert "MATERIAL_ALPHA_CUTOFF_INVALID_MODE" in ran.stdout and not marker.exists()

    ran = subprocess.run(command, cwd=work, env=env, **_TEXT)
    assert ran.returncode == 1 and not marker.exists(), ran.stdout + ran.stderr
    (line,) = ran.stderr.strip().splitlines()
    assert line.startswith("extrutool: error:") and "needs node and the npm package gltf-validator" in line


_TEXT = {"capture_output": True, "text": True, "timeout": 120}


# --- a targeted material keeps its own textures, with a warning ----------------------------------


def _textured_quad(folder: Path) -> tuple[Path, bytes, bytes]:
    """A quad whose material has its own base colour texture and normal map (PNGs made by PIL);
    returns the asset and the two images' bytes."""
    obj = folder / "quad.obj"
    builtin.write_obj(builtin.quad(), obj)
    document = load_document(obj)
    gltf = document.gltf
    encoded = []
    for name, colour in (("paint", (180, 90, 30)), ("bumps", (128, 128, 255))):
        buffer = io.BytesIO()
        Image.new("RGB", (4, 4), colour).save(buffer, format="PNG")
        encoded.append(buffer.getvalue())
        gltf.images.append(pygltflib.Image(bufferView=document.add_view(encoded[-1]), mimeType="image/png", name=name))
        gltf.textures.append(pygltflib.Texture(source=len(gltf.images) - 1, name=name))
    gltf.materials.append(
        pygltflib.Material(
            name="own",
            pbrMetallicRoughness=pygltflib.PbrMetallicRoughness(baseColorTexture=pygltflib.TextureInfo(index=0)),
            normalTexture=pygltflib.NormalMaterialTexture(index=1),
        )
    )
    primitive = gltf.meshes[0].primitives[0]
    primitive.material = 0
    # Its own normal map wants a tangent space, which the asset brings (the validator warns without).
    primitive.attributes.TANGENT = document.add_accessor(np.tile(np.float32([1, 0, 0, 1]), (4, 1)))
    path = folder / "own-textures.glb"
    document.save(path)
    return path, encoded[0], encoded[1]


def _fallback_textures(document: dict) -> list[int]:
    return [n for n, t in enumerate(document.get("textures", [])) if t.get("extras", {}).get("extrutool")]


def test_a_targeted_material_keeps_its_own_textures_with_a_warning(work, capfd):
    source, paint, bumps = _textured_quad(work)
    extrusion_map, out = _extrusion_map(work), work / "kept.glb"
    status, _, err = _run(["apply", str(source), "-m", str(extrusion_map), "-o", str(out), "--depth", "0.05"], capfd)
    assert status == 0, err
    warnings_printed = err.strip().splitlines()
    assert all(line.startswith("extrutool: warning: ") for line in warnings_printed), err
    assert any("keeps its base colour texture" in line for line in warnings_printed), err
    assert any("keeps its own normal map" in line for line in warnings_printed), err
    document, blob = read_glb(out)
    (material,) = document["materials"]
    base = document["textures"][material["pbrMetallicRoughness"]["baseColorTexture"]["index"]]["source"]
    normal = document["textures"][material["normalTexture"]["index"]]["source"]
    assert image_bytes(document, blob, base) == paint and image_bytes(document, blob, normal) == bumps
    assert material.get("alphaMode", "OPAQUE") == "OPAQUE"  # no mask went in, so no MASK either
    assert "extrutool" in material["extras"] and _fallback_textures(document) == []  # neither fallback embedded

    # The library says both with an ExtrutoolWarning.
    with pytest.warns(ExtrutoolWarning) as caught:
        extrutool.apply(source, extrusion_map, depth=0.05)
    said = [str(warning.message) for warning in caught]
    assert any("keeps its base colour texture" in m for m in said) and any("own normal map" in m for m in said)
    # With a floor no mask is wanted: the texture is kept with no warning about it.
    floor = work / "floor.glb"
    argv = ["apply", str(source), "-m", str(extrusion_map), "-o", str(floor), "--depth", "0.05", "--floor"]
    status, _, err = _run(argv, capfd)
    assert status == 0 and "base colour texture" not in err and "keeps its own normal map" in err, err
    document, blob = read_glb(floor)
    (material,) = document["materials"]
    base = document["textures"][material["pbrMetallicRoughness"]["baseColorTexture"]["index"]]["source"]
    assert image_bytes(document, blob, base) == paint


# --- the 256 limit of --max-steps ----------------------------------------------------------------


def test_max_steps_is_limited_to_256_everywhere_it_is_given(work, capfd, gl):
    assert MAX_STEPS_LIMIT == 256
    mesh = work / "quad.obj"
    builtin.write_obj(builtin.quad(), mesh)
    extrusion_map = _extrusion_map(work)
    apply_argv = ["apply", str(mesh), "-m", str(extrusion_map), "--depth", "0.05", "-o"]

    refused = work / "refused.glb"
    status, _, err = _run([*apply_argv, str(refused), "--max-steps", "257"], capfd)
    (line,) = err.strip().splitlines()
    assert status == 2 and "argument --max-steps" in line and "256" in line and not refused.exists()

    accepted = work / "accepted.glb"
    assert _run([*apply_argv, str(accepted), "--max-steps", "256"], capfd)[0] == 0
    assert read_glb(accepted)[0]["materials"][0]["extras"]["extrutool"]["maxSteps"] == 256

    preview = ["preview", str(accepted), "--size", "8x8", "-o"]
    status, _, err = _run([*preview, str(work / "refused.png"), "--max-steps", "257"], capfd)
    (line,) = err.strip().splitlines()
    assert status == 2 and "argument --max-steps" in line and "256" in line
    assert not (work / "refused.png").exists()
    assert _run([*preview, str(work / "accepted.png"), "--max-steps", "256"], capfd)[0] == 0

    with pytest.raises(UsageError, match="maxSteps must be between 1 and 256"):
        extrutool.apply(mesh, extrusion_map, depth=0.05, max_steps=257)
    # An asset that says 257 is refused by the reader, naming the field.
    document, blob = read_glb(accepted)
    document["materials"][0]["extras"]["extrutool"]["maxSteps"] = 257
    edited = deliberately_invalid(write_glb(work / "edited.glb", document, blob))
    status, _, err = _run(["preview", str(edited), "-o", str(work / "edited.png"), "--size", "8x8"], capfd)
    assert status == 1 and "maxSteps must be between 1 and 256" in err, err


def test_the_docs_state_the_step_limit_the_code_has():
    """Every place the docs give the limit names MAX_STEPS_LIMIT, in the page that owns the flag."""
    cli, formats, library = ((DOCS / name).read_text() for name in ("cli.md", "format.md", "library.md"))
    limit = str(MAX_STEPS_LIMIT)
    assert re.search(r"`--max-steps` is the march's step budget[^.]*at most (\d+)", cli).group(1) == limit
    assert re.search(r"`--max-steps N` overrides[^.]*?1 to (\d+)", cli, re.S).group(1) == limit
    assert re.search(r"`maxSteps` \| the march's step budget, 1 to (\d+)", formats).group(1) == limit
    assert re.search(r"`max_steps` \(1 to (\d+)\)", library).group(1) == limit


# --- Flags and schema fields no other test exercised (found by tests/test_docs_coverage.py) -----

_VALID_EXTRAS = {
    "version": 3,
    "extrusionMap": {"index": 0, "texCoord": 0, "digest": "sha256:" + "ab" * 32},
    "depth": 0.08,
    "maxDistance": 64.0,
    "mapSize": [512, 512],
    "distanceMethod": "exact",
    "tiles": [1.0, 1.0],
    "tileable": False,
    "maxSteps": 64,
    "outward": 0.0,
    "fallbacks": {"baseColorTexture": "sha256:" + "cd" * 32},
    "mapRegion": [0, 0, 512, 512],
    "floor": True,
    "chartMap": {"index": 1, "digest": "sha256:" + "ef" * 32},
}

#: Per documented field: a value the docs rule out (format.md's table and "Versions").
_WRONG_VALUES = {
    "version": 4,
    "extrusionMap.index": -1,
    "extrusionMap.texCoord": -1,
    "extrusionMap.digest": "sha256:ABC",
    "depth": 0.0,
    "maxDistance": -1.0,
    "mapSize": [512],
    "distanceMethod": "nearest",
    "tiles": [1.0, "x"],
    "tileable": "no",
    "maxSteps": 257,
    "outward": 64.0,
    "fallbacks": "sha256:" + "cd" * 32,
    "mapRegion": [0, 0, 256, 256],
    "floor": "yes",
    "chartMap.index": "one",
    "chartMap.digest": 7,
}


def _with(extras: dict, field: str, value: object) -> dict:
    edited = json.loads(json.dumps(extras))
    *parents, leaf = field.split(".")
    target = edited
    for parent in parents:
        target = target[parent]
    target[leaf] = value
    return edited


def test_the_full_extras_of_the_docs_read_back():
    read = material_from_extras({"extrutool": _VALID_EXTRAS}, "asset.glb", "m")
    assert read.material.floor is True and read.material.map_region == (0, 0, 512, 512)
    assert read.map_texture == 0 and read.chart_texture == 1 and read.chart_digest == "sha256:" + "ef" * 32
    assert dict(read.fallbacks) == {"baseColorTexture": "sha256:" + "cd" * 32}


@pytest.mark.parametrize("field", sorted(_WRONG_VALUES))
def test_every_schema_field_is_read_and_checked(field):
    """format.md: "Reading validates every field; ... a missing field or a value out of range is a
    clear error". Each field, given a value the docs rule out, is refused naming the field."""
    assert set(_WRONG_VALUES) == real_schema_fields()
    with pytest.raises(InputError) as refused:
        material_from_extras({"extrutool": _with(_VALID_EXTRAS, field, _WRONG_VALUES[field])}, "asset.glb", "m")
    name = "schema version" if field == "version" else field.split(".")[-1]
    if field == "fallbacks":
        name = "fallbacks"
    assert name in refused.value.message, refused.value.message


@pytest.mark.parametrize(
    "field", ["extrusionMap", "depth", "maxDistance", "mapSize", "distanceMethod", "tiles", "tileable", "maxSteps"]
)
def test_a_missing_required_field_is_named(field):
    edited = json.loads(json.dumps(_VALID_EXTRAS))
    del edited[field]
    with pytest.raises(InputError, match=f"missing field.*{field}"):
        material_from_extras({"extrutool": edited}, "asset.glb", "m")


@pytest.mark.parametrize(
    "version, field", [(1, "mapRegion"), (1, "floor"), (2, "floor"), (2, "chartMap"), (1, "chartMap")]
)
def test_a_field_of_a_later_version_is_refused_naming_the_version_it_needs(version, field):
    edited = {k: v for k, v in _VALID_EXTRAS.items() if k not in ("mapRegion", "floor", "chartMap")}
    edited["version"] = version
    if version == 2:
        edited["mapRegion"] = [0, 0, 512, 512]
    edited[field] = _VALID_EXTRAS[field]
    with pytest.raises(InputError, match=f"{field} needs schema version"):
        material_from_extras({"extrutool": edited}, "asset.glb", "m")


@pytest.fixture(scope="module")
def inputs(tmp_path_factory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("flags")
    mask = np.zeros((32, 32), bool)
    mask[8:24, 8:24] = True
    extrusion_map = folder / "map.png"
    extrutool.save_map(extrutool.bake(mask, max_distance=8.0), extrusion_map)
    quad = folder / "quad.obj"
    builtin.write_obj(builtin.quad(), quad)
    box = folder / "box.obj"
    builtin.write_obj(builtin.box(), box)
    glb = folder / "quad.glb"
    extrutool.save_asset(extrutool.apply(quad, extrusion_map, depth=0.05), glb)
    return {"map": extrusion_map, "quad": quad, "box": box, "glb": glb}


def test_apply_no_normal_map_leaves_out_the_normal_map_and_tangents(inputs, work, capfd):
    with_normals, without = work / "with.glb", work / "without.glb"
    argv = ["apply", str(inputs["quad"]), "-m", str(inputs["map"]), "--depth", "0.05", "-o"]
    assert _run([*argv, str(with_normals)], capfd)[0] == 0
    assert _run([*argv, str(without), "--no-normal-map"], capfd)[0] == 0
    for path, expected in ((with_normals, True), (without, False)):
        document = read_glb(path)[0]
        (material,) = document["materials"]
        attributes = document["meshes"][0]["primitives"][0]["attributes"]
        assert ("normalTexture" in material) is expected and ("TANGENT" in attributes) is expected, path.name
        assert "fallbacks" in material["extras"]["extrutool"]
        assert ("normalTexture" in material["extras"]["extrutool"]["fallbacks"]) is expected
        assert "baseColorTexture" in material["pbrMetallicRoughness"]  # the mask stays either way
    assert without.stat().st_size < with_normals.stat().st_size


def _uv_scale(document, primitive) -> np.ndarray:
    """Per triangle edge of ``primitive``'s atlas (TEXCOORD_1): UV length over world length."""
    positions = document.read(primitive.attributes.POSITION).astype(np.float64)
    uvs = document.read(primitive.attributes.TEXCOORD_1).astype(np.float64)
    triangles = document.read(primitive.indices).reshape(-1, 3)
    scales = []
    for a, b in ((0, 1), (1, 2), (2, 0)):
        world = np.linalg.norm(positions[triangles[:, a]] - positions[triangles[:, b]], axis=1)
        uv = np.linalg.norm(uvs[triangles[:, a]] - uvs[triangles[:, b]], axis=1)
        scales.append(uv / world)
    return np.concatenate(scales)


def _chart_gap_texels(document, primitive, resolution: int) -> float:
    """The smallest distance, in atlas texels, between UV points of two different charts
    (triangles sharing a vertex are one chart; edges sampled at 16 points each)."""
    triangles = document.read(primitive.indices).reshape(-1, 3)
    uvs = document.read(primitive.attributes.TEXCOORD_1).astype(np.float64) * resolution
    parent = list(range(len(uvs)))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for a, b, c in triangles:
        parent[root(b)] = root(a)
        parent[root(c)] = root(a)
    steps = np.linspace(0.0, 1.0, 16)[:, None]
    points, charts = [], []
    for triangle in triangles:
        for a, b in ((0, 1), (1, 2), (2, 0)):
            points.append(uvs[triangle[a]] + steps * (uvs[triangle[b]] - uvs[triangle[a]]))
            charts.append(np.full(len(steps), root(int(triangle[0]))))
    points, charts = np.concatenate(points), np.concatenate(charts)
    distances = np.linalg.norm(points[:, None] - points[None], axis=2)
    distances[charts[:, None] == charts[None]] = np.inf
    return float(distances.min())


def test_unwrap_padding_and_texels_per_unit_shape_the_atlas(inputs, work, capfd):
    """--texels-per-unit T makes every atlas edge T texels per scene unit (the box's faces are
    flat, so xatlas does not stretch them); --padding N keeps charts N texels apart, where
    --padding 0 lets them touch. apply --unwrap takes both the same way."""
    resolution = 128
    out = {name: work / f"{name}.glb" for name in ("dense", "padded", "tight", "applied")}
    base = ["unwrap", str(inputs["box"]), "--resolution", str(resolution)]
    assert _run([*base, "-o", str(out["dense"]), "--texels-per-unit", "24"], capfd)[0] == 0
    assert _run([*base, "-o", str(out["padded"]), "--padding", "6"], capfd)[0] == 0
    assert _run([*base, "-o", str(out["tight"]), "--padding", "0"], capfd)[0] == 0
    argv = ["apply", str(inputs["box"]), "-m", str(inputs["map"]), "-o", str(out["applied"]), "--depth", "0.02"]
    argv += ["--unwrap", "--resolution", str(resolution), "--texels-per-unit", "24", "--padding", "6"]
    assert _run([*argv, "--charts", "off"], capfd)[0] == 0
    for name in ("dense", "applied"):
        document = extrutool.load_document(out[name])
        scale = _uv_scale(document, document.gltf.meshes[0].primitives[0]) * resolution
        np.testing.assert_allclose(scale, 24.0, rtol=0.02, err_msg=name)
    gaps = {}
    for name in ("padded", "tight", "applied"):
        document = extrutool.load_document(out[name])
        gaps[name] = _chart_gap_texels(document, document.gltf.meshes[0].primitives[0], resolution)
    assert gaps["padded"] >= 6.0 - 0.5 and gaps["applied"] >= 6.0 - 0.5, gaps
    assert gaps["tight"] < 3.0, gaps  # the measure can fail: without padding the charts nearly touch


def test_bake_atlas_padding_repeats_each_tiles_edge(work, capfd):
    shapes = []
    for name, corner in (("left", (2, 2)), ("right", (6, 1))):
        pixels = np.zeros((12, 12), np.uint8)
        pixels[corner[0] : corner[0] + 6, corner[1] : corner[1] + 5] = 255
        Image.fromarray(pixels).save(work / f"{name}.png")
        shapes.append(str(work / f"{name}.png"))
    layouts, image_sizes = {}, {}

    def regions(layout: dict) -> list[list[int]]:
        return [tile["region"] for tile in layout["tiles"].values()]

    for padding in (0, 3):
        out = work / f"atlas-{padding}.png"
        status, _, err = _run(["bake", *shapes, "-o", str(out), "--atlas-padding", str(padding)], capfd)
        assert status == 0, err
        image = Image.open(out)
        layout = json.loads(image.text["extrutool:atlas"])
        assert layout["padding"] == padding
        rgba = np.asarray(image.convert("RGBA"))
        image_sizes[padding] = image.size
        for tile in layout["tiles"].values():
            x, y, w, h = tile["region"]
            assert x >= padding and y >= padding and (w, h) == (12, 12)
            inside = rgba[y : y + h, x : x + w]
            for step in range(1, padding + 1):  # each ring copies the tile's own edge
                np.testing.assert_array_equal(rgba[y : y + h, x - step], inside[:, 0])
                np.testing.assert_array_equal(rgba[y : y + h, x + w - 1 + step], inside[:, -1])
                np.testing.assert_array_equal(rgba[y - step, x : x + w], inside[0])
                np.testing.assert_array_equal(rgba[y + h - 1 + step, x : x + w], inside[-1])
        # No tile's ring reaches into another tile or its ring.
        (a, b) = ([x - padding, y - padding, x + w + padding, y + h + padding] for x, y, w, h in regions(layout))
        assert a[2] <= b[0] or b[2] <= a[0] or a[3] <= b[1] or b[3] <= a[1], layout
        layouts[padding] = layout
    assert image_sizes[3][0] * image_sizes[3][1] > image_sizes[0][0] * image_sizes[0][1]


def test_apply_unwrap_time_limit_stops_xatlas(inputs, work, capfd):
    """apply --unwrap --time-limit is the unwrap command's guard: a budget nothing can meet stops
    the command in one line naming the flag to raise, and writes nothing."""
    out = work / "out.glb"
    argv = ["apply", str(inputs["box"]), "-m", str(inputs["map"]), "-o", str(out), "--depth", "0.02", "--unwrap"]
    status, _, err = _run([*argv, "--time-limit", "0.000001"], capfd)
    (line,) = err.strip().splitlines()
    assert status == 1 and "--time-limit" in line and "box.obj" in line and not out.exists(), line


@pytest.mark.parametrize("command", ["validate", "preview", "apply", "unwrap"])
def test_max_gltf_objects_limits_every_glTF_reader(inputs, work, capfd, command, gltf_validator):
    """The quad's JSON has a few dozen objects and arrays: 5 refuses it in one line, naming the
    flag to raise; 100000 lets it through."""
    out = work / ("out.png" if command == "preview" else "out.glb")
    argv = {
        "validate": ["validate", str(inputs["glb"])],
        "preview": ["preview", str(inputs["glb"]), "-o", str(out), "--size", "8x8"],
        "apply": ["apply", str(inputs["glb"]), "-m", str(inputs["map"]), "-o", str(out), "--depth", "0.05"],
        "unwrap": ["unwrap", str(inputs["glb"]), "-o", str(out), "--resolution", "64"],
    }[command]
    status, _, err = _run([*argv, "--max-gltf-objects", "5"], capfd)
    (line,) = err.strip().splitlines()
    assert status == 1 and "--max-gltf-objects" in line and "quad.glb" in line, line
    assert not out.exists()
    status, _, err = _run([*argv, "--max-gltf-objects", "100000"], capfd)
    assert status == 0, err


def test_demo_figures_writes_the_papers_figures(work, capfd, monkeypatch, gl):
    """--figures adds figure-1, -3 and -4 as contact sheets of the figure size (made small here)."""
    import extrutool.demo.demo as demo
    from extrutool.core.images import write_image

    shapes = work / "shapes.png"
    write_image(builtin.shape_sheet_image(64), shapes)
    built_in = demo.asset_path
    monkeypatch.setattr(demo, "asset_path", lambda name: shapes if name == "shapes.png" else built_in(name))
    monkeypatch.setattr(demo, "DEMO_SIZE", (24, 24))
    monkeypatch.setattr(demo, "FIGURE_SIZE", (24, 24))
    plain, figures = work / "plain", work / "figures"
    assert _run(["demo", "--out", str(plain)], capfd)[0] == 0
    status, out, err = _run(["demo", "--out", str(figures), "--figures"], capfd)
    assert status == 0, err
    names = {"figure-1.png", "figure-3.png", "figure-4.png"}
    assert not names & {p.name for p in plain.iterdir()}
    for name in sorted(names):
        image = np.asarray(Image.open(figures / name).convert("RGBA"))
        assert name in out and image.shape[0] % 24 == 0 and image.shape[1] % 24 == 0 and image.shape[1] > 24
        assert len(np.unique(image.reshape(-1, 4), axis=0)) > 8, f"{name} is blank"


def test_preview_shadows_darkens_the_floor_behind_a_bar_and_nothing_else(work, capfd, gl):
    """preview --shadows: seen from straight above, a bar on a floor 0.1 deep under a light 30
    degrees above +x shadows the floor on its -x side, out to 0.1 / tan(30) from its foot; the
    flag darkens pixels there (more than half of that band), none elsewhere inside the quad, and
    brightens none. (tests/test_render.py checks shadows against a CPU cast; this is the flag.)"""
    mask = np.zeros((64, 64), np.uint8)
    mask[8:56, 26:38] = 255  # the bar: u in [0.41, 0.59], so x in [-0.09, 0.09]
    Image.fromarray(mask).save(work / "bar.png")
    extrusion_map, mesh, asset = work / "bar-map.png", work / "quad.obj", work / "bar.glb"
    builtin.write_obj(builtin.quad(), mesh)
    assert _run(["bake", str(work / "bar.png"), "-o", str(extrusion_map)], capfd)[0] == 0
    argv = ["apply", str(mesh), "-m", str(extrusion_map), "-o", str(asset), "--depth", "0.1", "--floor"]
    assert _run(argv, capfd)[0] == 0
    elevation = math.radians(30.0)
    view = ["preview", str(asset), "--size", "48x48", "--eye", "0,0,2.5", "--target", "0,0,0", "--fov", "30"]
    view += ["--light", f"{math.cos(elevation)},0,{math.sin(elevation)}", "-o"]
    assert _run([*view, str(work / "lit.png")], capfd)[0] == 0
    assert _run([*view, str(work / "shadowed.png"), "--shadows"], capfd)[0] == 0
    lit, shadowed = (np.asarray(Image.open(work / f"{n}.png").convert("RGB"), float) for n in ("lit", "shadowed"))
    assert (shadowed <= lit + 1).all(), "a shadow brightened a pixel"
    darker = (lit - shadowed).max(axis=2) > 4
    # Each pixel's point on the floor (straight below it, the view being straight down): x, y.
    half = 2.6 * math.tan(math.radians(15.0))  # half the view's width at the floor, 2.5 + 0.1 away
    centres = (np.arange(48) + 0.5) / 48 * 2 - 1
    x, y = np.meshgrid(centres * half, -centres * half)
    reach = 0.1 / math.tan(elevation)
    band = (x < -0.09 - 0.02) & (x > -0.09 - reach + 0.02) & (np.abs(y) < 0.35)
    # Away from the quad's outline, whose rim shadows the floor as the bar does (on the +x side,
    # out to the same reach).
    interior = (x > -0.44) & (x < 0.5 - reach - 0.03) & (np.abs(y) < 0.44)
    beyond = interior & ((x > 0.09 + 0.02) | (x < -0.09 - reach - 0.04) | (np.abs(y) > 0.4))
    assert darker[band].mean() > 0.5, darker[band].mean()
    assert not darker[beyond].any(), np.argwhere(darker & beyond)[:5]


# --- Other promises of the docs that nothing checked --------------------------------------------


def _parser_defaults(command: str) -> dict[str, object]:
    from extrutool.commands.main import build_parser

    parser = build_parser(command)
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction").choices[command]
    return {s: a.default for a in sub._actions for s in a.option_strings if s.startswith("--")}


def _numbers(text: str) -> tuple[float, ...] | None:
    found = re.match(r"-?\d+(?:\.\d+)?(?:[,x]-?\d+(?:\.\d+)?)*", text.strip())
    return tuple(float(n) for n in re.split(r"[,x]", found.group(0))) if found else None


def test_the_defaults_cli_md_states_are_the_parsers():
    """cli.md gives defaults in prose ("`--resolution` ... (default 1024)", "`--size WxH`:
    default 512x512"): each numeric one is what the command's parser (the library's) has."""
    text = (DOCS / "cli.md").read_text()
    checked = 0
    for section in re.split(r"\n## ", text)[1:]:
        command = section.split("\n", 1)[0].strip()
        if command not in ("bake", "unwrap", "apply", "validate", "preview", "demo", "bench"):
            continue
        defaults = _parser_defaults(command)
        stated = re.findall(r"`(--[a-z-]+)(?: [^`]*)?`[^`(]{0,80}?\(default ([^);:]+)", section)
        stated += re.findall(r"`(--[a-z-]+)[^`]*`: default ([^\s;]+)", section)
        for flag, text_value in stated:
            value = _numbers(text_value)
            if value is None or flag not in defaults:
                continue  # prose ("the asset's centre"), or a flag of another command named in passing
            default = defaults[flag]
            actual = tuple(float(v) for v in (default if isinstance(default, (tuple, list)) else (default,)))
            assert actual == value, f"{command} {flag}: docs say {text_value!r}, the parser has {default!r}"
            checked += 1
    assert checked >= 12  # the reader finds them: threshold, resolution, padding, size, fov, ...


def test_the_limits_table_is_the_code():
    """untrusted-assets.md's table: its flags are the commands' limit flags, each default is
    DEFAULT_LIMITS's, the commands that take them are the ones that do, and "nests more than 100
    levels deep" is the reader's bound."""
    from extrutool.commands.main import COMMANDS
    from extrutool.core.limits import DEFAULT_LIMITS, LIMIT_OPTIONS, MIB
    from extrutool.gltf.reader import MAX_JSON_DEPTH

    text = (DOCS / "untrusted-assets.md").read_text()
    rows = dict(re.findall(r"^\|[^|]+\| `(--[a-z-]+)` \| ([^|]+) \|$", text, re.M))
    assert set(rows) == {option.flag for option in LIMIT_OPTIONS}
    words = {"million": 1_000_000}
    for flag, field in ((o.flag, o.field) for o in LIMIT_OPTIONS):
        stated = rows[flag].strip().replace(",", "")
        if stated.endswith("²"):
            value = int(stated[:-1]) ** 2
        elif stated.endswith(" MiB"):
            value = int(stated[:-4]) * MIB
        else:
            number, _, unit = stated.partition(" ")
            value = int(number) * words.get(unit, 1)
        assert value == getattr(DEFAULT_LIMITS, field), (flag, rows[flag])
    takers = set(re.search(r"Each is a flag on ([^,]+(?:, [^,]+)*) and `([a-z]+)`", text).group(0).split("`")[1::2])
    assert takers == {c for c in COMMANDS if "--max-file-mb" in _parser_defaults(c)}
    assert re.search(r"nests more than (\d+) levels deep", text).group(1) == str(MAX_JSON_DEPTH)


def test_gltf_transform_with_no_words_shows_its_help_and_exits_2(capfd):
    status, out, err = _run(["gltf-transform"], capfd)
    assert status == 2, err
    assert "optimize" in out and "extrutool" in out  # the CLI's help, and what extrutool adds
    (line,) = err.strip().splitlines()
    assert line.startswith("extrutool: error:") and "needs a command" in line


def test_preview_takes_up_to_8_lights(work, capfd, gl):
    mesh, extrusion_map = work / "quad.obj", _extrusion_map(work)
    builtin.write_obj(builtin.quad(), mesh)
    asset = work / "quad.glb"
    assert _run(["apply", str(mesh), "-m", str(extrusion_map), "-o", str(asset), "--depth", "0.05"], capfd)[0] == 0
    lights = [word for n in range(9) for word in ("--light", f"{n - 4},1,2")]
    argv = ["preview", str(asset), "--size", "8x8", "-o"]
    assert _run([*argv, str(work / "eight.png"), *lights[:16]], capfd)[0] == 0
    status, _, err = _run([*argv, str(work / "nine.png"), *lights], capfd)
    (line,) = err.strip().splitlines()
    assert status == 2 and "8" in line and not (work / "nine.png").exists(), line


def test_no_node_modules_lookup_uses_the_working_directory(work, monkeypatch):
    """validate and gltf-transform share one lookup: with a working directory holding every
    package, it still finds only its own (EXTRUTOOL_NODE_MODULES, or above the package)."""
    from extrutool.gltf.transform import CLI_PACKAGE
    from extrutool.gltf.validate import find_node_modules

    for package in ("gltf-validator", CLI_PACKAGE):
        (work / "node_modules" / package).mkdir(parents=True)
        (work / "node_modules" / package / "package.json").write_text("{}")
    monkeypatch.chdir(work)
    monkeypatch.delenv("EXTRUTOOL_NODE_MODULES", raising=False)
    for packages in ((), ("gltf-validator",), (CLI_PACKAGE,)):
        found = find_node_modules(*packages)
        assert found is None or work not in found.resolve().parents, (packages, found)
    monkeypatch.setenv("EXTRUTOOL_NODE_MODULES", str(work / "node_modules"))
    assert find_node_modules() == work / "node_modules"  # the probe: the variable is honoured


def test_max_mesh_parse_mb_bounds_what_trimesh_may_take(work, capfd):
    """untrusted-assets.md: an OBJ's own line counts give an estimate of trimesh's parse, held to
    --max-mesh-parse-mb. A 50 x 50 quad grid (2,601 v and vt lines, 5,000 faces) is estimated at
    a few MiB: 1 refuses it in one line naming the flag, before anything is written; 64 lets it
    through."""
    side = 51
    u, v = np.meshgrid(np.linspace(0.0, 1.0, side), np.linspace(0.0, 1.0, side))
    lines = [f"v {a - 0.5:.4f} {b - 0.5:.4f} 0" for a, b in zip(u.ravel(), v.ravel(), strict=True)]
    lines += [f"vt {a:.4f} {b:.4f}" for a, b in zip(u.ravel(), v.ravel(), strict=True)]
    for row in range(side - 1):
        for col in range(side - 1):
            a = row * side + col + 1
            corners = (a, a + 1, a + side + 1, a + side)
            lines += [f"f {corners[0]}/{corners[0]} {corners[1]}/{corners[1]} {corners[2]}/{corners[2]}"]
            lines += [f"f {corners[0]}/{corners[0]} {corners[2]}/{corners[2]} {corners[3]}/{corners[3]}"]
    grid = work / "grid.obj"
    grid.write_text("\n".join(lines) + "\n")
    out = work / "grid.glb"
    argv = ["apply", str(grid), "-m", str(_extrusion_map(work)), "-o", str(out), "--depth", "0.01", "--no-normal-map"]
    status, _, err = _run([*argv, "--max-mesh-parse-mb", "1"], capfd)
    (line,) = err.strip().splitlines()
    assert status == 1 and "--max-mesh-parse-mb" in line and "grid.obj" in line and not out.exists(), line
    status, _, err = _run([*argv, "--max-mesh-parse-mb", "64"], capfd)
    assert status == 0 and out.exists(), err


def _backticked(text: str, after: str, until: str = ")") -> list[str]:
    """The `names` in ``text`` between ``after`` and the next ``until``."""
    start = text.index(after) + len(after)
    return re.findall(r"`([a-z_]+)`", text[start : text.index(until, start)])


def test_the_api_the_docs_list_is_the_librarys():
    """library.md and the README list RenderOptions's fields, ExtrusionMap's and what
    preview_stats and validate return: each list is the real one (a field added or renamed
    shows here, not in a user's AttributeError)."""
    import dataclasses

    from extrutool.gltf.validate import ValidationReport
    from extrutool.render.preview import PreviewStats

    assert isinstance(ValidationReport.ok, property)
    library, readme = (DOCS / "library.md").read_text(), (REPO / "README.md").read_text()
    fields = [f.name for f in dataclasses.fields(extrutool.RenderOptions)]
    assert _backticked(readme, "`RenderOptions` (frozen, keyword-only: ") == fields
    assert _backticked(library, "frozen and keyword-only. Its fields: ", "; each means") == fields
    public_map = [f.name for f in dataclasses.fields(extrutool.ExtrusionMap) if f.init]
    assert _backticked(library, "- `ExtrusionMap`: ", "; `to_rgba") == public_map
    stats = re.search(r"preview_stats\(.*?\n(?:#.*\n)+", library).group(0)
    documented = set(re.findall(r"\.([a-z_]+)", stats.split("#", 1)[1]))
    assert documented == {f.name for f in dataclasses.fields(PreviewStats)}
    report = re.search(r"report = extrutool\.validate\(.*", library).group(0)
    real = {f.name for f in dataclasses.fields(ValidationReport)} | {"ok"}  # ok: a property
    assert set(re.findall(r"\.([a-z_]+)", report.split("#", 1)[1])) <= real
