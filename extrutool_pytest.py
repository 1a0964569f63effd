"""pytest entry point (``pytest11``) for extrutool's golden render tests.

It imports nothing of extrutool until a test asks for the ``extrutool_golden`` fixture, so a
test suite that never uses it pays nothing for it (rendering brings numpy, OpenImageIO and
moderngl) and cannot be broken by it. The fixture's work is
:class:`extrutool.testing.pytest_plugin.GoldenRenders`.
"""

from __future__ import annotations

import sys
from typing import Any

import pytest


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


@pytest.fixture
def extrutool_golden(request: pytest.FixtureRequest) -> Any:
    """Render glTF assets with named cameras and compare each render with a golden PNG."""
    from extrutool.testing.pytest_plugin import GoldenRenders

    return GoldenRenders(request)


def pytest_terminal_summary(terminalreporter: Any) -> None:
    plugin = sys.modules.get("extrutool.testing.pytest_plugin")  # only if a test used the fixture
    if plugin is not None:
        plugin.report_written(terminalreporter)
