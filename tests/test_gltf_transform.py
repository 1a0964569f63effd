"""extrutool's assets through the real gltf-transform CLI (issue 18): ``@gltf-transform/cli``
4.5.1 from the root ``npm ci``, every function the issue names, on procedural assets the library
wrote (tiled, atlas tiles, floor, outward and a plain material side by side in one scene with
nested and shared-material nodes; an unwrapped box with its chart map on TEXCOORD_1).

- Through extrutool's extension (``extrutool gltf-transform CMD in out``, a real process): each
  output previews as its input does (the goldens' default tolerance, coverage identical, no
  warning; a function that quantizes the geometry, as extrutool's own apply on the geometry it
  wrote: see QUANTIZING) and ``extrutool validate`` passes it.
- Without it (the plain CLI): each output previews as its input does, or every reader refuses it
  with one line that names the fix; ``validate`` passes only what previews unchanged and without
  a warning. A silent difference is a failure.

Every CLI run of a module happens once, up front, two at a time: node's start-up is most of each.
"""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
import warnings
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pygltflib
import pytest

import extrutool
from extrutool.commands.main import main
from extrutool.core.errors import ExtrutoolWarning, InputError
from extrutool.gltf.constants import ELEMENT_ARRAY_BUFFER
from extrutool.gltf.document import empty_document
from extrutool.gltf.transform import CLI_PACKAGE, CLI_VERSION, HELP_NOTE, find_gltf_transform
from extrutool.gltf.validate import find_node_modules
from extrutool.testing.goldens import TOLERANCES, compare

from . import procedural

SIZE = (128, 128)

#: Every gltf-transform function issue 18 names, as its CLI arguments after the file names.
#: ktx2 (etc1s, uastc) is missing: the CLI runs KTX-Software's 'ktx' binary for it, which npm
#: does not install (docs/gltf-transform.md).
COMMANDS: dict[str, list[str]] = {
    "copy": [],
    "dedup": [],
    "prune": [],
    "weld": [],
    "join": [],
    "flatten": [],
    "resize": ["--width", "32", "--height", "32"],
    "quantize": [],
    "meshopt": [],
    "draco": [],
    "optimize": [],
    "webp": [],
}

#: Commands that quantize the geometry, lossy by design: vertices move by up to half a step of a
#: 14-bit grid and UVs of a 12-bit one, so a render of their output differs from the input's by a
#: few edge pixels whatever becomes of the maps (measured: 1 to 2 of 128 x 128 change coverage).
#: Their outputs are held to extrutool's own apply on the geometry they wrote (the recipe's maps,
#: not the output's), exactly, and to the input within the bound issue 18 sets for decoded
#: compressed geometry (coverage IoU at least 0.999) and the goldens' loose tolerance.
QUANTIZING = {"quantize", "meshopt", "draco", "optimize"}

CAMERAS = {
    "panels": extrutool.Camera(eye=(0.6, -0.9, 2.8), target=(0.1, 0.0, 0.0), up=(0.0, 1.0, 0.0), fov_deg=55.0),
    "unwrapped": extrutool.Camera(eye=(0.95, 0.75, 1.2), target=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0), fov_deg=45.0),
}
CASES = [(asset, command) for asset in CAMERAS for command in COMMANDS]
CASE_IDS = [f"{asset}-{command}" for asset, command in CASES]


# --- the assets ---------------------------------------------------------------------------------


def _disk_mask(size: int, outer: float, inner: float = 0.0) -> np.ndarray:
    rows, columns = np.mgrid[:size, :size]
    radius = np.hypot(rows - size / 2 + 0.5, columns - size / 2 + 0.5)
    return (radius < outer * size) & (radius >= inner * size)


def _bar_mask() -> np.ndarray:
    mask = np.zeros((32, 32), bool)
    mask[6:26, 10:22] = True
    return mask


def _dots_mask() -> np.ndarray:
    rows, columns = np.mgrid[:64, :64]
    return np.hypot(rows % 16 - 7.5, columns % 16 - 7.5) < 5.0


def _quad(document, material: int) -> pygltflib.Primitive:
    half = 0.45
    positions = np.array([(-half, half, 0), (half, half, 0), (half, -half, 0), (-half, -half, 0)], np.float32)
    attributes = pygltflib.Attributes(
        POSITION=document.add_accessor(positions, bounds=True),
        NORMAL=document.add_accessor(np.tile(np.float32([0.0, 0.0, 1.0]), (4, 1))),
        TEXCOORD_0=document.add_accessor(np.array([(0, 0), (1, 0), (1, 1), (0, 1)], np.float32)),
    )
    indices = document.add_accessor(np.array([0, 3, 2, 0, 2, 1], np.uint16), target=ELEMENT_ARRAY_BUFFER)
    return pygltflib.Primitive(attributes=attributes, indices=indices, material=material)


def _turn(axis: tuple[float, float, float], degrees: float) -> list[float]:
    half = math.radians(degrees) / 2.0
    return [axis[0] * math.sin(half), axis[1] * math.sin(half), axis[2] * math.sin(half), math.cos(half)]


MATERIALS = ("tiled", "atlas-ring", "atlas-disk", "floor", "outward", "plain")


def _panels_source(path: Path) -> Path:
    """Six quads, one material each but 'tiled', which two nodes share (join merges them, baking
    their transforms), the two atlas tiles under a scaled parent (flatten moves them), one quad
    turned about y and the plain one about x. Every quad has the same accessors (dedup merges
    them) and the plain material extrutool leaves alone."""
    document = empty_document(path)
    gltf = document.gltf
    gltf.materials += [pygltflib.Material(name=name) for name in MATERIALS]
    gltf.materials[-1].pbrMetallicRoughness = pygltflib.PbrMetallicRoughness(baseColorFactor=[0.2, 0.5, 0.9, 1.0])

    def node(material: int, translation: list[float], **transform) -> int:
        name = MATERIALS[material]
        gltf.meshes.append(pygltflib.Mesh(name=name, primitives=[_quad(document, material)]))
        gltf.nodes.append(pygltflib.Node(mesh=len(gltf.meshes) - 1, name=name, translation=translation, **transform))
        return len(gltf.nodes) - 1

    roots = [node(0, [-1.0, 0.5, 0.0]), node(0, [0.0, 0.5, 0.0], rotation=_turn((0, 1, 0), 20))]
    tiles = [node(1, [-0.5, 0.0, 0.0]), node(2, [0.5, 0.0, 0.0])]
    gltf.nodes.append(pygltflib.Node(name="atlas", children=tiles, translation=[1.25, 0.5, 0.0], scale=[0.55, 1, 1]))
    roots.append(len(gltf.nodes) - 1)
    roots += [node(3, [-1.0, -0.5, 0.0]), node(4, [0.0, -0.5, 0.0])]
    roots.append(node(5, [1.0, -0.5, 0.0], rotation=_turn((1, 0, 0), -25)))
    gltf.scenes[0].nodes += roots
    document.save(path)
    return path


def _recipes() -> dict[str, list[tuple[object, dict]]]:
    """Each asset's applications of extrutool, in order: (map or atlas, apply's options)."""
    ring, disk = extrutool.bake(_disk_mask(64, 0.4, 0.22)), extrutool.bake(_disk_mask(48, 0.3))
    panels = [
        (extrutool.bake(_bar_mask(), tileable=True), {"depth": 0.04, "tiles": (3, 3), "materials": ["tiled"]}),
        (
            extrutool.pack_atlas({"ring": ring, "disk": disk}),
            {"depth": 0.05, "materials": {"atlas-ring": "ring", "atlas-disk": "disk"}},
        ),
        (ring, {"depth": 0.05, "floor": True, "materials": ["floor"]}),
        (disk, {"depth": 0.05, "outward": 4.0, "materials": ["outward"]}),
    ]
    return {"panels": panels, "unwrapped": [(extrutool.bake(_dots_mask()), {"depth": 0.03})]}


@pytest.fixture(scope="module")
def recipes() -> dict[str, list[tuple[object, dict]]]:
    return _recipes()


def _applied(source: Path, steps: list[tuple[object, dict]], folder: Path, stem: str, **more) -> Path:
    """``source`` with every step of a recipe applied (``more`` added to each step's options)."""
    asset = source
    for number, (emap, options) in enumerate(steps):
        asset = extrutool.save_asset(extrutool.apply(asset, emap, **options, **more), folder / f"{stem}-{number}.glb")
    return asset.rename(folder / f"{stem}.glb")


@pytest.fixture(scope="module")
def assets(tmp_path_factory, recipes) -> dict[str, Path]:
    """The two inputs, written by extrutool's library as a user's script would."""
    folder = tmp_path_factory.mktemp("inputs")
    panels = _applied(_panels_source(folder / "panels-input.glb"), recipes["panels"], folder, "panels")
    box = procedural.split_box(folder / "box-input.glb")
    unwrapped = _applied(box, recipes["unwrapped"], folder, "unwrapped", unwrap=True)
    return {"panels": panels, "unwrapped": unwrapped}


def _preview(path: Path, asset: str) -> tuple[np.ndarray, list[str]]:
    """The render, and the ExtrutoolWarnings reading the asset gave."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ExtrutoolWarning)
        rgba = extrutool.preview(path, size=SIZE, camera=CAMERAS[asset])
    return rgba, [str(w.message) for w in caught if issubclass(w.category, ExtrutoolWarning)]


@pytest.fixture(scope="module")
def references(assets) -> dict[str, np.ndarray]:
    renders = {}
    for name, path in assets.items():
        renders[name], problems = _preview(path, name)
        assert not problems
        assert (renders[name][..., 3] > 0).mean() > 0.05, f"{name}: the camera misses the asset"
    return renders


# --- running the CLI ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Run:
    output: Path
    status: int
    stdout: str
    stderr: str

    def describe(self) -> str:
        return f"exit {self.status}; stdout: {self.stdout.strip()[-600:]!r}; stderr: {self.stderr.strip()[-600:]!r}"


def _run_all(assets: dict[str, Path], folder: Path, command_line: Callable[[list[str]], list[str]]) -> dict:
    def run(case: tuple[str, str]) -> Run:
        asset, command = case
        output = folder / f"{asset}-{command}.glb"
        words = [command, str(assets[asset]), str(output), *COMMANDS[command]]
        done = subprocess.run(command_line(words), capture_output=True, encoding="utf-8", check=False, timeout=300)
        return Run(output, done.returncode, done.stdout, done.stderr)

    with ThreadPoolExecutor(max_workers=2) as pool:
        return dict(zip(CASES, pool.map(run, CASES), strict=True))


@pytest.fixture(scope="module")
def with_extension(assets, tmp_path_factory) -> dict[tuple[str, str], Run]:
    """``extrutool gltf-transform CMD in out ARGS`` for every case, as a user runs it."""
    find_gltf_transform()  # fails (does not skip) with what to install when it is missing
    folder = tmp_path_factory.mktemp("with-extension")
    return _run_all(assets, folder, lambda words: [sys.executable, "-m", "extrutool", "gltf-transform", *words])


@pytest.fixture(scope="module")
def without_extension(assets, tmp_path_factory) -> dict[tuple[str, str], Run]:
    """The plain CLI, ``node cli.js CMD in out ARGS``, for every case."""
    node, modules = shutil.which("node"), find_node_modules(CLI_PACKAGE)
    assert node and modules, f"the tests need node and {CLI_PACKAGE}: run 'npm ci' (the README's test command does)"
    cli = modules / CLI_PACKAGE / "bin" / "cli.js"
    folder = tmp_path_factory.mktemp("without-extension")
    return _run_all(assets, folder, lambda words: [node, str(cli), *words])


def _same_render(expected: np.ndarray, actual: np.ndarray) -> str | None:
    """Why ``actual`` does not preview as ``expected`` does, or None when it does."""
    comparison = compare(expected, actual)
    flipped = int(np.count_nonzero((expected[..., 3] > 0) != (actual[..., 3] > 0)))
    if comparison.passes(TOLERANCES["default"]) and flipped == 0:
        return None
    return f"{comparison.describe()}, {flipped} pixel(s) of coverage changed"


def _close_to(expected: np.ndarray, actual: np.ndarray) -> str | None:
    """Why ``actual`` is not even within quantization's reach of ``expected``, or None."""
    ours, theirs = expected[..., 3] > 0, actual[..., 3] > 0
    overlap = np.count_nonzero(ours & theirs) / max(1, np.count_nonzero(ours | theirs))
    comparison = compare(expected, actual)
    if overlap >= 0.999 and comparison.passes(TOLERANCES["loose"]):
        return None
    return f"against the input: coverage IoU {overlap:.4f}, {comparison.describe()}"


def _reapplied(asset: str, output: Path, recipes, folder: Path) -> Path:
    """extrutool's own apply, with the test's maps, on the geometry ``output`` holds."""
    more = {}
    if asset == "unwrapped":  # the atlas is the primitive's last UV set (prune may renumber it)
        attributes = pygltflib.GLTF2().load(str(output)).meshes[0].primitives[0].attributes
        more["uv_set"] = max(n for n in range(8) if getattr(attributes, f"TEXCOORD_{n}", None) is not None)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ExtrutoolWarning)  # decoded geometry, the fallbacks it finds
        return _applied(output, recipes[asset], folder, f"{output.stem}-reapplied", **more)


def _difference(
    asset: str, command: str, output: Path, rendered: np.ndarray, problems, references, recipes, folder: Path
) -> tuple[str | None, bool]:
    """How ``output``'s preview (``rendered``, with the warnings it gave, ``problems``) differs
    from what it must be (None: it does not), and whether it previewed without a warning."""
    if command not in QUANTIZING:
        return _same_render(references[asset], rendered), not problems
    far = _close_to(references[asset], rendered)  # first: a lost map fails here, with no apply run
    if far is not None:
        return far, not problems
    expected, _ = _preview(_reapplied(asset, output, recipes, folder), asset)
    return _same_render(expected, rendered), not problems


# --- through the extension ----------------------------------------------------------------------


@pytest.mark.parametrize(("asset", "command"), CASES, ids=CASE_IDS)
def test_through_the_extension_every_output_previews_as_its_input(
    asset, command, with_extension, references, recipes, tmp_path
):
    run = with_extension[asset, command]
    assert run.status == 0, run.describe()
    assert run.output.name in run.stdout, "the CLI's log (on stdout) must pass through"
    rendered, problems = _preview(run.output, asset)
    difference, clean = _difference(asset, command, run.output, rendered, problems, references, recipes, tmp_path)
    assert clean, "a map found again by its digest: the extension lost the link"
    assert difference is None, f"{command}: {difference}"
    report = extrutool.validate(run.output)
    assert report.ok, (report.schema_problem, [m for m in report.messages if m["severity"] <= 1])
    assert report.extrusion_materials > 0


@pytest.mark.parametrize("asset", list(CAMERAS))
def test_a_copy_through_the_extension_adds_at_most_one_percent(asset, assets, with_extension):
    run = with_extension[asset, "copy"]
    assert run.status == 0, run.describe()
    before, after = assets[asset].stat().st_size, run.output.stat().st_size
    assert after <= before * 1.01, f"{asset}: {before} bytes became {after}"


def test_arguments_reach_the_cli_untouched(assets, with_extension):
    """resize's --width/--height arrived: the fallback textures (the asset's core textures) are
    now at most 32 texels a side, where the input's were larger."""

    def core_image_sizes(path: Path) -> list[tuple[int, int]]:
        gltf = pygltflib.GLTF2().load(str(path))
        blob = gltf.binary_blob()
        sizes = []
        for material in gltf.materials:
            info = material.normalTexture
            if info is None:
                continue
            view = gltf.bufferViews[gltf.images[gltf.textures[info.index].source].bufferView]
            png = blob[view.byteOffset or 0 : (view.byteOffset or 0) + view.byteLength]
            sizes.append((int.from_bytes(png[16:20], "big"), int.from_bytes(png[20:24], "big")))  # IHDR
        return sizes

    run = with_extension["panels", "resize"]
    assert run.status == 0, run.describe()
    assert max(max(size) for size in core_image_sizes(assets["panels"])) > 32
    assert max(max(size) for size in core_image_sizes(run.output)) <= 32


# --- without the extension ----------------------------------------------------------------------


@pytest.mark.parametrize(("asset", "command"), CASES, ids=CASE_IDS)
def test_without_the_extension_every_output_previews_as_its_input_or_is_refused(
    asset, command, without_extension, references, recipes, tmp_path
):
    run = without_extension[asset, command]
    assert run.status == 0, run.describe()
    try:  # only the preview of gltf-transform's output: a refusal must be the reader's, of that file
        rendered, problems = _preview(run.output, asset)
    except InputError as refusal:
        assert "\n" not in str(refusal), "a refusal is one line"
        assert "extrutool gltf-transform" in refusal.message, f"the refusal must name the fix: {refusal}"
        clean = False
    else:
        difference, clean = _difference(asset, command, run.output, rendered, problems, references, recipes, tmp_path)
        assert difference is None, f"{command} without the extension: a silent difference: {difference}"
    report = extrutool.validate(run.output)
    # validate passes only what previews unchanged and without a warning: a map found again by its
    # digest, or one that is gone, is an error there
    assert report.ok == clean, (report.schema_problem, report.errors)


def test_the_fix_a_stale_link_names_repairs_it(without_extension, references, tmp_path):
    """A plain copy left every link stale (the maps orphaned, but there); ``extrutool
    gltf-transform copy`` finds each map by its digest and writes the link back."""
    stale = without_extension["panels", "copy"]
    assert stale.status == 0, stale.describe()
    repaired = tmp_path / "repaired.glb"
    command = [sys.executable, "-m", "extrutool", "gltf-transform", "copy", str(stale.output), str(repaired)]
    done = subprocess.run(command, capture_output=True, encoding="utf-8", check=False)
    assert done.returncode == 0, done.stdout + done.stderr
    rendered, problems = _preview(repaired, "panels")
    assert not problems, problems
    difference = _same_render(references["panels"], rendered)
    assert difference is None, difference
    assert extrutool.validate(repaired).ok


# --- the command itself -------------------------------------------------------------------------


def test_help_is_the_clis_with_what_extrutool_adds():
    done = subprocess.run(
        [sys.executable, "-m", "extrutool", "gltf-transform", "--help"],
        capture_output=True,
        encoding="utf-8",
        check=False,
    )
    assert done.returncode == 0, done.stderr
    assert f"{CLI_VERSION} — Command-line interface (CLI) for the glTF Transform SDK" in done.stdout
    assert "optimize" in done.stdout and "--vertex-layout" in done.stdout
    assert " ".join(HELP_NOTE.split()) in " ".join(done.stdout.split())  # what extrutool adds


def test_options_extrutool_has_too_go_to_the_cli_and_load_nothing_heavy():
    """``--version`` is also extrutool's own option: after the command's name it is the CLI's.
    The wrapper imports no numpy (nor anything the readers need) on its way to node."""
    command = [sys.executable, "-X", "importtime", "-m", "extrutool", "gltf-transform", "--version"]
    done = subprocess.run(command, capture_output=True, encoding="utf-8", check=False)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split()[-1] == CLI_VERSION
    imported = {line.split("|")[-1].strip() for line in done.stderr.splitlines() if line.startswith("import time:")}
    assert "extrutool.gltf.transform" in imported  # the probe works
    assert imported & {"numpy", "pygltflib", "OpenImageIO", "numba", "moderngl"} == set()


def test_the_clis_exit_status_and_log_come_back(tmp_path):
    output = tmp_path / "out.glb"
    done = subprocess.run(
        [sys.executable, "-m", "extrutool", "gltf-transform", "copy", str(tmp_path / "missing.glb"), str(output)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 1
    assert "missing.glb" in done.stdout  # gltf-transform logs its errors to stdout
    assert not output.exists()


def test_an_output_that_is_its_input_is_refused_before_the_cli_runs(assets, tmp_path, capfd):
    """``copy a.glb a.glb`` would write over the asset it reads, as no extrutool command may."""
    asset = tmp_path / "asset.glb"
    asset.write_bytes(assets["panels"].read_bytes())
    before = asset.read_bytes()
    for words in (["copy", str(asset), str(asset)], ["merge", str(assets["unwrapped"]), str(asset), str(asset)]):
        status = main(["gltf-transform", *words])
        err = capfd.readouterr().err.strip().splitlines()
        assert status == 2 and len(err) == 1 and "output would overwrite the input" in err[0], err
    assert asset.read_bytes() == before


def test_the_pinned_cli_is_the_one_installed_and_named():
    """CLI_VERSION (in the install hint) is the extension's pin and what npm ci installed."""
    root = Path(__file__).resolve().parents[1]
    pinned = json.loads((root / "js" / "gltf-transform" / "package.json").read_text())["devDependencies"]
    modules = find_node_modules(CLI_PACKAGE)
    assert modules, f"the tests need {CLI_PACKAGE}: run 'npm ci' (the README's test command does)"
    installed = json.loads((modules / CLI_PACKAGE / "package.json").read_text())["version"]
    assert pinned[CLI_PACKAGE] == installed == CLI_VERSION


def test_a_config_of_the_users_is_refused_in_one_line(tmp_path, capfd):
    for words in (["--config", "mine.mjs"], ["--config=mine.mjs"]):
        status = main(["gltf-transform", "copy", "in.glb", str(tmp_path / "out.glb"), *words])
        out, err = capfd.readouterr()
        assert status == 2 and out == ""
        assert err.count("\n") == 1 and "supplies its own --config" in err
    assert not (tmp_path / "out.glb").exists()


def test_a_missing_node_or_package_names_what_to_install(tmp_path, capfd, monkeypatch):
    monkeypatch.setattr("extrutool.gltf.transform.find_node_modules", lambda *packages: None)
    assert main(["gltf-transform", "copy", "in.glb", "out.glb"]) == 1
    _, err = capfd.readouterr()
    assert err.count("\n") == 1
    assert "npm ci" in err and f"npm install {CLI_PACKAGE}@{CLI_VERSION} " in err
    monkeypatch.setenv("PATH", str(tmp_path))  # no node on it
    assert main(["gltf-transform", "copy", "in.glb", "out.glb"]) == 1
    _, err = capfd.readouterr()
    assert err.count("\n") == 1 and "needs node" in err
