"""Golden render tests for asset repositories: what the ``extrutool_golden`` pytest fixture does.

    def test_crate_looks_the_same(extrutool_golden):
        extrutool_golden.check("assets/crate.glb", cameras=["front", "three-quarter"])

Each named camera (the asset's own glTF cameras by node name, or a standard view framing the
asset: front, back, left, right, top, bottom, three-quarter) is rendered headless and compared
with ``goldens/<test module>/<test>/<camera>.png`` beside the test file
(:mod:`extrutool.testing.goldens`). A mismatch fails the test naming each view's figures and its actual,
expected, difference and side-by-side images, written under ``--extrutool-failures`` (default
``extrutool-golden-failures/`` in the rootdir). ``--extrutool-update-goldens`` writes the renders
as the new goldens instead. A missing golden fails with the command that creates it.

Goldens are llvmpipe renders (Mesa's software rasteriser, the same on every machine); on any
other renderer, or with no OpenGL at all, the check is skipped with the reason, and fails
instead under CI=true. The pytest entry point is the top-level module ``extrutool_pytest``,
which imports this only when a test asks for the fixture.
"""

from __future__ import annotations

import os
import shlex
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import pytest

from extrutool.core.camera import Camera
from extrutool.core.errors import ExtrutoolError
from extrutool.render.options import RenderOptions
from extrutool.testing.ci import running_in_ci
from extrutool.testing.goldens import (
    TOLERANCES,
    Tolerance,
    check_renders,
    require_flip,
    safe_name,
    tolerance_named,
    write_golden,
)

DEFAULT_GOLDEN_SIZE = (256, 256)
_written: list[Path] = []


def golden_key(node: pytest.Item) -> Path:
    """A test's folder under the goldens: its module, then its class and name with parameters,
    so tests of one name in different modules or classes never share goldens."""
    module, *rest = node.nodeid.split("::")
    return Path(safe_name(Path(module).stem)) / safe_name(".".join(rest) or node.name)


class GoldenRenders:
    """The ``extrutool_golden`` fixture's value: ``check`` renders an asset and compares."""

    def __init__(self, request: pytest.FixtureRequest) -> None:
        config = request.config
        self._request = request
        self._update = bool(config.getoption("--extrutool-update-goldens"))
        key = golden_key(request.node)
        base = config.getini("extrutool_goldens_dir")
        test_file = Path(str(request.node.path))
        if base:  # one folder for the whole repository: the module's folder keeps tests apart
            root = Path(config.rootpath)
            relative = test_file.parent.relative_to(root) if test_file.is_relative_to(root) else Path()
            self._goldens = Path(config.rootpath) / base / relative / key
        else:
            self._goldens = test_file.parent / "goldens" / key
        failures = config.getoption("--extrutool-failures")
        self._failures = (Path(failures) if failures else Path(config.rootpath) / "extrutool-golden-failures") / key
        self.tolerances: dict[str, Tolerance] = dict(TOLERANCES)
        try:
            require_flip()
        except ExtrutoolError as error:
            pytest.fail(str(error), pytrace=False)

    def golden_path(self, view: str, name: str | None = None) -> Path:
        """Where the golden of one view lives."""
        return self._goldens / (f"{safe_name(name)}-{safe_name(view)}.png" if name else f"{safe_name(view)}.png")

    def render(
        self,
        asset: Any,
        cameras: str | Sequence[str] | Mapping[str, Camera] = "three-quarter",
        options: RenderOptions | None = None,
        **overrides: Any,
    ) -> dict[str, Any]:
        """The renders ``check`` compares, by view name (H x W x 4 uint8 each): ``options`` with
        ``overrides`` applied, as ``preview`` takes them. Without ``options``, the renders are
        :data:`DEFAULT_GOLDEN_SIZE`; given options keep their own size."""
        from extrutool.render.preview import as_scene, named_views, preview_views

        chosen = RenderOptions.of(options or RenderOptions(size=DEFAULT_GOLDEN_SIZE), **overrides)
        scene = as_scene(asset)
        views = named_views(scene, cameras, chosen.size[0] / chosen.size[1], fov_deg=chosen.fov_deg)
        return preview_views(scene, views, options=chosen)

    def check(
        self,
        asset: Any,
        cameras: str | Sequence[str] | Mapping[str, Camera] = "three-quarter",
        *,
        name: str | None = None,
        tolerance: str | Tolerance = "default",
        options: RenderOptions | None = None,
        **overrides: Any,
    ) -> None:
        """Render ``asset`` (a .glb/.gltf path, a loaded scene or an asset from ``apply``) from
        each camera and compare with the goldens. ``name`` tells several checks in one test
        apart; ``tolerance`` is one of :attr:`tolerances` by name or a :class:`Tolerance`;
        ``options`` and ``overrides`` are the preview's (:class:`~extrutool.render.options.RenderOptions`:
        ``size``, ``technique``, ``debug``, ``shadows``, ``light``...)."""
        from extrutool.render.context import RenderEnvironmentError, renderer_name

        try:
            allowed = tolerance if isinstance(tolerance, Tolerance) else self.tolerances.get(tolerance)
            allowed = allowed or tolerance_named(tolerance)
            renderer = renderer_name()
            if "llvmpipe" not in renderer:
                self._cannot_compare(f"golden renders are made on llvmpipe; this machine renders with {renderer}")
            renders = self.render(asset, cameras, options, **overrides)
            goldens = {view: self.golden_path(view, name) for view in renders}
            if self._update:
                for view, pixels in renders.items():
                    if not _same_pixels(goldens[view], pixels):
                        _written.append(write_golden(pixels, goldens[view]))
                return
            failures = self._failures / safe_name(name) if name else self._failures
            missing, mismatches = check_renders(renders, goldens, allowed, failures)
        except RenderEnvironmentError as error:
            self._cannot_compare(str(error))
        except ExtrutoolError as error:  # a bad asset, camera name or golden file: one clear line
            pytest.fail(f"extrutool golden check: {error}", pytrace=False)
        if missing:
            pytest.fail(
                f"no golden for {', '.join(missing)} ({_shown(goldens[missing[0]].parent)}); create it with: "
                f"{self._update_command()}",
                pytrace=False,
            )
        if mismatches:
            label = tolerance if isinstance(tolerance, str) else "custom"
            lines = [
                f"{len(mismatches)} of {len(renders)} views differ from their goldens "
                f"(tolerance {label}: {allowed.describe()}):"
            ]
            for mismatch in mismatches:
                lines.append(f"  {mismatch.view}: {mismatch.describe()}")
                lines.append(f"    golden   {_shown(mismatch.golden)}")
                for image in mismatch.images:
                    lines.append(f"    {image.stem.rsplit('-', 1)[-1]:<8} {_shown(image)}")
            lines.append(f"if the change is intended, update the goldens: {self._update_command()}")
            pytest.fail("\n".join(lines), pytrace=False)

    def _cannot_compare(self, reason: str) -> None:
        if running_in_ci():
            pytest.fail(reason, pytrace=False)
        pytest.skip(reason)

    def _update_command(self) -> str:
        """The command that rewrites this test's goldens, runnable from the current folder."""
        module, *rest = self._request.node.nodeid.split("::")
        path = _shown(Path(self._request.config.rootpath) / module)
        return f"python -m pytest {shlex.quote('::'.join([path, *rest]))} --extrutool-update-goldens"


def _same_pixels(path: Path, pixels: Any) -> bool:
    """Whether the golden at ``path`` already holds exactly these pixels (then it stays as it is)."""
    import numpy as np

    from extrutool.testing.goldens import read_golden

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


def report_written(terminalreporter: Any) -> None:
    """The goldens ``--extrutool-update-goldens`` wrote, at the end of the run."""
    if _written:
        terminalreporter.write_sep("-", f"extrutool: wrote {len(_written)} golden renders")
        for path in _written:
            terminalreporter.write_line(f"  {_shown(path)}")
