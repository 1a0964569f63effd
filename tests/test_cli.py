"""The command line: success paths, flags, reports, and failures from a real process (the
bad-input corpus is tests/test_bad_input.py)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import extrutool
from extrutool.commands.main import main
from extrutool.core.images import read_image, write_image
from extrutool.demo import builtin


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
    pixels = extrutool.core.images.read_image(image).pixels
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


#: What `extrutool --help` must not cost: each of these takes a noticeable share of a second to load.
HEAVY = ("numpy", "numba", "cv2", "OpenImageIO", "trimesh", "moderngl", "pygltflib")


def _imported(*argv: str) -> tuple[subprocess.CompletedProcess, set[str]]:
    """Run ``python -X importtime -m extrutool ARGV``; the top-level packages it imported."""
    result = subprocess.run(
        [sys.executable, "-X", "importtime", "-m", "extrutool", *argv], capture_output=True, text=True, check=False
    )
    names = {
        line.rsplit("|", 1)[1].strip().split(".")[0]
        for line in result.stderr.splitlines()
        if line.startswith("import time:")
    }
    return result, names


@pytest.mark.parametrize(
    "argv", [["--help"], ["--version"], [], ["validate", "--help"]], ids=lambda a: " ".join(a) or "no-command"
)
def test_help_loads_no_heavy_library(argv):
    result, names = _imported(*argv)
    assert result.returncode == (2 if not argv else 0), result.stderr
    assert "extrutool" in names, "-X importtime printed nothing"  # the probe itself works
    assert names & set(HEAVY) == set(), result.stderr


def test_validate_loads_no_numba(files):
    result, names = _imported("validate", str(files / "quad.glb"))
    assert result.returncode in (0, 1) and "Traceback" not in result.stderr, result.stderr
    assert names & {"numba", "cv2", "trimesh", "moderngl"} == set()


def test_the_command_table_lists_each_module():
    import importlib

    from extrutool.commands.main import COMMANDS

    for name, (module_name, help_text) in COMMANDS.items():
        module = importlib.import_module(module_name)
        assert help_text and callable(module.add_arguments) and callable(module.run), name


#: Number-list flags and a value of each that starts with a minus sign: (command, flag, text,
#: the library argument it reaches, the value it must arrive as).
NEGATIVE_VALUES = [
    ("preview", "--eye", "-1.5,2,3", "eye", (-1.5, 2.0, 3.0)),
    ("preview", "--target", "-0.5,-0.25,0", "target", (-0.5, -0.25, 0.0)),
    ("preview", "--up", "-1,0,0", "up", (-1.0, 0.0, 0.0)),
    ("preview", "--light", "-1,-1,1", "light", ((-1.0, -1.0, 1.0),)),
    ("apply", "--color", "-0,0.5,1", "base_color", (0.0, 0.5, 1.0, 1.0)),
]


def _library_calls(monkeypatch) -> dict:
    """Stand-ins for the library calls the preview and apply commands make: what they were given."""
    import extrutool.extrude.apply as apply_module
    import extrutool.render.preview as preview_module

    seen: dict = {}

    def preview(asset, options=None, **overrides):
        seen.update((field, getattr(options, field)) for field in ("eye", "target", "up", "light", "size"))
        return np.zeros((options.size[1], options.size[0], 4), np.uint8)

    def apply(mesh, extrusion_map, **options):
        seen.update(options)
        return "asset"

    monkeypatch.setattr(preview_module, "preview", preview)
    monkeypatch.setattr(apply_module, "apply", apply)
    monkeypatch.setattr(apply_module, "save_asset", lambda asset, path: seen.setdefault("saved", path))
    return seen


def _command_line(files, tmp_path, command: str, *flags: str) -> list[str]:
    if command == "preview":
        return ["preview", str(files / "quad.glb"), "-o", str(tmp_path / "p.png"), "--size", "8x8", *flags]
    mesh, extrusion_map, output = files / "quad.obj", files / "map.png", tmp_path / "a.glb"
    return ["apply", str(mesh), "-m", str(extrusion_map), "-o", str(output), "--depth", "0.05", *flags]


@pytest.mark.parametrize("spelling", ["separate", "joined"])
@pytest.mark.parametrize(("command", "flag", "text", "argument", "expected"), NEGATIVE_VALUES, ids=lambda v: str(v))
def test_number_lists_may_start_with_a_minus_sign(
    files, tmp_path, capfd, monkeypatch, command, flag, text, argument, expected, spelling
):
    """``--eye -1,2,3`` and ``--eye=-1,2,3`` both reach the library (argparse alone reads the
    first as an unknown option, and then says --eye "expected one argument")."""
    seen = _library_calls(monkeypatch)
    words = [flag, text] if spelling == "separate" else [f"{flag}={text}"]
    status, _, err = _run(_command_line(files, tmp_path, command, *words), capfd)
    assert status == 0, err
    assert seen[argument] == expected


@pytest.mark.parametrize("spelling", ["separate", "joined"])
@pytest.mark.parametrize(
    ("command", "flag", "text", "message"),
    [
        ("apply", "--tiles", "-1,2", "invalid tiles '-1,2': both counts must be positive"),
        ("apply", "--color", "-0.5,0,0", "invalid colour '-0.5,0,0': each component must be in [0, 1]"),
        ("preview", "--eye", "-1,2", "invalid vector X,Y,Z '-1,2': expected 3 comma-separated numbers"),
        ("preview", "--light", "-0,0,-0", "invalid direction '-0,0,-0': it must not be zero"),
    ],
    ids=lambda v: str(v),
)
def test_a_bad_negative_number_list_gets_its_own_error(files, tmp_path, capfd, command, flag, text, message, spelling):
    words = [flag, text] if spelling == "separate" else [f"{flag}={text}"]
    status, _, err = _run(_command_line(files, tmp_path, command, *words), capfd)
    assert status == 2 and err.strip().splitlines() == [
        f"extrutool: error: argument {flag}: {message} (see 'extrutool {command} --help')"
    ]


def test_several_negative_lights_and_a_camera_reach_the_renderer(files, tmp_path, capfd, monkeypatch):
    seen = _library_calls(monkeypatch)
    flags = ["--light", "-1,0,0", "--light=-0,-1,-0.5", "--eye", "-.5,-1e-1,2", "--target=-1,-2,-3"]
    status, _, err = _run(_command_line(files, tmp_path, "preview", *flags), capfd)
    assert status == 0, err
    assert seen["light"] == ((-1.0, 0.0, 0.0), (0.0, -1.0, -0.5))
    assert seen["eye"] == (-0.5, -0.1, 2.0) and seen["target"] == (-1.0, -2.0, -3.0)


def test_the_library_keeps_the_rules_the_commands_rely_on(files, tmp_path):
    """Rules about the data live in the library, so the API refuses what the CLI refuses."""
    from extrutool.baking.atlas import bake_atlas

    with pytest.raises(extrutool.UsageError, match="atlas tiles are named by file: shape given twice"):
        bake_atlas([files / "shape.png", tmp_path / "shape.png"])
    with pytest.raises(extrutool.UsageError, match="an atlas tile cannot repeat"):
        bake_atlas([files / "shape.png"], tileable=True)
    atlas = bake_atlas([files / "shape.png", files / "black.png"][:1], max_distance=8.0)
    assert list(atlas.maps) == ["shape"] and atlas.maps["shape"].max_distance == 8.0
    with pytest.raises(extrutool.UsageError, match="preview renders glTF") as refused:
        extrutool.preview(files / "quad.obj", size=(8, 8))
    assert refused.value.path == str(files / "quad.obj")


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
    assert extrutool.core.images.read_image(sheet).pixels.shape == (40, 96, 4)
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
