"""``extrutool bench batch``: what ``extrutool batch`` saves over one command per step, how it
scales over workers and onto Dask, and whether a worker's memory stays flat.

Every run is a real batch (``extrutool.batch.run``) of the same kind of job on small procedural
assets: a quad or a box with UVs (a .glb written here), a small shared extrusion map, a small
preview and the Khronos validator. In one run, side by side:

- one local worker over the assets, two local workers, and a Dask ``LocalCluster`` of two
  single-threaded worker processes on 127.0.0.1, each batch from a cold start;
- one local worker over a few jobs, then at once over many more (the same assets again under
  other names), whose ``rss_mib`` in job order says whether memory stays flat; the long batch's
  extra jobs over the short one give the per-job cost of a warm worker: the two batches'
  difference in wall time, less their difference in the work the workers measured, per extra
  job, so start-up and warm-up cancel (run back to back, so the machine's load drifts little
  between them);
- a sample of the same jobs as separate commands (``extrutool apply``, ``preview`` and
  ``validate``, one process each, one after the other as a shell script runs them), each
  command's start-up being its wall time less the same stage's time in the warm worker.
"""

from __future__ import annotations

import json
import os
import statistics
import struct
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from extrutool.bench.startup_bench import machine_facts
from extrutool.core.fileio import write_bytes_atomic

#: A warm worker's cost per job beyond the job's own apply, preview and validate, in seconds.
OVERHEAD_TARGET_S = 0.060
#: Two local workers' throughput over one worker's, on two cores.
SCALING_TARGET = 1.7
#: The batch's throughput over the same jobs as separate commands.
COMMANDS_TARGET = 10.0
#: The LocalCluster's throughput at least this share of the local engine's (within 15%).
DASK_TARGET = 0.85
#: RSS after the last memory job over RSS after the tenth of them (job 1,000 over job 100).
MEMORY_TARGET = 1.2
#: The workers the projection assumes beside one.
FLEET_WORKERS = 100

#: (assets per batch, assets run as commands, jobs in the short batch before the memory run, jobs
#: in the memory run); --quick's are a test's.
FULL_SIZES = (200, 20, 5, 1000)
QUICK_SIZES = (6, 1, 2, 20)
#: The job every batch runs, as a plan's fields.
JOB_FIELDS = 'map = "maps/shared.png"\ndepth = 0.02\npreview = { size = "64x64" }\nvalidate = true\n'
#: The same options as commands take them (``{mesh}``, ``{glb}``, ``{png}``, ``{map}`` filled in).
COMMANDS = {
    "apply": ["apply", "{mesh}", "-m", "{map}", "-o", "{glb}", "--depth", "0.02"],
    "preview": ["preview", "{glb}", "-o", "{png}", "--size", "64x64"],
    "validate": ["validate", "{glb}"],
}
#: The stages that are a job's own work (what the commands do); digests and records are the batch's.
WORK_STAGES = tuple(COMMANDS)


@dataclass(frozen=True)
class BatchRun:
    """One batch: how it ran and what its workers measured, job by job in plan order."""

    name: str
    engine: str
    workers: int
    jobs: int
    wall_s: float
    stage_s: dict[str, list[float]]  # stage -> seconds per job ("total" included)
    rss_mib: list[float]
    worker_processes: int
    load: float = 0.0  # the machine's 1-minute load average as the batch started
    start_s: float = 0.0  # a cluster's own start, before the batch (not in wall_s)
    # CPU seconds of this process and the batch's processes (workers and their node validators,
    # counted once reaped); 0 for a cluster, whose processes outlive the batch.
    cpu_s: float = 0.0

    @property
    def cores_busy(self) -> float:
        """Cores the batch kept busy on average (0 where its CPU time is not known)."""
        return self.cpu_s / self.wall_s

    @property
    def jobs_per_s(self) -> float:
        return self.jobs / self.wall_s

    @property
    def work_s(self) -> float:
        """The jobs' own work, summed: apply, preview and validate as the workers timed them."""
        return sum(sum(self.stage_s.get(stage, [])) for stage in WORK_STAGES)

    def median(self, stage: str) -> float:
        values = self.stage_s.get(stage) or [0.0]
        return statistics.median(values)


@dataclass(frozen=True)
class CommandTiming:
    """One command run over the sample: its wall time per asset, and the same stage's in-process time."""

    command: str
    wall_s: list[float]
    in_process_s: list[float]

    @property
    def start_up_s(self) -> float:
        """The median over assets of the command's wall time less the warm worker's stage time."""
        return statistics.median(w - p for w, p in zip(self.wall_s, self.in_process_s, strict=True))


@dataclass(frozen=True)
class Target:
    name: str
    met: bool | None  # None: not measured
    figure: float | None
    limit: float
    detail: str


@dataclass
class Summary:
    """The figures the targets and the projection come from."""

    marginal_s: float  # a warm worker's wall time per extra job
    own_work_s: float  # the extra jobs' own work per job
    overhead_s: float  # marginal_s - own_work_s
    overhead_parts_s: dict[str, float]  # where the overhead goes, means over the memory run
    start_up_s: dict[str, float]  # command -> its start-up
    per_command_start_up_s: float
    commands_per_job_s: float
    scaling: float
    commands_ratio: float
    commands_ratio_one_worker: float
    dask_ratio: float | None
    memory_ratio: float
    memory_early_job: int
    per_worker_per_hour: float
    targets: list[Target] = field(default_factory=list)


def summarise(
    one: BatchRun,
    two: BatchRun,
    short: BatchRun,
    memory: BatchRun,
    dask: BatchRun | None,
    commands: Sequence[CommandTiming],
) -> Summary:
    """The targets from the runs: ``one`` and ``two`` local workers and ``dask`` over the same
    assets, ``short`` then ``memory`` one worker over a few and over many jobs of the same kind,
    and the ``commands`` sample."""
    extra = memory.jobs - short.jobs
    if extra <= 0:
        raise ValueError(f"the memory run needs more jobs than the short run ({memory.jobs} <= {short.jobs})")
    marginal = (memory.wall_s - short.wall_s) / extra
    if marginal <= 0:
        raise ValueError(f"the memory run's extra jobs took no time ({memory.wall_s:.3f} s, {short.wall_s:.3f} s)")
    own = (memory.work_s - short.work_s) / extra
    overhead = marginal - own
    per_job = {stage: statistics.fmean(values) for stage, values in memory.stage_s.items() if values}
    total = per_job.get("total", 0.0)
    digests = per_job.get("digests", 0.0)
    bookkeeping = total - sum(per_job.get(stage, 0.0) for stage in ("digests", *WORK_STAGES))
    parts = {  # they add up to the overhead: the last is what the worker's own clock does not see
        "digests (resume's content hashes)": digests,
        "in the job, outside its stages (staging, fsync, records, renames)": bookkeeping,
        "outside the job (dispatch, results, the runner)": overhead - digests - bookkeeping,
    }
    start_up = {timing.command: timing.start_up_s for timing in commands}
    per_command = statistics.fmean(start_up.values())
    commands_per_job = statistics.fmean(sum(values) for values in zip(*(t.wall_s for t in commands), strict=True))
    early = max(1, memory.jobs // 10)
    memory_ratio = memory.rss_mib[-1] / memory.rss_mib[early - 1]
    summary = Summary(
        marginal_s=marginal,
        own_work_s=own,
        overhead_s=overhead,
        overhead_parts_s=parts,
        start_up_s=start_up,
        per_command_start_up_s=per_command,
        commands_per_job_s=commands_per_job,
        scaling=two.jobs_per_s / one.jobs_per_s,
        commands_ratio=commands_per_job * two.jobs_per_s,
        commands_ratio_one_worker=commands_per_job * one.jobs_per_s,
        dask_ratio=None if dask is None else dask.jobs_per_s / two.jobs_per_s,
        memory_ratio=memory_ratio,
        memory_early_job=early,
        per_worker_per_hour=3600.0 / marginal,
    )
    summary.targets = _targets(summary, one, two, memory, dask)
    return summary


def _targets(s: Summary, one: BatchRun, two: BatchRun, memory: BatchRun, dask: BatchRun | None) -> list[Target]:
    ms = 1e3
    targets = [
        Target(
            f"a warm worker's cost per job beyond the job's own work at most {OVERHEAD_TARGET_S * ms:.0f} ms",
            s.overhead_s <= OVERHEAD_TARGET_S,
            s.overhead_s,
            OVERHEAD_TARGET_S,
            f"{s.overhead_s * ms:.0f} ms: {s.marginal_s * ms:.0f} ms of batch wall time per job after warm-up, "
            f"{s.own_work_s * ms:.0f} ms of it the job's apply, preview and validate; against "
            f"{s.per_command_start_up_s * ms:.0f} ms of start-up per command today (mean of "
            + ", ".join(f"{name} {value * ms:.0f} ms" for name, value in s.start_up_s.items())
            + ")",
        ),
        Target(
            f"2 local workers at least {SCALING_TARGET:g}x the throughput of 1 worker",
            s.scaling >= SCALING_TARGET,
            s.scaling,
            SCALING_TARGET,
            f"{s.scaling:.2f}x: {two.jobs_per_s:.2f} against {one.jobs_per_s:.2f} jobs/s over {one.jobs} assets, "
            "each batch's whole wall time (its start-up included)" + _cores_note(one, two),
        ),
        Target(
            f"{two.jobs} jobs through `batch` at least {COMMANDS_TARGET:g}x faster than as separate commands",
            s.commands_ratio >= COMMANDS_TARGET,
            s.commands_ratio,
            COMMANDS_TARGET,
            f"{s.commands_ratio:.1f}x: {two.wall_s / two.jobs:.3f} s per job through `batch` (2 workers, the default "
            f"on 2 cores) against {s.commands_per_job_s:.3f} s per job as 3 commands; with 1 worker "
            f"{s.commands_ratio_one_worker:.1f}x",
        ),
    ]
    if dask is None:
        targets.append(Target("the LocalCluster within 15% of the local engine", None, None, DASK_TARGET, ""))
    else:
        assert s.dask_ratio is not None
        targets.append(
            Target(
                "the LocalCluster within 15% of the local engine's throughput (2 workers each)",
                s.dask_ratio >= DASK_TARGET,
                s.dask_ratio,
                DASK_TARGET,
                f"{s.dask_ratio:.2f} of it: {dask.jobs_per_s:.2f} against {two.jobs_per_s:.2f} jobs/s",
            )
        )
    targets.append(
        Target(
            f"a worker's RSS after job {memory.jobs:,} at most {MEMORY_TARGET:g}x its RSS after job "
            f"{s.memory_early_job:,}",
            s.memory_ratio <= MEMORY_TARGET,
            s.memory_ratio,
            MEMORY_TARGET,
            f"{s.memory_ratio:.3f}x: {memory.rss_mib[-1]:.1f} MiB against {memory.rss_mib[s.memory_early_job - 1]:.1f} "
            "MiB",
        )
    )
    return targets


def _spin(seconds: float) -> int:
    """A plain CPU loop for about ``seconds``: how many rounds it made."""
    rounds, end = 0, time.perf_counter() + seconds
    while time.perf_counter() < end:
        sum(range(1000))
        rounds += 1
    return rounds


def two_process_scaling(seconds: float) -> float:
    """What the machine itself gives two processes: the rounds two copies of a plain CPU loop
    make side by side, over the rounds one makes alone in the same time. Two independent cores
    give 2; two vCPUs that share a physical core or its caches give less, and bound any batch."""
    import multiprocessing

    context = multiprocessing.get_context("spawn")
    with context.Pool(2) as pool:
        pool.map(_spin, [0.05, 0.05])  # started: the interpreters' start is not the loop's
        before = pool.apply(_spin, (seconds,))
        together = sum(pool.map(_spin, [seconds, seconds]))
        after = pool.apply(_spin, (seconds,))
    return together / max(before, after)  # alone at its best: a moment of other load does not flatter


def _cores_note(one: BatchRun, two: BatchRun) -> str:
    """What bounds the scaling: the cores one worker already keeps busy (its node validator
    works beside it, llvmpipe draws on two threads), measured as CPU time over wall time."""
    if not (one.cpu_s and two.cpu_s):
        return ""
    cores = os.cpu_count() or 1
    per_job_one, per_job_two = one.cpu_s / one.jobs, two.cpu_s / two.jobs
    return (
        f"; 1 worker alone kept {one.cores_busy:.2f} cores busy and 2 workers {two.cores_busy:.2f} (CPU time over "
        f"wall time, node's validation beside each worker included), so {cores} idle cores would allow "
        f"{cores / one.cores_busy:.2f}x; but a job cost {per_job_one * 1e3:.0f} ms of CPU alone and "
        f"{per_job_two * 1e3:.0f} ms with two at once ({per_job_two / per_job_one:.2f}x)"
    )


def report_markdown(
    summary: Summary,
    runs: Sequence[BatchRun],
    commands: Sequence[CommandTiming],
    machine: Mapping[str, object],
    *,
    quick: bool,
    seconds: float,
) -> str:
    """The report: the targets with their verdicts and figures, the projection, every batch and
    every command."""
    ms = 1e3
    sample = len(commands[0].wall_s) if commands else 0
    by_name = {run.name: run for run in runs}
    lines = [
        "# Batch benchmark",
        "",
        "Written by `extrutool bench batch" + (" --quick" if quick else "") + "`; rerun it to refresh. "
        f"Machine: {machine.get('processor')}, {machine.get('cores')} cores, load average {machine.get('load')} "
        f"at the start; Python {machine.get('python')}, node {machine.get('node') or '(none)'}, renderer "
        f"{machine.get('renderer')}; total {seconds:.0f} s. Two copies of a plain CPU loop side by side made "
        f"{machine.get('two_process_scaling', 0):.2f}x the rounds of one alone: what this machine's cores give two "
        "processes before any batch runs.",
        "",
        f"Every job: a small procedural mesh (a quad or a box with UVs, a .glb) with a shared 64x64 extrusion map "
        f"applied, a 64x64 preview and the Khronos validator. Each batch is `extrutool.batch.run` from a cold start "
        f"(worker processes spawned and warmed inside its wall time); the LocalCluster's own start is not in its "
        f"wall time. The warm worker's cost per job is the memory run's wall time less the short run's (just before "
        f"it, the first of the same assets), less "
        f"the difference in the jobs' own work (apply, preview and validate as the worker timed them), over the "
        f"memory run's extra jobs: start-up and warm-up cancel. The commands are the last {sample} of the same assets "
        f"run as `extrutool apply`, `extrutool preview` and `extrutool validate`, one process each, one after the "
        f"other (not all {by_name['local-1'].jobs}: that would take too long); their rate per job is compared with "
        f"the batch's. A command's start-up is the median over those assets of its wall time less the same stage "
        f"in the 1-worker batch. RSS is each job's `rss_mib`, the worker process's own resident memory after the "
        f"job (its node validator, a child process, not included).",
        "",
        "## Targets",
        "",
    ]
    for target in summary.targets:
        verdict = "not measured" if target.met is None else "met" if target.met else "NOT met"
        figures = f", {target.detail}" if target.detail else " (Dask distributed is not installed)"
        lines.append(f"- {target.name}: **{verdict}**{figures}.")
    fleet = summary.per_worker_per_hour * FLEET_WORKERS
    lines += [
        "",
        "## Assets per hour",
        "",
        f"From a warm worker's {summary.marginal_s * ms:.0f} ms per job (after warm-up, one worker), assuming "
        f"throughput scales linearly with workers at that measured per-worker rate (one core per worker, inputs "
        f"and outputs never the bottleneck): one worker **{summary.per_worker_per_hour:,.0f}** assets per hour, "
        f"{FLEET_WORKERS} workers **{fleet:,.0f}**. As separate commands, one after the other: "
        f"{3600.0 / summary.commands_per_job_s:,.0f} per hour.",
        "",
        "## Batches",
        "",
        "| batch | engine | workers | jobs | wall s | jobs/s | median apply / preview / validate / job total ms "
        "| RSS first / last MiB | cores busy | load at start |",
        "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for run in runs:
        stages = " / ".join(f"{run.median(stage) * ms:.0f}" for stage in (*WORK_STAGES, "total"))
        lines.append(
            f"| {run.name} | {run.engine} | {run.workers} | {run.jobs} | {run.wall_s:.2f} | {run.jobs_per_s:.2f} "
            f"| {stages} | {run.rss_mib[0]:.0f} / {run.rss_mib[-1]:.0f} "
            f"| {f'{run.cores_busy:.2f}' if run.cpu_s else '-'} | {run.load:.1f} |"
        )
    lines += [
        "",
        "Where a warm worker's time per job beyond the job's own work goes (the first two are means over the memory "
        "run's jobs as the worker timed them, the last the rest of the overhead):",
        "",
        "| part | ms per job |",
        "| --- | ---: |",
    ]
    lines += [f"| {part} | {value * ms:.1f} |" for part, value in summary.overhead_parts_s.items()]
    lines += [
        "",
        "## Commands",
        "",
        f"Over {sample} assets, medians:",
        "",
        "| command | wall s | the same stage in a warm worker s | start-up s |",
        "| --- | ---: | ---: | ---: |",
    ]
    for timing in commands:
        lines.append(
            f"| `extrutool {timing.command}` | {statistics.median(timing.wall_s):.3f} "
            f"| {statistics.median(timing.in_process_s):.3f} | {timing.start_up_s:.3f} |"
        )
    lines.append("")
    return "\n".join(lines)


# --- The assets and the runs ------------------------------------------------------------------


def write_glb(mesh: Any, path: Path) -> Path:
    """A plain glTF binary of ``mesh`` (positions, normals, UVs, triangles), written by hand so
    the inputs are not extrutool's own output."""
    import numpy as np

    from extrutool.gltf.constants import ARRAY_BUFFER, COMPONENT_DTYPES, ELEMENT_ARRAY_BUFFER, FLOAT_COMPONENT

    unsigned_short = next(code for code, dtype in COMPONENT_DTYPES.items() if dtype is np.uint16)
    arrays = [
        (np.asarray(mesh.positions, np.float32), "VEC3", FLOAT_COMPONENT, ARRAY_BUFFER),
        (np.asarray(mesh.normals, np.float32), "VEC3", FLOAT_COMPONENT, ARRAY_BUFFER),
        (np.asarray(mesh.uvs, np.float32), "VEC2", FLOAT_COMPONENT, ARRAY_BUFFER),
        (np.asarray(mesh.indices, np.uint16).reshape(-1), "SCALAR", unsigned_short, ELEMENT_ARRAY_BUFFER),
    ]
    blob, views, accessors = b"", [], []
    for index, (array, kind, component, target) in enumerate(arrays):
        blob += b"\0" * (-len(blob) % 4)
        views.append({"buffer": 0, "byteOffset": len(blob), "byteLength": array.nbytes, "target": target})
        accessor = {"bufferView": index, "componentType": component, "count": len(array), "type": kind}
        if index == 0:
            accessor |= {"min": array.min(axis=0).tolist(), "max": array.max(axis=0).tolist()}
        accessors.append(accessor)
        blob += array.tobytes()
    blob += b"\0" * (-len(blob) % 4)
    document = {
        "asset": {"version": "2.0", "generator": "extrutool bench batch"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [
            {
                "name": mesh.name,
                "primitives": [
                    {"attributes": {"POSITION": 0, "NORMAL": 1, "TEXCOORD_0": 2}, "indices": 3, "material": 0}
                ],
            }
        ],
        "materials": [{"name": "surface"}],
        "accessors": accessors,
        "bufferViews": views,
        "buffers": [{"byteLength": len(blob)}],
    }
    text = json.dumps(document, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 4)
    chunks = struct.pack("<II", len(text), 0x4E4F534A) + text + struct.pack("<II", len(blob), 0x004E4942) + blob
    path.write_bytes(struct.pack("<4sII", b"glTF", 2, 12 + len(chunks)) + chunks)
    return path


def write_assets(folder: Path, names: Sequence[str]) -> list[Path]:
    """Quads and boxes of slightly different sizes (so no two assets are the same bytes), one per name."""
    from extrutool.demo import builtin

    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for number, name in enumerate(names):
        variant = number % 200  # the memory run's extra assets repeat the first ones' shapes
        mesh = builtin.box(0.5 + 0.001 * variant) if variant % 2 else builtin.quad(1.0 + 0.001 * variant, 1.0)
        paths.append(write_glb(mesh, folder / f"{name}.glb"))
    return paths


def write_project(folder: Path, assets: int, short_jobs: int, memory_jobs: int) -> dict[str, Path]:
    """The shared map, the assets and a plan per run: ``assets`` (the scaling runs),
    ``memory_jobs`` (the memory run, the first ``assets`` of them the same shapes again) and the
    short run over the first ``short_jobs`` of those."""
    import numpy as np

    from extrutool.baking.bake import bake
    from extrutool.baking.extrusion_map import save_map

    (folder / "maps").mkdir(parents=True, exist_ok=True)
    rows, columns = np.mgrid[0:64, 0:64]
    save_map(bake((rows - 31.5) ** 2 + (columns - 31.5) ** 2 < 20.0**2), folder / "maps" / "shared.png")
    write_assets(folder / "meshes", [f"asset{n:04d}" for n in range(assets)])
    write_assets(folder / "memory", [f"job{n:04d}" for n in range(memory_jobs)])
    plans = {}
    for name, meshes in (("assets", '"meshes/*.glb"'), ("memory", '"memory/*.glb"')):
        plans[name] = folder / f"{name}.toml"
        plans[name].write_text(f"[[job]]\ninput = {meshes}\n{JOB_FIELDS}", encoding="utf-8")
    first = json.dumps([f"memory/job{n:04d}.glb" for n in range(short_jobs)])
    plans["short"] = folder / "short.toml"
    plans["short"].write_text(f"[[job]]\ninput = {first}\n{JOB_FIELDS}", encoding="utf-8")
    return plans


def run_batch(name: str, plan: Path, out: Path, **engine: Any) -> tuple[BatchRun, list[Any]]:
    """One batch into the fresh folder ``out``; every job must succeed."""
    from extrutool.batch import run

    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else 0.0
    before = os.times()
    report = run(plan, out, progress=False, **engine)
    after = os.times()
    local = "scheduler" not in engine  # a cluster's processes are not reaped by the batch
    cpu = sum(after[:4]) - sum(before[:4]) if local else 0.0
    bad = [result for result in report.jobs if result.status != "ok"]
    if bad or not report.jobs:
        detail = f"{bad[0].label}: {bad[0].error}" if bad else "no jobs"
        raise RuntimeError(f"bench batch: {name}: {len(bad)} of {len(report.jobs)} jobs failed ({detail})")
    stages = ("digests", *WORK_STAGES, "total")
    measured = BatchRun(
        name=name,
        engine=report.engine["engine"],
        workers=int(report.engine["workers"]),
        jobs=len(report.jobs),
        wall_s=report.wall_s,
        stage_s={stage: [result.timings.get(stage, 0.0) for result in report.jobs] for stage in stages},
        rss_mib=[result.rss_mib for result in report.jobs],
        worker_processes=len({result.worker for result in report.jobs}),
        load=load,
        cpu_s=cpu,
    )
    return measured, report.jobs


def run_commands(project: Path, count: int, in_process: Mapping[str, Mapping[str, float]]) -> list[CommandTiming]:
    """The last ``count`` assets as three commands each, one process after another; ``in_process``:
    input file name -> the warm worker's stage times for it."""
    # The batch's last assets: their stage times are a warm worker's, not the first job's.
    meshes = sorted((project / "meshes").glob("*.glb"))[-count:]
    folder = project / "commands"
    folder.mkdir()
    walls: dict[str, list[float]] = {command: [] for command in COMMANDS}
    stages: dict[str, list[float]] = {command: [] for command in COMMANDS}
    for mesh in meshes:
        words = {"mesh": str(mesh), "map": str(project / "maps" / "shared.png")}
        words |= {"glb": str(folder / f"{mesh.stem}.glb"), "png": str(folder / f"{mesh.stem}.png")}
        for command, template in COMMANDS.items():
            argv = [sys.executable, "-m", "extrutool", *(word.format(**words) for word in template)]
            started = time.perf_counter()
            done = subprocess.run(argv, capture_output=True, text=True, check=False)
            walls[command].append(time.perf_counter() - started)
            if done.returncode != 0:
                detail = (done.stderr.strip().splitlines() or ["no message"])[-1][:300]
                raise RuntimeError(f"bench batch: extrutool {command} failed (exit {done.returncode}): {detail}")
            stages[command].append(in_process[mesh.name][command])
    return [CommandTiming(command, walls[command], stages[command]) for command in COMMANDS]


def run_dask(plan: Path, out: Path) -> BatchRun | None:
    """The plan on a fresh LocalCluster of two single-threaded worker processes; None without Dask."""
    try:
        import distributed
    except ImportError:
        return None
    started = time.perf_counter()
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
    ) as cluster:
        start_s = time.perf_counter() - started
        measured, _ = run_batch("dask", plan, out, scheduler=cluster.scheduler_address)
    return BatchRun(**{**asdict(measured), "start_s": start_s})


def _renderer() -> str:
    """The GL renderer the workers use, asked in a child process: this one stays without a context."""
    script = "from extrutool.render.context import renderer_name; print(renderer_name())"
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=False)
    return done.stdout.strip() or "(no OpenGL)"


def run(out_dir: str | os.PathLike[str] = "docs", *, quick: bool = False, log: Callable[[str], None] = print) -> Path:
    """Run the batches and the commands; write ``bench-batch.md`` and ``bench-batch.json`` into ``out_dir``."""
    started = time.perf_counter()
    folder = Path(out_dir)
    folder.mkdir(parents=True, exist_ok=True)
    assets, sample, short_jobs, memory_jobs = QUICK_SIZES if quick else FULL_SIZES
    machine = machine_facts()
    machine["renderer"] = _renderer()
    machine["two_process_scaling"] = round(two_process_scaling(0.3 if quick else 2.0), 3)
    with tempfile.TemporaryDirectory(prefix="extrutool-bench-batch-") as scratch:
        project = Path(scratch)
        plans = write_project(project, assets, short_jobs, memory_jobs)
        log(f"bench batch: 1 local worker, {assets} jobs")
        one, one_jobs = run_batch("local-1", plans["assets"], project / "out-1", workers=1)
        log(f"bench batch: 2 local workers, {assets} jobs")
        two, _ = run_batch("local-2", plans["assets"], project / "out-2", workers=2)
        log(f"bench batch: LocalCluster, 2 workers, {assets} jobs")
        dask = run_dask(plans["assets"], project / "out-dask")
        log(f"bench batch: {sample} assets as separate commands")
        in_process = {Path(result.input).name: result.timings for result in one_jobs}
        commands = run_commands(project, sample, in_process)
        log(f"bench batch: 1 local worker, {short_jobs} jobs, then {memory_jobs} jobs (memory)")
        short, _ = run_batch("short", plans["short"], project / "out-short", workers=1)
        memory, _ = run_batch("memory", plans["memory"], project / "out-memory", workers=1)
    runs = [one, two, *([dask] if dask else []), short, memory]
    summary = summarise(one, two, short, memory, dask, commands)
    seconds = time.perf_counter() - started
    text = report_markdown(summary, runs, commands, machine, quick=quick, seconds=seconds)
    report_path = folder / "bench-batch.md"
    write_bytes_atomic(report_path, text.encode("utf-8"))
    data = {
        "machine": machine,
        "quick": quick,
        "seconds": seconds,
        "sizes": {"assets": assets, "command_sample": sample, "short_jobs": short_jobs, "memory_jobs": memory_jobs},
        "targets": [asdict(target) for target in summary.targets],
        "summary": {key: value for key, value in asdict(summary).items() if key != "targets"},
        "fleet": {"workers": FLEET_WORKERS, "per_hour": summary.per_worker_per_hour * FLEET_WORKERS},
        "runs": [{**asdict(run), "jobs_per_s": run.jobs_per_s} for run in runs],
        "commands": [{**asdict(timing), "start_up_s": timing.start_up_s} for timing in commands],
    }
    write_bytes_atomic(folder / "bench-batch.json", json.dumps(data, indent=1, allow_nan=False).encode("utf-8"))
    for target in summary.targets:
        verdict = "not measured" if target.met is None else "met" if target.met else "NOT met"
        log(f"bench batch: {target.name}: {verdict} ({target.detail or target.figure})")
    return report_path


if __name__ == "__main__":
    run(sys.argv[1] if len(sys.argv) > 1 else "docs", quick="--quick" in sys.argv)
