"""RenderOptions: one validated value that every way of rendering takes, with a preview-time
step budget; and the renderer's program cache, which belongs to its context."""

from __future__ import annotations

import dataclasses
import gc
import weakref

import numpy as np
import pytest

import extrutool
from extrutool.demo import builtin
from extrutool.render.options import RenderOptions

SIZE = (96, 96)
CAMERA = extrutool.Camera((0.0, -0.9, 1.1), (0.0, 0.0, 0.0), (0.0, 1.0, 0.0), fov_deg=40.0)


@pytest.fixture(scope="module")
def plane(tmp_path_factory):
    """A plane with the shape sheet applied at the default step budget, and one at 2 steps."""
    folder = tmp_path_factory.mktemp("options")
    emap = extrutool.bake(builtin.rasterize(builtin.shape_sheet(), 128, 128))
    paths = {}
    for steps in (64, 2):
        paths[steps] = folder / f"plane-{steps}.glb"
        extrutool.save_asset(extrutool.apply(builtin.quad(), emap, depth=0.08, max_steps=steps), paths[steps])
    return paths


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"size": (0, 10)}, "image size"),
        ({"size": (10.5, 10)}, "whole number"),
        ({"technique": "steep"}, "unknown technique"),
        ({"technique": "relief", "shadows": True}, "self-shadowing"),
        ({"technique": "pom", "wall_normals": "texel"}, "march's texel"),
        ({"debug": "heat"}, "unknown debug view"),
        ({"refine_steps": 17}, "refinement steps"),
        ({"max_steps": 0}, "step budget"),
        ({"max_steps": 257}, "step budget"),
        ({"max_steps": True}, "whole number"),
        ({"light": (0.0, 0.0, 0.0)}, "must not be zero"),
        ({"light": [(0.0, 0.0, 1.0)] * 9}, "1 to 8 light directions"),
        ({"eye": (0.0, float("nan"), 1.0)}, "eye must be three finite numbers"),
        ({"up": (0.0, 0.0, 0.0)}, "up must not be zero"),
        ({"fov_deg": 180.0}, "field of view"),
        ({"fov_deg": "40"}, "field of view must be a number"),
        ({"fov_deg": True}, "field of view must be a number"),
        ({"size": (64, 64, 3)}, "image size must be"),
        ({"shadows": "no"}, "shadows must be True or False"),
        ({"eye": (1.0, 1.0, 1.0), "target": (1.0, 1.0, 1.0)}, "eye and target must differ"),
        ({"camera": (1.0, 2.0, 3.0)}, "camera must be an extrutool.Camera"),
    ],
)
def test_options_are_checked_when_made(changes, message):
    with pytest.raises(extrutool.UsageError, match=message):
        RenderOptions(**changes)
    with pytest.raises(extrutool.UsageError, match=message):  # and when changed: replace checks again
        dataclasses.replace(RenderOptions(), **changes)


def test_options_normalise_what_they_are_given():
    options = RenderOptions(size=(64.0, 32), light=(0, 0, 2), eye=[1, 2, 3])
    assert options.size == (64, 32) and isinstance(options.size[0], int)
    assert options.light == ((0.0, 0.0, 2.0),)  # one direction is a list of one
    assert options.eye == (1.0, 2.0, 3.0)
    assert RenderOptions.of(options, max_steps=8) == dataclasses.replace(options, max_steps=8)
    assert RenderOptions.of(None) == RenderOptions()
    with pytest.raises(extrutool.UsageError, match=r"unknown render option.*fov"):
        RenderOptions.of(None, fov=30)


def test_options_take_numpy_values_as_python_ones():
    """Pipelines compute sizes, budgets and light directions with numpy: they are the same options."""
    given = RenderOptions(
        size=(np.int64(64), np.int32(32)),
        refine_steps=np.int32(2),
        max_steps=np.int64(30),
        fov_deg=np.float32(40.0),
        light=np.array([[1.0, 2.0, 3.0], [0.0, 1.0, 0.0]]),
        eye=np.array([1.0, 2.0, 3.0]),
    )
    plain = RenderOptions(
        size=(64, 32), refine_steps=2, max_steps=30, fov_deg=40.0, light=[(1, 2, 3), (0, 1, 0)], eye=(1, 2, 3)
    )
    assert given == plain
    assert RenderOptions(light=[np.array([0.0, 0.0, 1.0])]).light == ((0.0, 0.0, 1.0),)
    assert RenderOptions(light=np.array([0.0, 0.0, 1.0])).light_count == 1


def test_a_camera_that_cannot_be_made_is_refused_before_any_gl(plane, monkeypatch):
    """An eye on the asset's own centre cannot look at it: a usage error before the preview opens
    a GL context or uploads anything (here, with no GL at all)."""
    import extrutool.render.renderer as renderer

    def no_gl(*args, **kwargs):
        raise AssertionError("the preview reached the renderer")

    monkeypatch.setattr(renderer, "render_frame", no_gl)
    monkeypatch.setattr(renderer.SceneRenderer, "__init__", no_gl)
    centre = tuple(float(c) for c in extrutool.load_scene(plane[64]).bounds.mean(axis=0))
    for call in (
        lambda: extrutool.preview(plane[64], eye=centre),
        lambda: extrutool.preview_stats(plane[64], eye=centre),
    ):
        with pytest.raises(extrutool.UsageError):
            call()


def test_the_preview_takes_options_or_keywords_alike(gl, plane):
    options = RenderOptions(size=SIZE, camera=CAMERA, debug="depth")
    by_value = extrutool.preview(plane[64], options)
    assert np.array_equal(by_value, extrutool.preview(plane[64], size=SIZE, camera=CAMERA, debug="depth"))
    views = extrutool.preview_views(plane[64], {"a": CAMERA}, options=options)
    assert np.array_equal(views["a"], by_value)
    assert np.array_equal(extrutool.preview_stats(plane[64], options).image, by_value)


def test_a_preview_time_step_budget_renders_as_an_asset_shipped_with_it(gl, plane):
    """``max_steps`` overrides each material's budget for one render, exactly as if the asset
    had been written with it; without it the asset's own budget holds."""
    options = RenderOptions(size=SIZE, camera=CAMERA)
    shipped_with_two = extrutool.preview_stats(plane[2], options)
    overridden = extrutool.preview_stats(plane[64], options, max_steps=2)
    assert np.array_equal(overridden.image, shipped_with_two.image)
    assert overridden.max_iterations <= 2
    own = extrutool.preview_stats(plane[64], options)
    assert own.max_iterations > 2  # the default budget really marches further here
    assert not np.array_equal(own.image, overridden.image)
    raised = extrutool.preview_stats(plane[2], options, max_steps=64)
    assert np.array_equal(raised.image, own.image)


def test_a_program_cache_belongs_to_its_context():
    """Each context has its own cache, which goes when the context goes: a module-wide table
    keyed by id() kept every context alive and could hand a new context whose id reused a
    freed one's the freed context's programs."""
    from extrutool.render.renderer import program_cache

    class FakeContext:  # program_cache only files the cache with its context
        pass

    first, second = FakeContext(), FakeContext()
    assert program_cache(first) is program_cache(first)
    assert program_cache(second) is not program_cache(first)
    assert program_cache(second).ctx is second
    gone = weakref.ref(first)
    del first
    gc.collect()
    assert gone() is None, "the cache kept its context alive"
