"""Headless preview: a :class:`~extrutool.gltf.scene.Scene` and a camera in, RGBA pixels out.

A :class:`SceneRenderer` uploads a scene once (vertex buffers, map textures) and renders as
many frames of it as asked (views, benchmark repeats); a frame's time covers its draw calls
only, never uploads or read-back. What does not depend on the scene stays with the process's
context from one renderer to the next (a golden suite or a batch worker renders asset after
asset): the compiled programs (:func:`program_cache`) and the render targets, by size
(:func:`render_targets`). :func:`~extrutool.render.context.render_counters` shows it.
"""

from __future__ import annotations

import time
from collections import OrderedDict
from dataclasses import dataclass, field, replace
from types import TracebackType

import moderngl
import numpy as np

from extrutool.baking.extrusion_map import DISTANCE_SLACK
from extrutool.core.camera import Camera
from extrutool.core.frames import split_at_mirror_seams, uv_derivatives
from extrutool.gltf.constants import MIRRORED_REPEAT, REPEAT
from extrutool.gltf.extras import ExtrusionMaterial
from extrutool.gltf.materials import TEXTURE_SLOTS, SurfaceMaterial, TextureRef
from extrutool.gltf.scene import Primitive, Scene
from extrutool.render.context import RenderEnvironmentError, count_created, get_context, park_framebuffer
from extrutool.render.features import MAX_LIGHTS, RenderFeatures
from extrutool.render.options import GROUND_RADIANCE, KEY_IRRADIANCE, SKY_RADIANCE, RenderOptions
from extrutool.render.programs import ProgramCache

#: Texture units: the extrusion map (nearest and bilinear), the relaxed cone map, the chart map,
#: then the material's slots in TEXTURE_SLOTS order.
_MAP_NEAREST_UNIT, _MAP_LINEAR_UNIT, _RELAXED_UNIT, _CHART_UNIT = 0, 1, 2, 3
_SLOT_UNITS = {slot: 4 + number for number, slot in enumerate(TEXTURE_SLOTS)}
#: Slots whose colours are sRGB-encoded (glTF): decoded by the texture unit, before filtering.
_SRGB_SLOTS = frozenset({"base_color", "emissive"})
_GL_SRGB8_ALPHA8 = 0x8C43
_DEFAULT_FILTERS = (moderngl.LINEAR, moderngl.LINEAR_MIPMAP_LINEAR)  # glTF's "auto": magnification, minification
#: Render targets kept for reuse, each a (width, height, stats) combination: a suite or a batch
#: renders at a few sizes; beyond this many, the least recently used is freed.
MAX_KEPT_TARGETS = 4
#: Targets larger than this (in pixels) are freed with the renderer that used them: a one-off
#: poster-sized frame should not hold hundreds of megabytes for the rest of the process.
MAX_KEPT_TARGET_PIXELS = 4096 * 4096


@dataclass(frozen=True)
class Frame:
    """A rendered frame: RGBA pixels (row 0 at the top) and, with stats, per-pixel figures."""

    image: np.ndarray
    frame_ms: float  # draw calls until the GPU finished, without uploads or read-back
    iterations: np.ndarray | None = None  # H x W view-march iterations (0 where nothing was marched)
    hit_depth: np.ndarray | None = None  # H x W, 0 on the polygon to 1 at the extrusion depth
    shadow_iterations: np.ndarray | None = None  # H x W shadow-march iterations, all lights together


def features_for(primitive: Primitive, options: RenderOptions | None = None, *, others: bool = False) -> RenderFeatures:
    """The feature key a primitive's material (and the frame's effects and diagnostics) call for.

    ``others``: the scene has surfaces the extrusion can meet (other primitives, or this one's
    own faces in other planes), so the hit's depth must be written.
    """
    frame = (
        RenderFeatures()
        if options is None
        else RenderFeatures(
            debug_view=options.debug,
            stats=options.stats,
            shadows=options.shadows,
            refine=options.refine_steps,
            technique=options.technique,
            lights=options.light_count,
            wall_normals=options.wall_normals,
        )
    )
    surface = primitive.material
    mesh = primitive.mesh
    textures = tuple(surface.textures())
    frame = replace(
        frame,
        double_sided=surface.double_sided,
        textures=textures,
        uv_sets=surface.uv_sets_used(),
        vertex_colors=mesh.colors is not None,
        vertex_tangents=mesh.tangents is not None and "normal" in textures,
        alpha_mode=surface.alpha_mode,
        unlit=surface.unlit,
    )
    material = primitive.extrusion
    if material is None:
        return frame.canonical()
    height, width = primitive.map_pixels.shape[:2]
    return replace(
        frame,
        extrusion=True,
        tiled=tuple(material.tiles) != (1.0, 1.0) and not material.tileable,
        depth_write=others,
        outward=material.outward > 0,
        non_square=width != height,
        floor=material.floor,
        charts=primitive.chart_pixels is not None,
    ).canonical()


def _is_planar(primitive: Primitive) -> bool:
    normals = primitive.mesh.normals
    return bool(np.all(normals @ normals[0] > 0.9999))


def meets_other_surfaces(scene: Scene, primitive: Primitive) -> bool:
    """Whether an extrusion can meet anything but its own plane (then it writes its depth)."""
    return len(scene.primitives) > 1 or not _is_planar(primitive)


class _CountedProgramCache(ProgramCache):
    """A program cache that counts its compilations (``render_counters().programs_compiled``):
    a program it has not handed out before was just compiled, since the cache never lets one go."""

    def __init__(self, ctx: moderngl.Context) -> None:
        super().__init__(ctx)
        self._handed_out: set[int] = set()  # ids of the cache's programs, alive as long as it is

    def get(self, features: RenderFeatures) -> moderngl.Program:
        program = super().get(features)
        if id(program) not in self._handed_out:
            self._handed_out.add(id(program))
            count_created("programs_compiled")
        return program


def program_cache(ctx: moderngl.Context) -> ProgramCache:
    """The program cache of ``ctx``, kept on the context itself: it lives and dies with its
    context, and a later context (which may reuse a freed one's id) starts with its own."""
    cache = getattr(ctx, "_extrutool_programs", None)
    if cache is None:
        cache = ctx._extrutool_programs = _CountedProgramCache(ctx)
    return cache


class RenderTargets:
    """The framebuffers of one context by (width, height, stats), shared by every renderer on it:
    at most :data:`MAX_KEPT_TARGETS`, the least recently used freed first. Sharing is safe because
    a frame binds its target, draws, reads it back and parks it before the next frame starts."""

    def __init__(self, ctx: moderngl.Context, capacity: int = MAX_KEPT_TARGETS) -> None:
        self.ctx = ctx
        self.capacity = capacity
        self._kept: OrderedDict[tuple[int, int, bool], tuple[moderngl.Framebuffer, list]] = OrderedDict()

    def __len__(self) -> int:
        return len(self._kept)

    def get(self, width: int, height: int, stats: bool) -> moderngl.Framebuffer:
        """A framebuffer of that size: colour (RGBA8; with ``stats`` a second, RGBA32F) and depth."""
        key = (width, height, stats)
        if key in self._kept:
            self._kept.move_to_end(key)
            return self._kept[key][0]
        while len(self._kept) >= self.capacity:
            self._free(self._kept.popitem(last=False)[1])
        ctx = self.ctx
        attachments = [ctx.renderbuffer((width, height), 4)]
        if stats:
            attachments.append(ctx.renderbuffer((width, height), 4, dtype="f4"))
        depth = ctx.depth_renderbuffer((width, height))
        try:
            framebuffer = ctx.framebuffer(color_attachments=attachments, depth_attachment=depth)
        except BaseException:
            for attachment in (*attachments, depth):
                attachment.release()
            raise
        count_created("framebuffers_created")
        self._kept[key] = (framebuffer, [*attachments, depth])
        return framebuffer

    def release(self) -> None:
        """Free every kept framebuffer (the next frame makes its own again)."""
        while self._kept:
            self._free(self._kept.popitem()[1])

    def trim(self) -> None:
        """Free the kept framebuffers larger than :data:`MAX_KEPT_TARGET_PIXELS`."""
        for key in [key for key in self._kept if key[0] * key[1] > MAX_KEPT_TARGET_PIXELS]:
            self._free(self._kept.pop(key))

    @staticmethod
    def _free(target: tuple[moderngl.Framebuffer, list]) -> None:
        park_framebuffer()  # never delete the bound framebuffer (see park_framebuffer)
        framebuffer, attachments = target
        framebuffer.release()
        for attachment in attachments:
            attachment.release()


def render_targets(ctx: moderngl.Context) -> RenderTargets:
    """The render targets of ``ctx``, kept on the context as its programs are."""
    targets = getattr(ctx, "_extrutool_targets", None)
    if targets is None:
        targets = ctx._extrutool_targets = RenderTargets(ctx)
    return targets


def _vertex_data(primitive: Primitive) -> tuple[bytes, tuple[str, ...], bytes]:
    """The interleaved vertex buffer's bytes and its format (moderngl's: the format string, then
    the attribute names), and the index buffer's bytes. Vertices are split at mirror seams so
    that each side's frames are its own (``frames.split_at_mirror_seams``). Every attribute the
    mesh has is in the buffer (the frames only where the primitive is extruded); a program reads
    those its feature key compiles in."""
    mesh = primitive.mesh
    if primitive.extrusion is None:
        # No march, no frames: they cost most of a large plain asset's upload.
        source, indices = np.arange(len(mesh.positions)), mesh.indices
        columns = [mesh.positions, mesh.normals, mesh.uvs]
        names = ["in_position", "in_normal", "in_uv"]
    else:
        source, indices = split_at_mirror_seams(mesh.uvs, mesh.indices)
        positions, uvs = mesh.positions[source], mesh.uvs[source]
        dpdu, dpdv = uv_derivatives(positions, uvs, indices)
        columns = [positions, mesh.normals[source], uvs, dpdu, dpdv]
        names = ["in_position", "in_normal", "in_uv", "in_dpdu", "in_dpdv"]
    for number, uv_set in enumerate(mesh.uv_sets):
        columns.append(uv_set[source])
        names.append(f"in_uv{number}")
    if mesh.colors is not None:
        columns.append(mesh.colors[source])
        names.append("in_color")
    if mesh.tangents is not None:
        columns.append(mesh.tangents[source])
        names.append("in_tangent")
    vertices = np.hstack(columns).astype(np.float32)
    layout = " ".join(f"{column.shape[1]}f" for column in columns)
    return vertices.tobytes(), (layout, *names), np.ascontiguousarray(indices, np.uint32).tobytes()


def _map_texture(ctx: moderngl.Context, pixels: np.ndarray) -> moderngl.Texture:
    height, width = pixels.shape[:2]
    if pixels.dtype == np.uint8:
        return ctx.texture((width, height), 4, np.ascontiguousarray(pixels).tobytes(), dtype="f1")
    return ctx.texture((width, height), 4, np.ascontiguousarray(pixels, np.float32).tobytes(), dtype="f4")


@dataclass
class _Uploaded:
    """One primitive's GPU resources; vertex arrays are made per program as frames need them.
    The material's textures are the renderer's (primitives share them); its samplers are its own."""

    primitive: Primitive
    writes_depth: bool
    vbo: moderngl.Buffer
    vertex_format: tuple[str, ...]
    ibo: moderngl.Buffer
    samplers: tuple[moderngl.Sampler, moderngl.Sampler] | None
    texture: moderngl.Texture | None
    chart: tuple[moderngl.Texture, moderngl.Sampler] | None = None
    slots: dict[str, moderngl.Sampler] = field(default_factory=dict)  # slot -> its sampler of a shared texture
    vertex_arrays: dict[moderngl.Program, moderngl.VertexArray] = field(default_factory=dict)
    relaxed: tuple[moderngl.Texture, moderngl.Sampler] | None = None  # made when relaxed cones are asked for

    def release(self) -> None:
        resources = (*self.vertex_arrays.values(), self.vbo, self.ibo, *(self.samplers or ()), self.texture)
        for resource in (*resources, *(self.relaxed or ()), *(self.chart or ()), *self.slots.values()):
            if resource is not None:
                resource.release()


class SceneRenderer:
    """A scene uploaded once, rendered frame after frame. Use as a context manager."""

    def __init__(self, scene: Scene) -> None:
        self.scene = scene
        self.ctx = get_context()
        self._programs = program_cache(self.ctx)
        self._targets = render_targets(self.ctx)
        self._uploaded: list[_Uploaded] = []
        self._textures: dict[tuple[int, bool], moderngl.Texture] = {}  # (glTF texture, sRGB) -> texture
        self._released = False
        try:
            for primitive in scene.primitives:
                self._uploaded.append(self._upload(primitive))
        except BaseException:
            self.release()
            raise
        count_created("scenes_uploaded")

    def __enter__(self) -> SceneRenderer:
        return self

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None, trace: TracebackType | None):
        self.release()

    def release(self) -> None:
        """Free everything this renderer made on the GPU (the context's programs and render
        targets stay, for the next renderer); it renders no more frames after this."""
        self._released = True
        park_framebuffer()
        self._targets.trim()
        for uploaded in self._uploaded:
            uploaded.release()
        for texture in self._textures.values():
            texture.release()
        self._uploaded.clear()
        self._textures.clear()

    def _upload(self, primitive: Primitive) -> _Uploaded:
        ctx = self.ctx
        vertices, vertex_format, indices = _vertex_data(primitive)
        vbo = ctx.buffer(vertices)
        ibo = ctx.buffer(indices)
        try:
            uploaded = self._upload_map(primitive, vbo, vertex_format, ibo)
        except BaseException:
            vbo.release()
            ibo.release()
            raise
        try:
            if primitive.chart_pixels is not None:
                uploaded.chart = self._chart_map(primitive.chart_pixels)
            for slot, ref in primitive.material.textures().items():
                uploaded.slots[slot] = self._slot_sampler(ref, slot in _SRGB_SLOTS)
        except BaseException:
            uploaded.release()
            raise
        return uploaded

    def _chart_map(self, pixels: np.ndarray) -> tuple[moderngl.Texture, moderngl.Sampler]:
        height, width = pixels.shape[:2]
        texture = self.ctx.texture((width, height), 4, np.ascontiguousarray(pixels, np.uint8).tobytes())
        sampler = self.ctx.sampler(
            texture=texture, filter=(moderngl.NEAREST, moderngl.NEAREST), repeat_x=False, repeat_y=False
        )
        return texture, sampler

    def _material_texture(self, index: int, srgb: bool) -> moderngl.Texture:
        """The scene's texture ``index`` on the GPU, sRGB-decoding or not, with its mipmaps
        (made once, shared by every slot and primitive that reads it)."""
        key = (index, srgb)
        if key not in self._textures:
            pixels = self.scene.textures[index]
            height, width = pixels.shape[:2]
            if pixels.dtype == np.uint8:
                data = np.ascontiguousarray(pixels).tobytes()
                texture = self.ctx.texture((width, height), 4, data, internal_format=_GL_SRGB8_ALPHA8 if srgb else None)
            else:  # 16-bit images, as floats: decoded here (there is no sRGB float format)
                values = np.asarray(pixels, np.float32)
                if srgb:
                    values = values.copy()
                    values[..., :3] = _srgb_decode(values[..., :3])
                texture = self.ctx.texture((width, height), 4, np.ascontiguousarray(values).tobytes(), dtype="f4")
            texture.build_mipmaps()
            self._textures[key] = texture
        return self._textures[key]

    def _slot_sampler(self, ref: TextureRef, srgb: bool) -> moderngl.Sampler:
        """A sampler for one slot's reference: its filters and wrap modes (MIRRORED_REPEAT axes
        are clamped here and folded by the shader)."""
        texture = self._material_texture(ref.texture, srgb)
        magnification, minification = (
            code if code is not None else default for code, default in zip(ref.filters, _DEFAULT_FILTERS, strict=True)
        )
        repeat_x, repeat_y = (wrap == REPEAT for wrap in ref.wrap)
        return self.ctx.sampler(
            texture=texture, filter=(minification, magnification), repeat_x=repeat_x, repeat_y=repeat_y
        )

    def _upload_map(
        self, primitive: Primitive, vbo: moderngl.Buffer, vertex_format: tuple[str, ...], ibo: moderngl.Buffer
    ) -> _Uploaded:
        ctx = self.ctx
        texture = samplers = None
        if primitive.extrusion is not None:
            material = primitive.extrusion
            texture = _map_texture(ctx, primitive.map_pixels)
            nearest = ctx.sampler(
                texture=texture, filter=(moderngl.NEAREST, moderngl.NEAREST), repeat_x=True, repeat_y=True
            )
            # Bilinear normals blend neighbouring texels: across the map's edge only if it repeats.
            repeats = edges_repeat(material)
            linear = ctx.sampler(
                texture=texture, filter=(moderngl.LINEAR, moderngl.LINEAR), repeat_x=repeats, repeat_y=repeats
            )
            samplers = (nearest, linear)
        return _Uploaded(
            primitive, meets_other_surfaces(self.scene, primitive), vbo, vertex_format, ibo, samplers, texture
        )

    def _relaxed_cones(self, primitive: Primitive) -> tuple[moderngl.Texture, moderngl.Sampler]:
        """The relaxed cone map of a primitive's shape (baked once, on first use)."""
        from extrutool.baking.cones import relaxed_cone_ratios

        pixels = primitive.map_pixels
        shape = pixels[..., 3] >= (128 if pixels.dtype == np.uint8 else 0.5)
        ratios = relaxed_cone_ratios(shape, primitive.extrusion.max_distance)
        height, width = shape.shape
        texture = self.ctx.texture((width, height), 1, np.ascontiguousarray(ratios, np.float32).tobytes(), dtype="f4")
        sampler = self.ctx.sampler(
            texture=texture, filter=(moderngl.NEAREST, moderngl.NEAREST), repeat_x=True, repeat_y=True
        )
        return texture, sampler

    def render(self, options: RenderOptions) -> Frame:
        """One frame: the image, its draw time and (with ``options.stats``) per-pixel figures."""
        if self._released:
            raise RuntimeError("this SceneRenderer was released")
        ctx = self.ctx
        width, height = options.size
        options = options.resolved(self.scene.surface_bounds)
        camera = options.camera.with_clip_planes(self.scene.bounds)  # the volume under the surfaces too
        view_projection = camera.view_projection(width / height).astype(np.float32)
        lights = np.asarray(options.light, np.float64).reshape(-1, 3)
        lights = (lights / np.linalg.norm(lights, axis=1, keepdims=True)).astype(np.float32)
        framebuffer = self._targets.get(width, height, options.stats)
        try:
            framebuffer.use()
            ctx.viewport = (0, 0, width, height)
            framebuffer.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
            ctx.enable(moderngl.DEPTH_TEST)
            # Programs and vertex arrays first (compiling is not drawing); uniforms go just
            # before each draw, since primitives with one feature key share a program.
            order = _draw_order(self._uploaded, camera.eye)
            draws = {id(uploaded): self._draw_for(uploaded, options) for uploaded in order}
            blended = False
            ctx.finish()
            started = time.perf_counter()
            for uploaded in order:
                program, vertex_array, features = draws[id(uploaded)]
                self._set_uniforms(program, uploaded.primitive, options, view_projection, camera, lights)
                self._bind_textures(program, uploaded)
                if uploaded.primitive.double_sided:
                    ctx.disable(moderngl.CULL_FACE)
                else:
                    ctx.enable(moderngl.CULL_FACE)
                if features.alpha_mode == "BLEND" and not blended:  # as compiled: debug views draw it opaque
                    # Blended surfaces come last, far to near, over everything opaque, and leave
                    # the depth buffer as the opaque ones made it.
                    blended = True
                    ctx.enable(moderngl.BLEND)
                    ctx.blend_func = (
                        moderngl.SRC_ALPHA,
                        moderngl.ONE_MINUS_SRC_ALPHA,
                        moderngl.ONE,
                        moderngl.ONE_MINUS_SRC_ALPHA,
                    )
                    framebuffer.depth_mask = False
                vertex_array.render(moderngl.TRIANGLES)
            ctx.finish()
            frame_ms = (time.perf_counter() - started) * 1000.0
            pixels = framebuffer.read(components=4, dtype="f1")
            stats = framebuffer.read(components=4, dtype="f4", attachment=1) if options.stats else None
            error = ctx.error
            if error != "GL_NO_ERROR":
                raise RenderEnvironmentError(f"the OpenGL driver reported {error} while rendering")
        finally:
            framebuffer.depth_mask = True
            park_framebuffer()
            ctx.disable(moderngl.DEPTH_TEST | moderngl.CULL_FACE | moderngl.BLEND)
        count_created("frames_rendered")
        image = np.ascontiguousarray(np.frombuffer(pixels, np.uint8).reshape(height, width, 4)[::-1])  # bottom up
        if blended:
            image = _unpremultiplied(image)
        if stats is None:
            return Frame(image, frame_ms)
        figures = np.ascontiguousarray(np.frombuffer(stats, np.float32).reshape(height, width, 4)[::-1])
        return Frame(image, frame_ms, figures[..., 0], figures[..., 1], figures[..., 2])

    def _draw_for(
        self, uploaded: _Uploaded, options: RenderOptions
    ) -> tuple[moderngl.Program, moderngl.VertexArray, RenderFeatures]:
        """The primitive's program for this frame, its vertex array (made once per program) and
        the canonical feature key it was compiled from."""
        features = features_for(uploaded.primitive, options, others=uploaded.writes_depth)
        if features.technique == "relaxed-cone" and uploaded.relaxed is None:
            uploaded.relaxed = self._relaxed_cones(uploaded.primitive)
        program = self._program(features)
        if program not in uploaded.vertex_arrays:
            uploaded.vertex_arrays[program] = self.ctx.vertex_array(
                program,
                [(uploaded.vbo, *uploaded.vertex_format)],
                index_buffer=uploaded.ibo,
                index_element_size=4,
                skip_errors=True,
            )
        return program, uploaded.vertex_arrays[program], features.canonical()

    @staticmethod
    def _bind_textures(program: moderngl.Program, uploaded: _Uploaded) -> None:
        if uploaded.samplers is not None:
            uploaded.samplers[0].use(location=_MAP_NEAREST_UNIT)
            uploaded.samplers[1].use(location=_MAP_LINEAR_UNIT)
        if uploaded.relaxed is not None and "u_relaxed_cones" in program:
            uploaded.relaxed[1].use(location=_RELAXED_UNIT)
            program["u_relaxed_cones"].value = _RELAXED_UNIT
        if uploaded.chart is not None and "u_chart_map" in program:
            uploaded.chart[1].use(location=_CHART_UNIT)
            program["u_chart_map"].value = _CHART_UNIT
        for slot, sampler in uploaded.slots.items():
            name = f"u_{slot}_texture"
            if name in program:  # compiled away in debug views and unlit materials
                sampler.use(location=_SLOT_UNITS[slot])
                program[name].value = _SLOT_UNITS[slot]

    def _program(self, features: RenderFeatures) -> moderngl.Program:
        """The program a primitive with ``features`` is drawn with."""
        return self._programs.get(features)

    @staticmethod
    def _set_uniforms(
        program: moderngl.Program,
        primitive: Primitive,
        options: RenderOptions,
        view_projection: np.ndarray,
        camera: Camera,
        lights: np.ndarray,
    ) -> None:
        program["u_view_projection"].write(view_projection.T.tobytes())
        _set(program, "u_eye", tuple(map(float, camera.eye)))
        if "u_light_directions" in program:  # compiled away in debug views, which do not shade
            # The driver may keep only the leading elements a program reads.
            uniform = program["u_light_directions"]
            padded = np.zeros((MAX_LIGHTS, 3), np.float32)
            padded[: len(lights)] = lights
            uniform.write(padded[: uniform.array_length].tobytes())
        _set(program, "u_light_irradiance", KEY_IRRADIANCE / max(len(lights), 1))
        _set(program, "u_sky", SKY_RADIANCE)
        _set(program, "u_ground", GROUND_RADIANCE)
        _set_material(program, primitive.material)
        material = primitive.extrusion
        if material is not None:
            height, width = primitive.map_pixels.shape[:2]
            _set(program, "u_map_nearest", 0)
            _set(program, "u_map_linear", 1)
            _set(program, "u_map_size", (float(width), float(height)))
            _set(program, "u_max_distance", float(material.max_distance))
            _set(program, "u_depth", float(material.depth))
            _set(program, "u_max_steps", int(options.max_steps or material.max_steps))
            _set(program, "u_distance_slack", float(DISTANCE_SLACK[material.distance_method]))
            _set(program, "u_outward", float(material.outward))
            _set(program, "u_map_repeats", edges_repeat(material))
            levels = 255.0 if primitive.map_pixels.dtype == np.uint8 else 0.0
            _set(program, "u_level_bias", 0.5 * float(material.max_distance) / levels if levels else 0.0)
            _set(program, "u_tiles", tuple(map(float, material.tiles)))
            _set(program, "u_extrusion_uv_set", int(material.tex_coord))
            if primitive.chart_pixels is not None:
                chart_height, chart_width = primitive.chart_pixels.shape[:2]
                _set(program, "u_chart_size", (float(chart_width), float(chart_height)))


def _set_material(program: moderngl.Program, material: SurfaceMaterial) -> None:
    """The material's numbers, and each texture slot's UV set, transform and mirrored axes."""
    _set(program, "u_base_color", tuple(map(float, material.base_color)))
    _set(program, "u_metallic", float(material.metallic))
    _set(program, "u_roughness", float(material.roughness))
    _set(program, "u_emissive", tuple(float(c) * float(material.emissive_strength) for c in material.emissive))
    _set(program, "u_normal_scale", float(material.normal_scale))
    _set(program, "u_occlusion_strength", float(material.occlusion_strength))
    _set(program, "u_alpha_cutoff", float(material.alpha_cutoff))
    for slot, ref in material.textures().items():
        prefix = f"u_{slot}_slot"
        transform = tuple(map(float, ref.transform))
        _set(program, f"{prefix}.row0", transform[:3])
        _set(program, f"{prefix}.row1", transform[3:])
        _set(program, f"{prefix}.uv_set", int(ref.tex_coord))
        _set(program, f"{prefix}.mirror", tuple(wrap == MIRRORED_REPEAT for wrap in ref.wrap))


def _draw_order(uploaded: list[_Uploaded], eye: np.ndarray) -> list[_Uploaded]:
    """Opaque and masked primitives in scene order, then blended ones far to near (by the
    distance from the eye to their bounds' centres)."""
    solid = [u for u in uploaded if u.primitive.material.alpha_mode != "BLEND"]
    blended = [u for u in uploaded if u.primitive.material.alpha_mode == "BLEND"]
    eye = np.asarray(eye, np.float64)

    def distance(item: _Uploaded) -> float:
        return -float(np.linalg.norm(item.primitive.mesh.bounds.mean(axis=0) - eye))

    return solid + sorted(blended, key=distance)


def _unpremultiplied(image: np.ndarray) -> np.ndarray:
    """Straight colour from blended pixels: over the empty background, blending leaves colour
    times alpha; a PNG holds colour and alpha apart."""
    alpha = image[..., 3:4].astype(np.float64)
    partial = (alpha > 0) & (alpha < 255)
    scaled = np.clip(np.rint(image[..., :3] * 255.0 / np.maximum(alpha, 1.0)), 0, 255)
    straight = np.where(partial, scaled, image[..., :3])
    return np.concatenate([straight.astype(np.uint8), image[..., 3:]], axis=-1)


def _srgb_decode(values: np.ndarray) -> np.ndarray:
    """The exact sRGB curve, encoded [0, 1] to linear."""
    return np.where(values <= 0.04045, values / 12.92, ((values + 0.055) / 1.055) ** 2.4).astype(np.float32)


def edges_repeat(material: ExtrusionMaterial) -> bool:
    """Whether filtering reads across the map's edges: it repeats (tiled, or made tileable)."""
    return bool(material.tileable or tuple(material.tiles) != (1.0, 1.0))


def render_frame(scene: Scene, options: RenderOptions) -> Frame:
    """Upload ``scene``, render one frame of it and free it again."""
    with SceneRenderer(scene) as renderer:
        return renderer.render(options)


def _set(program: moderngl.Program, name: str, value: object) -> None:
    # Uniforms a variant does not use are compiled away; setting them is then a no-op.
    if name in program:
        program[name].value = value
