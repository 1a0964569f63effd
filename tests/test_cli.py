"""The command line: success paths, flags, reports, and failures from a real process (the
bad-input corpus is tests/test_bad_input.py)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import extrutool
from extrutool import builtin
from extrutool.cli import main
from extrutool.images import read_image, write_image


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
    write_image(np.zeros((8, 8), np.uint8), folder / "black.png")
    return folder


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


def test_wall_normals_from_the_command_line(files, tmp_path, capfd, gl):
    """--wall-normals reaches the renderer, for one view and for several: the walls' normals
    change, the coverage does not."""
    shown = {}
    for source in ("bilinear", "texel"):
        for views in ([], ["--orbit", "2"]):
            out = tmp_path / f"{source}{len(views)}.png"
            argv = ["preview", str(files / "quad.glb"), "-o", str(out), "--debug", "normals", "--wall-normals", source]
            assert _run([*argv, "--size", "96x96", *views], capfd)[0] == 0
        names = (f"{source}0.png", f"{source}2-orbit-000.png")
        shown[source] = [read_image(tmp_path / name).pixels for name in names]
    for bilinear, texel in zip(shown["bilinear"], shown["texel"], strict=True):
        assert np.array_equal(bilinear[..., 3], texel[..., 3])
        assert np.count_nonzero(np.abs(bilinear - texel).max(axis=-1) > 8 / 255) > 20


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
    floors = [row["floor_ms"] for row in rows]  # the plane without a march, timed beside: reported, not bounded
    assert all(isinstance(value, float) for value in floors)
    assert "| floor ms | one read ms |" in report
    reads = [row["one_read_ms"] for row in rows]  # one map read per pixel, timed beside: reported, not bounded
    assert all(isinstance(value, float) for value in reads)
    assert all(row["normal_error_deg"] is not None for row in rows)  # the quick scene is the text map
    knobs = {(knob["knob"], knob["setting"]) for knob in raw["knobs"]}
    assert ("map precision (512²)", "16-bit levels (float texture)") in knobs
    assert ("self-shadowing (512²)", "on") in knobs
    walls = {knob["setting"]: knob for knob in raw["knobs"] if knob["knob"] == "wall normals"}
    assert set(walls) == {"bilinear", "texel"}
    assert all(0.0 < knob["normal_error_deg"] < 15.0 and knob["iou"] > 0.99 for knob in walls.values())
    assert walls["bilinear"]["iou"] == walls["texel"]["iou"]  # the same march: only the normals differ
    assert walls["bilinear"]["normal_error_deg"] != walls["texel"]["normal_error_deg"]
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


def test_the_same_input_gives_the_same_bytes_run_after_run(files, tmp_path, gl):
    """Bake, apply and preview in separate processes, twice each: identical files (asset
    pipelines cache and diff by content; goldens must not churn)."""
    commands = {
        "map.png": ["bake", str(files / "shape.png"), "-o", "{out}"],
        "map.exr": ["bake", str(files / "shape.png"), "-o", "{out}"],
        "asset.glb": ["apply", str(files / "quad.obj"), "-m", str(files / "map.png"), "-o", "{out}", "--depth", "0.05"],
        "view.png": ["preview", str(files / "quad.glb"), "-o", "{out}", "--size", "64x64"],
    }
    for name, command in commands.items():
        written = []
        for run in range(2):
            out = tmp_path / f"{run}-{name}"
            argv = [sys.executable, "-m", "extrutool", *(a.replace("{out}", str(out)) for a in command)]
            subprocess.run(argv, check=True, capture_output=True)
            written.append(out.read_bytes())
        assert written[0] == written[1], f"{name} differs between two runs"
