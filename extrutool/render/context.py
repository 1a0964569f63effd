"""The one factory for headless OpenGL contexts (moderngl over EGL, no display needed)."""

from __future__ import annotations

import os
from collections import Counter
from dataclasses import asdict, dataclass

import moderngl

from extrutool.core.errors import ExtrutoolError

#: Debian packages that provide headless EGL with Mesa's software rasteriser (llvmpipe).
MESA_EGL_PACKAGES = ("libegl1", "libgl1", "libegl-mesa0", "libgl1-mesa-dri")
REQUIRED_GL_VERSION = 330

_context: moderngl.Context | None = None
_home: moderngl.Framebuffer | None = None
_counts: Counter[str] = Counter()


@dataclass(frozen=True)
class RenderCounters:
    """What this process's rendering has created so far (each counts creations, never reuses):
    a warm process renders asset after asset with one context, each program compiled once and
    a render target per size."""

    contexts_created: int = 0
    programs_compiled: int = 0
    framebuffers_created: int = 0
    scenes_uploaded: int = 0
    frames_rendered: int = 0

    def as_dict(self) -> dict[str, int]:
        return asdict(self)


def render_counters() -> RenderCounters:
    """The process's counts so far (cheap: a few ints)."""
    return RenderCounters(**_counts)


def count_created(what: str) -> None:
    """Count one creation of ``what`` (a :class:`RenderCounters` field)."""
    if what not in RenderCounters.__dataclass_fields__:
        raise ValueError(f"no render counter named {what!r}")
    _counts[what] += 1


class RenderEnvironmentError(ExtrutoolError):
    """No usable OpenGL context: a machine set-up problem, not bad input."""

    exit_status = 1


def _create() -> moderngl.Context:
    failures = []
    # glcontext opens the unversioned dev names (libGL.so, libEGL.so) by default; machines
    # with only the runtime packages have just the versioned ones.
    for libs in ({}, {"libgl": "libGL.so.1", "libegl": "libEGL.so.1"}):
        try:
            return moderngl.create_context(standalone=True, backend="egl", require=REQUIRED_GL_VERSION, **libs)
        except Exception as error:  # glcontext raises bare Exceptions
            failures.append(str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__)
    raise RenderEnvironmentError(
        "cannot create a headless OpenGL context over EGL "
        f"({'; '.join(dict.fromkeys(failures))}); on Debian or Ubuntu install the Mesa EGL libraries: "
        f"apt-get install {' '.join(MESA_EGL_PACKAGES)}"
    )


def get_context() -> moderngl.Context:
    """The process-wide headless context, created on first use and then reused."""
    global _context, _home
    if _context is None:
        os.environ.setdefault("EGL_LOG_LEVEL", "fatal")  # keep libEGL's probing chatter off stderr
        _context = _create()
        count_created("contexts_created")
        _home = _context.simple_framebuffer((1, 1))
    return _context


def park_framebuffer() -> None:
    """Bind the context's own 1x1 framebuffer.

    Call before releasing a bound framebuffer: moderngl rebinds the previously bound one after
    creating the next, and a deleted name there is GL_INVALID_OPERATION.
    """
    get_context()
    assert _home is not None
    _home.use()


def renderer_name() -> str:
    """The OpenGL renderer's name (for example ``llvmpipe (LLVM 15.0.6, 256 bits)``), for reports."""
    return str(get_context().info.get("GL_RENDERER", "unknown"))
