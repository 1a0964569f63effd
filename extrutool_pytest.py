"""pytest entry point (``pytest11``) for extrutool's golden render tests.

It imports nothing of extrutool until a test asks for the ``extrutool_golden`` fixture, so a
test suite that never uses it pays nothing for it (rendering brings numpy, OpenImageIO and
moderngl) and cannot be broken by it. The fixture's work is
:class:`extrutool.testing.pytest_plugin.GoldenRenders`; what is here needs only the standard
library: the options, where goldens and failure images live, clearing the failure images of
earlier runs, and the end-of-run summaries.

A check tells this module what it did through its test's ``user_properties`` (the goldens it
looked at, wrote or kept), which pytest-xdist carries from its workers to the controller in
each test report, so the summaries are the same with ``-n``.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import pytest

UPDATE_OPTION = "--extrutool-update-goldens"
#: ``user_properties`` keys a check records, read back from the reports.
CHECKED, WRITTEN, KEPT = "extrutool_golden_checked", "extrutool_golden_written", "extrutool_golden_kept"
TIMED = "extrutool_golden_timed"  # a check that rendered: its time and its process's render counters
DEFAULT_FAILURES = "extrutool-golden-failures"
#: The images a mismatch leaves (``<view>-actual.png``...): the only files a new session clears.
FAILURE_IMAGE_SUFFIXES = ("-actual.png", "-expected.png", "-diff.png", "-compare.png")


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("extrutool", "extrutool golden renders")
    # Two spellings of one option rather than an optional value: with an optional value,
    # "--extrutool-update-goldens tests/" would take the folder as the value.
    group.addoption(
        UPDATE_OPTION,
        action="store_const",
        const="failing",
        dest="extrutool_update_goldens",
        default=None,
        help="write the renders that fail their tolerance (and missing goldens) as the new golden PNGs",
    )
    group.addoption(
        f"{UPDATE_OPTION}=all",
        action="store_const",
        const="all",
        dest="extrutool_update_goldens",
        help="rewrite every golden the run checks, within tolerance or not",
    )
    group.addoption(
        "--extrutool-failures",
        default=None,
        metavar="DIR",
        help="where mismatching renders are written, relative to the invocation folder "
        f"(default: {DEFAULT_FAILURES}/ in the rootdir); a new run clears the images earlier runs left there",
    )
    group.addoption(
        "--extrutool-orphans",
        action="store_true",
        default=False,
        help="list the golden PNGs no test of this run checked (meaningful on a run of the whole suite)",
    )
    parser.addini(
        "extrutool_goldens_dir",
        "folder of golden renders, relative to the rootdir (default: goldens/ beside each test file)",
        default="",
    )


@pytest.fixture
def extrutool_golden(request: pytest.FixtureRequest) -> Any:
    """Render glTF assets with named cameras and compare each render with a golden PNG."""
    from extrutool.testing.pytest_plugin import GoldenRenders

    return GoldenRenders(request)


def invocation_dir(config: pytest.Config) -> Path:
    """The folder pytest was started in: what every path the plugin prints or takes is relative
    to, whatever a test does with its working directory."""
    return Path(config.invocation_params.dir)


def shown(config: pytest.Config, path: Path) -> str:
    """``path`` as the person who started pytest would type it there."""
    try:
        return os.path.relpath(path, invocation_dir(config))
    except ValueError:  # another drive (Windows)
        return str(path)


def failures_root(config: pytest.Config) -> Path:
    """Where mismatch images go: ``--extrutool-failures`` (from the invocation folder), or
    ``extrutool-golden-failures/`` in the rootdir."""
    chosen = config.getoption("--extrutool-failures")
    return invocation_dir(config) / chosen if chosen else Path(config.rootpath) / DEFAULT_FAILURES


def goldens_root(config: pytest.Config, test_file: Path) -> Path:
    """The folder a test file's goldens are under: ``goldens/`` beside it, or with the
    ``extrutool_goldens_dir`` ini option that folder of the rootdir, by the test file's folder."""
    base = config.getini("extrutool_goldens_dir")
    if not base:
        return test_file.parent / "goldens"
    root = Path(config.rootpath)
    relative = test_file.parent.relative_to(root) if test_file.parent.is_relative_to(root) else Path()
    return root / base / relative


def _is_worker(config: pytest.Config) -> bool:
    return hasattr(config, "workerinput")  # pytest-xdist sets it on its workers' configs


def pytest_configure(config: pytest.Config) -> None:
    config.pluginmanager.register(_Run(config), "extrutool-golden-run")


def clear_failure_images(folder: Path) -> None:
    """Remove the plugin's images under ``folder`` (and the folders that leaves empty): files
    named as a mismatch names them, where it puts them (``<module>/<test>/[<name>/]``), and
    nothing else, wherever ``--extrutool-failures`` points."""
    if not folder.is_dir():
        return
    emptied: set[Path] = set()
    for path in sorted([*folder.glob("*/*/*.png"), *folder.glob("*/*/*/*.png")]):
        if path.name.endswith(FAILURE_IMAGE_SUFFIXES) and path.is_file() and not path.is_symlink():
            path.unlink()
            emptied.update(parent for parent in path.parents if folder in parent.parents)
    # Only the folders its images were in: a user's empty folders there (or a .git's) stay.
    for directory in sorted(emptied, key=lambda p: len(p.parts), reverse=True):
        if not any(directory.iterdir()):
            directory.rmdir()


class _Run:
    """What the checks of this run did, as the reports tell it (in xdist's controller, the
    workers' reports), and the summaries made of it."""

    def __init__(self, config: pytest.Config) -> None:
        self.config = config
        self.checked: set[str] = set()
        self.written: list[dict[str, str]] = []
        self.kept: list[dict[str, str]] = []
        self.timed: list[dict[str, Any]] = []
        self.test_files: set[Path] = set()

    def pytest_sessionstart(self) -> None:
        """Clear the failure images earlier runs left, so that what is there after a run is
        this run's. Once per run: xdist's workers start after this, and leave it alone."""
        if not _is_worker(self.config):
            clear_failure_images(failures_root(self.config))

    def pytest_runtest_logreport(self, report: pytest.TestReport) -> None:
        if report.when != "teardown":  # every phase's report carries the properties so far: read them once
            return
        self.test_files.add(Path(report.nodeid.split("::")[0]))
        for key, value in report.user_properties:
            if key == CHECKED:
                self.checked.update(value)
            elif key == WRITTEN:
                self.written.append(value)
            elif key == KEPT:
                self.kept.append(value)
            elif key == TIMED:
                self.timed.append(value)

    def pytest_terminal_summary(self, terminalreporter: Any) -> None:
        config = self.config
        if _is_worker(config):
            return
        if self.timed:  # first: the sections below run to the end of the summary
            terminalreporter.write_line(warm_renderer_summary(self.timed))
        if config.getoption("extrutool_update_goldens") and (self.written or self.kept):
            terminalreporter.write_sep(
                "-", f"extrutool: wrote {_renders(len(self.written))}, kept {len(self.kept)} within tolerance"
            )
            for entry in sorted(self.written, key=lambda e: e["path"]):
                terminalreporter.write_line(f"  {shown(config, Path(entry['path']))}: {entry['figures']}")
        if config.getoption("--extrutool-orphans"):
            _report_orphans(terminalreporter, config, self)


def warm_renderer_summary(timed: list[dict[str, Any]]) -> str:
    """The run's golden checks in one line: how many, the GL set-up they paid for (each
    process's counters as its last check saw them, summed over processes), and the time per
    check, the first of each process (which creates the context) apart."""
    last: dict[int, dict[str, int]] = {}
    for entry in sorted(timed, key=lambda e: e["order"]):
        last[entry["process"]] = entry["counters"]
    totals = {key: sum(counters.get(key, 0) for counters in last.values()) for key in _SUMMED_COUNTERS}
    first = [entry["ms"] for entry in timed if entry["order"] == 1]
    rest = [entry["ms"] for entry in timed if entry["order"] != 1]
    processes = f" in {len(last)} processes" if len(last) > 1 else ""
    line = (
        f"extrutool: {_plural(len(timed), 'golden check')}{processes}, "
        f"{_plural(totals['contexts_created'], 'GL context')}, "
        f"{_plural(totals['programs_compiled'], 'program')} compiled, "
        f"{_plural(totals['framebuffers_created'], 'render target')} created"
    )
    starts = f"first {_mean_ms(first)}" if len(first) == 1 else f"first of each process {_mean_ms(first)} on average"
    if rest:
        return f"{line}; {_mean_ms(rest)} per check after the first ({starts})"
    return f"{line}; {starts}"


_SUMMED_COUNTERS = ("contexts_created", "programs_compiled", "framebuffers_created")


def _plural(count: int, noun: str) -> str:
    return f"{count} {noun}{'' if count == 1 else 's'}"


def _mean_ms(values: list[float]) -> str:
    return f"{sum(values) / len(values):.0f} ms" if values else "no time"


def _report_orphans(terminalreporter: Any, config: pytest.Config, run: _Run) -> None:
    roots = _golden_roots(config, (Path(config.rootpath) / path for path in run.test_files))
    checked = {Path(path).resolve() for path in run.checked}
    orphans = sorted(
        path for root in roots if root.is_dir() for path in root.rglob("*.png") if path.resolve() not in checked
    )
    terminalreporter.write_sep(
        "-",
        f"extrutool: {_renders(len(orphans))} no test of this run checked "
        "(meaningful on a run of the whole suite; a test that stopped before its check counts too)",
    )
    for path in orphans:
        terminalreporter.write_line(f"  {shown(config, path)}")


def _golden_roots(config: pytest.Config, test_files: Iterable[Path]) -> set[Path]:
    if config.getini("extrutool_goldens_dir"):
        return {Path(config.rootpath) / config.getini("extrutool_goldens_dir")}
    return {goldens_root(config, path) for path in test_files}


def _renders(count: int) -> str:
    return f"{count} golden render{'' if count == 1 else 's'}"
