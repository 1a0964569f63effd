"""Headless preview: a :class:`~extrutool.gltf_io.Scene` and a camera in, RGBA pixels out."""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import moderngl
import numpy as np

from ..camera import Camera
from ..extrusion_map import DISTANCE_SLACK
from ..frames import uv_derivatives
from ..gltf_io import Primitive, Scene
from . import MAX_LIGHTS
from .context import RenderEnvironmentError, get_context, park_framebuffer
from .programs import ProgramCache, RenderFeatures

_VERTEX_FORMAT = ("3f 3f 2f 3f 3f", "in_position", "in_normal", "in_uv", "in_dpdu", "in_dpdv")
_caches: dict[int, ProgramCache] = {}


@dataclass(frozen=True)
class RenderSettings:
    """Per-frame settings: image size, camera, light, and the optional debug view and stats."""

    size: tuple[int, int]
    camera: Camera
    light_directions: tuple[tuple[float, float, float], ...]
    debug_view: str | None = None
    stats: bool = False
    shadows: bool = False  # walls shadowed by the extrusion itself


@dataclass(frozen=True)
class Frame:
    """A rendered frame: RGBA pixels (row 0 at the top) and, with stats, per-pixel figures."""

    image: np.ndarray
    frame_ms: float  # draw calls until the GPU finished, without set-up or read-back
    iterations: np.ndarray | None = None  # H x W march iterations (0 where nothing was marched)
    hit_depth: np.ndarray | None = None  # H x W, 0 on the polygon to 1 at the extrusion depth


def features_for(
    primitive: Primitive, settings: RenderSettings | None = None, *, others: bool = False
) -> RenderFeatures:
    """The feature key a primitive's material (and the frame's debug view and stats) call for.

    ``others``: the scene has surfaces the extrusion can meet (other primitives, or this one's
    own faces in other planes), so the hit's depth must be written.
    """
    frame = (
        RenderFeatures()
        if settings is None
        else RenderFeatures(debug_view=settings.debug_view, stats=settings.stats, shadows=settings.shadows)
    )
    material = primitive.extrusion
    if material is None:
        return frame.canonical()
    tiled = tuple(material.tiles) != (1.0, 1.0) and not material.tileable
    return replace(frame, extrusion=True, tiled=tiled, depth_write=others, outward=material.outward > 0).canonical()


def _is_planar(primitive: Primitive) -> bool:
    normals = primitive.mesh.normals
    return bool(np.all(normals @ normals[0] > 0.9999))


def meets_other_surfaces(scene: Scene, primitive: Primitive) -> bool:
    """Whether an extrusion can meet anything but its own plane (then it writes its depth)."""
    return len(scene.primitives) > 1 or not _is_planar(primitive)


def program_cache(ctx: moderngl.Context) -> ProgramCache:
    key = id(ctx)
    if key not in _caches:
        _caches[key] = ProgramCache(ctx)
    return _caches[key]


def _vertex_data(primitive: Primitive) -> bytes:
    mesh = primitive.mesh
    dpdu, dpdv = uv_derivatives(mesh.positions, mesh.uvs, mesh.indices)
    return np.hstack([mesh.positions, mesh.normals, mesh.uvs, dpdu, dpdv]).astype(np.float32).tobytes()


def _map_texture(ctx: moderngl.Context, pixels: np.ndarray) -> moderngl.Texture:
    height, width = pixels.shape[:2]
    if pixels.dtype == np.uint8:
        return ctx.texture((width, height), 4, np.ascontiguousarray(pixels).tobytes(), dtype="f1")
    return ctx.texture((width, height), 4, np.ascontiguousarray(pixels, np.float32).tobytes(), dtype="f4")


def render_frame(scene: Scene, settings: RenderSettings) -> Frame:
    """Render ``scene`` and return the image with its timing and (with ``stats``) per-pixel data."""
    ctx = get_context()
    width, height = settings.size
    camera = settings.camera.with_clip_planes(scene.bounds)
    view_projection = camera.view_projection(width / height).astype(np.float32)
    lights = np.asarray(settings.light_directions, np.float64).reshape(-1, 3)
    lights = (lights / np.linalg.norm(lights, axis=1, keepdims=True)).astype(np.float32)

    resources: list = []  # everything created here is released before returning
    try:
        color = ctx.renderbuffer((width, height), 4)
        depth = ctx.depth_renderbuffer((width, height))
        attachments = [color]
        if settings.stats:
            attachments.append(ctx.renderbuffer((width, height), 4, dtype="f4"))
        framebuffer = ctx.framebuffer(color_attachments=attachments, depth_attachment=depth)
        resources += [*attachments, depth, framebuffer]
        framebuffer.use()
        ctx.viewport = (0, 0, width, height)
        framebuffer.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.finish()
        started = time.perf_counter()
        for primitive in scene.primitives:
            features = features_for(primitive, settings, others=meets_other_surfaces(scene, primitive))
            resources += _draw(ctx, primitive, features, view_projection, camera, lights)
        ctx.finish()
        frame_ms = (time.perf_counter() - started) * 1000.0
        pixels = framebuffer.read(components=4, dtype="f1")
        stats = framebuffer.read(components=4, dtype="f4", attachment=1) if settings.stats else None
        error = ctx.error
        if error != "GL_NO_ERROR":
            raise RenderEnvironmentError(f"the OpenGL driver reported {error} while rendering")
    finally:
        park_framebuffer()
        for resource in reversed(resources):
            resource.release()
        ctx.disable(moderngl.DEPTH_TEST | moderngl.CULL_FACE)
    image = np.ascontiguousarray(np.frombuffer(pixels, np.uint8).reshape(height, width, 4)[::-1])  # GL: bottom up
    if stats is None:
        return Frame(image, frame_ms)
    figures = np.frombuffer(stats, np.float32).reshape(height, width, 4)[::-1]
    return Frame(image, frame_ms, np.ascontiguousarray(figures[..., 0]), np.ascontiguousarray(figures[..., 1]))


def _draw(
    ctx: moderngl.Context,
    primitive: Primitive,
    features: RenderFeatures,
    view_projection: np.ndarray,
    camera: Camera,
    lights: np.ndarray,
) -> list:
    program = program_cache(ctx).get(features)
    vbo = ctx.buffer(_vertex_data(primitive))
    ibo = ctx.buffer(np.ascontiguousarray(primitive.mesh.indices, np.uint32).tobytes())
    vao = ctx.vertex_array(program, [(vbo, *_VERTEX_FORMAT)], index_buffer=ibo, index_element_size=4, skip_errors=True)
    created: list = [vao, vbo, ibo]

    program["u_view_projection"].write(view_projection.T.tobytes())
    _set(program, "u_eye", tuple(map(float, camera.eye)))
    padded = np.zeros((MAX_LIGHTS, 3), np.float32)
    padded[: len(lights)] = lights
    if "u_light_directions" in program:  # compiled away in debug views, which do not shade
        program["u_light_directions"].write(padded.tobytes())
    _set(program, "u_light_count", len(lights))
    _set(program, "u_base_color", tuple(map(float, primitive.base_color)))
    if features.extrusion:
        material = primitive.extrusion
        texture = _map_texture(ctx, primitive.map_pixels)
        nearest = ctx.sampler(
            texture=texture, filter=(moderngl.NEAREST, moderngl.NEAREST), repeat_x=True, repeat_y=True
        )
        # Bilinear normals blend neighbouring texels: across the map's edge only if it repeats.
        repeats = material.tileable or tuple(material.tiles) != (1.0, 1.0)
        linear = ctx.sampler(
            texture=texture, filter=(moderngl.LINEAR, moderngl.LINEAR), repeat_x=repeats, repeat_y=repeats
        )
        created += [nearest, linear, texture]
        nearest.use(location=0)
        linear.use(location=1)
        _set(program, "u_map_nearest", 0)
        _set(program, "u_map_linear", 1)
        _set(program, "u_map_size", (float(texture.width), float(texture.height)))
        _set(program, "u_max_distance", float(material.max_distance))
        _set(program, "u_depth", float(material.depth))
        _set(program, "u_max_steps", int(material.max_steps))
        _set(program, "u_distance_slack", float(DISTANCE_SLACK[material.distance_method]))
        _set(program, "u_outward", float(material.outward))
        _set(program, "u_tiles", tuple(map(float, material.tiles)))
    if primitive.double_sided:
        ctx.disable(moderngl.CULL_FACE)
    else:
        ctx.enable(moderngl.CULL_FACE)
    vao.render(moderngl.TRIANGLES)
    return created


def _set(program: moderngl.Program, name: str, value: object) -> None:
    # Uniforms a variant does not use are compiled away; setting them is then a no-op.
    if name in program:
        program[name].value = value
