"""pytest plugin (entry point ``extrutool``): golden render tests for asset repositories.

    def test_crate_looks_the_same(extrutool_golden):
        extrutool_golden.check("assets/crate.glb", cameras=["front", "three-quarter"])

Each named camera (the asset's own glTF cameras by node name, or a standard view framing the
asset: front, back, left, right, top, bottom, three-quarter) is rendered headless and compared
with ``goldens/<test name>/<camera>.png`` beside the test file (:mod:`extrutool.goldens`).
A mismatch fails the test naming each view's figures and its actual, expected, difference and
side-by-side images, written under ``--extrutool-failures`` (default
``extrutool-golden-failures/`` in the rootdir). ``--extrutool-update-goldens`` writes the
renders as the new goldens instead. A missing golden fails with the command that creates it.

Goldens are llvmpipe renders (Mesa's software rasteriser, the same on every machine); on any
other renderer the check is skipped with that reason, and fails instead under CI=true.
"""

from __future__ import annotations

import os
import re
import shlex
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import pytest

from .camera import DEFAULT_FOV_DEG, Camera
from .goldens import TOLERANCES, Tolerance, check_renders, tolerance_named, write_golden

DEFAULT_GOLDEN_SIZE = (256, 256)
_written: list[Path] = []


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("extrutool", "extrutool golden renders")
    group.addoption(
        "--extrutool-update-goldens",
        action="store_true",
        default=False,
        help="write the renders as the new golden PNGs instead of comparing with them",
    )
    group.addoption(
        "--extrutool-failures",
        default=None,
        metavar="DIR",
        help="where mismatching renders are written (default: extrutool-golden-failures/ in the rootdir)",
    )
    parser.addini(
        "extrutool_goldens_dir",
        "folder of golden renders, relative to the rootdir (default: goldens/ beside each test file)",
        default="",
    )


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "-", name).strip("-.") or "view"


class GoldenRenders:
    """The ``extrutool_golden`` fixture's value: ``check`` renders an asset and compares."""

    def __init__(self, request: pytest.FixtureRequest) -> None:
        config = request.config
        self._request = request
        self._update = bool(config.getoption("--extrutool-update-goldens"))
        base = config.getini("extrutool_goldens_dir")
        test_file = Path(str(request.node.path))
        self._goldens = (Path(config.rootpath) / base if base else test_file.parent / "goldens") / _safe(
            request.node.name
        )
        failures = config.getoption("--extrutool-failures")
        self._failures = (Path(failures) if failures else Path(config.rootpath) / "extrutool-golden-failures") / _safe(
            request.node.name
        )
        self.tolerances: dict[str, Tolerance] = dict(TOLERANCES)

    def golden_path(self, view: str, name: str | None = None) -> Path:
        """Where the golden of one view lives."""
        return self._goldens / (f"{_safe(name)}-{_safe(view)}.png" if name else f"{_safe(view)}.png")

    def render(
        self,
        asset: Any,
        cameras: str | Sequence[str] | Mapping[str, Camera] = "three-quarter",
        *,
        size: tuple[int, int] = DEFAULT_GOLDEN_SIZE,
        fov_deg: float = DEFAULT_FOV_DEG,
        **options: Any,
    ) -> dict[str, Any]:
        """The renders ``check`` compares, by view name (H x W x 4 uint8 each)."""
        from .preview import as_scene, named_views, preview_views

        scene = as_scene(asset)
        views = named_views(scene, cameras, size[0] / size[1], fov_deg=fov_deg)
        return preview_views(scene, views, size=size, fov_deg=fov_deg, **options)

    def check(
        self,
        asset: Any,
        cameras: str | Sequence[str] | Mapping[str, Camera] = "three-quarter",
        *,
        name: str | None = None,
        tolerance: str | Tolerance = "default",
        size: tuple[int, int] = DEFAULT_GOLDEN_SIZE,
        fov_deg: float = DEFAULT_FOV_DEG,
        **options: Any,
    ) -> None:
        """Render ``asset`` (a .glb/.gltf path, a loaded scene or an asset from ``apply``) from
        each camera and compare with the goldens. ``name`` tells several checks in one test
        apart; ``tolerance`` is one of :attr:`tolerances` by name or a :class:`Tolerance`;
        ``options`` go to the preview (``technique``, ``debug``, ``shadows``, ``light``...)."""
        allowed = self.tolerances[tolerance] if isinstance(tolerance, str) and tolerance in self.tolerances else None
        allowed = allowed or tolerance_named(tolerance)
        self._require_reference_renderer()
        renders = self.render(asset, cameras, size=size, fov_deg=fov_deg, **options)
        goldens = {view: self.golden_path(view, name) for view in renders}
        if self._update:
            for view, pixels in renders.items():
                if not _same_pixels(goldens[view], pixels):
                    _written.append(write_golden(pixels, goldens[view]))
            return
        failures = self._failures / _safe(name) if name else self._failures
        missing, mismatches = check_renders(renders, goldens, allowed, failures)
        if missing:
            pytest.fail(
                f"no golden for {', '.join(missing)} ({_shown(goldens[missing[0]].parent)}); create it with: "
                f"{self._update_command()}",
                pytrace=False,
            )
        if mismatches:
            lines = [
                f"{len(mismatches)} of {len(renders)} views differ from their goldens "
                f"(tolerance {tolerance if isinstance(tolerance, str) else 'custom'}: {allowed.describe()}):"
            ]
            for mismatch in mismatches:
                figures = "size differs" if mismatch.comparison is None else mismatch.comparison.describe()
                lines.append(f"  {mismatch.view}: {figures}")
                lines.append(f"    golden   {_shown(mismatch.golden)}")
                for image in mismatch.images:
                    lines.append(f"    {image.stem.rsplit('-', 1)[-1]:<8} {_shown(image)}")
            lines.append(f"if the change is intended, update the goldens: {self._update_command()}")
            pytest.fail("\n".join(lines), pytrace=False)

    def _update_command(self) -> str:
        return f"python -m pytest {shlex.quote(self._request.node.nodeid)} --extrutool-update-goldens"

    def _require_reference_renderer(self) -> None:
        from .render.context import renderer_name

        renderer = renderer_name()
        if "llvmpipe" not in renderer:
            reason = f"golden renders are made on llvmpipe; this machine renders with {renderer}"
            if os.environ.get("CI", "").lower() in ("1", "true", "yes"):
                pytest.fail(reason, pytrace=False)
            pytest.skip(reason)


def _same_pixels(path: Path, pixels: Any) -> bool:
    """Whether the golden at ``path`` already holds exactly these pixels (then it stays as it is)."""
    import numpy as np

    from .errors import ExtrutoolError
    from .goldens import read_golden

    if not path.exists():
        return False
    try:
        return bool(np.array_equal(read_golden(path), pixels))
    except ExtrutoolError:
        return False


def _shown(path: Path) -> str:
    try:
        return os.path.relpath(path)
    except ValueError:
        return str(path)


@pytest.fixture
def extrutool_golden(request: pytest.FixtureRequest) -> GoldenRenders:
    """Render glTF assets with named cameras and compare each render with a golden PNG."""
    return GoldenRenders(request)


def pytest_terminal_summary(terminalreporter: Any) -> None:
    if _written:
        terminalreporter.write_sep("-", f"extrutool: wrote {len(_written)} golden renders")
        for path in _written:
            terminalreporter.write_line(f"  {_shown(path)}")
