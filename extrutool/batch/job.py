"""One batch job, run where a worker runs it: bake a shape, or apply, preview and validate one mesh.

Workers are long-lived processes (local ones, or Dask's): the imports, the GL context, the
compiled shader programs and the Khronos validator's node process stay warm from one job to the
next. A job never raises for its own failure: what went wrong is in the :class:`JobResult`, so
one bad asset costs only its own job.

Outputs are staged as temporary files beside their targets, the job's record (the digest of its
inputs and the digests of its outputs) is written next, and only then are the outputs renamed
into place. So a kill at any moment leaves each output either complete and recorded, or absent
(or as it was), never partial; and ``--resume`` keeps every output whose bytes match its record.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import signal
import sys
import tempfile
import threading
import time
import traceback
import warnings
from collections.abc import Iterable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from extrutool._version import __version__
from extrutool.batch.digests import asset_digest, file_digest
from extrutool.batch.plan import CACHE_FOLDER, BakeSpec, Job
from extrutool.core.errors import ExtrutoolError, InputError, InternalError
from extrutool.core.fileio import readable_file, write_bytes_atomic
from extrutool.core.limits import limits_in_effect

#: Environment variables that size the thread pools of the libraries a job uses: Mesa's llvmpipe,
#: numba, OpenMP and BLAS. Several workers on one machine each get a share of its cores.
THREAD_VARIABLES = ("LP_NUM_THREADS", "NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS")
#: Where the batch keeps its own files inside the output folder.
MAPS_FOLDER = "maps"
RECORDS_FOLDER = "records"

# Read once: setting the umask to read it would change it for every thread of the process a moment.
_UMASK = os.umask(0o022)
os.umask(_UMASK)

STATUS_OK = "ok"
STATUS_SKIPPED = "skipped"
STATUS_FAILED = "failed"
STATUS_CANCELLED = "cancelled"


@dataclass
class JobResult:
    """What became of one job (a plain record: it travels between processes and into the report)."""

    label: str
    job: int  # the [[job]] table's number in the plan
    input: str
    status: str
    outputs: dict[str, str] = field(default_factory=dict)  # kind ("glb", "png") -> path
    error: str | None = None
    exit_status: int = 0  # the status the same failure gives as a command (1 input, 2 usage, 3 internal)
    warnings: list[str] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)  # seconds per stage, and "total"
    inputs: dict[str, str] = field(default_factory=dict)  # file -> SHA-256, what the job read
    worker: str = ""
    rss_mib: float = 0.0  # the worker's resident memory after the job
    validator_rss_mib: float = 0.0  # its Khronos validator's (node, a child process), when it validates
    validation: dict[str, Any] = field(default_factory=dict)  # the validator's counts, when the job validates
    # The worker's renderer so far (extrutool.render.context.render_counters): a warm worker
    # shows one GL context, and programs compiled only for feature keys it had not met.
    renderer: dict[str, int] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass
class BakeResult:
    """What became of one bake: its cached map, or the error every job that needs it reports."""

    key: str
    shape: str
    map: str
    cached: bool
    error: str | None = None
    exit_status: int = 0
    seconds: float = 0.0
    worker: str = ""


def share_cores(threads: int) -> None:
    """Size the libraries' thread pools of this process, before they start (a Dask worker's
    share of its machine, set by the batch)."""
    for name in THREAD_VARIABLES:
        os.environ[name] = str(threads)


def configure_process(threads: int | None) -> None:
    """A local worker: its share of the cores, and Ctrl-C left to the batch (a worker
    interrupted mid-job would only leave its work half done; the batch stops it)."""
    if threads is not None:
        share_cores(threads)
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)


#: What a worker can warm before its first job, each only when the plan's jobs use it: importing
#: trimesh alone takes a second, and a plan of glTF inputs never needs it.
WARM_PARTS = ("mesh files", "unwrap", "render", "validate")


def start_worker(threads: int | None, uses: frozenset[str] = frozenset(WARM_PARTS)) -> None:
    """A local worker process's initialiser: configured, then warmed for what the plan ``uses``.
    It must not raise (a pool whose initialiser fails takes no work at all): what fails here fails
    again in the first job, which reports it."""
    configure_process(threads)
    with contextlib.suppress(Exception):
        warm_up(uses)


def parts_used(jobs: Iterable[Job]) -> frozenset[str]:
    """The :data:`WARM_PARTS` that ``jobs`` use."""
    used = set()
    for job in jobs:
        if job.input.suffix.lower() in (".obj", ".ply", ".stl"):
            used.add("mesh files")
        if any(name == "unwrap" for name, _ in job.apply):
            used.add("unwrap")
        if job.preview is not None:
            used.add("render")
        if job.validate:
            used.add("validate")
    return frozenset(used)


def warm_up(uses: Iterable[str] = WARM_PARTS) -> None:
    """Import what jobs use, open the GL context and start the validator, so the first job pays
    no more than the rest. A machine without OpenGL is warmed without it: its preview jobs fail
    with the reason."""
    uses = set(uses)
    import extrutool.extrude.apply
    import extrutool.gltf.scene

    if "mesh files" in uses:
        import trimesh  # noqa: F401

        import extrutool.gltf.mesh_files
    if "unwrap" in uses:
        import extrutool.baking.charts  # noqa: F401  (scipy.sparse, for unwrapped atlases)
    if "render" in uses:
        with contextlib.suppress(ExtrutoolError):
            from extrutool.render.context import get_context

            get_context()
    if "validate" in uses:
        with contextlib.suppress(ExtrutoolError):
            from extrutool.gltf.validate import shared_validator

            shared_validator().start()


def worker_name() -> str:
    return f"{os.uname().nodename}:{os.getpid()}"


def resident_mib(pid: int | str = "self") -> float:
    """A process's resident memory now (Linux); for this process where /proc is absent, its peak."""
    try:
        with open(f"/proc/{pid}/statm") as handle:
            return int(handle.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
    except (OSError, ValueError, IndexError):
        if pid != "self":
            return 0.0
        import resource

        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _validator_mib() -> float:
    validate = sys.modules.get("extrutool.gltf.validate")  # not imported: the worker never validated
    pid = validate.shared_validator_pid() if validate is not None else None
    return round(resident_mib(pid), 1) if pid else 0.0


def bake_map(spec: BakeSpec, out: str) -> BakeResult:
    """Bake ``spec`` into the output folder's cache, unless a bake with its key is there."""
    started = time.perf_counter()
    target = Path(out) / CACHE_FOLDER / MAPS_FOLDER / spec.cache_name
    result = BakeResult(spec.key, str(spec.shape), str(target), cached=target.is_file(), worker=worker_name())
    if not result.cached:
        try:
            from extrutool.baking.bake import bake
            from extrutool.baking.extrusion_map import save_map

            _check_shape(spec)
            target.parent.mkdir(parents=True, exist_ok=True)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # a full shape's warning is the jobs' to give, not the cache's
                baked = bake(spec.shape, **dict(spec.options))
            _check_shape(spec)  # the cache is named by the bytes the plan read: baked from those, or not kept
            save_map(baked, target, spec.bits)
        except BaseException as error:  # a bake's failure is its jobs' failure, reported
            result.error, result.exit_status = _failure(error)
    result.seconds = time.perf_counter() - started
    return result


def _check_shape(spec: BakeSpec) -> None:
    digest = file_digest(readable_file(spec.shape))
    if digest != spec.shape_digest:
        raise InputError("the shape changed while the batch ran (a bake is named by the bytes read first)", spec.shape)


def job_key(job: Job, inputs: dict[str, str], map_digest: str) -> str:
    """The digest a job's record holds: everything its outputs depend on."""
    described = {
        "extrutool": __version__,
        "inputs": inputs,
        "map": map_digest,
        "apply": job.apply,
        "preview": job.preview,
        "validate": job.validate,
        "limits": job.limits,
    }
    return hashlib.sha256(json.dumps(described, sort_keys=True, default=str).encode()).hexdigest()


def output_paths(job: Job, out: Path) -> dict[str, Path]:
    paths = {"glb": out / f"{job.output}.glb"}
    if job.preview is not None:
        paths["png"] = out / f"{job.output}.png"
    return paths


def record_path(job: Job, out: Path) -> Path:
    return out / CACHE_FOLDER / RECORDS_FOLDER / f"{job.output}.json"


def read_record(path: Path) -> dict[str, Any]:
    try:
        record = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    return record if isinstance(record, dict) else {}


def holds(path: Path, digest: str | None) -> bool:
    """Whether the file at ``path`` exists with the content ``digest`` names."""
    return digest is not None and path.is_file() and file_digest(path) == digest


def run_job(job: Job, out: str, resume: bool = False, map_path: str | None = None) -> JobResult:
    """Run one job (``map_path``: the map to apply, a baked one from the cache) and say how it went."""
    started = time.perf_counter()
    folder = Path(out)
    result = JobResult(job.label, job.number, str(job.input), STATUS_FAILED, worker=worker_name())
    timings = result.timings
    try:
        with limits_in_effect(**dict(job.limits)), warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            _run(job, folder, resume, Path(map_path) if map_path else job.map, result)
            result.warnings = [str(w.message) for w in caught if issubclass(w.category, UserWarning)]
    except BaseException as error:  # the job fails, the batch goes on
        if isinstance(error, KeyboardInterrupt | SystemExit):
            raise
        result.status = STATUS_FAILED
        result.error, result.exit_status = _failure(error)
    timings["total"] = time.perf_counter() - started
    result.rss_mib = round(resident_mib(), 1)
    result.validator_rss_mib = _validator_mib()
    if "extrutool.render.context" in sys.modules:  # a worker that never rendered has nothing to count
        result.renderer = asdict(sys.modules["extrutool.render.context"].render_counters())
    return result


def _run(job: Job, folder: Path, resume: bool, map_path: Path | None, result: JobResult) -> None:
    timings = result.timings
    clock = time.perf_counter()
    if map_path is None:
        raise InternalError(f"{job.label} has no map to apply")
    result.inputs = asset_digest(readable_file(job.input))  # a missing file is named as the commands name it
    map_digest = file_digest(readable_file(map_path))
    key = job_key(job, result.inputs, map_digest)
    targets = output_paths(job, folder)
    result.outputs = {kind: str(path) for kind, path in targets.items()}
    record_file = record_path(job, folder)
    record = read_record(record_file)
    recorded = record.get("outputs", {}) if record.get("key") == key else {}
    timings["digests"] = time.perf_counter() - clock
    if resume and recorded and all(holds(path, recorded.get(kind)) for kind, path in targets.items()):
        result.status = STATUS_SKIPPED
        return

    from extrutool.extrude.apply import apply, asset_to_glb

    clock = time.perf_counter()
    asset = apply(job.input, map_path, **_apply_keywords(job))
    glb = asset_to_glb(asset)
    timings["apply"] = time.perf_counter() - clock
    staged: dict[str, Path] = {}
    try:
        staged["glb"] = _stage(targets["glb"], glb)
        if job.preview is not None:
            clock = time.perf_counter()
            staged["png"] = _stage_preview(job, staged["glb"], targets["png"])
            timings["preview"] = time.perf_counter() - clock
        problem = None
        if job.validate:
            clock = time.perf_counter()
            problem = _validation_problem(staged["glb"], targets["glb"], job.validate, result)
            timings["validate"] = time.perf_counter() - clock
        if problem is not None:  # not published: the outputs stay as they were, and nothing is up to date
            with contextlib.suppress(FileNotFoundError):
                record_file.unlink()
            raise _ValidationFailed(problem)
        digests = {kind: file_digest(path) for kind, path in staged.items()}
        record_file.parent.mkdir(parents=True, exist_ok=True)
        write_bytes_atomic(record_file, json.dumps({"key": key, "outputs": digests}, indent=1).encode())
        for kind, path in staged.items():
            if resume and kind in recorded and holds(targets[kind], digests[kind]):
                continue  # complete already, from the run this resumes: left as it is
            os.replace(path, targets[kind])
    finally:
        for path in staged.values():
            with contextlib.suppress(FileNotFoundError):
                path.unlink()
    result.status = STATUS_OK


class _ValidationFailed(ExtrutoolError):
    exit_status = 1


def _apply_keywords(job: Job) -> dict[str, Any]:
    keywords = dict(job.apply)
    if "unwrap" in keywords:
        from extrutool.unwrap.options import UnwrapOptions

        keywords["unwrap"] = UnwrapOptions(**dict(keywords["unwrap"]))
    return keywords


def _stage(target: Path, data: bytes) -> Path:
    """``data`` in a temporary file beside ``target`` (the name atomic writes use), flushed to disk."""
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=f".tmp{target.suffix}", dir=target.parent)
    with os.fdopen(fd, "wb") as handle:
        handle.write(data)
        handle.flush()
        os.fsync(handle.fileno())
        os.fchmod(handle.fileno(), 0o666 & ~_UMASK)  # mkstemp's 0600, as a plain open() would make it
    return Path(name)


def _stage_preview(job: Job, glb: Path, target: Path) -> Path:
    from extrutool.core.images import encode_image
    from extrutool.render.options import RenderOptions
    from extrutool.render.preview import preview

    image = preview(glb, RenderOptions(**dict(job.preview or ())))
    staged = _stage(target, b"")
    encode_image(image, staged)
    with open(staged, "rb+") as handle:
        os.fsync(handle.fileno())
    return staged


def _validation_problem(staged: Path, target: Path, mode: bool | str, result: JobResult) -> str | None:
    """What the Khronos validator or extrutool's schema check found wrong, in one line, or None.
    ``mode`` "errors" lets warnings pass: many real assets bring warnings of their own (a normal
    map without tangents, a skinned mesh below the root) that no apply can take away."""
    from extrutool.gltf.validate import shared_validator, validate

    report = validate(staged, validator=shared_validator())
    result.validation = {
        "errors": report.errors,
        "warnings": report.warnings,
        "infos": report.infos,
        "hints": report.hints,
        "schema_problem": report.schema_problem,
    }
    allowed = report.errors == 0 and report.schema_problem is None and (mode == "errors" or report.warnings == 0)
    if allowed:
        return None
    first = next((m for m in report.messages if m.get("severity", 3) <= 1), None)
    detail = f"; first: {first['code']} at {first.get('pointer', '?')}" if first else ""
    if report.schema_problem:
        detail += f"; extrutool: {report.schema_problem}"
    return f"{target}: not valid: {report.errors} errors, {report.warnings} warnings (Khronos glTF-Validator){detail}"


def _failure(error: BaseException) -> tuple[str, int]:
    """The one line and exit status the CLI would give for ``error``."""
    if isinstance(error, ExtrutoolError):
        return str(error), error.exit_status
    if isinstance(error, OSError):
        where = f"{error.filename}: " if error.filename else ""
        return f"{where}{error.strerror or error}", 1
    if isinstance(error, MemoryError):
        return "out of memory", 1
    where = traceback.extract_tb(error.__traceback__)[-1] if error.__traceback__ else None
    at = f" at {Path(where.filename).name}:{where.lineno}" if where else ""
    return f"internal error: {type(error).__name__}: {error}{at} (a bug, not a problem with the input)", 3


# Dask runs tasks on a pool of threads, but an EGL context is current in one thread only: every
# job of a process runs on this one thread, so GL is never touched from two.
_job_thread: ThreadPoolExecutor | None = None
_job_thread_lock = threading.Lock()


def on_job_thread(function: Any, *args: Any) -> Any:
    """Call ``function(*args)`` on the process's one job thread (warming it on first use)."""
    global _job_thread
    with _job_thread_lock:
        if _job_thread is None:
            _job_thread = ThreadPoolExecutor(max_workers=1, thread_name_prefix="extrutool-job")
            _job_thread.submit(warm_up).result()
    return _job_thread.submit(function, *args).result()


def run_job_on_cluster(job: Job, out: str, resume: bool, map_path: str | None) -> JobResult:
    """:func:`run_job` as a Dask task."""
    return on_job_thread(run_job, job, out, resume, map_path)


def bake_map_on_cluster(spec: BakeSpec, out: str) -> BakeResult:
    """:func:`bake_map` as a Dask task."""
    return on_job_thread(bake_map, spec, out)


def worker_facts(plan_folder: str, out: str) -> dict[str, Any]:
    """What the batch asks every Dask worker before sending it work: its extrutool version, its
    cores, and whether it sees the plan's folder and the output folder (shared storage)."""
    return {
        "extrutool": __version__,
        "python": sys.version.split()[0],
        "cpus": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1,
        "host": os.uname().nodename,
        "sees_plan": os.path.isdir(plan_folder),
        "sees_out": os.path.isdir(out) and os.access(out, os.W_OK),
    }
