"""The golden plugin in an asset repository as its users have it: a strict pytest.ini, an
autouse fixture that moves every test into its temporary folder, pytest started with
``python -m pytest`` in a child process (once with pytest-xdist's ``-n 2``), and assets that
move, grow or go blank between runs. Every expectation is worked out here from the repository's
layout and from renders made here, not read from the plugin's own output.

Renders are 64x64 and the shape map 64x64: the whole module runs about ten child pytests."""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np
import pygltflib
import pytest

import extrutool
from extrutool.core.camera import Camera, standard_view
from extrutool.demo import builtin
from extrutool.render.preview import as_scene
from extrutool.testing.goldens import (
    CAMERA_KEY,
    GLYPH_HEIGHT,
    CameraRecord,
    read_golden,
    read_golden_file,
    write_golden,
)

SIZE = (64, 64)
DEPTH = 0.05

STRICT_INI = """[pytest]
addopts = -ra --strict-markers --strict-config -p no:cacheprovider
testpaths = tests
xfail_strict = true
filterwarnings = error
"""

# The common autouse fixture that made the printed paths point into the temporary folder.
CHDIR_CONFTEST = """import pytest


@pytest.fixture(autouse=True)
def _work_in_a_temporary_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
"""

ASSET_TESTS = """from pathlib import Path

ASSETS = Path(__file__).parent / "assets"


def test_plane(extrutool_golden):
    extrutool_golden.check(ASSETS / "plane.glb", cameras=["front", "three-quarter"], size=(64, 64))


def test_grown(extrutool_golden):
    extrutool_golden.check(ASSETS / "grown.glb", cameras="three-quarter", size=(64, 64))


def test_steady(extrutool_golden):
    extrutool_golden.check(ASSETS / "steady.glb", cameras="front", size=(64, 64))
"""


@pytest.fixture(scope="module")
def assets(tmp_path_factory) -> dict[str, bytes]:
    """A 1 x 1 plane with a disc and a box extruded from it (one node), as .glb bytes: as made,
    moved 1 cm along x, and 2% larger (the node scaled): framed anew, either would look the
    same as the original."""
    folder = tmp_path_factory.mktemp("plugin-assets")
    rows, columns = np.mgrid[0:64, 0:64]
    shape = ((columns - 22) ** 2 + (rows - 26) ** 2 < 14**2) | ((abs(columns - 44) < 9) & (abs(rows - 40) < 12))
    extrusion_map = extrutool.bake(shape)
    plane = extrutool.save_asset(
        extrutool.apply(builtin.quad(1.0, 1.0), extrusion_map, depth=DEPTH), folder / "plane.glb"
    )
    made = {"plane": plane.read_bytes()}
    for name, change in (("moved", {"translation": [0.01, 0.0, 0.0]}), ("grown", {"scale": [1.02, 1.02, 1.02]})):
        gltf = pygltflib.GLTF2().load(str(plane))
        assert len(gltf.nodes) == 1 and gltf.nodes[0].translation is None and gltf.nodes[0].scale is None
        for key, value in change.items():
            setattr(gltf.nodes[0], key, value)
        gltf.save(str(folder / f"{name}.glb"))
        made[name] = (folder / f"{name}.glb").read_bytes()
    return made


class Repository:
    """A scratch asset repository: pytest.ini at its root, tests in tests/."""

    def __init__(self, root: Path, ini_extra: str = "") -> None:
        self.root = root
        self.tests = root / "tests"
        (self.tests / "assets").mkdir(parents=True)
        (root / "pytest.ini").write_text(STRICT_INI + ini_extra)
        (self.tests / "conftest.py").write_text(CHDIR_CONFTEST)

    def asset(self, name: str, data: bytes) -> Path:
        path = self.tests / "assets" / f"{name}.glb"
        path.write_bytes(data)
        return path

    def run(self, *args: str, cwd: Path | None = None, ci: str = "", extra_env: dict[str, str] | None = None) -> str:
        return run_pytest(cwd or self.root, *args, ci=ci, extra_env=extra_env)

    def shell(self, command: str, *, cwd: Path | None = None) -> str:
        return run_shell(command, cwd or self.root)


def run_pytest(folder: Path, *args: str, ci: str = "", extra_env: dict[str, str] | None = None) -> str:
    """``python -m pytest ARGS`` started in ``folder``: its output."""
    return run_shell(shlex.join(["python", "-m", "pytest", *args]), folder, ci=ci, extra_env=extra_env)


def run_shell(command: str, folder: Path, *, ci: str = "", extra_env: dict[str, str] | None = None) -> str:
    """``command`` as a person types it in ``folder``, with this interpreter as ``python``
    (and ``CI`` as given: the suite's own CI setting is not the child's)."""
    env = {key: value for key, value in os.environ.items() if not key.startswith("PYTEST_")}
    env.update(CI=ci, COLUMNS="200", PYTHONDONTWRITEBYTECODE="1", **(extra_env or {}))
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    # hypothesis's pytest plugin costs a second at every start, and these repositories have no use for it
    env["PYTEST_ADDOPTS"] = "-p no:hypothesispytest"
    result = subprocess.run(command, shell=True, cwd=folder, env=env, capture_output=True, text=True, timeout=300)
    return result.stdout + result.stderr


def outcomes(output: str) -> dict[str, int]:
    """The counts of pytest's last line: ``{"failed": 1, "passed": 2}``."""
    (summary,) = re.findall(
        r"^=+ (.*\d+ (?:passed|failed|skipped|error|deselected).*) in [\d.]+s", output, re.MULTILINE
    )
    return {word: int(count) for count, word in re.findall(r"(\d+) (\w+)", summary)}


def failures_section(output: str) -> str:
    """What pytest prints between FAILURES and the short summary: each failure's message once."""
    return output.split(" FAILURES ", 1)[1].split(" short test summary info ", 1)[0]


def _render(path: Path, camera: Camera) -> np.ndarray:
    return extrutool.preview_views(path, {"view": camera}, size=SIZE)["view"]


def _label_glyphs(sheet: np.ndarray, panels: int) -> list[int]:
    """How many letters are written above each panel of a comparison sheet: runs of columns
    with white ink in the strip above the renders, counted per panel."""
    width = (sheet.shape[1] - 4 * (panels - 1)) // panels
    strip = sheet[: sheet.shape[0] - width]  # the panels are square here: what is above them
    ink = (strip[..., :3] == 255).all(axis=-1).any(axis=0)
    counts = []
    for number in range(panels):
        columns = ink[number * (width + 4) : number * (width + 4) + width].astype(np.int8)
        counts.append(int((np.diff(np.concatenate([[0], columns])) == 1).sum()))
    return counts


def test_printed_paths_and_the_pasted_update_command_work_from_where_pytest_started(gl, tmp_path, assets):
    repository = Repository(tmp_path)
    plane = repository.asset("plane", assets["plane"])
    (repository.tests / "test_assets.py").write_text(
        ASSET_TESTS.split("\n\n\ndef test_grown")[0] + "\n"  # test_plane only
    )
    goldens = repository.tests / "goldens" / "test_assets" / "test_plane"

    # Started in tests/, below the rootdir, while the test itself works in its temporary folder.
    missing = repository.run(cwd=repository.tests)
    assert outcomes(missing) == {"failed": 1}, missing
    expected = (
        "no golden for front, three-quarter (goldens/test_assets/test_plane); create it with: "
        "python -m pytest test_assets.py::test_plane --extrutool-update-goldens"
    )
    assert expected in missing, missing
    assert failures_section(missing).count("no golden for") == 1 and "During handling" not in missing

    command = re.search(r"create it with: (.+)$", missing, re.MULTILINE)[1]
    pasted = repository.shell(command, cwd=repository.tests)
    assert outcomes(pasted) == {"passed": 1}, pasted
    assert "goldens/test_assets/test_plane/front.png: new, coverage" in pasted
    for view in ("front", "three-quarter"):
        golden = read_golden_file(goldens / f"{view}.png")
        record = golden.record
        assert record is not None and record.size == SIZE and record.camera.fov_deg == 35.0
        # The record is the camera the golden was made with: rendering from it gives the golden.
        assert np.array_equal(_render(plane, record.camera), golden.pixels), view
    assert not list(tmp_path.glob("**/extrutool-golden-failures"))
    # Another field of view is another picture: the recorded camera (35 degrees) is not reused for it.
    test_file = repository.tests / "test_assets.py"
    test_file.write_text(test_file.read_text().replace("size=(64, 64)", "size=(64, 64), fov_deg=30.0"))
    narrower = repository.run(cwd=repository.tests)
    assert outcomes(narrower) == {"failed": 1} and "2 of 2 views differ" in narrower, narrower


def test_moved_and_grown_assets_fail_and_update_rewrites_only_what_fails(gl, tmp_path, assets):
    """With the goldens in one folder (``extrutool_goldens_dir``) and the failure images where
    ``--extrutool-failures`` says, relative to where pytest started."""
    repository = Repository(tmp_path, "extrutool_goldens_dir = golden-renders\n")
    for name in ("plane", "grown", "steady"):
        repository.asset(name, assets["plane"])
    (repository.tests / "test_assets.py").write_text(ASSET_TESTS)
    goldens = tmp_path / "golden-renders" / "tests" / "test_assets"
    failures = tmp_path / "out" / "failures"

    assert outcomes(repository.run("--extrutool-update-goldens")) == {"passed": 3}
    # The steady golden changed by one level in one pixel: within the tolerance, not the same pixels.
    steady = goldens / "test_steady" / "front.png"
    nudged = read_golden_file(steady)
    pixels = nudged.pixels.copy()
    row, column = np.argwhere(pixels[..., 3] == 255)[0]
    pixels[row, column, 0] ^= 1
    write_golden(pixels, steady, nudged.record)
    steady_bytes = steady.read_bytes()
    orphan = goldens / "test_removed" / "front.png"
    write_golden(pixels, orphan)

    repository.asset("plane", assets["moved"])  # the same asset 1 cm to the right
    grown = repository.asset("grown", assets["grown"])  # 2% larger
    old_grown = read_golden_file(goldens / "test_grown" / "three-quarter.png")
    failures.mkdir(parents=True)
    (failures / "notes.txt").write_text("not the plugin's")
    (failures / "mine-actual.png").write_bytes(steady_bytes)  # named like the plugin's, not where it writes
    (failures / "kept" / "empty").mkdir(parents=True)  # a user's empty folders are not the plugin's to remove

    changed = repository.run("--extrutool-failures", "out/failures")
    assert outcomes(changed) == {"failed": 2, "passed": 1}, changed
    report = failures_section(changed)
    assert "2 of 2 views differ" in report and "1 of 1 views differ" in report
    assert report.count("(from the camera the golden records)") == 3
    # Each path as typed from the rootdir, where pytest started: the goldens' folder, the failures'.
    assert "golden   golden-renders/tests/test_assets/test_plane/front.png" in report
    assert "compare  out/failures/test_assets/test_plane/front-compare.png" in report
    assert "python -m pytest tests/test_assets.py::test_plane --extrutool-update-goldens" in report
    # The grown asset was seen from the golden's own camera, not framed anew.
    actual = read_golden(failures / "test_assets" / "test_grown" / "three-quarter-actual.png")
    assert np.array_equal(actual, _render(grown, old_grown.record.camera))
    framed_anew = standard_view("three-quarter", as_scene(grown).surface_bounds)
    assert old_grown.record.camera != framed_anew
    sheet = read_golden(failures / "test_assets" / "test_plane" / "front-compare.png")
    assert sheet.shape[0] > SIZE[1] + GLYPH_HEIGHT and _label_glyphs(sheet, 3) == [6, 6, 10]  # golden actual difference

    old = {path: read_golden(path) for path in goldens.glob("test_[pg]*/*.png")}
    updated = repository.run("-n", "2", "--extrutool-failures", "out/failures", "--extrutool-update-goldens")
    assert outcomes(updated) == {"passed": 3}, updated
    assert steady.read_bytes() == steady_bytes  # within tolerance: kept as it was
    summary = updated.split("extrutool: wrote 3 golden renders, kept 1 within tolerance", 1)[1]
    for path, before in old.items():
        after = read_golden(path)
        share = np.any(before != after, axis=-1).mean()
        level = int(np.abs(before.astype(int) - after.astype(int)).max())
        shown = path.relative_to(tmp_path).as_posix()
        line = re.search(rf"^  {re.escape(shown)}: (.*)$", summary, re.MULTILINE)
        assert line, (shown, summary)
        assert line[1].startswith(f"{share:.2%} of pixels changed, max difference {level}/255, mean FLIP "), line[1]
        covered = [(image[..., 3] >= 128).mean() for image in (before, after)]
        assert line[1].endswith(f"coverage {covered[0]:.1%} -> {covered[1]:.1%}"), line[1]
    # A new session cleared the images the last one left (in xdist's controller), and only them.
    assert sorted(p.name for p in failures.rglob("*")) == ["empty", "kept", "mine-actual.png", "notes.txt"]

    rewritten = repository.run("--extrutool-update-goldens=all", "--extrutool-orphans")
    assert outcomes(rewritten) == {"passed": 3}, rewritten
    assert "extrutool: wrote 4 golden renders, kept 0 within tolerance" in rewritten
    assert read_golden(steady)[row, column, 0] == pixels[row, column, 0] ^ 1  # the nudge is gone
    one_level = f"{1 / (SIZE[0] * SIZE[1]):.2%} of pixels changed, max difference 1/255, mean FLIP "
    assert f"golden-renders/tests/test_assets/test_steady/front.png: {one_level}" in rewritten
    orphans = rewritten.split("extrutool: 1 golden render no test of this run checked", 1)[1].split("\n=")[0]
    assert orphans.split("\n", 1)[1].strip().splitlines() == ["golden-renders/tests/test_assets/test_removed/front.png"]


BROKEN_TESTS = """from pathlib import Path

from extrutool import Camera

ASSETS = Path(__file__).parent / "assets"


def test_looks_away(extrutool_golden):
    away = Camera(eye=(0.0, 0.0, 3.0), target=(0.0, 0.0, 6.0))
    extrutool_golden.check(ASSETS / "plane.glb", cameras={"away": away}, size=(64, 64))


def test_still_looks_away(extrutool_golden):
    away = Camera(eye=(0.0, 0.0, 3.0), target=(0.0, 0.0, 6.0))
    extrutool_golden.check(ASSETS / "plane.glb", cameras={"away": away}, size=(64, 64))


def test_blank_golden(extrutool_golden):
    extrutool_golden.check(ASSETS / "plane.glb", cameras="front", size=(64, 64))


def test_unknown_camera(extrutool_golden):
    extrutool_golden.check(ASSETS / "plane.glb", cameras="villain", size=(64, 64))


def test_older_golden(extrutool_golden):
    extrutool_golden.check(ASSETS / "plane.glb", cameras="three-quarter", size=(64, 64))
"""


def test_blank_goldens_fail_and_are_never_written_and_each_message_prints_once(gl, tmp_path, assets):
    """And a golden from before goldens recorded their camera still passes, framed as then;
    an update gives it its camera and keeps its pixels."""
    repository = Repository(tmp_path)
    plane = repository.asset("plane", assets["plane"])
    (repository.tests / "test_broken.py").write_text(BROKEN_TESTS)
    goldens = repository.tests / "goldens" / "test_broken"
    blank = np.zeros((*SIZE, 4), np.uint8)
    write_golden(blank, goldens / "test_blank_golden" / "front.png")  # an old, empty one
    write_golden(blank, goldens / "test_still_looks_away" / "away.png")  # empty, and its render is too
    framed = standard_view("three-quarter", as_scene(plane).surface_bounds)
    older = goldens / "test_older_golden" / "three-quarter.png"
    write_golden(_render(plane, framed), older)  # no camera record

    checked = repository.run()
    assert outcomes(checked) == {"failed": 4, "passed": 1}, checked
    report = failures_section(checked)
    assert "the golden of front shows nothing (it covers 0.00% of its pixels, less than 0.50%)" in report
    assert "the golden of away shows nothing" in report
    assert "the render of away shows nothing" in report and "no golden would be written" in report
    assert report.count("no camera named 'villain'") == 1 and "During handling" not in checked

    updated = repository.run("--extrutool-update-goldens", "-k", "not unknown")
    assert outcomes(updated) == {"failed": 2, "passed": 2, "deselected": 1}, updated
    assert failures_section(updated).count("shows nothing (less than 0.50% of its pixels covered): not written") == 2
    assert (
        "tests/goldens/test_broken/test_older_golden/three-quarter.png: within tolerance, pixels kept, camera recorded"
        in updated
    )
    recorded = read_golden_file(older)
    assert recorded.record == CameraRecord(framed, SIZE) and np.array_equal(recorded.pixels, _render(plane, framed))
    assert "the render of away shows nothing (less than 0.50% of its pixels covered): not written" in updated
    assert not (goldens / "test_looks_away").exists()
    rewritten = read_golden_file(goldens / "test_blank_golden" / "front.png")
    assert (rewritten.pixels[..., 3] >= 128).mean() > 0.05 and rewritten.record is not None


def test_another_renderer_skips_and_fails_under_ci(gl, tmp_path, assets):
    """Mesa's softpipe (chosen by GALLIUM_DRIVER, as a person would) against a golden made on llvmpipe."""
    repository = Repository(tmp_path)
    plane = repository.asset("plane", assets["plane"])
    (repository.tests / "test_assets.py").write_text(ASSET_TESTS.split("\n\n\ndef test_grown")[0] + "\n")
    camera = Camera(eye=(0.0, 0.0, 3.0), target=(0.0, 0.0, 0.0))
    write_golden(_render(plane, camera), repository.tests / "goldens" / "test_assets" / "test_plane" / "front.png")
    softpipe = {"GALLIUM_DRIVER": "softpipe", "LIBGL_ALWAYS_SOFTWARE": "1"}
    reason = "golden renders are made on llvmpipe; this machine renders with softpipe"

    skipped = repository.run(extra_env=softpipe)
    assert outcomes(skipped) == {"skipped": 1}, skipped
    assert reason in skipped
    failed = repository.run(ci="true", extra_env=softpipe)
    assert outcomes(failed) == {"failed": 1}, failed
    assert f"{reason} (CI is set" in failures_section(failed)


def test_the_golden_format_keeps_its_camera_as_png_text(tmp_path):
    """The record is a tEXt chunk of JSON (readable by any PNG tool), and an older golden
    without one reads as having none."""
    camera = Camera(eye=(0.5, 1.0, 2.0), target=(0.0, 0.0, 0.025), fov_deg=30.0)
    pixels = np.zeros((4, 6, 4), np.uint8)
    path = write_golden(pixels, tmp_path / "new.png", CameraRecord(camera, (6, 4)))
    data = path.read_bytes()
    chunk = re.search(rb"tEXt" + re.escape(CAMERA_KEY.encode()) + rb"\x00(\{[^}]*\})", data)
    assert chunk and b'"eye": [0.5, 1.0, 2.0]' in chunk[1] and b'"size": [6, 4]' in chunk[1]
    read = read_golden_file(path)
    assert read.record == CameraRecord(camera, (6, 4))
    assert read_golden_file(write_golden(pixels, tmp_path / "old.png")).record is None
