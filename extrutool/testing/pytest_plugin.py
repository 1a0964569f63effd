"""Golden render tests for asset repositories: what the ``extrutool_golden`` pytest fixture does.

    def test_crate_looks_the_same(extrutool_golden):
        extrutool_golden.check("assets/crate.glb", cameras=["front", "three-quarter"])

Each named camera (the asset's own glTF cameras by node name, or a standard view framing the
asset: front, back, left, right, top, bottom, three-quarter) is rendered headless and compared
with ``goldens/<test module>/<test>/<camera>.png`` beside the test file
(:mod:`extrutool.testing.goldens`). A golden records the camera it was rendered with, and a
standard view reuses it while the golden exists, so an asset that moved or grew shows as a
difference instead of being framed anew. A mismatch fails the test naming each view's figures
and its actual, expected, difference and side-by-side images, written under
``--extrutool-failures`` (default ``extrutool-golden-failures/`` in the rootdir).
``--extrutool-update-goldens`` rewrites the goldens that fail their tolerance (framing the
asset anew) and keeps the others; ``--extrutool-update-goldens=all`` rewrites every one. A
missing golden fails with the command that creates it; a golden or render that shows nothing
fails, and is never written.

Every path the plugin prints, and the update command, is relative to the folder pytest was
started in, whatever the test does with its working directory.

The renderer stays warm for the whole session: one GL context per process, created by the
first check, each shader program compiled once and render targets reused by size
(:mod:`extrutool.render.renderer`), so only the first check of a process pays the start-up.
Each check records its time and the process's render counters, and the end of the run prints
them in one line (with pytest-xdist, every worker's, summed on the controller).

Goldens are llvmpipe renders (Mesa's software rasteriser, the same on every machine); on any
other renderer, or with no OpenGL at all, the check is skipped with the reason, and fails
instead under CI=true. The pytest entry point is the top-level module ``extrutool_pytest``,
which imports this only when a test asks for the fixture.
"""

from __future__ import annotations

import itertools
import os
import shlex
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from extrutool.core.camera import STANDARD_VIEWS, Camera
from extrutool.core.errors import ExtrutoolError, InputError
from extrutool.render.options import RenderOptions
from extrutool.testing.ci import running_in_ci
from extrutool.testing.goldens import (
    MIN_COVERAGE,
    TOLERANCES,
    CameraRecord,
    Golden,
    Tolerance,
    change,
    check_renders,
    compare,
    coverage,
    read_golden_file,
    require_flip,
    safe_name,
    tolerance_named,
    write_golden,
)
from extrutool_pytest import CHECKED, KEPT, TIMED, UPDATE_OPTION, WRITTEN, failures_root, goldens_root, shown

DEFAULT_GOLDEN_SIZE = (256, 256)


def golden_key(node: pytest.Item) -> Path:
    """A test's folder under the goldens: its module, then its class and name with parameters,
    so tests of one name in different modules or classes never share goldens."""
    module, *rest = node.nodeid.split("::")
    return Path(safe_name(Path(module).stem)) / safe_name(".".join(rest) or node.name)


def _view_names(cameras: str | Sequence[str] | Mapping[str, Camera]) -> list[str]:
    if isinstance(cameras, str):
        return [cameras]
    return list(cameras.keys() if isinstance(cameras, Mapping) else cameras)


@dataclass(frozen=True)
class _Views:
    """One check's renders and where they came from."""

    scene: Any  # the loaded asset (extrutool.render's Scene)
    options: RenderOptions
    paths: dict[str, Path]  # the golden of each view
    stored: dict[str, Golden | None]  # each golden as read (None: there is none yet)
    framed: dict[str, Camera]  # each view's camera as a new golden would have it
    used: dict[str, Camera]  # the camera each render was made with: a golden's own, for standard views
    standard: frozenset[str]  # the views framing the asset (the others' cameras are given)
    renders: dict[str, np.ndarray]

    def record(self, view: str, camera: Camera | None = None) -> CameraRecord:
        return CameraRecord(camera or self.used[view], self.options.size)


class GoldenRenders:
    """The ``extrutool_golden`` fixture's value: ``check`` renders an asset and compares."""

    def __init__(self, request: pytest.FixtureRequest) -> None:
        config = request.config
        self._request = request
        self._config = config
        self._update: str | None = config.getoption("extrutool_update_goldens")
        key = golden_key(request.node)
        self._goldens = goldens_root(config, Path(str(request.node.path))) / key
        self._failures = failures_root(config) / key
        self.tolerances: dict[str, Tolerance] = dict(TOLERANCES)
        problem = None
        try:
            require_flip()
        except ExtrutoolError as error:
            problem = str(error)
        if problem:  # outside the except block: the message is printed once, not as a chain
            pytest.fail(problem, pytrace=False)

    def golden_path(self, view: str, name: str | None = None) -> Path:
        """Where the golden of one view lives."""
        return self._goldens / (f"{safe_name(name)}-{safe_name(view)}.png" if name else f"{safe_name(view)}.png")

    def render(
        self,
        asset: Any,
        cameras: str | Sequence[str] | Mapping[str, Camera] = "three-quarter",
        options: RenderOptions | None = None,
        *,
        name: str | None = None,
        **overrides: Any,
    ) -> dict[str, Any]:
        """The renders ``check`` compares, by view name (H x W x 4 uint8 each): ``options`` with
        ``overrides`` applied, as ``preview`` takes them, and a standard view from the camera
        its golden records (``name`` as ``check`` takes it). Without ``options``, the renders
        are :data:`DEFAULT_GOLDEN_SIZE`; given options keep their own size."""
        return self._views(asset, cameras, options, name, overrides).renders

    def _views(
        self,
        asset: Any,
        cameras: str | Sequence[str] | Mapping[str, Camera],
        options: RenderOptions | None,
        name: str | None,
        overrides: Mapping[str, Any],
    ) -> _Views:
        from extrutool.render.preview import as_scene, named_views, preview_views

        chosen = RenderOptions.of(options or RenderOptions(size=DEFAULT_GOLDEN_SIZE), **overrides)
        scene = as_scene(asset)
        framed = named_views(scene, cameras, chosen.size[0] / chosen.size[1], fov_deg=chosen.fov_deg)
        paths = {view: self.golden_path(view, name) for view in framed}
        stored = {view: self._stored(path) for view, path in paths.items()}
        standard = frozenset(
            view
            for view in framed
            if not isinstance(cameras, Mapping) and view in STANDARD_VIEWS and view not in scene.cameras
        )
        used = dict(framed)
        for view in standard:
            record = stored[view].record if stored[view] else None
            # A record made at another size or field of view is not this view's camera: framed
            # anew, the render differs from the golden, as it should.
            if record and record.size == chosen.size and record.camera.fov_deg == chosen.fov_deg:
                used[view] = record.camera
        renders = preview_views(scene, used, options=chosen)
        return _Views(scene, chosen, paths, stored, framed, used, standard, renders)

    def _stored(self, path: Path) -> Golden | None:
        """The golden at ``path``, None if there is none; an unreadable one is refused, except
        by an update, which replaces it."""
        if not path.exists():
            return None
        try:
            return read_golden_file(path)
        except InputError:
            if self._update:
                return None
            raise

    def check(
        self,
        asset: Any,
        cameras: str | Sequence[str] | Mapping[str, Camera] = "three-quarter",
        *,
        name: str | None = None,
        tolerance: str | Tolerance = "default",
        min_coverage: float = MIN_COVERAGE,
        options: RenderOptions | None = None,
        **overrides: Any,
    ) -> None:
        """Render ``asset`` (a .glb/.gltf path, a loaded scene or an asset from ``apply``) from
        each camera and compare with the goldens. ``name`` tells several checks in one test
        apart; ``tolerance`` is one of :attr:`tolerances` by name or a :class:`Tolerance`;
        ``min_coverage`` the share of pixels a golden must cover; ``options`` and ``overrides``
        are the preview's (:class:`~extrutool.render.options.RenderOptions`: ``size``,
        ``technique``, ``debug``, ``shadows``, ``light``...). A relative ``asset`` path is
        opened from the working directory, as Python opens files."""
        from extrutool.render.context import RenderEnvironmentError, render_counters, renderer_name

        node = self._request.node
        started = time.perf_counter()
        problem = cannot_compare = None
        try:
            node.user_properties.append((CHECKED, [str(self.golden_path(v, name)) for v in _view_names(cameras)]))
            allowed = tolerance if isinstance(tolerance, Tolerance) else self.tolerances.get(tolerance)
            allowed = allowed or tolerance_named(tolerance)
            renderer = renderer_name()
            if "llvmpipe" not in renderer:
                cannot_compare = f"golden renders are made on llvmpipe; this machine renders with {renderer}"
            else:
                views = self._views(asset, cameras, options, name, overrides)
                if self._update:
                    problem = self._write_goldens(views, allowed, min_coverage)
                else:
                    problem = self._compare(views, tolerance, allowed, name, min_coverage)
                node.user_properties.append((TIMED, _timing(started, render_counters().as_dict())))
        except RenderEnvironmentError as error:
            cannot_compare = str(error)
        except ExtrutoolError as error:  # a bad asset, camera name or golden file: one clear line
            problem = f"extrutool golden check: {error}"
        # The outcomes are raised here, outside the except blocks: raised inside one, pytest
        # would print the caught error too ("During handling of the above exception...").
        if cannot_compare:
            if running_in_ci():
                pytest.fail(f"{cannot_compare} (CI is set: a golden check that cannot run fails)", pytrace=False)
            pytest.skip(cannot_compare)
        if problem:
            pytest.fail(problem, pytrace=False)

    def _compare(
        self, views: _Views, tolerance: str | Tolerance, allowed: Tolerance, name: str | None, min_coverage: float
    ) -> str | None:
        """The failure message of a check, or None when every view matches its golden."""
        failures = self._failures / safe_name(name) if name else self._failures
        verdicts = check_renders(views.renders, views.paths, allowed, failures, views.stored, min_coverage)
        lines = []
        for view, share in verdicts.blank:
            lines.append(
                f"the golden of {view} shows nothing (it covers {share:.2%} of its pixels, less than "
                f"{min_coverage:.2%}): {self._shown(views.paths[view])}; fix the asset or the camera, "
                f"then update it: {self._update_command()}"
            )
        if verdicts.missing:
            missing = verdicts.missing
            blank = [view for view in missing if coverage(views.renders[view]) < min_coverage]
            message = f"no golden for {', '.join(missing)} ({self._shown(views.paths[missing[0]].parent)}); "
            if blank:
                message += (
                    f"the render of {', '.join(blank)} shows nothing (less than {min_coverage:.2%} of its pixels "
                    "covered), so no golden would be written: fix the asset or the camera first"
                )
            else:
                message += f"create it with: {self._update_command()}"
            lines.append(message)
        if verdicts.mismatches:
            label = tolerance if isinstance(tolerance, str) else "custom"
            lines.append(
                f"{len(verdicts.mismatches)} of {len(views.renders)} views differ from their goldens "
                f"(tolerance {label}: {allowed.describe()}):"
            )
            for mismatch in verdicts.mismatches:
                own = (
                    " (from the camera the golden records)"
                    if views.used[mismatch.view] != views.framed[mismatch.view]
                    else ""
                )
                lines.append(f"  {mismatch.view}: {mismatch.describe()}{own}")
                lines.append(f"    golden   {self._shown(mismatch.golden)}")
                for image in mismatch.images:
                    lines.append(f"    {image.stem.rsplit('-', 1)[-1]:<8} {self._shown(image)}")
            lines.append(f"if the change is intended, update the goldens: {self._update_command()}")
        return "\n".join(lines) or None

    def _write_goldens(self, views: _Views, allowed: Tolerance, min_coverage: float) -> str | None:
        """Update: write the goldens that are missing, fail ``allowed`` or show nothing (all of
        them with ``=all``), framed anew; keep the others. Returns the failure message for
        renders that show nothing (never written)."""
        from extrutool.render.preview import preview_views

        properties = self._request.node.user_properties
        rewrite = []
        for view, golden in views.stored.items():
            if (
                golden is None
                or self._update == "all"
                or not _passes(golden, views.renders[view], allowed, min_coverage)
            ):
                rewrite.append(view)
                continue
            entry = {"path": str(views.paths[view]), "figures": "within tolerance, kept"}
            if golden.record is None and view in views.standard:
                # An older golden without its camera: the same pixels, now with the camera that
                # just matched them, so that the next check holds the asset to it.
                write_golden(golden.pixels, views.paths[view], views.record(view))
                entry["figures"] = "within tolerance, pixels kept, camera recorded"
                properties.append((WRITTEN, entry))
            else:
                properties.append((KEPT, entry))
        reframed = [view for view in rewrite if views.used[view] != views.framed[view]]
        fresh = dict(views.renders)
        if reframed:
            fresh.update(preview_views(views.scene, {v: views.framed[v] for v in reframed}, options=views.options))
        blank = []
        for view in rewrite:
            pixels, golden = fresh[view], views.stored[view]
            if coverage(pixels) < min_coverage:
                blank.append(view)
                continue
            write_golden(pixels, views.paths[view], views.record(view, views.framed[view]))
            figures = (
                f"new, coverage {coverage(pixels):.1%}" if golden is None else change(golden.pixels, pixels).describe()
            )
            properties.append((WRITTEN, {"path": str(views.paths[view]), "figures": figures}))
        if not blank:
            return None
        return (
            f"the render of {', '.join(blank)} shows nothing (less than {min_coverage:.2%} of its pixels covered): "
            f"not written as a golden ({self._shown(views.paths[blank[0]].parent)}); fix the asset or the camera"
        )

    def _shown(self, path: Path) -> str:
        return shown(self._config, path)

    def _update_command(self) -> str:
        """The command that rewrites this test's goldens, run from the folder pytest was started in."""
        module, *rest = self._request.node.nodeid.split("::")
        path = self._shown(Path(self._config.rootpath) / module)
        return f"python -m pytest {shlex.quote('::'.join([path, *rest]))} {UPDATE_OPTION}"


def _timing(started: float, counters: dict[str, int]) -> dict[str, Any]:
    """What one check tells the summary: its time, and its process's render counters so far
    (the process by id: xdist's workers report to one controller) and which of its checks it
    was (the first pays the start-up)."""
    return {
        "ms": (time.perf_counter() - started) * 1000.0,
        "process": os.getpid(),
        "order": next(_check_numbers),
        "counters": counters,
    }


_check_numbers = itertools.count(1)  # this process's checks, in the order they rendered


def _passes(golden: Golden, render: np.ndarray, allowed: Tolerance, min_coverage: float) -> bool:
    if golden.pixels.shape != render.shape or coverage(golden.pixels) < min_coverage:
        return False
    return compare(golden.pixels, render).passes(allowed)
