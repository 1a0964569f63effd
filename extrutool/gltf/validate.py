"""``extrutool validate``: the Khronos glTF-Validator and extrutool's own schema, on one asset.

The Khronos validator is the npm package ``gltf-validator`` run by node; it is looked up in
``EXTRUTOOL_NODE_MODULES``, then in a ``node_modules`` folder above this package (a source
checkout after ``npm ci``); never in the working directory, whose code may not be trusted.
Nothing is downloaded. The schema check reads the asset as the preview does: every material's
``extras.extrutool`` validated field by field, every accessor bounds-checked. It runs while node
does, and this module imports what it needs (numpy, pygltflib, OpenImageIO) only once node has
started, so ``extrutool validate`` takes little longer than the validator by itself.

A process that validates many assets (``extrutool batch``'s workers) keeps one node running
instead: :class:`WarmValidator` (or the process's :func:`shared_validator`) given to
:func:`validate` as ``validator=`` pays node's start and gltf-validator's loading once, and gives
the same report as a node started for the one file.
"""

from __future__ import annotations

import atexit
import contextlib
import json
import os
import re
import select
import shutil
import subprocess
import tempfile
import threading
import time
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import IO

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
    return [node, str(_SCRIPT), *map(_script_argument, files)], env


def _script_argument(file: Path) -> str:
    # A relative path such as "--serve" would be read as the script's flag, not a file.
    text = str(file)
    return os.path.join(os.curdir, text) if text.startswith("-") else text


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


def validate(path: str | os.PathLike[str], *, validator: WarmValidator | None = None) -> ValidationReport:
    """Both checks on one asset. Raises :class:`ValidatorUnavailable` when the validator cannot
    run, and :class:`InputError` when the validator cannot read the file (or does not finish) or
    extrutool cannot read it as glTF at all; every other finding is in the report.

    ``validator``: a :class:`WarmValidator` (such as :func:`shared_validator`) to ask instead of
    starting node for this one file; the report is the same."""
    p = readable_file(path)
    if p.suffix.lower() not in GLTF_FILE_SUFFIXES:  # as preview says it: a usage error, status 2
        raise UsageError("validate checks glTF: give a .glb or .gltf file (make one with 'extrutool apply')", p)
    # node first: extrutool's own check, and importing what it needs, then run while node does.
    with contextlib.ExitStack() as stack:
        if validator is None:
            process = _start_validator([p])
            stack.callback(_stop, process)

            def khronos() -> dict:
                return _validator_reports(process, [p])[0]

        else:
            khronos = stack.enter_context(validator.asking(p))
        try:
            extruded, problem, unreadable = *schema_check(p), None
        except InputError as error:
            extruded, problem, unreadable = 0, None, error  # raised after the validator's verdict, which comes first
        try:
            issues = khronos()["issues"]
        except InputError:
            if unreadable is not None:  # extrutool's own reading says what is wrong more plainly
                raise unreadable from None
            raise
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


class WarmValidator:
    """One node process running the Khronos validator in server mode (``gltf_validator.cjs
    --serve``), asked about many assets over its pipes: node starts and loads gltf-validator once
    instead of once per asset. Give it to :func:`validate` as ``validator=``, or ask it directly
    with :meth:`report` (what :func:`khronos_report` returns).

    node is started at the first request (or by :meth:`start`) and again whenever it has died: a
    request that finds it gone is sent to a fresh one, transparently. A request that gets no
    answer within ``timeout_s`` seconds kills node and raises :class:`InputError` naming the file;
    the next request starts a fresh node. The byte limit in effect (:func:`limits.current`) is sent
    with every request, so a changed limit applies at once. Requests from several threads take
    turns. :meth:`close` (or leaving a ``with`` block) ends node; a node whose Python process has
    gone ends by itself when its stdin closes."""

    def __init__(self, *, timeout_s: float = _TIMEOUT_S) -> None:
        if not timeout_s > 0:
            raise ValueError(f"timeout_s must be positive, got {timeout_s!r}")
        self.timeout_s = timeout_s
        self._lock = threading.Lock()
        self._process: subprocess.Popen[bytes] | None = None
        self._stderr: IO[bytes] | None = None
        self._pending = bytearray()  # what node wrote past the last complete line
        self._awaiting = False  # a request was sent whose answer is not read yet
        self._owner = os.getpid()
        self._closed = False

    @property
    def pid(self) -> int | None:
        """node's process id; None before it starts, after :meth:`close`, and after a timeout
        until the next request."""
        process = self._process
        return process.pid if process is not None and self._owner == os.getpid() else None

    def start(self) -> int:
        """Start node now, if it does not run (so that its start-up overlaps other work); its pid."""
        with self._lock:
            return self._running().pid

    def report(self, path: str | os.PathLike[str]) -> dict:
        """The Khronos glTF-Validator's JSON report on ``path``, as :func:`khronos_report` gives it."""
        with self.asking(readable_file(path)) as answer:
            return answer()

    @contextlib.contextmanager
    def asking(self, file: Path) -> Iterator[Callable[[], dict]]:
        """Send ``file`` (already checked by :func:`readable_file`) to node and yield the function
        that waits for its report, so the caller can work while node validates. Other requests
        wait until the block ends."""
        with self._lock:
            if self._closed:
                raise ValueError("this WarmValidator is closed")
            self._send(file)
            try:
                yield lambda: self._answer(file)
            finally:
                if self._awaiting:  # an answer left unread would be taken for the next request's
                    self._kill()

    def close(self) -> None:
        """End node (it exits when its stdin closes; killed if it does not promptly). Idempotent."""
        with self._lock:
            self._closed = True
            process = self._process
            if process is not None and self._owner == os.getpid():
                with contextlib.suppress(OSError):
                    process.stdin.close()
                with contextlib.suppress(subprocess.TimeoutExpired):
                    process.wait(timeout=_CLOSE_WAIT_S)
            self._kill()

    def __enter__(self) -> WarmValidator:
        return self

    def __exit__(
        self, kind: type[BaseException] | None, error: BaseException | None, traceback: TracebackType | None
    ) -> None:
        self.close()

    def _running(self) -> subprocess.Popen[bytes]:
        """The node process, started if it is not running."""
        if self._owner != os.getpid():
            # A forked child: the process and its pipes are the parent's, to be left alone.
            self._process, self._stderr, self._owner = None, None, os.getpid()
            self._pending.clear()
        if self._process is not None and self._process.poll() is not None:
            self._kill()  # died since the last request: reap it, start another
        if self._process is None:
            command, env = validator_invocation([])
            # stderr in a file, not a pipe: nothing drains it between requests, and its last words
            # name what killed node.
            self._stderr = tempfile.TemporaryFile()  # noqa: SIM115 (closed with its process, in _kill)
            self._process = subprocess.Popen(
                [*command, "--serve"],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                stderr=self._stderr,
                env=env,
                bufsize=0,  # read and written by file descriptor, with select
            )
        return self._process

    def _send(self, file: Path) -> None:
        # An absolute path: node's working directory is the one Python had when node started.
        request = {"path": os.path.abspath(file), "maxFileBytes": limits.current().file_bytes}
        line = json.dumps(request).encode() + b"\n"
        for attempt in range(2):
            process = self._running()
            try:
                _write_all(process.stdin.fileno(), line)
                self._awaiting = True
                return
            except BrokenPipeError:  # node died since the last request
                if attempt:
                    raise InputError(_could_not_read(self._died()), file) from None
                self._died()

    def _answer(self, file: Path) -> dict:
        """The answer to the request just sent: the report, or InputError. A node that dies
        without answering may have been killed before the request (between requests, while
        idle): the request is sent once more to a fresh node, and a second death is the file's."""
        for attempt in range(2):
            line = self._line(file)
            if line is not None:
                answer = json.loads(line)
                if "error" in answer:
                    raise InputError(_could_not_read(f"node: {answer['error']}"), file)
                return answer
            detail = self._died()
            if attempt:
                raise InputError(_could_not_read(detail), file)
            self._send(file)
        raise AssertionError("unreachable")

    def _line(self, file: Path) -> bytes | None:
        """node's next line of output, None when it closed stdout (died); InputError on timeout."""
        process = self._process
        assert process is not None
        deadline = time.monotonic() + self.timeout_s
        stdout = process.stdout.fileno()
        while (end := self._pending.find(b"\n")) < 0:
            left = deadline - time.monotonic()
            if left <= 0:
                self._kill()
                raise InputError(f"the glTF-Validator did not finish within {self.timeout_s:g} s", file)
            if select.select([stdout], [], [], left)[0]:
                chunk = os.read(stdout, 1 << 16)
                if not chunk:
                    return None
                self._pending += chunk
        line = bytes(self._pending[:end])
        del self._pending[: end + 1]
        self._awaiting = False
        return line

    def _died(self) -> str:
        """How node ended and its last words (it has died, or is killed now); it is reaped."""
        process, stderr = self._process, self._stderr
        self._kill(keep_stderr=True)
        said = ""
        if stderr is not None:
            stderr.seek(0)
            said = stderr.read()[-_STDERR_TAIL:].decode(errors="replace")
            stderr.close()
        status = process.returncode if process is not None else None
        return f"{_node_status(status)}: {node_error_line(said)}"

    def _kill(self, *, keep_stderr: bool = False) -> None:
        """Kill and reap node if it runs; the next request starts a fresh one."""
        process, self._process = self._process, None
        self._pending.clear()
        self._awaiting = False
        if process is not None and self._owner == os.getpid():
            if process.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    process.kill()
            process.wait()
            for pipe in (process.stdin, process.stdout):
                with contextlib.suppress(OSError):
                    pipe.close()
        if not keep_stderr and self._stderr is not None:
            self._stderr.close()
            self._stderr = None


#: How long :meth:`WarmValidator.close` lets node finish on its own before killing it.
_CLOSE_WAIT_S = 2.0
#: How much of a dead node's stderr is read for its error line (an uncaught exception's report).
_STDERR_TAIL = 64 * 1024


def _could_not_read(detail: str) -> str:
    return f"the glTF-Validator could not read the file ({detail[:240]})"


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view) :]


_shared: WarmValidator | None = None
_shared_lock = threading.Lock()


def shared_validator() -> WarmValidator:
    """This process's own :class:`WarmValidator`, made at the first call and closed when the
    interpreter exits: for long-lived processes (a batch worker) that validate many assets. A
    forked child gets a fresh one rather than sharing its parent's node."""
    global _shared
    with _shared_lock:
        if _shared is None or _shared._owner != os.getpid() or _shared._closed:
            if _shared is None:
                atexit.register(_close_shared)
            _shared = WarmValidator()
        return _shared


def shared_validator_pid() -> int | None:
    """The node process id of this process's shared validator, None when it has none running
    (a batch reports node's memory beside its worker's)."""
    with _shared_lock:
        return _shared.pid if _shared is not None else None


def _close_shared() -> None:
    if _shared is not None and _shared._owner == os.getpid():
        _shared.close()
