"""``extrutool batch`` on real Dask clusters, all on 127.0.0.1: a LocalCluster of worker
processes, and a ``dask scheduler`` with ``dask worker`` processes started as a user starts them,
one of them killed mid-batch; the GL resource annotation; the errors given when no cluster can be
reached or Dask is not installed.

Every asset is one procedural box (a .glb with UVs, tests/procedural.py) under another name, so
any two outputs of one job table must be the same bytes wherever they were made, and the local
engine's outputs are the ground truth for the cluster's. (A .glb, not an OBJ: its workers need
not import trimesh, which on 2 cores costs seconds per worker process.)
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import distributed  # the test extra installs it (extrutool[dask]): never a skip
import psutil  # distributed's own dependency
import pytest

import extrutool.batch
from extrutool.gltf.validate import validate
from tests import procedural

REPO = Path(__file__).resolve().parent.parent
SHAPES = REPO / "assets" / "shapes.png"
HOST = "127.0.0.1"
#: How long a cluster may take to start, and a batch on it to end, before the test gives up
#: (generous: only a hang ever reaches them).
START_LIMIT_S = 60
BATCH_LIMIT_S = 240
#: Any temporary name an atomic write uses: ``.NAME.XXXXXXXX.tmp.SUFFIX``.
STAGED = re.compile(r"\.tmp(\.[A-Za-z0-9]+)?$")

PLAN = """\
[defaults]
depth = 0.02

[[job]]
input = "meshes/*.glb"
shape = "shapes/shapes.png"
tiles = [2, 2]
bake = {{ tileable = true }}
validate = {validate}
{preview}
"""


def _plan(folder: Path, assets: int, validate: bool = False) -> Path:
    """A plan over ``assets`` copies of the box, each previewed, in ``folder``. (Validation
    starts a node process per worker: only the test that checks the outputs' validity asks.)"""
    (folder / "meshes").mkdir(parents=True)
    (folder / "shapes").mkdir()
    shutil.copy(SHAPES, folder / "shapes" / "shapes.png")
    box = procedural.split_box(folder / "box.glb")
    for number in range(assets):
        shutil.copy(box, folder / "meshes" / f"box{number:02d}.glb")
    path = folder / "plan.toml"
    path.write_text(PLAN.format(preview='preview = { size = "96x96" }', validate=str(validate).lower()))
    return path


def _outputs(folder: Path) -> dict[str, bytes]:
    return {path.name: path.read_bytes() for path in sorted(folder.iterdir()) if path.is_file()}


def _staged_files(folder: Path) -> list[Path]:
    return [path for path in folder.rglob("*") if STAGED.search(path.name)]


def _worker_name(pid: int) -> str:
    return f"{os.uname().nodename}:{pid}"


def test_local_cluster_runs_a_plan_as_the_local_engine_does(tmp_path):
    plan = _plan(tmp_path / "plan", 6)
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, host=HOST, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        worker_names = {_worker_name(pid) for pid in client.run(os.getpid).values()}
        report = extrutool.batch.run(plan, tmp_path / "dask", scheduler=cluster.scheduler_address)
    local = extrutool.batch.run(plan, tmp_path / "local", workers=2)

    assert [r.status for r in report.jobs] == ["ok"] * 6, [r.error for r in report.jobs]
    assert [r.status for r in local.jobs] == ["ok"] * 6, [r.error for r in local.jobs]
    assert report.engine["engine"] == "dask" and report.engine["workers"] == 2
    assert report.exit_status == 0
    assert {r.worker for r in report.jobs} == worker_names, "the jobs were not spread over both workers"
    assert len(worker_names) == 2
    dask_outputs, local_outputs = _outputs(tmp_path / "dask"), _outputs(tmp_path / "local")
    assert len(dask_outputs) == 12  # a .glb and a .png per asset
    assert dask_outputs == local_outputs


class _Cluster:
    """A ``dask scheduler`` and ``dask worker`` processes, each in its own process group, so that
    killing a worker's group kills its nanny too (else the nanny starts it again)."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self.processes: list[subprocess.Popen] = []
        self.workers: list[subprocess.Popen] = []
        self.address = ""

    def _start(self, name: str, *arguments: str) -> subprocess.Popen:
        log = open(self.folder / f"{name}.log", "wb")  # noqa: SIM115 (closed with the process)
        process = subprocess.Popen(
            [sys.executable, "-m", "dask", *arguments],
            stdout=log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
        )
        log.close()
        self.processes.append(process)
        return process

    def start(self, worker_resources: list[str | None]) -> None:
        scheduler_file = self.folder / "scheduler.json"
        self._start(
            "scheduler",
            "scheduler",
            "--host",
            HOST,
            "--port",
            "0",
            "--no-dashboard",
            "--scheduler-file",
            str(scheduler_file),
        )
        for number, resources in enumerate(worker_resources):
            extra = ["--resources", resources] if resources else []
            self.workers.append(
                self._start(
                    f"worker{number}",
                    "worker",
                    "--scheduler-file",
                    str(scheduler_file),
                    "--nthreads",
                    "1",
                    "--host",
                    HOST,
                    "--no-dashboard",
                    *extra,
                )
            )
        deadline = time.monotonic() + START_LIMIT_S
        while not scheduler_file.is_file() or not scheduler_file.read_text().strip():
            assert time.monotonic() < deadline, f"the scheduler did not start:\n{self.logs()}"
            time.sleep(0.1)
        self.address = json.loads(scheduler_file.read_text())["address"]
        assert self.address.startswith(f"tcp://{HOST}:"), self.address
        with distributed.Client(self.address, timeout=START_LIMIT_S) as client:
            client.wait_for_workers(len(worker_resources), timeout=START_LIMIT_S)

    def worker_names(self, worker: subprocess.Popen) -> set[str]:
        """The names ("host:pid") a job run by ``worker`` reports: its nanny's child processes."""
        processes = [psutil.Process(worker.pid), *psutil.Process(worker.pid).children(recursive=True)]
        return {_worker_name(process.pid) for process in processes}

    def kill(self, process: subprocess.Popen) -> None:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, signal.SIGKILL)
        process.wait()

    def stop(self) -> None:
        for process in reversed(self.processes):
            self.kill(process)

    def logs(self) -> str:
        return "\n".join(
            f"--- {log.name}\n{log.read_text(errors='replace')[-3000:]}" for log in self.folder.glob("*.log")
        )


@contextlib.contextmanager
def _dask_cluster(folder: Path, worker_resources: list[str | None]) -> Iterator[_Cluster]:
    """A cluster of one worker per entry of ``worker_resources`` (its ``--resources``, if any),
    stopped whatever happens."""
    folder.mkdir()
    cluster = _Cluster(folder)
    try:
        cluster.start(worker_resources)
        yield cluster
    finally:
        cluster.stop()


def _jobs_on(client: distributed.Client, worker: str) -> list[str]:
    """The batch jobs the scheduler has given ``worker`` that it has not finished."""
    keys = client.processing(workers=[worker]).get(worker, ())
    return [str(key) for key in keys if str(key).startswith("run_job_on_cluster-")]


def test_a_batch_survives_a_worker_killed_mid_batch(tmp_path):
    assets = 12
    plan = _plan(tmp_path / "plan", assets, validate=True)
    out, report_file = tmp_path / "out", tmp_path / "report.json"
    with _dask_cluster(tmp_path / "cluster", [None, None]) as cluster:
        victim = cluster.workers[0]
        victim_names = cluster.worker_names(victim)
        command = [
            sys.executable,
            "-m",
            "extrutool",
            "batch",
            str(plan),
            "-o",
            str(out),
            "--scheduler",
            cluster.address,
            "--report",
            str(report_file),
        ]
        log = tmp_path / "batch.log"  # a file, not a pipe: nothing reads it until the batch ends
        with open(log, "wb") as output:
            batch = subprocess.Popen(command, stdout=output, stderr=subprocess.STDOUT, start_new_session=True)
        try:
            with distributed.Client(cluster.address, timeout=START_LIMIT_S) as observer:
                pids = observer.run(os.getpid)
                victim_address = next(a for a, pid in pids.items() if _worker_name(pid) in victim_names)
                deadline = time.monotonic() + BATCH_LIMIT_S
                # Killed mid-batch, holding a job: once some outputs exist and the scheduler has
                # a job on the victim (running, or next in its queue).
                while not (list(out.glob("*.glb")) and _jobs_on(observer, victim_address)):
                    assert batch.poll() is None, log.read_text()
                    assert time.monotonic() < deadline, f"no output appeared:\n{cluster.logs()}"
                    time.sleep(0.02)
                cluster.kill(victim)
            finished_before_the_kill = len(list(out.glob("*.glb")))
            batch.wait(timeout=BATCH_LIMIT_S)
        finally:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(batch.pid, signal.SIGKILL)
        said = log.read_text()
        assert batch.returncode == 0, said + cluster.logs()
        assert "Traceback" not in said and "extrutool: error" not in said, said

    report = json.loads(report_file.read_text())
    jobs = report["jobs"]
    assert report["engine"]["engine"] == "dask" and report["engine"]["workers"] == 2
    assert [job["status"] for job in jobs] == ["ok"] * assets, [job["error"] for job in jobs]
    assert finished_before_the_kill < assets, "the worker was killed after the batch's work was done"
    assert {job["worker"] for job in jobs} - victim_names, "the surviving worker ran nothing"
    assert len(jobs) == assets and report["totals"]["ok"] == assets
    glbs, pngs = sorted(out.glob("*.glb")), sorted(out.glob("*.png"))
    assert [p.stem for p in glbs] == [p.stem for p in pngs] == [f"box{n:02d}" for n in range(assets)]
    assert len({p.read_bytes() for p in glbs}) == 1, "one asset's output differs from the others'"
    assert len({p.read_bytes() for p in pngs}) == 1 and pngs[0].stat().st_size > 0
    checked = validate(glbs[0])
    assert checked.ok, checked
    assert _staged_files(out) == []


def test_preview_jobs_go_only_to_workers_with_the_gl_resource(tmp_path):
    plan = _plan(tmp_path / "plan", 6)
    # A second job table without preview, over other names, that either worker may take.
    (tmp_path / "plan" / "plain").mkdir()
    for number in range(4):
        shutil.copy(tmp_path / "plan" / "box.glb", tmp_path / "plan" / "plain" / f"plain{number}.glb")
    plan.write_text(plan.read_text() + '\n[[job]]\ninput = "plain/*.glb"\nshape = "shapes/shapes.png"\n')
    with _dask_cluster(tmp_path / "cluster", ["GL=1", None]) as cluster:
        gl_worker = cluster.workers[0]
        gl_names = cluster.worker_names(gl_worker)
        report = extrutool.batch.run(plan, tmp_path / "out", scheduler=cluster.address)
        # A cluster where no worker offers GL: nothing is restricted, the one worker left runs all.
        cluster.kill(gl_worker)
        without_gl = extrutool.batch.run(plan, tmp_path / "without-gl", scheduler=cluster.address)

    assert report.engine["gl_workers"] == 1
    assert [r.status for r in report.jobs] == ["ok"] * 10, [r.error for r in report.jobs]
    previewed = [r for r in report.jobs if "png" in r.outputs]
    assert len(previewed) == 6
    assert {r.worker for r in previewed} <= gl_names, "a preview job ran on a worker without GL"

    assert without_gl.engine["gl_workers"] == 0 and without_gl.engine["workers"] == 1
    assert [r.status for r in without_gl.jobs] == ["ok"] * 10, [r.error for r in without_gl.jobs]


def _batch_command(tmp_path: Path, *arguments: str, blocked: str | None = None) -> subprocess.CompletedProcess:
    plan = _plan(tmp_path / "plan", 1)
    argv = ["batch", str(plan), "-o", str(tmp_path / "out"), *arguments]
    block = f"sys.modules[{blocked!r}] = None; " if blocked else ""
    code = f"import sys; {block}from extrutool.commands.main import main; sys.exit(main({argv!r}))"
    # Dask's own setting for how long a connection may take: the batch honours it.
    environment = {**os.environ, "DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT": "1s"}
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=environment, timeout=120)


def test_an_unreachable_scheduler_is_one_line(tmp_path):
    done = _batch_command(tmp_path, "--scheduler", f"tcp://{HOST}:1")  # nothing listens on port 1
    assert done.returncode == 2, done.stderr
    assert done.stderr.count("\n") == 1 and "Traceback" not in done.stderr, done.stderr
    assert done.stderr.startswith(f"extrutool: error: cannot reach the Dask scheduler at tcp://{HOST}:1"), done.stderr
    assert not list((tmp_path / "out").glob("*.glb"))


def test_scheduler_without_dask_installed_is_one_line(tmp_path):
    done = _batch_command(tmp_path, "--scheduler", f"tcp://{HOST}:1", blocked="distributed")
    assert done.returncode == 2, done.stderr
    assert done.stderr.count("\n") == 1 and "Traceback" not in done.stderr, done.stderr
    assert "--scheduler needs Dask distributed: pip install 'extrutool[dask]'" in done.stderr, done.stderr


def test_a_preview_job_with_no_gl_worker_left_fails_in_one_line(tmp_path, monkeypatch):
    """The GL worker leaves before the job is placed, and the scheduler's no-workers-timeout
    (Dask's setting) fails the job instead of holding it: the engine reports the worker as lost,
    in one line. An in-process cluster: nothing here needs a network or a render."""
    import dask

    from extrutool.batch import job as jobs
    from extrutool.batch.engines import DaskEngine, WorkerLost

    # In-process workers would set this process's thread variables.
    monkeypatch.setattr(jobs, "configure_process", lambda threads: None)
    plan = extrutool.batch.load_plan(_plan(tmp_path / "plan", 1), tmp_path / "out")
    (tmp_path / "out").mkdir()
    with (
        dask.config.set({"distributed.scheduler.no-workers-timeout": "1s"}),
        distributed.LocalCluster(
            n_workers=1, threads_per_worker=1, processes=False, resources={"GL": 1}, dashboard_address=None
        ) as cluster,
    ):
        engine = DaskEngine(cluster.scheduler_address, plan.path.parent, tmp_path / "out")
        try:
            assert engine.describe()["gl_workers"] == 1
            cluster.scale(0)
            deadline = time.monotonic() + START_LIMIT_S
            while engine.client.scheduler_info()["workers"]:
                assert time.monotonic() < deadline, "the worker did not leave"
                time.sleep(0.05)
            future = engine.submit_job(plan.jobs[0], str(tmp_path / "out"), False, None)
            (ended,) = engine.wait([future])
            with pytest.raises(WorkerLost) as lost:
                engine.outcome(ended)
        finally:
            engine.close()
    message = str(lost.value)
    assert message.startswith("no worker able to run it (with the resource GL) was left"), message
    assert "\n" not in message
