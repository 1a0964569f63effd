"""The pytest plugin as an asset repository uses it: a three-line test, a missing golden, the
update flag, a passing rerun, a readable failure when the asset changes (run in a child pytest,
as the repository's CI would)."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pygltflib

import extrutool
from extrutool.core.camera import Camera
from extrutool.demo import builtin
from extrutool.testing.goldens import read_golden

THREE_LINE_TEST = """
def test_plane(extrutool_golden):
    extrutool_golden.check("assets/plane.glb", cameras=["front", "three-quarter"])
"""


def _write_asset(folder: Path, depth: float) -> Path:
    path = folder / "assets" / "plane.glb"
    path.parent.mkdir(exist_ok=True)
    extrusion_map = extrutool.bake(builtin.asset_path("shapes.png"))
    extrutool.save_asset(extrutool.apply(builtin.quad(1.0, 1.0), extrusion_map, depth=depth), path)
    return path


def _run(pytester, *args: str):
    return pytester.runpytest_subprocess("-p", "no:cacheprovider", *args)


def test_an_asset_repository_gets_goldens_and_a_readable_diff(gl, pytester):
    _write_asset(pytester.path, 0.05)
    pytester.makepyfile(test_asset=THREE_LINE_TEST)
    goldens = pytester.path / "goldens" / "test_asset" / "test_plane"

    missing = _run(pytester)
    missing.assert_outcomes(failed=1)
    missing.stdout.fnmatch_lines(["*no golden for front, three-quarter*--extrutool-update-goldens*"])

    _run(pytester, "--extrutool-update-goldens").assert_outcomes(passed=1)
    written = {view: (goldens / f"{view}.png").read_bytes() for view in ("front", "three-quarter")}
    assert read_golden(goldens / "front.png").shape == (256, 256, 4)
    _run(pytester).assert_outcomes(passed=1)

    # Deterministic: the same input writes the same bytes, run after run.
    for path in goldens.iterdir():
        path.unlink()
    _run(pytester, "--extrutool-update-goldens").assert_outcomes(passed=1)
    assert {view: (goldens / f"{view}.png").read_bytes() for view in written} == written

    _write_asset(pytester.path, 0.05 * 1.02)  # a 2% deeper extrusion
    changed = _run(pytester)
    changed.assert_outcomes(failed=1)
    output = changed.stdout.str()
    assert "views differ from their goldens" in output and "three-quarter: mean FLIP" in output
    assert "--extrutool-update-goldens" in output
    shown = re.findall(r"^\s+(actual|expected|diff|compare)\s+(\S+)$", output, re.MULTILINE)
    assert {kind for kind, _ in shown} == {"actual", "expected", "diff", "compare"}
    for _, image in shown:
        assert (pytester.path / image).is_file(), image
    sheet = next(pytester.path / image for kind, image in shown if kind == "compare")
    assert read_golden(sheet).shape[1] == 3 * 256 + 2 * 4  # expected | actual | difference
    assert {view: (goldens / f"{view}.png").read_bytes() for view in written} == written  # goldens untouched


def test_tolerances_cameras_of_the_asset_and_unknown_names(gl, pytester):
    path = _write_asset(pytester.path, 0.05)
    gltf = pygltflib.GLTF2().load(str(path))
    gltf.cameras = [pygltflib.Camera(type="perspective", perspective=pygltflib.Perspective(yfov=0.7, znear=0.05))]
    gltf.nodes.append(pygltflib.Node(name="hero", camera=0, translation=[0.0, -0.6, 1.6], rotation=[0.2, 0, 0, 0.98]))
    gltf.scenes[0].nodes.append(len(gltf.nodes) - 1)
    gltf.save(str(path))
    pytester.makepyfile(
        test_asset="""
from extrutool.testing.goldens import Tolerance

def test_own_camera(extrutool_golden):
    extrutool_golden.check("assets/plane.glb", cameras="hero")

def test_lenient(extrutool_golden):
    extrutool_golden.check("assets/plane.glb", cameras="top", tolerance=Tolerance(1.0, 1.0))

def test_unknown_camera(extrutool_golden):
    extrutool_golden.check("assets/plane.glb", cameras="villain")
"""
    )
    _run(pytester, "--extrutool-update-goldens", "-k", "not unknown").assert_outcomes(passed=2)
    hero = pytester.path / "goldens" / "test_asset" / "test_own_camera" / "hero.png"
    # It looks through the glTF camera: the same picture as that camera given by hand.
    rotation = np.array([0.2, 0.0, 0.0, 0.98]) / np.linalg.norm([0.2, 0.0, 0.0, 0.98])
    x, y, z, w = rotation
    matrix = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )
    eye = np.array([0.0, -0.6, 1.6])
    by_hand = Camera(tuple(eye), tuple(eye - matrix[:, 2]), tuple(matrix[:, 1]), math.degrees(0.7), near=0.05)
    expected = extrutool.preview_views(path, {"hero": by_hand}, size=(256, 256))["hero"]
    assert np.array_equal(read_golden(hero), expected)
    assert (expected[..., 3] > 0).mean() > 0.05  # and it sees the plane
    _write_asset(pytester.path, 0.08)  # deeper, and the camera is gone: the lenient test still passes
    result = _run(pytester)
    result.assert_outcomes(passed=1, failed=2)
    result.stdout.fnmatch_lines(["*no camera named 'villain'*standard views: three-quarter, front*"])
    result.stdout.fnmatch_lines(["*no camera named 'hero' (the asset has none*"])


def test_tests_of_one_name_in_two_modules_keep_their_own_goldens(gl, pytester):
    _write_asset(pytester.path, 0.05)
    for module, view in (("test_front", "front"), ("test_top", "top")):
        pytester.makepyfile(
            **{module: f"def test_plane(extrutool_golden):\n    extrutool_golden.check('assets/plane.glb', '{view}')\n"}
        )
    _run(pytester, "--extrutool-update-goldens").assert_outcomes(passed=2)
    _run(pytester).assert_outcomes(passed=2)
    assert (pytester.path / "goldens" / "test_front" / "test_plane" / "front.png").is_file()
    assert (pytester.path / "goldens" / "test_top" / "test_plane" / "top.png").is_file()


def test_a_suite_that_does_not_use_the_plugin_does_not_import_extrutool(pytester):
    pytester.makepyfile(test_other="import sys\n\ndef test_other():\n    assert 'extrutool' not in sys.modules\n")
    _run(pytester).assert_outcomes(passed=1)


def test_ci_is_what_ci_services_set_and_the_suite_agrees(monkeypatch):
    """The plugin and the suite's own fixtures share one rule for when a skip must be a failure."""
    import tests.conftest as suite
    from extrutool.testing.ci import running_in_ci

    for value, expected in [("true", True), ("1", True), ("on", True), ("yes", True), ("TRUE", True)] + [
        (value, False) for value in ("", "0", "false", "no", "off", " False ")
    ]:
        monkeypatch.setenv("CI", value)
        assert running_in_ci() is expected, value
        assert suite.running_in_ci is running_in_ci
    monkeypatch.delenv("CI")
    assert running_in_ci() is False
