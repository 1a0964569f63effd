"""Packaging and the built-in assets: a plain (non-editable) install renders; the demo works."""

from __future__ import annotations

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np

import extrutool
from extrutool.core.images import read_image
from extrutool.demo import builtin
from extrutool.demo.demo import run_demo

from .conftest import REPO, assert_valid_gltf


def test_wheel_ships_shaders_and_assets_and_renders_when_installed(tmp_path):
    wheels, target = tmp_path / "wheels", tmp_path / "site"
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", REPO, "--no-deps", "--no-build-isolation", "-q", "-w", str(wheels)],
        check=True,
        capture_output=True,
    )
    (wheel,) = wheels.glob("extrutool-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    shaders = {
        f"extrutool/shaders/{path.relative_to(Path(REPO) / 'shaders').as_posix()}"
        for path in (Path(REPO) / "shaders").rglob("*")
        if path.suffix in (".glsl", ".vert", ".frag")
    }
    assert {f"extrutool/shaders/{name}" for name in ("surface.frag", "brdf.glsl", "material.glsl")} <= shaders
    assert shaders <= names, f"shaders missing from the wheel: {sorted(shaders - names)}"
    assert {"extrutool/assets/shapes.png", "extrutool/assets/crate.obj"} <= names
    modules = {path.relative_to(REPO).as_posix() for path in (Path(REPO) / "extrutool").rglob("*.py")}
    assert modules <= names, f"modules missing from the wheel: {sorted(modules - names)}"
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(target), str(wheel)],
        check=True,
        capture_output=True,
    )
    script = (
        "import extrutool, extrutool.demo.demo as d, sys\n"
        f"assert extrutool.__file__.startswith({str(target)!r}), extrutool.__file__\n"
        f"out = d.run_demo({str(tmp_path / 'demo')!r})\n"
        "print(out.preview)\n"
    )
    env = {**os.environ, "PYTHONPATH": str(target)}
    result = subprocess.run(
        [sys.executable, "-c", script], cwd=tmp_path, env=env, capture_output=True, text=True, check=False
    )
    assert result.returncode == 0, result.stderr
    covered = read_image(result.stdout.strip()).pixels[..., 3] > 0
    assert 0.1 < covered.mean() < 0.6  # the crate's shapes, framed: not empty, not a flat square


def test_built_in_assets_are_what_the_generator_makes(tmp_path):
    builtin.write_assets(tmp_path)
    for name in ("shapes.png", "crate.obj"):
        shipped = builtin.asset_path(name)
        if name.endswith(".png"):
            np.testing.assert_array_equal(read_image(shipped).pixels, read_image(tmp_path / name).pixels)
        else:
            assert shipped.read_text() == (tmp_path / name).read_text()


def test_demo_writes_a_valid_asset_and_a_preview_of_the_shapes(gl, tmp_path, gltf_validator):
    outputs = run_demo(tmp_path / "demo")
    assert_valid_gltf(gltf_validator(outputs.asset))
    preview = read_image(outputs.preview).pixels
    covered = preview[..., 3] > 0
    assert preview.shape[2] == 4 and 0.1 < covered.mean() < 0.6
    assert not covered[0].any() and not covered[:, 0].any(), "the framed asset touches the border"
    # Relief, not a flat decal: walls in light and in shade give a spread of grey levels.
    levels = np.unique(np.round(preview[covered][:, 0] * 255))
    assert len(levels) > 40


def test_demo_figures_show_the_papers_effects(gl, tmp_path):
    from extrutool.core.images import read_image
    from extrutool.demo.demo import FIGURE_SIZE, run_figures

    figure_1, figure_3, figure_4 = (read_image(path).pixels for path in run_figures(tmp_path))
    width, height = FIGURE_SIZE
    assert figure_1.shape[:2] == (2 * height, 3 * width) and figure_4.shape[:2] == (height, 4 * width)
    # Figure 1: deeper extrusions show more wall; Figure 4: outward extrusion grows the shapes.
    depths = [figure_1[height:, k * width : (k + 1) * width] for k in range(3)]
    walls = [int(((tile[..., 3] > 0) & (tile[..., 0] < 0.75)).sum()) for tile in depths]
    assert walls[0] < walls[1] < walls[2], walls
    grown = [int((figure_4[:, k * width : (k + 1) * width, 3] > 0).sum()) for k in range(4)]
    assert grown == sorted(grown) and grown[3] > 1.3 * grown[0], grown
    # Figure 3: the iterations view draws every marched fragment, the shading only hits.
    shading, iterations = figure_3[:, :width, 3], figure_3[:, width:, 3]
    assert (iterations > 0).sum() > (shading > 0).sum()


def test_every_name_the_package_exports_exists():
    missing = [name for name in extrutool.__all__ if not hasattr(extrutool, name)]
    assert not missing
