"""``extrutool.batch.run``: a plan's jobs on warm workers, with a bake cache, resume and a report.

The order of work: the plan is read and checked whole (a mistake stops everything before any
work); the output folder is locked against a second batch; each distinct shape is baked once into
``OUTDIR/.extrutool-cache/maps/`` (or found there, baked by an earlier batch); then every job runs.
A job that fails is recorded with its one-line error and the others go on. Ctrl-C (or SIGTERM)
stops the workers, keeps every finished output, removes staged files and still writes the report.
"""

from __future__ import annotations

import contextlib
import datetime
import json
import os
import re
import signal
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from extrutool._version import __version__
from extrutool.batch.engines import DaskEngine, LocalEngine, WorkerLost
from extrutool.batch.job import (
    STATUS_CANCELLED,
    STATUS_FAILED,
    STATUS_OK,
    STATUS_SKIPPED,
    BakeResult,
    JobResult,
    holds,
    output_paths,
    parts_used,
    read_record,
    record_path,
)
from extrutool.batch.plan import CACHE_FOLDER, Job, Plan, load_plan
from extrutool.core.errors import UsageError
from extrutool.core.fileio import output_folder, write_bytes_atomic

#: The names atomic writes give their temporary files (``core.fileio.atomic_output``, and the
#: jobs' staged outputs): ``.NAME.XXXXXXXX.tmp.SUFFIX``.
_STAGED_NAME = re.compile(r"^\..+\.[A-Za-z0-9_]{8}\.tmp(\.[A-Za-z0-9]+)?$")
#: How many times a job whose local worker died is tried again, alone, before it counts as failed.
_LOST_WORKER_TRIES = 1


@dataclass
class BatchReport:
    """What a batch did: every bake and job with its status, error, timings and outputs, and the totals."""

    plan: str
    out: str
    engine: dict[str, Any]
    started: str
    wall_s: float = 0.0
    bakes: list[BakeResult] = field(default_factory=list)
    jobs: list[JobResult] = field(default_factory=list)
    interrupted: bool = False

    @property
    def totals(self) -> dict[str, Any]:
        counts = {status: 0 for status in (STATUS_OK, STATUS_SKIPPED, STATUS_FAILED, STATUS_CANCELLED)}
        for result in self.jobs:
            counts[result.status] += 1
        ran = [r for r in self.jobs if r.status == STATUS_OK]
        return {
            "jobs": len(self.jobs),
            **counts,
            "bakes": len(self.bakes),
            "bakes_cached": sum(b.cached for b in self.bakes),
            "bakes_failed": sum(b.error is not None for b in self.bakes),
            "wall_s": round(self.wall_s, 3),
            "jobs_per_s": round(len(ran) / self.wall_s, 3) if self.wall_s > 0 else 0.0,
        }

    @property
    def failed(self) -> list[JobResult]:
        return [r for r in self.jobs if r.status == STATUS_FAILED]

    @property
    def exit_status(self) -> int:
        """0 when every job is done or up to date, 1 when any failed, 130 when interrupted."""
        return 130 if self.interrupted else 1 if self.failed else 0

    def as_dict(self) -> dict[str, Any]:
        return {
            "extrutool": __version__,
            "plan": self.plan,
            "out": self.out,
            "engine": self.engine,
            "started": self.started,
            "interrupted": self.interrupted,
            "totals": self.totals,
            "bakes": [vars(b) for b in self.bakes],
            "jobs": [r.as_dict() for r in self.jobs],
        }

    def write(self, path: str | os.PathLike[str]) -> Path:
        return write_bytes_atomic(path, (json.dumps(self.as_dict(), indent=1) + "\n").encode())


def run(
    plan: str | os.PathLike[str] | Plan,
    out: str | os.PathLike[str],
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    report: str | os.PathLike[str] | None = None,
    progress: bool | None = None,
) -> BatchReport:
    """Run ``plan`` (a TOML file, or a :class:`~extrutool.batch.plan.Plan`) into the folder ``out``.

    ``workers`` local processes (default: one per core), or the Dask cluster whose scheduler is at
    ``scheduler`` (``tcp://host:port``). ``resume`` skips jobs whose outputs match their record
    (same inputs, options and extrutool version, by content). ``report`` is a JSON file to write.
    ``progress`` shows a progress bar on stderr (default: when stderr is a terminal). Returns the
    report; raises :class:`~extrutool.batch.plan.PlanError` for a bad plan, before any work, and
    :class:`BatchInterrupted` (a KeyboardInterrupt carrying the report) when interrupted, once the
    workers are stopped and the report is written.
    """
    if scheduler is not None and workers is not None:
        raise UsageError("--workers is for local workers: a Dask cluster has its own")
    if report is not None and Path(report).resolve().parent == (Path(out) / CACHE_FOLDER).resolve():
        raise UsageError("the report must not go inside the batch's own folder", report)
    checked = plan if isinstance(plan, Plan) else load_plan(plan, out)  # every mistake, before any work
    folder = output_folder(out, "batch")
    with _locked(folder), _interruptible():
        sweep_staged(folder)
        engine = DaskEngine(scheduler, checked.path.resolve().parent, folder.resolve()) if scheduler else None
        engine = engine or LocalEngine(workers, parts_used(checked.jobs))
        result = BatchReport(
            plan=str(checked.path),
            out=str(folder),
            engine=engine.describe(),
            started=datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        )
        started = time.perf_counter()
        runner = _Runner(engine, checked, folder, resume, result, _progress_bar(checked, progress))
        try:
            runner.run()
        except KeyboardInterrupt:
            result.interrupted = True
            with _signals_ignored():  # a second Ctrl-C must not cut the clean-up short
                runner.cancel_rest()
                _finish(runner, result, folder, started, report)
            raise BatchInterrupted(result) from None
        except BaseException:
            _finish(runner, result, folder, started, report)
            raise
        _finish(runner, result, folder, started, report)
    return result


class BatchInterrupted(KeyboardInterrupt):
    """Ctrl-C or SIGTERM stopped the batch; :attr:`report` says what was done (and written)."""

    def __init__(self, report: BatchReport) -> None:
        super().__init__("batch interrupted")
        self.report = report


def _finish(runner: _Runner, result: BatchReport, folder: Path, started: float, report: Any) -> None:
    runner.close()
    sweep_staged(folder)
    result.wall_s = time.perf_counter() - started
    result.jobs.sort(key=lambda r: (r.job, r.input))
    if report is not None:
        result.write(report)


@contextlib.contextmanager
def _signals_ignored() -> Iterator[None]:
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {number: signal.signal(number, signal.SIG_IGN) for number in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)


class _Runner:
    def __init__(self, engine: Any, plan: Plan, out: Path, resume: bool, report: BatchReport, bar: Any) -> None:
        self.engine, self.plan, self.out, self.resume, self.report, self.bar = engine, plan, out, resume, report, bar
        self.in_flight: dict[Any, Any] = {}  # future -> the bake spec or (job number, map path)
        self.finished: set[int] = set()  # indices into plan.jobs
        self.killed = False
        self.answers = 0  # results workers sent back (bakes and jobs)
        self.started = time.time()
        self.losses = 0  # futures whose worker died

    def run(self) -> None:
        try:
            self.run_all()
        except _WorkersDie as dying:
            self.in_flight.clear()
            for index, job in enumerate(self.plan.jobs):
                if index not in self.finished:
                    self.done(index, self.failed(job, str(dying), 3))

    def run_all(self) -> None:
        maps = self.bake()
        runnable: list[tuple[int, str | None]] = []
        for index, job in enumerate(self.plan.jobs):
            if job.bake is None:
                runnable.append((index, None))
                continue
            baked = maps[job.bake.key]
            if baked.error is None:
                runnable.append((index, baked.map))
            else:
                error = f"bake of {baked.shape} failed: {baked.error}"
                self.done(index, self.failed(job, error, baked.exit_status))
        suspects = self.run_jobs(runnable, self.engine.window)
        for _ in range(_LOST_WORKER_TRIES):  # each alone now: a crash names its own job
            suspects = self.run_jobs(list(suspects), 1)
        for (index, _), why in suspects.items():
            self.done(index, self.failed(self.plan.jobs[index], f"{why}; tried {1 + _LOST_WORKER_TRIES} times", 3))

    def bake(self) -> dict[str, BakeResult]:
        results: dict[str, BakeResult] = {}
        waiting = {}
        for spec in self.plan.bakes:
            target = self.out / CACHE_FOLDER / "maps" / spec.cache_name
            if target.is_file():  # content-addressed: a map with this name is this bake's
                results[spec.key] = BakeResult(spec.key, str(spec.shape), str(target), cached=True)
                self.report.bakes.append(results[spec.key])
                self.advance()
            else:
                waiting[self.engine.submit_bake(spec, str(self.out))] = spec
        self.in_flight = dict(waiting)
        tries = dict.fromkeys((spec.key for spec in waiting.values()), 1)
        while self.in_flight:
            for future in self.engine.wait(self.in_flight):
                spec = self.in_flight.pop(future)
                try:
                    baked = self.engine.outcome(future)
                except WorkerLost as lost:
                    self.lost()
                    if tries[spec.key] <= _LOST_WORKER_TRIES:  # as a job is: once more
                        tries[spec.key] += 1
                        self.in_flight[self.engine.submit_bake(spec, str(self.out))] = spec
                        continue
                    error = f"{lost}; tried {tries[spec.key]} times"
                    baked = BakeResult(spec.key, str(spec.shape), "", cached=False, error=error, exit_status=3)
                else:
                    self.answers += 1
                results[spec.key] = baked
                self.report.bakes.append(baked)  # so far: an interrupted batch reports what it baked
                self.advance()
        self.report.bakes = [results[spec.key] for spec in self.plan.bakes]
        return results

    def run_jobs(self, work: list[tuple[int, str | None]], window: int) -> dict[tuple[int, str | None], str]:
        """Run ``work`` (job index, map path) with at most ``window`` jobs handed out; returns the
        jobs whose worker died, with why."""
        queue = list(reversed(work))
        lost: dict[tuple[int, str | None], str] = {}
        while queue or self.in_flight:
            while queue and len(self.in_flight) < window:
                index, map_path = item = queue.pop()
                future = self.engine.submit_job(self.plan.jobs[index], str(self.out), self.resume, map_path)
                self.in_flight[future] = item
            for future in self.engine.wait(self.in_flight):
                item = self.in_flight.pop(future)
                try:
                    result = self.engine.outcome(future)
                except WorkerLost as why:
                    self.lost()
                    lost[item] = str(why)
                    continue
                except Exception as error:  # the cluster's own failure to run it: that job's, not the batch's
                    detail = str(error).strip().splitlines()[0] if str(error).strip() else ""
                    message = f"the cluster could not run it: {type(error).__name__}: {detail}"
                    self.done(item[0], self.failed(self.plan.jobs[item[0]], message, 3))
                    continue
                self.answers += 1
                self.done(item[0], result)
        return lost

    def lost(self) -> None:
        """A worker died: start another, unless workers die before ever answering (an install
        they cannot import, a script that starts batches without ``if __name__ == "__main__"``),
        when retrying each job on a fresh worker would only take minutes to say the same."""
        self.losses += 1
        if self.answers == 0 and self.losses > 2 * self.engine.workers + 1:
            raise _WorkersDie(
                "worker processes die before finishing any job (their own messages are above; a script that "
                'runs a batch needs if __name__ == "__main__", as spawned workers import it)'
            )
        self.engine.restart()

    def done(self, index: int, result: JobResult) -> None:
        self.report.jobs.append(result)
        self.finished.add(index)
        self.advance()

    def advance(self) -> None:
        if self.bar is not None:
            self.bar.update(1)

    def failed(self, job: Job, error: str, status: int) -> JobResult:
        result = JobResult(job.label, job.number, str(job.input), STATUS_FAILED, error=error, exit_status=status)
        result.outputs = {kind: str(path) for kind, path in output_paths(job, self.out).items()}
        return result

    def cancel_rest(self) -> None:
        """Interrupted: every job not finished is recorded as cancelled, then the workers stop.
        A job that published its outputs as the workers were stopped, its result never received,
        is reported as done: its record and outputs say so."""
        cancelled = {}
        for index, job in enumerate(self.plan.jobs):
            if index not in self.finished:
                result = JobResult(job.label, job.number, str(job.input), STATUS_CANCELLED)
                self.report.jobs.append(result)
                self.finished.add(index)
                cancelled[index] = result
        self.killed = True
        self.close()
        for index, result in cancelled.items():
            if _published_since(self.plan.jobs[index], self.out, self.started):
                result.status = STATUS_OK
                result.outputs = {
                    kind: str(path) for kind, path in output_paths(self.plan.jobs[index], self.out).items()
                }
                result.warnings.append("finished as the batch was interrupted: its timings were not received")

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None
        if self.engine is None:
            return
        if isinstance(self.engine, DaskEngine):
            self.engine.close(kill=self.killed, futures=list(self.in_flight))
        else:
            self.engine.close(kill=self.killed)
        self.engine = None


def _published_since(job: Job, out: Path, started: float) -> bool:
    """Whether ``job`` wrote its record since ``started`` and every output holds what it records."""
    record_file = record_path(job, out)
    try:
        if record_file.stat().st_mtime < started:
            return False
    except OSError:
        return False
    recorded = read_record(record_file).get("outputs", {})
    targets = output_paths(job, out)
    return set(recorded) == set(targets) and all(holds(path, recorded[kind]) for kind, path in targets.items())


class _WorkersDie(Exception):
    """Every worker started so far died without sending back one result."""


def sweep_staged(folder: Path) -> list[Path]:
    """Remove temporary files that a killed batch (or worker) left in the output folder."""
    removed = []
    for root, folders, names in os.walk(folder):
        if Path(root) != folder:  # another batch's output folder inside this one is that batch's
            folders[:] = [f for f in folders if not (Path(root) / f / CACHE_FOLDER).is_dir()]
        else:
            folders[:] = [f for f in folders if f == CACHE_FOLDER or not (folder / f / CACHE_FOLDER).is_dir()]
        for name in names:
            if _STAGED_NAME.match(name):
                path = Path(root) / name
                with contextlib.suppress(FileNotFoundError):
                    path.unlink()
                    removed.append(path)
    return removed


@contextlib.contextmanager
def _locked(folder: Path) -> Iterator[None]:
    """Hold the output folder's lock: two batches writing one folder would sweep each other's files."""
    cache = folder / CACHE_FOLDER
    cache.mkdir(exist_ok=True)
    try:
        import fcntl
    except ImportError:  # not POSIX: no lock
        yield
        return
    with open(cache / "lock", "a+") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.seek(0)
            holder = handle.read().strip() or "another process"
            raise UsageError(f"another batch ({holder}) is writing into this folder", folder) from None
        handle.seek(0)
        handle.truncate()
        handle.write(f"pid {os.getpid()}")
        handle.flush()
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


@contextlib.contextmanager
def _interruptible() -> Iterator[None]:
    """SIGTERM (a CI timeout, a scheduler's kill) stops the batch as Ctrl-C does."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def interrupt(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _progress_bar(plan: Plan, wanted: bool | None) -> Any:
    """tqdm on stderr: jobs done, their rate and the time left; none when stderr is not a terminal."""
    if wanted is None:
        wanted = sys.stderr.isatty()
    if not wanted:
        return None
    from tqdm import tqdm

    return tqdm(total=len(plan.jobs) + len(plan.bakes), unit="job", desc="batch", file=sys.stderr, smoothing=0.1)


def summary(report: BatchReport) -> str:
    """The one line ``extrutool batch`` ends with."""
    totals = report.totals
    if report.interrupted:
        return f"batch interrupted after {report.wall_s:.1f} s: " + ", ".join(
            f"{totals[s]} {s}" for s in (STATUS_OK, STATUS_SKIPPED, STATUS_FAILED, STATUS_CANCELLED) if totals[s]
        )
    parts = [f"{totals[s]} {s}" for s in (STATUS_OK, STATUS_SKIPPED, STATUS_FAILED, STATUS_CANCELLED) if totals[s]]
    rate = f", {totals['jobs_per_s']:.2f} jobs/s" if totals[STATUS_OK] else ""
    return f"batch: {totals['jobs']} jobs in {report.wall_s:.1f} s{rate}: {', '.join(parts) or 'none'}"
