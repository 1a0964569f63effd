"""Where a batch's jobs run: local worker processes, or an existing Dask distributed cluster.

Both engines run the same functions (:mod:`extrutool.batch.job`) in long-lived processes that
stay warm between jobs, and hand back futures the runner waits on. The runner sees one interface:
``submit_bake``, ``submit_job``, ``wait``, ``close``.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
import threading
from collections.abc import Collection, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, CancelledError, Future, ProcessPoolExecutor
from concurrent.futures import wait as wait_futures
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any

from extrutool._version import __version__
from extrutool.batch import job as jobs
from extrutool.batch.plan import BakeSpec, Job
from extrutool.core.errors import UsageError

#: The Dask worker resource that marks GL-capable workers (``dask worker --resources GL=1``).
GL_RESOURCE = "GL"
#: How many times Dask runs a task again after it raised (the scheduler's own
#: ``distributed.scheduler.allowed-failures`` covers tasks on a worker that died).
DASK_RETRIES = 2


def default_workers() -> int:
    """The cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


class WorkerLost(Exception):
    """The process running a job died (a crash, a kill, out of memory)."""


class LocalEngine:
    """Worker processes on this machine (spawned, so each starts clean), each with its share of
    the cores for the libraries' own threads."""

    name = "local"

    def __init__(self, workers: int | None = None, uses: frozenset[str] = frozenset(jobs.WARM_PARTS)) -> None:
        self.uses = uses  # what the workers warm before their first job (job.WARM_PARTS)
        self.workers = workers or default_workers()
        if self.workers < 1:
            raise UsageError(f"--workers must be at least 1, got {self.workers}")
        self.threads = max(1, default_workers() // self.workers)
        self.window = 2 * self.workers  # jobs handed out ahead: enough to keep every worker busy
        self._pool = self._start()

    def _start(self) -> ProcessPoolExecutor:
        return ProcessPoolExecutor(
            max_workers=self.workers,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=jobs.start_worker,
            initargs=(self.threads, self.uses),
        )

    def describe(self) -> dict[str, Any]:
        return {"engine": self.name, "workers": self.workers, "threads_per_worker": self.threads}

    def submit_bake(self, spec: BakeSpec, out: str) -> Future:
        return self._submit(jobs.bake_map, spec, out)

    def submit_job(self, job: Job, out: str, resume: bool, map_path: str | None) -> Future:
        return self._submit(jobs.run_job, job, out, resume, map_path)

    def _submit(self, function: Any, *args: Any) -> Future:
        with _interrupts_held():
            try:
                return self._pool.submit(function, *args)
            except BrokenProcessPool:
                self.restart()
                return self._pool.submit(function, *args)

    def wait(self, futures: Collection[Future]) -> set[Future]:
        done, _ = wait_futures(futures, return_when=FIRST_COMPLETED)
        return done

    @staticmethod
    def outcome(future: Future) -> Any:
        """The future's result; :class:`WorkerLost` when its worker died."""
        try:
            return future.result()
        except (BrokenProcessPool, CancelledError) as error:
            raise WorkerLost("the worker process running it died (crashed, killed or out of memory)") from error

    def restart(self) -> None:
        """A new pool after a worker died, once however many jobs that pool's death failed (a
        broken pool takes no more work)."""
        if getattr(self._pool, "_broken", False):
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = self._start()

    def close(self, kill: bool = False) -> None:
        if kill:  # Ctrl-C: the workers' current jobs are abandoned; their staged files are swept
            for process in list(getattr(self._pool, "_processes", {}).values()):
                process.kill()
        self._pool.shutdown(wait=True, cancel_futures=True)


@contextlib.contextmanager
def _interrupts_held() -> Iterator[None]:
    """Hold SIGINT back while the pool may start a worker (it spawns them as work is submitted):
    a child inherits the blocked signal, so a Ctrl-C to the terminal's process group cannot stop a
    worker still importing, before it ignores SIGINT itself. The parent gets a Ctrl-C that came
    meanwhile as soon as the block ends."""
    if not hasattr(signal, "pthread_sigmask") or threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


class DaskEngine:
    """An existing Dask distributed cluster, reached at its scheduler's address.

    Inputs and outputs travel by shared storage: every worker must see the plan's folder and the
    output folder at the same paths as this machine (checked before any work), and have this
    version of extrutool installed. Each worker process runs one job at a time on one thread, its
    GL context's; a worker lost mid-job has its job rescheduled by the scheduler. When any worker
    offers the resource ``GL``, jobs that preview go only to such workers.
    """

    name = "dask"

    def __init__(self, address: str, plan_folder: Path, out: Path) -> None:
        try:
            import distributed
        except ImportError:
            raise UsageError(
                "--scheduler needs Dask distributed: pip install 'extrutool[dask]' (on every worker too)"
            ) from None
        self._distributed = distributed
        self.address = address
        try:
            # No timeout of our own: Dask's setting distributed.comm.timeouts.connect (30 s unless
            # set, e.g. DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT=5s) is the one its users know.
            self.client = distributed.Client(address, set_as_default=False)
        except (OSError, TimeoutError, ValueError) as error:
            raise UsageError(f"cannot reach the Dask scheduler at {address} ({error})") from None
        try:
            self._check_workers(plan_folder, out)
        except BaseException:
            self.client.close()
            raise
        self.window = 1 << 30  # the scheduler queues and balances the whole batch itself
        self._completed = distributed.as_completed(loop=self.client.loop)  # every future submitted, as it ends

    def _check_workers(self, plan_folder: Path, out: Path) -> None:
        workers = self.client.scheduler_info(n_workers=-1).get("workers", {})
        if not workers:
            raise UsageError(f"the Dask cluster at {self.address} has no workers")
        facts = self._reachable(self.client.run(jobs.worker_facts, str(plan_folder), str(out), on_error="return"))
        if not facts:
            raise UsageError(f"no worker of the Dask cluster at {self.address} answered")
        for address, seen in facts.items():
            if seen["extrutool"] != __version__:
                raise UsageError(f"Dask worker {address} runs extrutool {seen['extrutool']}, this is {__version__}")
            if not (seen["sees_plan"] and seen["sees_out"]):
                missing = plan_folder if not seen["sees_plan"] else out
                raise UsageError(
                    f"Dask worker {address} on {seen['host']} cannot see {missing} (a batch on a cluster reads and "
                    "writes shared storage: mount the plan's folder and the output folder at the same paths on every "
                    "worker)"
                )
        per_host: dict[str, list[str]] = {}
        for address, seen in facts.items():
            per_host.setdefault(seen["host"], []).append(address)
        for addresses in per_host.values():
            threads = max(1, facts[addresses[0]]["cpus"] // len(addresses))
            self._reachable(self.client.run(jobs.share_cores, threads, workers=addresses, on_error="return"))
        self.workers = len(facts)
        self.gl_workers = [
            address
            for address, info in workers.items()
            if address in facts and GL_RESOURCE in (info.get("resources") or {})
        ]

    def _reachable(self, answers: dict[str, Any]) -> dict[str, Any]:
        """The answers of the workers that answered a ``client.run``. A worker that could not be
        reached has died or is leaving (the scheduler lists a killed worker until it notices): it
        is left out, as the scheduler will leave it out. Any other error is a worker that cannot
        run extrutool (not installed: the call cannot be unpickled there)."""
        answered = {}
        for address, answer in answers.items():
            if isinstance(answer, OSError):  # distributed's CommClosedError included
                continue
            if isinstance(answer, BaseException):
                raise UsageError(
                    f"Dask worker {address} of {self.address} cannot run extrutool ({type(answer).__name__}: "
                    f"{answer}); install extrutool on every worker"
                )
            answered[address] = answer
        return answered

    def describe(self) -> dict[str, Any]:
        return {
            "engine": self.name,
            "scheduler": self.address,
            "workers": self.workers,
            "gl_workers": len(self.gl_workers),
        }

    def submit_bake(self, spec: BakeSpec, out: str) -> Any:
        future = self.client.submit(jobs.bake_map_on_cluster, spec, out, pure=False, retries=DASK_RETRIES)
        self._completed.add(future)
        return future

    def submit_job(self, job: Job, out: str, resume: bool, map_path: str | None) -> Any:
        resources = {GL_RESOURCE: 1} if job.preview is not None and self.gl_workers else None
        future = self.client.submit(
            jobs.run_job_on_cluster, job, out, resume, map_path, pure=False, retries=DASK_RETRIES, resources=resources
        )
        self._completed.add(future)
        return future

    def wait(self, futures: Collection[Any]) -> set[Any]:
        """At least one of ``futures`` that has ended (each future submitted is among them)."""
        return {next(self._completed)}

    def outcome(self, future: Any) -> Any:
        """The future's result; :class:`WorkerLost` when the cluster could not run it: its workers
        died more often than the scheduler allows, no worker able to run it was left for longer
        than the scheduler's ``no-workers-timeout``, or it was cancelled."""
        scheduler = self._distributed.scheduler
        try:
            return future.result()
        except self._distributed.client.FutureCancelledError as error:
            raise WorkerLost(f"the cluster cancelled it ({_first_line(error)})") from error
        except scheduler.KilledWorker as error:
            raise WorkerLost(f"every worker that ran it died ({_first_line(error)})") from error
        except (scheduler.NoValidWorkerError, scheduler.NoWorkerError) as error:
            needs = f" (with the resource {GL_RESOURCE})" if self.gl_workers else ""
            raise WorkerLost(f"no worker able to run it{needs} was left ({_first_line(error)})") from error

    def restart(self) -> None:
        """Nothing to do: the scheduler replaces lost workers' tasks itself."""

    def close(self, kill: bool = False, futures: Iterable[Any] = ()) -> None:
        if kill:
            self.client.cancel(list(futures), force=True)
        self.client.close()


def _first_line(error: BaseException) -> str:
    """Dask's messages run over several lines (the task's restrictions, hints): a job's error is one."""
    return next((line.strip() for line in str(error).splitlines() if line.strip()), type(error).__name__)
