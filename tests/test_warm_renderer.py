"""A warm renderer: one GL context per process, each program compiled once, render targets
reused by size, so that a golden suite (or a batch worker) over many assets pays the start-up
once. The counters (``extrutool.render.context.render_counters``) make it observable; the
plugin's end-of-run line reports them.

The plugin runs in child pytests, as in test_pytest_plugin (not through pytester: see there).
Live GL objects are counted by asking the driver about every name it could have handed out
(``glIs*``), not from the renderer's own bookkeeping."""

from __future__ import annotations

import ctypes
import functools
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import extrutool
from extrutool.demo import builtin
from extrutool.render.context import park_framebuffer, render_counters
from extrutool.render.options import RenderOptions
from extrutool.render.preview import as_scene
from extrutool.render.renderer import (
    MAX_KEPT_TARGETS,
    SceneRenderer,
    features_for,
    meets_other_surfaces,
    render_targets,
)
from extrutool_pytest import warm_renderer_summary
from tests.test_plugin_repository import outcomes, run_pytest

SUITE = """from pathlib import Path

import pytest

ASSETS = Path(__file__).parent / "assets"


@pytest.mark.parametrize("asset", ["quad", "box", "deep-quad"])
def test_asset(extrutool_golden, asset):
    extrutool_golden.check(ASSETS / f"{asset}.glb", cameras="front", size=(64, 64))


def test_normals(extrutool_golden):
    extrutool_golden.check(ASSETS / "quad.glb", cameras="front", size=(64, 64), debug="normals")


def test_larger(extrutool_golden):
    extrutool_golden.check(ASSETS / "box.glb", cameras=["front", "top"], size=(96, 96))


def test_plain():
    pass
"""
#: What SUITE renders: (asset, options) per check, as the plugin builds the options.
SUITE_RENDERS = [
    ("quad", RenderOptions(size=(64, 64))),
    ("box", RenderOptions(size=(64, 64))),
    ("deep-quad", RenderOptions(size=(64, 64))),
    ("quad", RenderOptions(size=(64, 64), debug="normals")),
    ("box", RenderOptions(size=(96, 96))),
]
SUMMARY = re.compile(
    r"^extrutool: (\d+) golden checks?(?: in (\d+) processes)?, (\d+) GL contexts?, (\d+) programs? compiled, "
    r"(\d+) render targets? created; (?:\d+ ms per check after the first \(first(?: of each process)? \d+ ms.*\)"
    r"|first \d+ ms)$",
    re.MULTILINE,
)


@functools.cache
def _extrusion_map() -> extrutool.ExtrusionMap:
    rows, columns = np.mgrid[0:64, 0:64]
    return extrutool.bake(
        ((columns - 22) ** 2 + (rows - 26) ** 2 < 14**2) | ((abs(columns - 44) < 9) & (abs(rows - 40) < 12))
    )


@pytest.fixture(scope="module")
def assets(tmp_path_factory) -> dict[str, Path]:
    """A plane and a box with the map extruded (a box's faces meet each other: another feature
    key), and the plane extruded deeper (the plane's key again)."""
    folder = tmp_path_factory.mktemp("warm-assets")
    made = {
        "quad": extrutool.apply(builtin.quad(1.0, 1.0), _extrusion_map(), depth=0.05),
        "box": extrutool.apply(builtin.box(1.0), _extrusion_map(), depth=0.05),
        "deep-quad": extrutool.apply(builtin.quad(1.0, 1.0), _extrusion_map(), depth=0.09),
    }
    paths = {}
    for name, asset in made.items():
        paths[name] = folder / f"{name}.glb"
        extrutool.save_asset(asset, paths[name])
    return paths


def _feature_keys(path: Path, options: RenderOptions) -> set:
    scene = as_scene(path)
    return {features_for(p, options, others=meets_other_surfaces(scene, p)) for p in scene.primitives}


def _summary(output: str) -> tuple[int, int, int, int, int]:
    """checks, processes, contexts, programs compiled, render targets created."""
    (match,) = SUMMARY.findall(output)
    checks, processes, contexts, programs, targets = match
    return int(checks), int(processes or 1), int(contexts), int(programs), int(targets)


def test_a_golden_session_sets_up_once_and_says_so(gl, assets, tmp_path):
    (tmp_path / "assets").mkdir()
    for path in assets.values():
        (tmp_path / "assets" / path.name).write_bytes(path.read_bytes())
    (tmp_path / "test_assets.py").write_text(SUITE)
    keys = set().union(*(_feature_keys(assets[name], options) for name, options in SUITE_RENDERS))
    sizes = {options.size for _, options in SUITE_RENDERS}
    assert (len(keys), len(sizes)) == (3, 2)  # the suite is built to tell these apart from the checks' 5

    written = run_pytest(tmp_path, "-p", "no:cacheprovider", "--extrutool-update-goldens")
    assert outcomes(written) == {"passed": 6}, written
    assert _summary(written) == (5, 1, 1, len(keys), len(sizes)), written
    checked = run_pytest(tmp_path, "-p", "no:cacheprovider")
    assert outcomes(checked) == {"passed": 6}, checked
    assert _summary(checked) == (5, 1, 1, len(keys), len(sizes)), checked

    # With xdist each worker warms its own renderer; the controller sums what they report.
    parallel = run_pytest(tmp_path, "-p", "no:cacheprovider", "-n", "2", "--dist", "load")
    assert outcomes(parallel) == {"passed": 6}, parallel
    checks, processes, contexts, programs, targets = _summary(parallel)
    assert (checks, processes, contexts) == (5, 2, 2), parallel
    assert len(keys) <= programs <= 2 * len(keys) and len(sizes) <= targets <= 2 * len(sizes), parallel

    only_plain = run_pytest(tmp_path, "-p", "no:cacheprovider", "-k", "plain")
    assert outcomes(only_plain) == {"passed": 1, "deselected": 5}
    assert "extrutool:" not in only_plain  # no check ran: no line


def test_the_summary_sums_each_processes_last_counters():
    def entry(process: int, order: int, ms: float, contexts: int, programs: int, targets: int) -> dict:
        counters = {"contexts_created": contexts, "programs_compiled": programs, "framebuffers_created": targets}
        return {"ms": ms, "process": process, "order": order, "counters": counters}

    timed = [entry(7, 2, 30.0, 1, 2, 1), entry(9, 1, 300.0, 1, 1, 1), entry(7, 1, 200.0, 1, 1, 1)]
    timed.append(entry(7, 3, 50.0, 1, 3, 2))
    assert warm_renderer_summary(timed) == (
        "extrutool: 4 golden checks in 2 processes, 2 GL contexts, 4 programs compiled, 3 render targets created; "
        "40 ms per check after the first (first of each process 250 ms on average)"
    )
    assert warm_renderer_summary([entry(7, 1, 200.0, 1, 1, 1)]) == (
        "extrutool: 1 golden check, 1 GL context, 1 program compiled, 1 render target created; first 200 ms"
    )


def test_renderers_share_the_contexts_programs_and_targets(gl, assets):
    scenes = [as_scene(path) for path in assets.values()]
    sizes = [(40, 40), (48, 32), (40, 40)]
    warm = [(scene, RenderOptions(size=size)) for scene in scenes for size in sizes]
    before = render_counters()
    for scene, options in warm + warm:  # every renderer new, as a suite makes them
        with SceneRenderer(scene) as renderer:
            renderer.render(options)
    after = render_counters()
    keys = set().union(*(_feature_keys(path, RenderOptions(size=(40, 40))) for path in assets.values()))
    assert after.contexts_created == before.contexts_created <= 1
    assert after.programs_compiled - before.programs_compiled <= len(keys)  # none again on the second pass
    assert after.framebuffers_created - before.framebuffers_created <= len(set(sizes))
    assert (after.scenes_uploaded - before.scenes_uploaded, after.frames_rendered - before.frames_rendered) == (
        2 * len(warm),
        2 * len(warm),
    )
    again = render_counters()
    for scene, options in warm:
        with SceneRenderer(scene) as renderer:
            renderer.render(options)
    last = render_counters()
    assert (last.programs_compiled, last.framebuffers_created) == (again.programs_compiled, again.framebuffers_created)


def test_a_warm_renderer_draws_the_bytes_a_fresh_process_does(gl, assets, tmp_path):
    # Warm it with other assets, sizes and effects first (stats leave a second attachment).
    for name in ("quad", "deep-quad"):
        extrutool.preview_views(assets[name], orbit=2, size=(48, 48), stats=True, debug="iterations")
        extrutool.preview_views(assets[name], orbit=2, size=(64, 48))
    warm = np.stack(list(extrutool.preview_views(assets["box"], orbit=3, size=(48, 48), shadows=True).values()))
    out = tmp_path / "fresh.npy"
    script = (
        "import sys, numpy as np, extrutool\n"
        "views = extrutool.preview_views(sys.argv[1], orbit=3, size=(48, 48), shadows=True)\n"
        "np.save(sys.argv[2], np.stack(list(views.values())))\n"
    )
    subprocess.run([sys.executable, "-c", script, str(assets["box"]), str(out)], check=True, timeout=120)
    fresh = np.load(out)
    assert (fresh[..., 3] > 0).mean() > 0.05  # the views show the box
    assert np.array_equal(warm, fresh)


_GL_KINDS = ("Buffer", "Texture", "Framebuffer", "Renderbuffer", "VertexArray", "Sampler", "Program")


def _live_gl_objects(ctx) -> dict[str, int]:
    """How many objects of each kind the driver holds: every name from 1 up to a fresh probe's
    (Mesa hands out ever larger names) asked with glIs*; the probes are released first."""
    library = ctypes.CDLL("libGL.so.1")
    program = ctx.program(
        vertex_shader="#version 330\nvoid main() { gl_Position = vec4(0.0); }",
        fragment_shader="#version 330\nout vec4 colour;\nvoid main() { colour = vec4(1.0); }",
    )
    probes = {
        "Buffer": ctx.buffer(reserve=4),
        "Texture": ctx.texture((1, 1), 4),
        "Renderbuffer": ctx.renderbuffer((1, 1)),
        "Sampler": ctx.sampler(),
        "Program": program,
        "VertexArray": ctx.vertex_array(program, []),
    }
    probes["Framebuffer"] = ctx.framebuffer(color_attachments=[probes["Renderbuffer"]])
    # moderngl names a sampler's GL name only privately
    bounds = {kind: getattr(probe, "glo", None) or probe._glo for kind, probe in probes.items()}
    park_framebuffer()  # never delete a bound framebuffer
    for kind in ("Framebuffer", "VertexArray", "Program", "Renderbuffer", "Buffer", "Texture", "Sampler"):
        probes[kind].release()
    counts = {}
    for kind in _GL_KINDS:
        function = getattr(library, f"gl{'Is' + kind}")
        function.restype = ctypes.c_ubyte
        counts[kind] = sum(function(name) for name in range(1, bounds[kind] + 1))
    return counts


def test_fifty_renders_leave_no_gl_object_behind(gl, assets):
    scenes = [as_scene(path) for path in assets.values()]
    frames = [
        (scenes[number % len(scenes)], RenderOptions(size=size, stats=stats, technique=technique))
        for number, (size, stats, technique) in enumerate(
            [((32, 32), False, "extrusion"), ((24, 40), True, "extrusion"), ((32, 32), False, "relaxed-cone")]
        )
    ]
    for scene, options in frames:  # programs and targets made: the warm state
        extrutool.preview(scene, options)
    park_framebuffer()
    before = _live_gl_objects(gl)
    for number in range(50):
        scene, options = frames[number % len(frames)]
        with SceneRenderer(scene) as renderer:
            renderer.render(options)
    assert _live_gl_objects(gl) == before
    assert gl.error == "GL_NO_ERROR"


def test_past_its_capacity_the_least_recently_used_target_is_freed(gl, assets):
    scene = as_scene(assets["quad"])
    extrutool.preview(scene, size=(16, 16))  # its program compiled (the context keeps it)
    targets = render_targets(gl)
    targets.release()
    before = _live_gl_objects(gl)
    library = ctypes.CDLL("libGL.so.1")
    library.glIsFramebuffer.restype = ctypes.c_ubyte
    made = []
    with SceneRenderer(scene) as renderer:
        for side in range(16, 16 + MAX_KEPT_TARGETS + 2):
            renderer.render(RenderOptions(size=(side, side)))
            made.append(targets.get(side, side, False).glo)
    assert len(targets) == MAX_KEPT_TARGETS
    alive = [bool(library.glIsFramebuffer(name)) for name in made]
    assert alive == [False, False] + [True] * MAX_KEPT_TARGETS
    targets.release()
    assert len(targets) == 0 and not any(library.glIsFramebuffer(name) for name in made)
    assert _live_gl_objects(gl) == before  # their renderbuffers too
    assert extrutool.preview(scene, size=(20, 20)).shape == (20, 20, 4)  # and rendering goes on


def test_a_target_larger_than_the_limit_is_freed_with_its_renderer(gl, assets, monkeypatch):
    from extrutool.render import renderer as module

    monkeypatch.setattr(module, "MAX_KEPT_TARGET_PIXELS", 32 * 32)
    scene = as_scene(assets["quad"])
    targets = render_targets(gl)
    targets.release()
    with SceneRenderer(scene) as renderer:
        small, large = (renderer.render(RenderOptions(size=(side, side))) for side in (32, 33))
        assert len(targets) == 2  # kept while the renderer may draw more frames
    created = render_counters().framebuffers_created
    targets.get(32, 32, False)
    assert len(targets) == 1 and render_counters().framebuffers_created == created  # the small one kept
    assert small.image.shape == (32, 32, 4) and large.image.shape == (33, 33, 4)
