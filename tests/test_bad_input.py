"""The bad-input corpus (tests/corpus/bad/, made by tests/corpus/make_corpus.py): every command
on nonexistent, empty, truncated and mis-named files, images of no or huge size or the wrong
channel count, meshes with no faces, non-finite vertices or indices out of range, glTF needing
unsupported extensions, extras of a wrong or future schema, out-of-range flags, outputs in a
missing or read-only folder or onto the input.

Each must print exactly one line on stderr naming the file and the problem, exit 2 for usage and 1
for input, print no traceback, leave no file behind (not even a temporary one), leave an
existing output exactly as it was, and never touch its inputs.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import warnings
from pathlib import Path

import pytest

from extrutool.commands.main import main
from extrutool.core.errors import ExtrutoolError
from extrutool.core.images import read_image
from extrutool.gltf.document import load_document
from extrutool.gltf.scene import load_scene

from .conftest import deliberately_invalid
from .corpus import make_corpus

CORPUS = Path(__file__).parent / "corpus"
BAD, GOOD = CORPUS / "bad", CORPUS / "good"
PROC = "/proc/extrutool-out"  # a folder no one may create files in, root included
BAKE = "bake {good}/shape.png -o {out}.png"
APPLY = "apply {good}/quad.obj -m {good}/map.png -o {out}.glb --depth 0.05"
PREVIEW = "preview {good}/quad.glb -o {out}.png --size 32x32"
UNWRAP = "unwrap {good}/quad.obj -o {out}.glb"

# (command line: {bad}, {good} corpus folders, {out} the output's path without suffix;
#  exit status; text the one line must hold, or a tuple of alternatives; the file it must name)
CASES = [
    # Files that are missing, empty, truncated, mis-named, or not files at all.
    ("bake {bad}/missing.png -o {out}.png", 1, "no such file", "missing.png"),
    ("bake {bad}/empty.png -o {out}.png", 1, "file is empty", "empty.png"),
    ("bake {good} -o {out}.png", 1, "not a regular file", "good"),
    ("bake {bad}/truncated.png -o {out}.png", 1, "image data is corrupt", "truncated.png"),
    ("bake {bad}/text-named.png -o {out}.png", 1, "not a readable image", "text-named.png"),
    ("bake {bad}/glb-named.png -o {out}.png", 1, "the file holds a binary glTF asset", "glb-named.png"),
    ("apply {bad}/empty.obj -m {good}/map.png -o {out}.glb --depth 0.05", 1, "file is empty", "empty.obj"),
    ("apply {bad}/binary-junk.obj -m {good}/map.png -o {out}.glb --depth 0.05", 1, "no triangles", "binary-junk.obj"),
    ("apply {bad}/png-named.obj -m {good}/map.png -o {out}.glb --depth 0.05", 1, "holds a PNG image", "png-named.obj"),
    ("apply {bad}/truncated.glb -m {good}/map.png -o {out}.glb --depth 0.05", 1, "GLB header length", "truncated.glb"),
    ("apply {good}/quad.obj -m {bad}/missing.png -o {out}.glb --depth 0.05", 1, "no such file", "missing.png"),
    ("apply {good}/quad.obj -m {bad}/truncated.png -o {out}.glb --depth 0.05", 1, "corrupt", "truncated.png"),
    ("preview {bad}/empty.glb -o {out}.png", 1, "file is empty", "empty.glb"),
    ("preview {bad}/truncated.glb -o {out}.png", 1, "not a valid glTF file", "truncated.glb"),
    ("preview {bad}/png-named.glb -o {out}.png", 1, "the file holds a PNG image", "png-named.glb"),
    ("preview {good}/quad.obj -o {out}.png", 2, "preview renders glTF", "quad.obj"),
    ("unwrap {bad}/empty.glb -o {out}.glb", 1, "file is empty", "empty.glb"),
    ("unwrap {bad}/png-named.glb -o {out}.glb", 1, "holds a PNG image", "png-named.glb"),
    ("validate {bad}/missing.glb", 1, "no such file", "missing.glb"),
    ("validate {bad}/empty.glb", 1, "file is empty", "empty.glb"),
    ("validate {bad}/truncated.glb", 1, "not a valid glTF file", "truncated.glb"),
    ("validate {good}/quad.obj", 2, "validate checks glTF: give a .glb or .gltf file", "quad.obj"),
    # Images of no pixels, of a huge declared size, with the wrong channels; a shape with none.
    ("bake {bad}/zero-width.png -o {out}.png", 1, "not a readable image", "zero-width.png"),
    ("bake {bad}/huge-declared.png -o {out}.png", 1, ("MB image", "larger than the limit"), "huge-declared.png"),
    ("bake {bad}/five-channels.tif -o {out}.png", 1, "image has 5 channels", "five-channels.tif"),
    ("bake {bad}/all-black.png -o {out}.png", 1, "shape is empty", "all-black.png"),
    ("apply {good}/quad.obj -m {bad}/rgb-not-a-map.png -o {out}.glb --depth 0.05", 1, "has 3", "rgb-not-a-map.png"),
    ("apply {good}/quad.obj -m {bad}/grey-alpha.png -o {out}.glb --depth 0.05", 1, "has 2", "grey-alpha.png"),
    (
        "apply {good}/quad.obj -m {bad}/huge-declared.png -o {out}.glb --depth 0.05",
        1,
        ("MB image", "larger than the limit"),
        "huge-declared.png",
    ),
    (
        "apply {good}/quad.obj -m {good}/shape.png -o {out}.glb --depth 0.05",
        1,
        "an extrusion map has 4 channels (RGBA), this image has 1",
        "shape.png",
    ),
    (
        "apply {good}/quad.obj -m {bad}/rgba-not-a-map.png -o {out}.glb --depth 0.05",
        1,
        "not an extrutool extrusion map",
        "rgba-not-a-map.png",
    ),
    ("apply {good}/shape.png -m {good}/map.png -o {out}.glb --depth 0.05", 2, "unsupported mesh type", "shape.png"),
    # Meshes with no faces, non-finite vertices, indices out of range, no UVs.
    ("apply {bad}/no-faces.obj -m {good}/map.png -o {out}.glb --depth 0.05", 1, "no triangles", "no-faces.obj"),
    ("unwrap {bad}/no-faces.obj -o {out}.glb", 1, "no triangles", "no-faces.obj"),
    ("apply {bad}/nan-vertex.obj -m {good}/map.png -o {out}.glb --depth 0.05", 1, "NaN or infinite", "nan-vertex.obj"),
    ("unwrap {bad}/infinite-vertex.obj -o {out}.glb", 1, "NaN or infinite", "infinite-vertex.obj"),
    (
        "apply {bad}/index-out-of-range.obj -m {good}/map.png -o {out}.glb --depth 0.05",
        1,
        "out of bounds",
        "index-out-of-range.obj",
    ),
    ("apply {bad}/no-uvs.obj -m {good}/map.png -o {out}.glb --depth 0.05", 1, "no TEXCOORD_0", "no-uvs.obj"),
    ("preview {bad}/nan-position.glb -o {out}.png", 1, "NaN or infinite positions", "nan-position.glb"),
    (
        "apply {bad}/nan-position.glb -m {good}/map.png -o {out}.glb --depth 0.05",
        1,
        "NaN or infinite",
        "nan-position.glb",
    ),
    (
        "preview {bad}/index-out-of-range.glb -o {out}.png",
        1,
        "indices outside its 4 vertices",
        "index-out-of-range.glb",
    ),
    (
        "apply {bad}/index-out-of-range.glb -m {good}/map.png -o {out}.glb --depth 0.05",
        1,
        "indices outside",
        "index-out-of-range.glb",
    ),
    (
        "unwrap {bad}/accessor-out-of-range.glb -o {out}.glb",
        1,
        "accessor index 999 is out of range",
        "accessor-out-of-range.glb",
    ),
    ("preview {bad}/lying-accessor-count.glb -o {out}.png", 1, "needs 12000000000 bytes", "lying-accessor-count.glb"),
    (
        "apply {bad}/lying-accessor-count.glb -m {good}/map.png -o {out}.glb --depth 0.05",
        1,
        "bytes but its",
        "lying-accessor-count.glb",
    ),
    ("preview {bad}/float-indices.glb -o {out}.png", 1, "indices must be unsigned", "float-indices.glb"),
    ("preview {bad}/no-meshes.glb -o {out}.png", 1, "no triangle meshes", "no-meshes.glb"),
    ("apply {bad}/no-meshes.glb -m {good}/map.png -o {out}.glb --depth 0.05", 1, "no triangle", "no-meshes.glb"),
    ("preview {bad}/zero-scale.glb -o {out}.png", 1, "transform is singular", "zero-scale.glb"),
    ("preview {bad}/short-matrix.glb -o {out}.png", 1, "matrix must be 16 finite numbers", "short-matrix.glb"),
    ("preview {bad}/shared-child.glb -o {out}.png", 1, "more than once in the scene's hierarchy", "shared-child.glb"),
    ("preview {bad}/bad-color.glb -o {out}.png", 1, "baseColorFactor must be 4 numbers", "bad-color.glb"),
    ("preview {bad}/bad-data-uri.glb -o {out}.png", 1, "data URI is not valid base64", "bad-data-uri.glb"),
    # Compressed geometry that lies (tests/test_compressed.py has the real encoders' streams).
    ("preview {bad}/draco.glb -o {out}.png", 1, "is not a Draco stream", "draco.glb"),
    ("apply {bad}/draco.glb -m {good}/map.png -o {out}.glb --depth 0.05", 1, "is not a Draco stream", "draco.glb"),
    ("unwrap {bad}/meshopt.glb -o {out}.glb", 1, "but the bufferView holds", "meshopt.glb"),
    # glTF that needs extensions extrutool does not decode.
    (
        "preview {bad}/unknown-required-extension.glb -o {out}.png",
        1,
        "EXT_from_the_future",
        "unknown-required-extension.glb",
    ),
    (
        "apply {bad}/unknown-required-extension.glb -m {good}/map.png -o {out}.glb --depth 0.05",
        1,
        "EXT_from_the_future",
        "unknown-required-extension.glb",
    ),
    # Extras of a future or a wrong schema: refused, never read wrong or overwritten.
    ("preview {bad}/future-schema.glb -o {out}.png", 1, "schema version 7 is newer", "future-schema.glb"),
    (
        "apply {bad}/future-schema.glb -m {good}/map.png -o {out}.glb --depth 0.05",
        1,
        "schema version 7 is newer",
        "future-schema.glb",
    ),
    ("unwrap {bad}/future-schema.glb -o {out}.glb", 1, "schema version 7 is newer", "future-schema.glb"),
    ("preview {bad}/wrong-schema.glb -o {out}.png", 1, "depth must be a number", "wrong-schema.glb"),
    ("unwrap {bad}/wrong-schema.glb -o {out}.glb", 1, "depth must be a number", "wrong-schema.glb"),
    ("preview {bad}/negative-depth.glb -o {out}.png", 1, "depth must be a positive number", "negative-depth.glb"),
    (
        "apply {bad}/schema-not-an-object.glb -m {good}/map.png -o {out}.glb --depth 0.05",
        1,
        "must be an object",
        "schema-not-an-object.glb",
    ),
    (
        "preview {good}/quad.glb -o {out}.png --cameras {bad}/not-json.json --sheet",
        1,
        "not a JSON camera list",
        "not-json.json",
    ),
    (
        "preview {good}/quad.glb -o {out}.png --cameras {bad}/cameras-not-views.json --sheet",
        1,
        "must be an object with eye and target",
        "cameras-not-views.json",
    ),
    # Flags out of range.
    (BAKE + " --threshold 2", 2, "--threshold", None),
    (BAKE + " --max-distance 0", 2, "--max-distance", None),
    (BAKE + " --bits 12", 2, "--bits", None),
    (BAKE + " --edt nearest", 2, "--edt", None),
    (APPLY.replace("0.05", "0"), 2, "--depth: must be a positive number", None),
    (APPLY.replace("0.05", "nan"), 2, "--depth: must be a positive number", None),
    (APPLY + " --tiles 0,1", 2, "--tiles", None),
    (APPLY + " --outward -2", 2, "--outward", None),
    (APPLY + " --outward 500", 2, "outward must be at least 0 and below maxDistance", None),
    (APPLY + " --max-steps 0", 2, "--max-steps", None),
    (APPLY + " --uv-set -1", 2, "--uv-set", None),
    (APPLY + " --color 2,2,2", 2, "--color", None),
    (PREVIEW.replace("32x32", "0x10"), 2, "--size", None),
    (PREVIEW.replace("32x32", "100000x100000"), 2, "--size", None),
    (PREVIEW + " --eye 0,0,0 --target 0,0,0", 2, "eye and target must differ", None),
    (PREVIEW + " --eye 0,0,0", 2, "camera eye and target must differ", None),  # the quad's centre
    (PREVIEW + " --up 0,0,0", 2, "--up: invalid direction", None),
    (PREVIEW + " --fov 180", 2, "field of view must be between 0 and 180 degrees", None),
    (PREVIEW + " --light 0,0,0", 2, "--light: invalid direction", None),
    (PREVIEW + " --orbit 0", 2, "--orbit: must be between 1 and 360", None),
    (PREVIEW + " --refine 99", 2, "--refine", None),
    (PREVIEW + " --technique ray-tracing", 2, "--technique", None),
    (PREVIEW + " --wall-normals smooth", 2, "--wall-normals", None),
    (PREVIEW + " --wall-normals texel --technique pom", 2, "wall normals from the march's texel", None),
    (UNWRAP + " --resolution 0", 2, "--resolution", None),
    (UNWRAP + " --time-limit -1", 2, "--time-limit", None),
    # Outputs in a missing or read-only folder, onto a folder, onto the input, of the wrong type.
    ("bake {good}/shape.png -o {bad}/no/such/folder/map.png", 2, "output folder does not exist", "map.png"),
    ("bake {good}/shape.png -o " + PROC + ".png", 2, "cannot create a file in the output folder", PROC),
    ("apply {good}/quad.obj -m {good}/map.png -o " + PROC + ".glb --depth 0.05", 2, "cannot create a file", PROC),
    ("preview {good}/quad.glb -o " + PROC + ".png", 2, "cannot create a file", PROC),
    ("unwrap {good}/quad.obj -o " + PROC + ".glb", 2, "cannot create a file", PROC),
    ("preview {good}/quad.glb -o {bad}", 2, "output path is a folder", "bad"),
    ("bake {good}/shape.png -o {good}/shape.png", 2, "overwrite the input", "shape.png"),
    ("apply {good}/quad.glb -m {good}/map.png -o {good}/quad.glb --depth 0.05", 2, "overwrite the input", "quad.glb"),
    ("apply {good}/quad.obj -m {good}/map.png -o {good}/map.png --depth 0.05", 2, "overwrite the input", "map.png"),
    ("unwrap {good}/quad.glb -o {good}/quad.glb", 2, "overwrite the input", "quad.glb"),
    (APPLY.replace("{out}.glb", "{out}.gltf"), 2, "must be a .glb file", None),
    ("bake {good}/shape.png -o {out}.jpg", 2, ".png (8 or 16 bit) or .exr", None),
    ("bench render --out {good}/shape.png", 2, "bench output must be a folder", "shape.png"),
    ("bench unwrap --quick --out " + PROC, 2, "cannot create the output folder", PROC),
    ("demo --out {good}/shape.png", 2, "demo output must be a folder", "shape.png"),
    ("demo --out " + PROC, 2, "cannot create the output folder", PROC),
]


def _digest(folder: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir()) if p.is_file()}


@pytest.fixture(scope="module")
def corpus_digest():
    return {"bad": _digest(BAD), "good": _digest(GOOD)}


def test_the_corpus_is_large_enough():
    assert len(CASES) >= 40
    used = {name for command, *_ in CASES for name in (p.name for p in BAD.iterdir()) if f"{{bad}}/{name}" in command}
    assert used == {p.name for p in BAD.iterdir()}, "corpus files no case uses"


def _verdict(path: Path) -> str:
    """What extrutool's readers make of a file: "ok", or the problem (without the path)."""
    readers = {".png": read_image, ".tif": read_image, ".glb": load_scene, ".obj": load_document}
    reader = readers.get(path.suffix, lambda p: json.loads(p.read_bytes()))
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            reader(path)
    except ExtrutoolError as error:
        return error.message
    except ValueError as error:  # the JSON files
        return type(error).__name__
    return "ok"


def test_the_committed_corpus_is_what_the_generator_makes(tmp_path):
    """Regenerated, every file reads the same way as the committed one. (Not byte for byte: the
    bytes of PNGs and .glb files change with OpenImageIO's and pygltflib's versions.)"""
    good = make_corpus.good_inputs()
    bad = make_corpus.bad_inputs(good)
    for folder, files in ((GOOD, good), (BAD, bad)):
        assert {p.name for p in folder.iterdir()} == set(files)
        fresh = tmp_path / folder.name
        make_corpus.write(fresh, files)
        for name in files:
            deliberately_invalid(fresh / name)
            assert _verdict(fresh / name) == _verdict(folder / name), name


@pytest.mark.parametrize("existing", [False, True], ids=["no-output-yet", "output-exists"])
@pytest.mark.parametrize(("command", "status", "message", "names"), CASES, ids=[c[0] for c in CASES])
def test_bad_input(gl, tmp_path, capfd, corpus_digest, command, status, message, names, existing):
    out = tmp_path / "out"
    argv = command.format(bad=BAD, good=GOOD, out=out).split()
    outputs = [Path(a) for flag, a in itertools.pairwise(argv) if flag in ("-o", "--out")]
    previous = b"a previous result, which must survive"
    if existing:
        for path in outputs:
            if path.parent == tmp_path:
                deliberately_invalid(path).write_bytes(previous)
    before = sorted(tmp_path.iterdir())
    code = main(argv)
    err = capfd.readouterr().err
    assert code == status, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("extrutool: error: ") and "Traceback" not in err
    assert any(m in lines[0] for m in ((message,) if isinstance(message, str) else message)), lines[0]
    if names is not None:
        assert names in lines[0], f"the message does not name {names}: {lines[0]}"
    assert sorted(tmp_path.iterdir()) == before, "a failed command left a file behind"
    for path in before:
        assert path.read_bytes() == previous
    assert {"bad": _digest(BAD), "good": _digest(GOOD)} == corpus_digest, "an input was modified"
