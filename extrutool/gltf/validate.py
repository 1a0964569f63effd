"""``extrutool validate``: the Khronos glTF-Validator and extrutool's own schema, on one asset.

The Khronos validator is the npm package ``gltf-validator`` run by node; it is looked up in
``EXTRUTOOL_NODE_MODULES``, then in a ``node_modules`` folder above this package (a source
checkout after ``npm ci``); never in the working directory, whose code may not be trusted.
Nothing is downloaded. The schema check reads the asset as the preview does: every material's
``extras.extrutool`` validated field by field, every accessor bounds-checked. It runs while node
does, and this module imports what it needs (numpy, pygltflib, OpenImageIO) only once node has
started, so ``extrutool validate`` takes little longer than the validator by itself.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import warnings
from dataclasses import dataclass, field
from pathlib import Path

from extrutool.core import limits
from extrutool.core.errors import ExtrutoolError, InputError, UsageError
from extrutool.core.fileio import GLTF_FILE_SUFFIXES, readable_file

VALIDATOR_PACKAGE = "gltf-validator"
_SCRIPT = Path(__file__).with_name("gltf_validator.cjs")
_TIMEOUT_S = 120.0


class ValidatorUnavailable(ExtrutoolError):
    """node or the gltf-validator package is missing (a set-up problem, not bad input)."""

    exit_status = 1


@dataclass(frozen=True)
class ValidationReport:
    """What the Khronos validator found (errors, warnings, infos, hints, their messages) and
    what extrutool's own reading of the asset found."""

    path: Path
    errors: int
    warnings: int
    infos: int
    hints: int
    messages: list[dict] = field(default_factory=list)
    extrusion_materials: int = 0
    schema_problem: str | None = None

    @property
    def ok(self) -> bool:
        """No errors, no warnings, and extrutool reads the asset."""
        return self.errors == 0 and self.warnings == 0 and self.schema_problem is None


def find_node_modules(*packages: str) -> Path | None:
    """The first ``node_modules`` folder that holds every one of the npm ``packages`` (scoped
    names such as ``@gltf-transform/cli`` too; none given: gltf-validator), or None."""
    wanted = packages or (VALIDATOR_PACKAGE,)
    candidates = []
    if os.environ.get("EXTRUTOOL_NODE_MODULES"):
        candidates.append(Path(os.environ["EXTRUTOOL_NODE_MODULES"]))
    # Never the working directory's: validating an asset inside an untrusted folder must not run
    # that folder's JavaScript. Above the package is a source checkout after 'npm ci'.
    here = Path(__file__).resolve().parent
    candidates += [folder / "node_modules" for folder in here.parents]
    return next(
        (folder for folder in candidates if all((folder / name / "package.json").is_file() for name in wanted)), None
    )


def validator_invocation(files: list[Path]) -> tuple[list[str], dict[str, str]]:
    """The node command line and environment that validate ``files`` (``bench startup`` times
    the validator by itself through this too, so its baseline is exactly what ``validate`` runs)."""
    node = shutil.which("node")
    modules = find_node_modules()
    if node is None or modules is None:
        raise ValidatorUnavailable(
            "the Khronos glTF-Validator needs node and the npm package gltf-validator "
            "(run 'npm ci' in a source checkout, or 'npm install gltf-validator' here, "
            "or set EXTRUTOOL_NODE_MODULES)"
        )
    env = {**os.environ, "NODE_PATH": str(modules), "EXTRUTOOL_MAX_FILE_BYTES": str(limits.current().file_bytes)}
    return [node, str(_SCRIPT), *map(str, files)], env


def khronos_reports(paths: list[str | os.PathLike[str]]) -> list[dict]:
    """The Khronos glTF-Validator's JSON report on each of ``paths`` (one node process)."""
    files = [readable_file(path) for path in paths]
    if not files:
        return []
    process = _start_validator(files)
    try:
        return _validator_reports(process, files)
    finally:
        _stop(process)


def _start_validator(files: list[Path]) -> subprocess.Popen[str]:
    command, env = validator_invocation(files)
    return subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)


def _validator_reports(process: subprocess.Popen[str], files: list[Path]) -> list[dict]:
    """The reports of a validator started by :func:`_start_validator` on ``files``, once it ends."""
    try:
        stdout, stderr = process.communicate(timeout=_TIMEOUT_S + 5.0 * len(files))
    except subprocess.TimeoutExpired:
        raise InputError(f"the glTF-Validator did not finish within {_TIMEOUT_S:g} s", files[0]) from None
    reports = [json.loads(line) for line in stdout.splitlines() if line.strip()]
    if process.returncode != 0 or len(reports) != len(files):
        failed = files[min(len(reports), len(files) - 1)]
        detail = f"{_node_status(process.returncode)}: {node_error_line(stderr)}"
        raise InputError(f"the glTF-Validator could not read the file ({detail[:240]})", failed)
    return reports


def _node_status(returncode: int | None) -> str:
    if returncode is not None and returncode < 0:
        return f"node was killed by signal {-returncode}"
    return f"node exited with status {returncode}"


#: Lines of an uncaught exception's report that are not the error: node's version at the end,
#: its hint, the caret under the throwing line, and the stack.
_NODE_NOISE = re.compile(r"^(Node\.js v|\(Use `node|\^+$|at |node:internal|Thrown at:|Emitted )")


def node_error_line(stderr: str) -> str:
    """The line of node's report of an uncaught exception or a crash that says what it was:
    ``TypeError: ...`` or ``FATAL ERROR: ...`` (out of memory) where there is one, else the
    thrown value (node prints it under the throwing line of code and a caret), else the last
    line that is not node's version or hint."""
    lines = [line.rstrip() for line in stderr.splitlines() if line.strip()]
    named = [line.strip() for line in lines if _ERROR_NAME.match(line.strip()) or "FATAL ERROR" in line]
    if named:
        return named[0]
    for at, line in enumerate(lines[:-1]):
        if line.strip() and set(line.strip()) == {"^"}:  # node prints the thrown value after the caret
            after = next((later.strip() for later in lines[at + 1 :] if not _NODE_NOISE.match(later.strip())), None)
            if after:
                return after
    meaningful = [line.strip() for line in lines if not _NODE_NOISE.match(line.strip())]
    return meaningful[-1] if meaningful else "no error message"


_ERROR_NAME = re.compile(r"^(Uncaught )?[A-Z]\w*(Error|Exception)\b.*")


def _stop(process: subprocess.Popen[str]) -> None:
    """Kill the validator if it still runs (a timeout, or an error while it ran) and reap it."""
    if process.returncode is None:
        process.kill()
        process.communicate()


def khronos_report(path: str | os.PathLike[str]) -> dict:
    """The Khronos glTF-Validator's JSON report on ``path``."""
    return khronos_reports([path])[0]


def validate(path: str | os.PathLike[str]) -> ValidationReport:
    """Both checks on one asset. Raises :class:`ValidatorUnavailable` when the validator cannot
    run, and :class:`InputError` when the validator cannot read the file (or does not finish) or
    extrutool cannot read it as glTF at all; every other finding is in the report."""
    p = readable_file(path)
    if p.suffix.lower() not in GLTF_FILE_SUFFIXES:  # as preview says it: a usage error, status 2
        raise UsageError("validate checks glTF: give a .glb or .gltf file (make one with 'extrutool apply')", p)
    # node first: extrutool's own check, and importing what it needs, then run while node does.
    process = _start_validator([p])
    try:
        try:
            extruded, problem, unreadable = *schema_check(p), None
        except InputError as error:
            extruded, problem, unreadable = 0, None, error  # raised after the validator's verdict, which comes first
        try:
            issues = _validator_reports(process, [p])[0]["issues"]
        except InputError:
            if unreadable is not None:  # extrutool's own reading says what is wrong more plainly
                raise unreadable from None
            raise
    finally:
        _stop(process)
    if unreadable is not None:
        raise unreadable
    return ValidationReport(
        p,
        issues["numErrors"],
        issues["numWarnings"],
        issues["numInfos"],
        issues["numHints"],
        issues["messages"],
        extruded,
        problem,
    )


def schema_check(path: Path) -> tuple[int, str | None]:
    """extrutool's half of :func:`validate`: the number of extruded primitives, and what is wrong
    with the asset for extrutool (None when nothing is): required extensions the readers cannot
    read, and on an asset with extrutool materials or compressed geometry whatever the preview
    would refuse or would only read by repairing it (a map link whose index went stale). Raises :class:`InputError`
    only when the file cannot be read as glTF at all."""
    from extrutool.gltf.checks import unsupported_extensions_problem
    from extrutool.gltf.compression import uses_compression
    from extrutool.gltf.constants import CARRIED_REQUIRED_EXTENSIONS
    from extrutool.gltf.extras import EXTRAS_KEY
    from extrutool.gltf.reader import read_gltf_file

    gltf, _ = read_gltf_file(path)
    problem = unsupported_extensions_problem(gltf)
    if problem:
        if unsupported_extensions_problem(gltf, CARRIED_REQUIRED_EXTENSIONS):
            return 0, f"{problem}; preview, apply and unwrap refuse it"
        return 0, f"{problem}; preview refuses it (apply and unwrap carry its images through)"
    extruded = any(isinstance(m.extras, dict) and EXTRAS_KEY in m.extras for m in gltf.materials or [])
    if not extruded and not uses_compression(gltf):
        return 0, None  # a plain asset: nothing of ours to check, and its geometry the validator's
    from extrutool.gltf.identity import MapLinkWarning
    from extrutool.gltf.scene import load_scene  # numpy, pygltflib, OpenImageIO: after node started

    with warnings.catch_warnings():
        # A link the preview repairs is still broken: the asset should be fixed, not shipped.
        warnings.simplefilter("error", MapLinkWarning)
        try:
            return sum(primitive.extrusion is not None for primitive in load_scene(path).primitives), None
        except InputError as error:
            return 0, error.message
        except MapLinkWarning as warning:
            return 0, str(warning).removeprefix(f"{path}: ")
