"""When a test run is a CI run: one rule for the golden plugin and for the project's own suite
(a missing renderer or validator is a skip on a workstation and a failure in CI). Importing it
loads nothing: the suite's conftest reads it before anything else is imported."""

from __future__ import annotations

import os


def running_in_ci() -> bool:
    """Whether ``CI`` says this is a CI run (as CI services set it: ``true``, ``1``, ``on``, ...;
    empty, ``0``, ``false``, ``no`` and ``off`` say it is not)."""
    return os.environ.get("CI", "").strip().lower() not in ("", "0", "false", "no", "off")
