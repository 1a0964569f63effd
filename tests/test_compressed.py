"""Compressed geometry (issue 18): Draco and meshopt inputs, made by the real gltf-transform CLI
from procedural assets, read as their uncompressed sources.

- Each compressed input previews as its source does (coverage IoU at least 0.999, colours
  close), and its decoded triangles are the source's (read by trimesh from the uncompressed
  file) within the codecs' quantisation, winding kept.
- ``apply`` and ``unwrap`` write decoded, uncompressed geometry, say so in one line, and what
  they write validates clean; ``validate`` reads the compressed input itself.
- Truncated and lying compressed data (a Draco stream cut short, counts that disagree with the
  stream, meshopt bytes corrupted or cut, meshopt counts larger than declared, declared sizes
  over the limits) is refused by the ``extrutool`` command with exit status 1 and one line,
  before anything is decoded where the JSON alone shows the lie, and nothing is written.

The extruded sources are compressed with extrutool's gltf-transform configuration (the one
``extrutool gltf-transform`` uses), since the bare CLI drops the extrusion map's texture and
the fallback textures' marks, which would change the render for reasons other than the
compression; the plain source is compressed by the bare CLI.
"""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import meshopt
import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree

import extrutool
from extrutool.commands.main import main
from extrutool.core.camera import Camera
from extrutool.core.errors import ExtrutoolWarning
from extrutool.demo import builtin
from extrutool.gltf.compression import decode_draco
from extrutool.gltf.document import attribute_names
from extrutool.gltf.reader import GltfReader, read_gltf_file
from extrutool.gltf.transform import CLI_PACKAGE, GltfTransformUnavailable, find_gltf_transform
from extrutool.gltf.validate import find_node_modules
from extrutool.testing.ci import running_in_ci
from tests import procedural
from tests.glb import read_glb, write_glb
from tests.groundtruth import iou

from .conftest import deliberately_invalid

SIZE = (128, 128)
COMPRESSION = ("KHR_draco_mesh_compression", "EXT_meshopt_compression", "KHR_meshopt_compression")
CAMERAS = {
    "crate": Camera(eye=(1.6, 1.3, 2.1), target=(0.0, 0.0, 0.0)),
    "sphere": Camera(eye=(0.9, 0.7, 1.3), target=(0.0, 0.0, 0.0)),
    "rich": Camera(eye=(0.4, 0.6, 2.2), target=(0.4, 0.6, -1.0)),
}
#: gltf-transform's precision raised to 16 bits: at its defaults (10-bit normals for Draco,
#: 8-bit octahedral normals for meshopt) the march over a curved surface moves a few silhouette
#: pixels (IoU 0.996 to 0.998 measured on this sphere), the codecs' loss and not a decoding error;
#: test_decoding_matches_gltf_transforms_own_decoders checks decoding exactly.
PRECISE = ["--quantize-position", "16", "--quantize-normal", "16", "--quantize-texcoord", "16"]
#: (source, gltf-transform command and options) of every compressed input.
VARIANTS = {
    "crate-draco": ("crate", ["draco"]),
    "crate-draco-sequential": ("crate", ["draco", "--method", "sequential"]),
    "crate-meshopt": ("crate", ["meshopt"]),
    "sphere-draco": ("sphere", ["draco", *PRECISE]),
    "sphere-meshopt": ("sphere", ["meshopt", "--level", "medium", *PRECISE]),
    "rich-draco": ("rich", ["draco"]),
    "rich-meshopt": ("rich", ["meshopt"]),
}
EXTRUDED = {"crate", "sphere"}


# --- Assets -----------------------------------------------------------------------------------


def _gltf_transform_install() -> tuple[str, Path, Path]:
    """node, the CLI's script and extrutool's configuration for it, found as ``extrutool
    gltf-transform`` finds them (a missing one fails in CI)."""
    try:
        install = find_gltf_transform()
    except GltfTransformUnavailable as missing:
        if running_in_ci():
            pytest.fail(str(missing))
        pytest.skip(str(missing))
    return install.node, install.cli, install.config


def _as_khr_meshopt(source: Path, path: Path) -> Path:
    """The EXT_meshopt_compression asset as KHR_meshopt_compression, which reads the same
    bitstreams and adds a newer vertex codec: its unfiltered attribute views are encoded again
    with that codec (version 1), from their decoded bytes (which
    test_decoding_matches_gltf_transforms_own_decoders checks against gltf-transform's decoder)."""
    document, blob = read_glb(source)
    blob = bytearray(blob)
    for view in document["bufferViews"]:
        extension = view.get("extensions", {}).get("EXT_meshopt_compression")
        if extension and extension["mode"] == "ATTRIBUTES" and extension.get("filter", "NONE") == "NONE":
            start = extension.get("byteOffset", 0)
            data = bytes(blob[start : start + extension["byteLength"]])
            rows = meshopt.decode_gltf_buffer(data, extension["count"], extension["byteStride"], "ATTRIBUTES")
            encoded = meshopt.encode_vertex_buffer_level(rows, 2, version=1)
            assert encoded[0] == 0xA1  # the version-1 codec's header
            blob.extend(b"\0" * (-len(blob) % 4))
            extension.update(byteOffset=len(blob), byteLength=len(encoded))
            blob.extend(encoded)
    document["buffers"][0]["byteLength"] = len(blob)
    text = json.dumps(document).replace("EXT_meshopt_compression", "KHR_meshopt_compression")
    return write_glb(path, json.loads(text), bytes(blob))


@pytest.fixture(scope="module")
def emap():
    return extrutool.bake(builtin.rasterize(builtin.shape_sheet(), 64, 64))


@pytest.fixture(scope="module")
def assets(tmp_path_factory, emap) -> dict[str, Path]:
    """The sources and every compressed variant (validated at the end of the session, as
    every asset is: the validator reads compressed ones as infos only)."""
    node, cli, config = _gltf_transform_install()
    folder = tmp_path_factory.mktemp("compressed")
    paths = {"crate": folder / "crate.glb", "sphere": folder / "sphere.glb", "rich": folder / "rich.glb"}
    extrutool.save_asset(extrutool.apply(builtin.box(), emap, depth=0.08, tiles=(2.0, 2.0)), paths["crate"])
    procedural.icosphere(folder / "sphere-plain.glb", subdivisions=2)
    extrutool.save_asset(
        extrutool.apply(folder / "sphere-plain.glb", emap, depth=0.04, tiles=(4.0, 2.0)), paths["sphere"]
    )
    procedural.rich_asset(paths["rich"])
    for name, (source, command) in VARIANTS.items():
        paths[name] = folder / f"{name}.glb"
        keep_extras = ["--config", str(config)] if source in EXTRUDED else []
        subprocess.run(
            [node, str(cli), command[0], str(paths[source]), str(paths[name]), *command[1:], *keep_extras],
            check=True,
            capture_output=True,
            timeout=120,
        )
    paths["crate-khr-meshopt"] = _as_khr_meshopt(paths["crate-meshopt"], folder / "crate-khr-meshopt.glb")
    return paths


@pytest.fixture(scope="module")
def previews(assets) -> Callable[[str], np.ndarray]:
    """Each asset's preview from its source's camera, rendered once."""
    done: dict[str, np.ndarray] = {}

    def preview(name: str) -> np.ndarray:
        if name not in done:
            done[name] = extrutool.preview(assets[name], camera=CAMERAS[name.split("-")[0]], size=SIZE)
        return done[name]

    return preview


def _compressed_names(path: Path) -> set[str]:
    document, _ = read_glb(path)
    return set(document.get("extensionsUsed", [])) & set(COMPRESSION)


# --- Reading ----------------------------------------------------------------------------------


@pytest.mark.parametrize("name", [*VARIANTS, "crate-khr-meshopt"])
def test_compressed_input_previews_as_its_source(gl, assets, previews, name):
    source = name.split("-")[0]
    assert _compressed_names(assets[name]), "gltf-transform did not compress the asset"
    expected, actual = previews(source), previews(name)
    covered = expected[..., 3] > 0
    assert covered.mean() > 0.1
    assert iou(covered, actual[..., 3] > 0) >= 0.999
    both = covered & (actual[..., 3] > 0)
    difference = np.abs(expected[both, :3].astype(int) - actual[both, :3].astype(int))
    # Draco and meshopt quantise positions, normals and UVs: a wall edge may move by a pixel.
    assert difference.mean() < 1.5 and np.percentile(difference, 99) < 48, (difference.mean(), difference.max())


def _source_triangles(path: Path) -> np.ndarray:
    """The uncompressed file's world-space triangles, corners in their winding order, as trimesh reads them."""
    scene = trimesh.load(str(path), force="scene", process=False)
    parts = []
    for node in scene.graph.nodes_geometry:
        matrix, name = scene.graph[node]
        geometry = scene.geometry[name]
        corners = np.asarray(geometry.vertices, np.float64)[np.asarray(geometry.faces)]
        corners = corners @ np.asarray(matrix)[:3, :3].T + np.asarray(matrix)[:3, 3]
        if np.linalg.det(np.asarray(matrix)[:3, :3]) < 0:
            corners = corners[:, ::-1]
        parts.append(corners)
    return np.concatenate(parts)


def _matched(triangles: np.ndarray, against: np.ndarray, tolerance: float) -> bool:
    """Whether every triangle of ``triangles`` is one of ``against`` (any rotation of its
    corners, which keeps the winding) within ``tolerance`` per coordinate."""
    rotations = np.concatenate([np.roll(against, shift, axis=1) for shift in range(3)]).reshape(-1, 9)
    distance, _ = cKDTree(rotations).query(triangles.reshape(-1, 9), p=np.inf)
    return bool((distance <= tolerance).all())


@pytest.mark.parametrize("name", ["crate-draco", "sphere-draco", "sphere-meshopt", "rich-draco", "rich-meshopt"])
def test_decoded_triangles_are_the_source_triangles(assets, name):
    expected = _source_triangles(assets[name.split("-")[0]])
    decoded = np.concatenate(
        [p.mesh.positions[p.mesh.indices].astype(np.float64) for p in extrutool.load_scene(assets[name]).primitives]
    )
    assert decoded.shape == expected.shape
    tolerance = 1e-3 * float(np.ptp(expected.reshape(-1, 3), axis=0).max())  # 14-bit positions are within 1e-4
    assert _matched(decoded, expected, tolerance) and _matched(expected, decoded, tolerance)
    meshes = extrutool.load_mesh(assets[name])  # the library's mesh reader decodes it too
    assert sum(len(mesh.indices) for mesh in meshes) == len(expected)


#: Each primitive's attribute arrays (and indices) as gltf-transform's own reader decodes them,
#: with the decoders its CLI uses (draco3dgltf and meshoptimizer's, both WebAssembly).
_GLTF_TRANSFORM_DUMP = """
const { createRequire } = require('module');
const [modules, ...files] = process.argv.slice(2);
const load = createRequire(modules + '/');
(async () => {
  const { NodeIO } = load('@gltf-transform/core');
  const { ALL_EXTENSIONS } = load('@gltf-transform/extensions');
  const { MeshoptDecoder } = load('meshoptimizer');
  await MeshoptDecoder.ready;
  const io = new NodeIO().registerExtensions(ALL_EXTENSIONS).registerDependencies({
    'meshopt.decoder': MeshoptDecoder, 'draco3d.decoder': await load('draco3dgltf').createDecoderModule() });
  const out = [];
  for (const file of files) {
    const document = await io.read(file);
    out.push(document.getRoot().listMeshes().flatMap((mesh) => mesh.listPrimitives().map((primitive) => {
      const arrays = {};
      for (const semantic of primitive.listSemantics()) {
        arrays[semantic] = Array.from(primitive.getAttribute(semantic).getArray());
      }
      if (primitive.getIndices()) arrays.indices = Array.from(primitive.getIndices().getArray());
      return arrays;
    })));
  }
  console.log(JSON.stringify(out));
})();
"""


def _stored_arrays(path: Path) -> list[dict[str, np.ndarray]]:
    """Each primitive's attributes (and indices) as extrutool's reader decodes and stores them
    (normalised integers as integers)."""
    gltf, blob = read_gltf_file(path)
    reader = GltfReader(gltf, path, blob)
    found = []
    for mesh in gltf.meshes:
        for number, primitive in enumerate(mesh.primitives):
            decode_draco(reader, primitive, f"{mesh.name}/{number}")
            accessors = {name: getattr(primitive.attributes, name) for name in attribute_names(primitive)}
            arrays = {}
            for name, index in {**accessors, "indices": primitive.indices}.items():
                accessor = gltf.accessors[index]
                accessor.normalized = False
                arrays[name] = reader.accessor(index, ("SCALAR", "VEC2", "VEC3", "VEC4")).reshape(-1)
            found.append(arrays)
    return found


def test_decoding_matches_gltf_transforms_own_decoders(tmp_path, assets):
    """Exactly, but for the octahedral filter, whose float rounding differs by one step between
    meshoptimizer's C++ decoder and its WebAssembly one on about 1% of the components."""
    node, _, _ = _gltf_transform_install()
    names = ["crate-draco", "crate-draco-sequential", "crate-meshopt", "sphere-draco", "sphere-meshopt", "rich-meshopt"]
    script = tmp_path / "dump.cjs"
    script.write_text(_GLTF_TRANSFORM_DUMP)
    modules = find_node_modules(CLI_PACKAGE)  # the dump script requires the CLI's own decoders from here
    done = subprocess.run(
        [node, str(script), str(modules), *(str(assets[name]) for name in names)],
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    for name, theirs in zip(names, json.loads(done.stdout), strict=True):
        mine = _stored_arrays(assets[name])
        assert [set(arrays) for arrays in mine] == [set(arrays) for arrays in theirs], name
        filtered = {"NORMAL", "TANGENT"} if name == "crate-meshopt" else set()
        for ours, reference in zip(mine, theirs, strict=True):
            for semantic, values in ours.items():
                expected = np.asarray(reference[semantic], np.float64)
                difference = np.abs(values.astype(np.float64) - expected)
                assert difference.max(initial=0.0) <= (1.0 if semantic in filtered else 0.0), (name, semantic)


def test_khr_meshopt_with_the_newer_codec_reads_as_ext_meshopt(assets):
    document, _ = read_glb(assets["crate-khr-meshopt"])
    assert document["extensionsRequired"][0] == "KHR_meshopt_compression"
    for khr, ext in zip(
        _stored_arrays(assets["crate-khr-meshopt"]), _stored_arrays(assets["crate-meshopt"]), strict=True
    ):
        assert khr.keys() == ext.keys() and all(np.array_equal(khr[name], ext[name]) for name in khr)


def test_validate_reads_compressed_inputs(assets):
    for name in ("crate-draco", "crate-meshopt"):
        report = extrutool.validate(assets[name])
        assert report.ok and report.extrusion_materials == 1, (name, report.schema_problem)


# --- Writing ----------------------------------------------------------------------------------


def _command(*argv: str | Path) -> subprocess.CompletedProcess[str]:
    """The extrutool command as a user runs it."""
    return subprocess.run(
        [sys.executable, "-m", "extrutool", *map(str, argv)], capture_output=True, text=True, timeout=300
    )


def _assert_plain(path: Path) -> None:
    """Written uncompressed: no compression extension anywhere, one buffer, no fallback."""
    document, _ = read_glb(path)
    assert not _compressed_names(path) and not set(document.get("extensionsRequired", [])) & set(COMPRESSION)
    assert len(document["buffers"]) == 1
    for kind in ("bufferViews", "buffers"):
        assert not any(set(item.get("extensions", {})) & set(COMPRESSION) for item in document[kind])
    primitives = [p for mesh in document["meshes"] for p in mesh["primitives"]]
    assert not any(set(p.get("extensions", {})) & set(COMPRESSION) for p in primitives)
    assert all(document["accessors"][p["attributes"]["POSITION"]].get("bufferView") is not None for p in primitives)


def test_apply_writes_decoded_geometry_and_says_so(gl, tmp_path, assets, emap):
    """The library's apply on a Draco input: one warning, a plain asset that validates clean and
    renders as the same apply on the uncompressed source."""
    with pytest.warns(ExtrutoolWarning) as caught:
        asset = extrutool.apply(assets["rich-draco"], emap, depth=0.05)
    said = [str(w.message) for w in caught if "compressed geometry" in str(w.message)]
    assert said == [f"{assets['rich-draco']}: decoded Draco-compressed geometry; writing it uncompressed"]
    written = extrutool.save_asset(asset, tmp_path / "applied.glb")
    with pytest.warns(ExtrutoolWarning, match="keeps its base colour texture"):  # as the compressed one says
        extrutool.save_asset(extrutool.apply(assets["rich"], emap, depth=0.05), tmp_path / "reference.glb")
    _assert_plain(written)
    assert extrutool.validate(written).ok
    expected = extrutool.preview(tmp_path / "reference.glb", camera=CAMERAS["rich"], size=SIZE)
    actual = extrutool.preview(written, camera=CAMERAS["rich"], size=SIZE)
    assert (expected[..., 3] > 0).mean() > 0.1 and iou(expected[..., 3] > 0, actual[..., 3] > 0) >= 0.999


@pytest.mark.parametrize(
    ("command", "name", "kind"),
    [("apply", "crate-draco-sequential", "Draco"), ("unwrap", "crate-meshopt", "meshopt")],
)
def test_commands_write_decoded_geometry_and_say_so(gl, tmp_path, assets, previews, command, name, kind):
    out = tmp_path / f"{command}.glb"
    extra = ["-m", tmp_path / "map.png", "--depth", "0.08", "--tiles", "2,2"] if command == "apply" else []
    if command == "apply":
        extrutool.save_map(extrutool.bake(builtin.rasterize(builtin.shape_sheet(), 64, 64)), tmp_path / "map.png")
    done = _command(command, assets[name], "-o", out, *extra)
    assert done.returncode == 0, done.stderr
    said = [line for line in done.stderr.splitlines() if "compressed geometry" in line]
    assert said == [f"extrutool: warning: {assets[name]}: decoded {kind}-compressed geometry; writing it uncompressed"]
    _assert_plain(out)
    report = extrutool.validate(out)
    assert report.ok and report.extrusion_materials == 1, report.schema_problem
    expected = previews(name)  # the same look: the compressed input as the preview decodes it
    actual = extrutool.preview(out, camera=CAMERAS[name.split("-")[0]], size=SIZE)
    assert iou(expected[..., 3] > 0, actual[..., 3] > 0) >= 0.999


# --- Refusals ---------------------------------------------------------------------------------


def _edited(source: Path, path: Path, change: Callable[[dict, bytearray], None]) -> Path:
    document, blob = read_glb(source)
    blob = bytearray(blob)
    change(document, blob)
    return deliberately_invalid(write_glb(path, document, bytes(blob)))


def _draco(document: dict) -> tuple[dict, dict]:
    """The first primitive and its Draco extension."""
    primitive = document["meshes"][0]["primitives"][0]
    return primitive, primitive["extensions"]["KHR_draco_mesh_compression"]


def _meshopt_view(document: dict, mode: str = "ATTRIBUTES") -> tuple[dict, dict]:
    """The first meshopt bufferView of the mode, and its extension."""
    view = next(
        v
        for v in document["bufferViews"]
        if v.get("extensions", {}).get("EXT_meshopt_compression", {}).get("mode") == mode
    )
    return view, view["extensions"]["EXT_meshopt_compression"]


def _cut_draco(document: dict, blob: bytearray) -> None:
    _, extension = _draco(document)
    document["bufferViews"][extension["bufferView"]]["byteLength"] //= 2


def _cut_draco_header(document: dict, blob: bytearray) -> None:
    _, extension = _draco(document)
    document["bufferViews"][extension["bufferView"]]["byteLength"] = 12


def _more_draco_indices(document: dict, blob: bytearray) -> None:
    primitive, _ = _draco(document)
    document["accessors"][primitive["indices"]]["count"] += 3


def _more_draco_vertices(document: dict, blob: bytearray) -> None:
    primitive, _ = _draco(document)
    for accessor in primitive["attributes"].values():
        document["accessors"][accessor]["count"] += 1


def _corrupt_meshopt(document: dict, blob: bytearray) -> None:
    _, extension = _meshopt_view(document)
    blob[extension["byteOffset"]] = 0x00  # the stream's header byte: no codec version


def _cut_meshopt(document: dict, blob: bytearray) -> None:
    _, extension = _meshopt_view(document, "TRIANGLES")
    extension["byteLength"] -= 4


def _larger_meshopt_count(document: dict, blob: bytearray) -> None:
    _, extension = _meshopt_view(document, "TRIANGLES")
    extension["count"] += 3


def _larger_meshopt_view(document: dict, blob: bytearray) -> None:
    """A count larger than the compressed data holds, with the bufferView grown to match it."""
    view, extension = _meshopt_view(document)
    extension["count"] += 64
    view["byteLength"] += 64 * extension["byteStride"]
    document["buffers"][view["buffer"]]["byteLength"] += 64 * extension["byteStride"]


def _meshopt_past_buffer(document: dict, blob: bytearray) -> None:
    _, extension = _meshopt_view(document)
    extension["byteOffset"] = len(blob) - extension["byteLength"] // 2


def _huge_meshopt_view(document: dict, blob: bytearray) -> None:
    """A view declaring 2 MiB decoded (over --max-file-mb 1) from its few compressed bytes."""
    view, extension = _meshopt_view(document)
    extension["count"] = (2 << 20) // extension["byteStride"]
    view["byteLength"] = extension["count"] * extension["byteStride"]
    document["buffers"][view["buffer"]]["byteLength"] += view["byteLength"]


def _mislaid_meshopt_data(document: dict, blob: bytearray) -> None:
    """The bufferView reads its placeholder buffer itself (its extension gone)."""
    view, _ = _meshopt_view(document)
    del view["extensions"]


# (case, input, change, command and options, what the one line says)
REFUSALS = [
    ("draco-cut", "crate-draco", _cut_draco, ["preview"], "does not decode: it is truncated or corrupt"),
    ("draco-header-cut", "crate-draco", _cut_draco_header, ["preview"], "ends inside its header"),
    (
        "draco-more-indices",
        "crate-draco",
        _more_draco_indices,
        ["apply"],
        "holds 12 triangles, but its accessors declare 13 triangles of 24 vertices",
    ),
    (
        "draco-sequential-more-vertices",
        "crate-draco-sequential",
        _more_draco_vertices,
        ["unwrap"],
        "holds 12 triangles of 24 vertices, but its accessors declare 12 triangles of 25 vertices",
    ),
    ("draco-more-vertices", "crate-draco", _more_draco_vertices, ["preview"], "but its accessor declares 25 "),
    ("draco-triangle-budget", "crate-draco", None, ["preview", "--max-triangles", "10"], "declares 12 triangles"),
    ("meshopt-corrupt", "crate-meshopt", _corrupt_meshopt, ["preview"], "data does not decode (Malformed"),
    ("meshopt-cut", "crate-meshopt", _cut_meshopt, ["unwrap"], "data does not decode (Malformed"),
    (
        "meshopt-larger-count",
        "crate-meshopt",
        _larger_meshopt_count,
        ["apply"],
        "declares 39 elements of 2 bytes (78 bytes), but the bufferView holds 72",
    ),
    ("meshopt-larger-view", "crate-meshopt", _larger_meshopt_view, ["preview"], "data does not decode (Malformed"),
    ("meshopt-past-buffer", "crate-meshopt", _meshopt_past_buffer, ["preview"], "the file is truncated"),
    (
        "meshopt-over-the-limit",
        "crate-meshopt",
        _huge_meshopt_view,
        ["preview", "--max-file-mb", "1"],
        "compressed geometry declares 2 MiB decoded, over the limit of 1 MiB",
    ),
    (
        "meshopt-placeholder-read",
        "crate-meshopt",
        _mislaid_meshopt_data,
        ["preview"],
        "meshopt fallback that holds no data",
    ),
]


#: Cases run as a user runs the command (a new process); the rest call its entry point in this one.
IN_A_NEW_PROCESS = {"draco-cut", "meshopt-corrupt"}


@pytest.mark.parametrize(("case", "source", "change", "command", "message"), REFUSALS, ids=[r[0] for r in REFUSALS])
def test_bad_compressed_data_is_refused_with_one_line(tmp_path, capfd, assets, case, source, change, command, message):
    path = _edited(assets[source], tmp_path / f"{case}.glb", change) if change else assets[source]
    out = tmp_path / ("out.png" if command[0] == "preview" else "out.glb")
    options = ["-m", tmp_path / "map.png", "--depth", "0.05"] if command[0] == "apply" else []
    if command[0] == "apply":
        extrutool.save_map(extrutool.bake(builtin.rasterize(builtin.shape_sheet(), 32, 32)), options[1])
    argv = [str(word) for word in (command[0], path, "-o", out, *options, *command[1:])]
    if case in IN_A_NEW_PROCESS:
        done = _command(*argv)
        status, err = done.returncode, done.stderr
    else:
        status, err = main(argv), capfd.readouterr().err
    lines = err.strip().splitlines()
    assert status == 1 and len(lines) == 1, err
    assert lines[0].startswith(f"extrutool: error: {path}: ") and "Traceback" not in err
    assert message in lines[0], lines[0]
    assert not out.exists(), "a refused input left an output behind"
