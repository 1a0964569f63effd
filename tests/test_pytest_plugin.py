"""The pytest plugin as an asset repository uses it: a three-line test, a missing golden, the
update flag, a passing rerun, a readable failure when the asset changes (run in a child pytest,
as the repository's CI would; more of it, with xdist and a strict ini, in test_plugin_repository).

Not through pytester: it puts sys.modules back as it was before each test, so a module first
imported during one (OpenImageIO, numpy.fft) is imported again in the next, and their
extensions refuse that or abort the process."""

from __future__ import annotations

import fnmatch
import functools
import math
import re
from pathlib import Path

import numpy as np
import pygltflib

import extrutool
from extrutool.core.camera import Camera
from extrutool.demo import builtin
from extrutool.testing.goldens import read_golden
from tests.test_plugin_repository import outcomes, run_pytest

THREE_LINE_TEST = """
def test_plane(extrutool_golden):
    extrutool_golden.check("assets/plane.glb", cameras=["front", "three-quarter"])
"""


@functools.cache
def _extrusion_map() -> extrutool.ExtrusionMap:
    """A disc and a box on 64 x 64 texels: baked in a second (the shipped shapes.png takes 20)."""
    rows, columns = np.mgrid[0:64, 0:64]
    return extrutool.bake(
        ((columns - 22) ** 2 + (rows - 26) ** 2 < 14**2) | ((abs(columns - 44) < 9) & (abs(rows - 40) < 12))
    )


def _write_asset(folder: Path, depth: float) -> Path:
    path = folder / "assets" / "plane.glb"
    path.parent.mkdir(exist_ok=True)
    extrutool.save_asset(extrutool.apply(builtin.quad(1.0, 1.0), _extrusion_map(), depth=depth), path)
    return path


def _run(folder: Path, *args: str) -> str:
    return run_pytest(folder, "-p", "no:cacheprovider", *args)


def _has_line(output: str, pattern: str) -> bool:
    return any(fnmatch.fnmatch(line, pattern) for line in output.splitlines())


def test_an_asset_repository_gets_goldens_and_a_readable_diff(gl, tmp_path):
    _write_asset(tmp_path, 0.05)
    (tmp_path / "test_asset.py").write_text(THREE_LINE_TEST)
    goldens = tmp_path / "goldens" / "test_asset" / "test_plane"

    missing = _run(tmp_path)
    assert outcomes(missing) == {"failed": 1}
    assert _has_line(missing, "*no golden for front, three-quarter*--extrutool-update-goldens*")

    assert outcomes(_run(tmp_path, "--extrutool-update-goldens")) == {"passed": 1}
    written = {view: (goldens / f"{view}.png").read_bytes() for view in ("front", "three-quarter")}
    assert read_golden(goldens / "front.png").shape == (256, 256, 4)
    assert outcomes(_run(tmp_path)) == {"passed": 1}

    # Deterministic: the same input writes the same bytes, run after run.
    for path in goldens.iterdir():
        path.unlink()
    assert outcomes(_run(tmp_path, "--extrutool-update-goldens")) == {"passed": 1}
    assert {view: (goldens / f"{view}.png").read_bytes() for view in written} == written

    _write_asset(tmp_path, 0.05 * 1.02)  # a 2% deeper extrusion
    changed = _run(tmp_path)
    assert outcomes(changed) == {"failed": 1}
    output = changed
    assert "views differ from their goldens" in output and "three-quarter: mean FLIP" in output
    assert "--extrutool-update-goldens" in output
    shown = re.findall(r"^\s+(actual|expected|diff|compare)\s+(\S+)$", output, re.MULTILINE)
    assert {kind for kind, _ in shown} == {"actual", "expected", "diff", "compare"}
    for _, image in shown:
        assert (tmp_path / image).is_file(), image
    sheet = next(tmp_path / image for kind, image in shown if kind == "compare")
    assert read_golden(sheet).shape[1] == 3 * 256 + 2 * 4  # expected | actual | difference
    assert {view: (goldens / f"{view}.png").read_bytes() for view in written} == written  # goldens untouched


def test_tolerances_cameras_of_the_asset_and_unknown_names(gl, tmp_path):
    path = _write_asset(tmp_path, 0.05)
    gltf = pygltflib.GLTF2().load(str(path))
    gltf.cameras = [pygltflib.Camera(type="perspective", perspective=pygltflib.Perspective(yfov=0.7, znear=0.05))]
    gltf.nodes.append(pygltflib.Node(name="hero", camera=0, translation=[0.0, -0.6, 1.6], rotation=[0.2, 0, 0, 0.98]))
    gltf.scenes[0].nodes.append(len(gltf.nodes) - 1)
    gltf.save(str(path))
    (tmp_path / "test_asset.py").write_text(
        """
from extrutool.testing.goldens import Tolerance

def test_own_camera(extrutool_golden):
    extrutool_golden.check("assets/plane.glb", cameras="hero")

def test_lenient(extrutool_golden):
    extrutool_golden.check("assets/plane.glb", cameras="three-quarter", tolerance=Tolerance(1.0, 1.0))

def test_unknown_camera(extrutool_golden):
    extrutool_golden.check("assets/plane.glb", cameras="villain")
"""
    )
    assert outcomes(_run(tmp_path, "--extrutool-update-goldens", "-k", "not unknown")) == {"passed": 2, "deselected": 1}
    hero = tmp_path / "goldens" / "test_asset" / "test_own_camera" / "hero.png"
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
    _write_asset(tmp_path, 0.08)  # deeper, and the camera is gone: the lenient test still passes
    result = _run(tmp_path)
    assert outcomes(result) == {"passed": 1, "failed": 2}
    assert _has_line(result, "*no camera named 'villain'*standard views: three-quarter, front*")
    assert _has_line(result, "*no camera named 'hero' (the asset has none*")


def test_tests_of_one_name_in_two_modules_keep_their_own_goldens(gl, tmp_path):
    _write_asset(tmp_path, 0.05)
    for module, view in (("test_front", "front"), ("test_side", "three-quarter")):
        (tmp_path / f"{module}.py").write_text(
            f"def test_plane(extrutool_golden):\n    extrutool_golden.check('assets/plane.glb', '{view}')\n"
        )
    assert outcomes(_run(tmp_path, "--extrutool-update-goldens")) == {"passed": 2}
    assert outcomes(_run(tmp_path)) == {"passed": 2}
    assert (tmp_path / "goldens" / "test_front" / "test_plane" / "front.png").is_file()
    assert (tmp_path / "goldens" / "test_side" / "test_plane" / "three-quarter.png").is_file()


def test_a_suite_that_does_not_use_the_plugin_does_not_import_extrutool(tmp_path):
    (tmp_path / "test_other.py").write_text(
        "import sys\n\ndef test_other():\n    assert 'extrutool' not in sys.modules\n"
    )
    assert outcomes(_run(tmp_path)) == {"passed": 1}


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
