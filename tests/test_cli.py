"""The command line: success paths and every bad input the end-to-end issue names.

Each failure must print exactly one line on stderr naming the file and the problem, exit with
status 2 (usage) or 1 (input), and leave no output file behind (an existing one untouched).
"""

from __future__ import annotations

import base64
import subprocess
import sys

import numpy as np
import pygltflib
import pytest

import extrutool
from extrutool import builtin
from extrutool.cli import main
from extrutool.images import read_image, write_image

from .conftest import deliberately_invalid


def _bad_map_data_uri(gltf: pygltflib.GLTF2) -> None:
    """The extrusion map's image as a data URI that is not base64."""
    texture = gltf.materials[0].extras["extrutool"]["extrusionMap"]["index"]
    image = gltf.images[gltf.textures[texture].source]
    image.bufferView, image.uri = None, "data:image/png;base64,@@@" + base64.b64encode(b"x").decode()


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("inputs")
    shape = folder / "shape.png"
    write_image(builtin.shape_sheet_image(64), shape)
    extrusion_map = folder / "map.png"
    extrutool.save_map(extrutool.bake(shape), extrusion_map)
    mesh = folder / "quad.obj"
    builtin.write_obj(builtin.quad(), mesh)
    asset = folder / "quad.glb"
    extrutool.save_asset(extrutool.apply(mesh, extrusion_map, depth=0.05), asset)
    (folder / "junk.png").write_text("this is not an image\n")
    (folder / "junk.obj").write_bytes(b"\x00\x01 not a mesh \xff" * 10)
    deliberately_invalid(folder / "junk.glb").write_bytes(b"glTF\x02\x00\x00\x00garbage")
    (folder / "empty.png").write_bytes(b"")
    (folder / "no-uv.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    write_image(np.zeros((8, 8), np.uint8), folder / "black.png")
    write_image(np.zeros((8, 8, 4), np.uint8), folder / "not-a-map.png")
    (folder / "a-folder.png").mkdir()
    (folder / "truncated.png").write_bytes(shape.read_bytes()[:200])
    (folder / "nan.obj").write_text("v 0 0 0\nv nan 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nf 1/1 2/2 3/3\n")
    variants = {
        "zero-scale.glb": lambda g: setattr(g.nodes[0], "scale", [0.0, 1.0, 1.0]),
        "short-matrix.glb": lambda g: setattr(g.nodes[0], "matrix", [1.0, 0.0, 0.0]),
        "bad-color.glb": lambda g: setattr(g.materials[0].pbrMetallicRoughness, "baseColorFactor", [1.0, 1.0]),
        "shared-child.glb": _shared_child_graph,
        "float-indices.glb": lambda g: setattr(g.accessors[g.meshes[0].primitives[0].indices], "componentType", 5126),
        "bad-index.glb": lambda g: setattr(g.meshes[0].primitives[0], "indices", 999),
        "future-schema.glb": lambda g: g.materials[0].extras["extrutool"].update(version=7),
        "bad-data-uri.glb": _bad_map_data_uri,
    }
    for name, change in variants.items():
        _gltf_variant(asset, folder / name, change)
    return folder


def _gltf_variant(source, target, change) -> None:
    """A copy of the glTF ``source`` with ``change(gltf)`` applied, written to ``target``."""
    gltf = pygltflib.GLTF2().load(str(source))
    change(gltf)
    gltf.save_binary(str(deliberately_invalid(target)))


def _shared_child_graph(gltf) -> None:
    """41 nodes, each listing the next one twice: 2**40 paths if a reader follows them all."""
    first = len(gltf.nodes)
    gltf.nodes += [pygltflib.Node(children=[first + i + 1, first + i + 1]) for i in range(40)] + [
        pygltflib.Node(mesh=0)
    ]
    gltf.scenes[0].nodes = [first]


def _run(argv: list[str], capfd) -> tuple[int, str, str]:
    status = main(argv)
    captured = capfd.readouterr()
    return status, captured.out, captured.err


def test_bake_apply_preview_from_the_command_line(files, tmp_path, capfd, gl):
    map_path, asset, image = tmp_path / "m.png", tmp_path / "a.glb", tmp_path / "p.png"
    assert _run(["bake", str(files / "shape.png"), "-o", str(map_path), "--max-distance", "16"], capfd)[0] == 0
    assert extrutool.load_map(map_path).max_distance == 16.0
    apply_args = ["apply", str(files / "quad.obj"), "-m", str(map_path), "-o", str(asset), "--depth", "0.05"]
    assert _run([*apply_args, "--tiles", "2,2"], capfd)[0] == 0
    camera = ["--eye", "0.5,0.4,1.6", "--target", "0,0,0", "--up", "0,1,0", "--fov", "45"]
    assert _run(["preview", str(asset), "-o", str(image), "--size", "96x64", *camera], capfd)[0] == 0
    pixels = extrutool.images.read_image(image).pixels
    assert pixels.shape == (64, 96, 4) and 0 < (pixels[..., 3] > 0).mean() < 1


BAD = [
    # (command line with {f} for the inputs folder and {o} for the output, exit status, text in the message)
    ("bake {f}/missing.png -o {o}.png", 1, "missing.png: no such file"),
    ("bake {f}/empty.png -o {o}.png", 1, "empty.png: file is empty"),
    ("bake {f}/a-folder.png -o {o}.png", 1, "a-folder.png: not a regular file"),
    ("bake {f}/junk.png -o {o}.png", 1, "junk.png: not a readable image"),
    ("bake {f}/black.png -o {o}.png", 1, "black.png: shape is empty"),
    ("bake {f}/truncated.png -o {o}.png", 1, "truncated.png: image data is corrupt"),
    ("bake {f}/shape.png -o /proc/map.png", 2, "/proc/map.png: cannot create a file in the output folder"),
    ("bake {f}/shape.png -o {f}/no/such/dir/map.png", 2, "output folder does not exist"),
    ("bake {f}/shape.png -o {f}/shape.png", 2, "overwrite the input"),
    ("bake {f}/shape.png -o {o}.jpg", 2, ".png (8 or 16 bit) or .exr"),
    ("bake {f}/shape.png -o {o}.png --threshold 2", 2, "--threshold"),
    ("bake {f}/shape.png -o {o}.png --max-distance 0", 2, "--max-distance"),
    ("apply {f}/junk.obj -m {f}/map.png -o {o}.glb --depth 0.1", 1, "junk.obj"),
    ("apply {f}/junk.glb -m {f}/map.png -o {o}.glb --depth 0.1", 1, "junk.glb: not a valid glTF file"),
    (
        "apply {f}/no-uv.obj -m {f}/map.png -o {o}.glb --depth 0.1",
        1,
        "no-uv.obj: primitive no-uv.obj/0 has no TEXCOORD_0; unwrap it first",
    ),
    ("apply {f}/shape.png -m {f}/map.png -o {o}.glb --depth 0.1", 2, "shape.png: unsupported mesh type"),
    ("apply {f}/nan.obj -m {f}/map.png -o {o}.glb --depth 0.1", 1, "nan.obj: mesh 'nan.obj' has NaN or infinite"),
    (
        "apply {f}/zero-scale.glb -m {f}/map.png -o {o}.glb --depth 0.1",
        1,
        "zero-scale.glb: node 0: transform is singular",
    ),
    (
        "apply {f}/quad.obj -m {f}/not-a-map.png -o {o}.glb --depth 0.1",
        1,
        "not-a-map.png: not an extrutool extrusion map",
    ),
    ("apply {f}/quad.obj -m {f}/missing.png -o {o}.glb --depth 0.1", 1, "missing.png: no such file"),
    ("apply {f}/quad.obj -m {f}/map.png -o {o}.glb --depth 0", 2, "--depth: must be a positive number"),
    ("apply {f}/quad.obj -m {f}/map.png -o {o}.glb --depth -0.1", 2, "--depth: must be a positive number"),
    ("apply {f}/quad.obj -m {f}/map.png -o {o}.glb --depth nan", 2, "--depth: must be a positive number"),
    ("apply {f}/quad.obj -m {f}/map.png -o {o}.glb --depth 0.1 --tiles 0,1", 2, "--tiles"),
    (
        "apply {f}/quad.obj -m {f}/map.png -o {o}.glb --depth 0.1 --outward -2",
        2,
        "--outward: must be zero or a positive",
    ),
    (
        "apply {f}/quad.obj -m {f}/map.png -o {o}.glb --depth 0.1 --outward 500",
        2,
        "outward must be at least 0 and below maxDistance",
    ),
    ("apply {f}/quad.obj -m {f}/map.png -o {o}.gltf --depth 0.1", 2, "must be a .glb file"),
    ("apply {f}/quad.obj -m {f}/map.png -o {o}.glb --depth 0.1 --color 2,2,2", 2, "--color: invalid colour"),
    ("preview {f}/missing.glb -o {o}.png", 1, "missing.glb: no such file"),
    ("preview {f}/junk.glb -o {o}.png", 1, "junk.glb: not a valid glTF file"),
    ("preview {f}/quad.obj -o {o}.png", 2, "quad.obj: preview renders glTF: give a .glb or .gltf file"),
    ("preview {f}/quad.glb -o {o}.png --size 0x10", 2, "--size"),
    ("preview {f}/quad.glb -o {o}.png --eye 0,0,0 --target 0,0,0", 2, "eye and target must differ"),
    ("preview {f}/quad.glb -o {o}.png --up 0,0,0", 2, "--up: invalid direction"),
    ("preview {f}/quad.glb -o {o}.png --eye 0,0,0", 2, "camera eye and target must differ"),  # the quad's centre
    ("preview {f}/quad.glb -o {o}.png --light 0,0,0", 2, "--light: invalid direction"),
    ("preview {f}/quad.glb -o {o}.png --fov 180", 2, "field of view must be between 0 and 180 degrees"),
    ("preview {f}/zero-scale.glb -o {o}.png", 1, "zero-scale.glb: node 0: transform is singular"),
    ("preview {f}/short-matrix.glb -o {o}.png", 1, "short-matrix.glb: node 0: matrix must be 16 finite numbers"),
    ("preview {f}/bad-color.glb -o {o}.png", 1, "bad-color.glb: material 0: baseColorFactor must be 4 numbers"),
    ("preview {f}/shared-child.glb -o {o}.png", 1, "appears more than once in the scene's hierarchy"),
    ("preview {f}/float-indices.glb -o {o}.png", 1, "float-indices.glb: primitive quad/0: indices must be unsigned"),
    ("preview {f}/bad-index.glb -o {o}.png", 1, "bad-index.glb: accessor index 999 is out of range"),
    (
        "preview {f}/future-schema.glb -o {o}.png",
        1,
        "future-schema.glb: material 'extrusion': extras.extrutool: schema version 7 is newer",
    ),
    ("preview {f}/bad-data-uri.glb -o {o}.png", 1, "bad-data-uri.glb: image 0: data URI is not valid base64"),
]


@pytest.mark.parametrize(("command", "status", "message"), BAD, ids=[c for c, _, _ in BAD])
def test_bad_input_gives_one_line_and_no_output(files, tmp_path, capfd, command, status, message):
    output = tmp_path / "out"
    argv = command.format(f=files, o=output).split()
    inputs_before = {p.name: p.read_bytes() for p in files.iterdir() if p.is_file()}
    code, _, err = _run(argv, capfd)
    assert code == status, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], err
    assert "Traceback" not in err
    assert list(tmp_path.iterdir()) == [], "a failed command left a file behind"
    assert inputs_before == {p.name: p.read_bytes() for p in files.iterdir() if p.is_file()}


def test_failed_run_leaves_an_existing_output_untouched(files, tmp_path, capfd):
    output = tmp_path / "map.png"
    output.write_bytes(b"previous result")
    status, _, _ = _run(["bake", str(files / "black.png"), "-o", str(output)], capfd)
    assert status == 1 and output.read_bytes() == b"previous result"


def test_full_shape_warns_on_one_line(files, tmp_path, capfd):
    white = tmp_path / "white.png"
    write_image(np.full((8, 8), 255, np.uint8), white)
    status, _, err = _run(["bake", str(white), "-o", str(tmp_path / "m.png")], capfd)
    assert status == 0 and err.strip().splitlines() == [
        f"extrutool: warning: {white}: every pixel is shape; the map renders as a flat top face"
    ]


@pytest.mark.parametrize("command", ["", "bake", "apply", "preview", "demo"])
def test_every_command_has_help(command):
    args = [sys.executable, "-m", "extrutool", *([command] if command else []), "--help"]
    result = subprocess.run(args, capture_output=True, text=True, check=False)
    assert result.returncode == 0 and "usage: extrutool" in result.stdout


def test_bad_usage_from_a_real_process_is_one_line(files, tmp_path):
    """The process as a user runs it: exit status and stderr, without pytest in between."""
    result = subprocess.run(
        [sys.executable, "-m", "extrutool", "bake", str(files / "junk.png"), "-o", str(tmp_path / "m.png")],
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 1
    assert result.stderr.strip().startswith(f"extrutool: error: {files / 'junk.png'}: not a readable image (")
    assert len(result.stderr.strip().splitlines()) == 1


def test_missing_egl_names_the_debian_packages(files, tmp_path, capfd, monkeypatch):
    import moderngl

    import extrutool.render.context as context

    def no_egl(**_):
        raise Exception("libEGL.so: cannot open shared object file")

    monkeypatch.setattr(context, "_context", None)
    monkeypatch.setattr(moderngl, "create_context", no_egl)
    status, _, err = _run(["preview", str(files / "quad.glb"), "-o", str(tmp_path / "p.png")], capfd)
    assert status == 1 and len(err.strip().splitlines()) == 1
    assert "apt-get install libegl1 libgl1 libegl-mesa0 libgl1-mesa-dri" in err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("method", ["exact", "4sed", "subpixel"])
def test_bake_methods_and_tileable_from_the_command_line(files, tmp_path, capfd, method):
    output = tmp_path / f"{method}.png"
    status, _, err = _run(["bake", str(files / "shape.png"), "-o", str(output), "--edt", method, "--tileable"], capfd)
    assert status == 0, err
    emap = extrutool.load_map(output)
    assert emap.distance_method == method and emap.tileable


def test_bench_bake_quick_writes_its_report(tmp_path, capfd):
    status, _, err = _run(["bench", "bake", "--quick", "--out", str(tmp_path / "docs")], capfd)
    assert status == 0, err
    report = (tmp_path / "docs" / "bench-bake.md").read_text()
    assert (tmp_path / "docs" / "bench-bake.png").stat().st_size > 1000
    for expected in ("| shapes | 1024² | exact |", "| subpixel |", "paper total", "scipy EDT alone"):
        assert expected in report
    assert "bench bake: shapes 1024² subpixel" in err


def test_bench_effects_quick_writes_its_report(tmp_path, capfd, gl):
    import json

    status, _, err = _run(["bench", "effects", "--quick", "--out", str(tmp_path / "docs")], capfd)
    assert status == 0, err
    report = (tmp_path / "docs" / "bench-effects.md").read_text()
    for expected in (
        "| bare march |",
        "| no effect |",
        "| shadows, 4 lights |",
        "| outward 2, refine 0 |",
        "x no effect",
    ):
        assert expected in report
    rows = json.loads((tmp_path / "docs" / "bench-effects.json").read_text())["rows"]
    # Flags that must not change the picture did not (the bare march draws the same image too).
    assert all(row["same_image"] for row in rows if row["same_image"] is not None)
    assert {row["variant"] for row in rows if row["same_image"] is not None} >= {"bare march", "tiled", "depth write"}
    assert all(row["covered"] > 1000 for row in rows)


def test_preview_double_sided_and_refine_flags(files, tmp_path, capfd, gl):
    asset = tmp_path / "double.glb"
    status, _, err = _run(
        [
            "apply",
            str(files / "quad.obj"),
            "-m",
            str(files / "map.png"),
            "-o",
            str(asset),
            "--depth",
            "0.05",
            "--double-sided",
            "--outward",
            "2",
        ],
        capfd,
    )
    assert status == 0, err
    assert extrutool.load_scene(asset).primitives[0].double_sided
    image = tmp_path / "back.png"
    behind = ["--eye", "0.3,0.2,-2", "--target", "0,0,0"]
    assert _run(["preview", str(asset), "-o", str(image), *behind, "--refine", "8"], capfd)[0] == 0
    assert (read_image(image).pixels[..., 3] > 0).any(), "the back face shows nothing"
    status, _, err = _run(["preview", str(asset), "-o", str(image), "--refine", "17"], capfd)
    assert status == 2 and "--refine" in err


def test_preview_stats_and_debug_from_the_command_line(files, tmp_path, capfd, gl):
    import json

    image = tmp_path / "p.png"
    status, out, err = _run(["preview", str(files / "quad.glb"), "-o", str(image), "--size", "64x64", "--stats"], capfd)
    assert status == 0, err
    figures = json.loads(out.strip().splitlines()[-1])
    assert figures["image"] == str(image) and figures["covered_pixels"] > 0
    assert 1 <= figures["mean_iterations"] <= figures["max_iterations"] <= 64
    reported = figures["frame_ms"]  # reported, never bounded: speed belongs in benchmarks
    assert isinstance(reported, float)
    debug = tmp_path / "d.png"
    assert _run(["preview", str(files / "quad.glb"), "-o", str(debug), "--debug", "normals"], capfd)[0] == 0
    assert _run(["preview", str(files / "quad.glb"), "-o", str(debug), "--debug", "wireframe"], capfd)[0] == 2


def test_orbit_and_named_cameras_from_the_command_line(files, tmp_path, capfd, gl):
    import json

    output = tmp_path / "view.png"
    assert (
        _run(["preview", str(files / "quad.glb"), "-o", str(output), "--orbit", "3", "--size", "48x48"], capfd)[0] == 0
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == [f"view-orbit-00{k}.png" for k in range(3)]
    cameras = tmp_path / "cameras.json"
    cameras.write_text(
        json.dumps({"front": {"eye": [0, 0, 2], "target": [0, 0, 0]}, "side": {"eye": [2, 0, 1], "target": [0, 0, 0]}})
    )
    sheet = tmp_path / "sheet.png"
    argv = [
        "preview",
        str(files / "quad.glb"),
        "-o",
        str(sheet),
        "--cameras",
        str(cameras),
        "--sheet",
        "--size",
        "48x40",
    ]
    assert _run(argv, capfd)[0] == 0
    assert extrutool.images.read_image(sheet).pixels.shape == (40, 96, 4)
    cameras.write_text(json.dumps({"front": {"eye": [0, 0]}}))
    status, _, err = _run(argv, capfd)
    assert status == 1 and err.strip().splitlines() == [
        f"extrutool: error: {cameras}: camera 'front' must be an object with eye and target"
    ]


@pytest.mark.parametrize(
    ("cameras", "message"),
    [
        ({"a/b": {"eye": [0, 0, 2], "target": [0, 0, 0]}}, "camera name 'a/b' must be"),
        ({"front": {"eye": [10**400, 0, 2], "target": [0, 0, 0]}}, "eye, target and up are three numbers"),
        ({"front": {"eye": "123", "target": [0, 0, 0]}}, "eye, target and up are three numbers"),
        ({"front": {"eye": [0, 0, 2], "target": [0, 0, 0], "fov": True}}, "fov a number"),
    ],
    ids=["slash", "huge", "string", "bool-fov"],
)
def test_bad_camera_files(files, tmp_path, capfd, cameras, message):
    import json

    path = tmp_path / "cameras.json"
    path.write_text(json.dumps(cameras))
    status, _, err = _run(
        ["preview", str(files / "quad.glb"), "-o", str(tmp_path / "v.png"), "--cameras", str(path)], capfd
    )
    assert status == 1 and len(err.strip().splitlines()) == 1 and message in err, err


def test_sheet_needs_views(files, tmp_path, capfd):
    status, _, err = _run(["preview", str(files / "quad.glb"), "-o", str(tmp_path / "v.png"), "--sheet"], capfd)
    assert status == 2 and "--sheet goes with --orbit or --cameras" in err


def test_bench_render_quick_writes_its_report(tmp_path, capfd, gl):
    import json

    status, _, err = _run(["bench", "render", "--quick", "--out", str(tmp_path / "docs")], capfd)
    assert status == 0, err
    report = (tmp_path / "docs" / "bench-render.md").read_text()
    for expected in ("## Targets", "The paper's Table 2", "| extrusion |", "| cone |", "At equal accuracy"):
        assert expected in report, expected
    raw = json.loads((tmp_path / "docs" / "bench-render.json").read_text())
    rows = raw["rows"]
    assert {row["technique"] for row in rows} == {"extrusion", "relief", "pom", "cone", "relaxed-cone"}
    assert all(0.0 <= row["iou"] <= 1.0 for row in rows)
    reported = [row["frame_ms"] for row in rows]  # reported, never bounded: speed belongs in benchmarks
    assert all(isinstance(value, float) for value in reported)
    assert all(isinstance(row["floor_ms"], float) for row in rows)  # the plane without a march, timed beside
    assert "| floor ms |" in report
    assert all(row["normal_error_deg"] is not None for row in rows)  # the quick scene is the text map
    knobs = {(knob["knob"], knob["setting"]) for knob in raw["knobs"]}
    assert ("map precision (512²)", "16-bit levels (float texture)") in knobs
    assert ("self-shadowing (512²)", "on") in knobs
    assert "## The bake and render knobs" in report
    assert (tmp_path / "docs" / "bench-render.png").stat().st_size > 1000
    assert "bench render [" in err


def test_bench_render_interrupted_keeps_what_it_measured(tmp_path, monkeypatch, gl):
    from extrutool.bench import render_bench

    calls = []

    def step_then_stop(self, what):
        calls.append(what)
        raise KeyboardInterrupt

    monkeypatch.setattr(render_bench.Progress, "step", step_then_stop)
    report = render_bench.run(tmp_path, quick=True, log=lambda line: None)
    text = report.read_text()
    assert len(calls) == 1 and "**interrupted**" in text
    assert "| 512x384 | text 512² | 45 | extrusion | 8 |" in text  # the first unit's rows are kept
    assert "| 512x384 | text 512² | 45 | extrusion | 30 |" not in text
