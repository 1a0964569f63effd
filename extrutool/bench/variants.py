"""A renderer for benchmarks: frames drawn with a changed feature key (a flag forced on a scene
that does not need it, the march compiled out) or with another fragment stage (the reference
shaders in ``shaders/bench/``). The production renderer has no such hooks; this subclass adds
them through its one program-choosing method."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any  # moderngl's types: GL names stay in extrutool.render

from extrutool.render.features import RenderFeatures
from extrutool.render.options import RenderOptions
from extrutool.render.programs import compose
from extrutool.render.renderer import Frame, SceneRenderer

SURFACE = "surface.frag"
BARE_MARCH = "bench/bare_march.frag"  # the march, wall normal and one light, written straight
ONE_READ = "bench/one_read.frag"  # the plane and one map read per pixel: the least any technique does

Adjust = Callable[[RenderFeatures], RenderFeatures]


class VariantRenderer(SceneRenderer):
    """A :class:`SceneRenderer` whose frames can be drawn as variants (:meth:`render_variant`)."""

    _adjust: Adjust | None = None
    _fragment: str = SURFACE

    def render_variant(self, options: RenderOptions, *, adjust: Adjust | None = None, fragment: str = SURFACE) -> Frame:
        """A frame with each primitive's feature key passed through ``adjust`` and drawn with
        ``fragment`` (a file under shaders/)."""
        self._adjust, self._fragment = adjust, fragment
        try:
            return self.render(options)
        finally:
            self._adjust, self._fragment = None, SURFACE

    def _program(self, features: RenderFeatures) -> Any:
        if self._adjust is None and self._fragment == SURFACE:
            return super()._program(features)
        key = (self._fragment, (self._adjust(features) if self._adjust else features).canonical())
        programs = self.ctx.__dict__.setdefault("_extrutool_bench_programs", {})  # per context, as the renderer's
        if key not in programs:
            programs[key] = self.ctx.program(
                vertex_shader=compose("surface.vert", key[1]), fragment_shader=compose(key[0], key[1])
            )
        return programs[key]
