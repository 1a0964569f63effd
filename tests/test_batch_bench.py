"""bench batch: its arithmetic on made-up runs whose figures are worked out by hand, and one real
``--quick`` run through the CLI whose report must hold together (every figure finite, the
Markdown's verdicts the JSON's, the summary recomputable from the runs it lists). No figure is
held against its target: those depend on the machine."""

from __future__ import annotations

import json
import math
import statistics

import pytest

from extrutool.bench.batch_bench import (
    FLEET_WORKERS,
    QUICK_SIZES,
    BatchRun,
    CommandTiming,
    report_markdown,
    summarise,
)
from extrutool.commands.main import main

MACHINE = {"processor": "x86_64", "cores": 2, "load": "0.1 0.2 0.3", "python": "3.11.7", "node": "v20.0.0"}


def _run(name: str, workers: int, jobs: int, wall_s: float, work_s: float, rss: list[float] | None = None) -> BatchRun:
    """A batch whose every job took ``work_s`` of apply, preview and validate (split 1:2:1), plus
    10 ms of digests and 20 ms more inside the job."""
    stages = {"digests": 0.01, "apply": work_s / 4, "preview": work_s / 2, "validate": work_s / 4}
    stages["total"] = sum(stages.values()) + 0.02
    return BatchRun(
        name=name,
        engine="dask" if name == "dask" else "local",
        workers=workers,
        jobs=jobs,
        wall_s=wall_s,
        stage_s={stage: [seconds] * jobs for stage, seconds in stages.items()},
        rss_mib=rss or [100.0] * jobs,
        worker_processes=workers,
    )


def _commands() -> list[CommandTiming]:
    # Two assets; each command 0.8 s more than its stage in the worker, except validate's second.
    return [
        CommandTiming("apply", [0.9, 0.9], [0.1, 0.1]),
        CommandTiming("preview", [1.0, 1.0], [0.2, 0.2]),
        CommandTiming("validate", [0.9, 1.3], [0.1, 0.1]),
    ]


def test_summary_figures_worked_out_by_hand():
    one = _run("local-1", 1, 10, wall_s=8.0, work_s=0.5)
    short = _run("short", 1, 10, wall_s=7.0, work_s=0.5)
    two = _run("local-2", 2, 10, wall_s=4.4, work_s=0.5)
    dask = _run("dask", 2, 10, wall_s=5.5, work_s=0.5)
    rss = [100.0 + job for job in range(50)]  # one MiB more per job
    memory = _run("memory", 1, 50, wall_s=31.0, work_s=0.5, rss=rss)
    summary = summarise(one, two, short, memory, dask, _commands())

    # (31 - 7) s over the short run's, over 40 extra jobs; each extra job did 0.5 s of its own work.
    assert summary.marginal_s == pytest.approx(0.6)
    assert summary.own_work_s == pytest.approx(0.5)
    assert summary.overhead_s == pytest.approx(0.1)
    parts = summary.overhead_parts_s
    assert list(parts.values()) == pytest.approx([0.01, 0.02, 0.07])
    assert summary.start_up_s == pytest.approx({"apply": 0.8, "preview": 0.8, "validate": 1.0})
    assert summary.per_command_start_up_s == pytest.approx(2.6 / 3)
    assert summary.commands_per_job_s == pytest.approx((2.8 + 3.2) / 2)
    assert summary.scaling == pytest.approx(8.0 / 4.4)
    assert summary.commands_ratio == pytest.approx(3.0 / 0.44)
    assert summary.commands_ratio_one_worker == pytest.approx(3.0 / 0.8)
    assert summary.dask_ratio == pytest.approx(0.8)
    assert summary.memory_early_job == 5
    assert summary.memory_ratio == pytest.approx(149.0 / 104.0)
    assert summary.per_worker_per_hour == pytest.approx(6000.0)
    verdicts = [target.met for target in summary.targets]
    # overhead 100 ms > 60; scaling 1.82 >= 1.7; commands 6.8x < 10; dask 0.80 < 0.85; memory 1.43 > 1.2
    assert verdicts == [False, True, False, False, False]

    text = report_markdown(summary, [one, two, dask, short, memory], _commands(), MACHINE, quick=True, seconds=60.0)
    targets = text.split("## Targets", 1)[1].split("##", 1)[0]
    assert "at most 60 ms: **NOT met**, 100 ms: 600 ms of batch wall time per job after warm-up, 500 ms" in targets
    assert "1.7x the throughput of 1 worker: **met**, 1.82x: 2.27 against 1.25 jobs/s over 10 assets" in targets
    assert "10x faster than as separate commands: **NOT met**, 6.8x: 0.440 s per job" in targets
    assert "**NOT met**, 0.80 of it: 1.82 against 2.27 jobs/s" in targets
    assert "RSS after job 50 at most 1.2x its RSS after job 5: **NOT met**, 1.433x: 149.0 MiB against 104.0" in targets
    assert "one worker **6,000** assets per hour, 100 workers **600,000**" in text


def test_the_cluster_is_reported_not_measured_without_dask():
    one, two = _run("local-1", 1, 4, 4.0, 0.5), _run("local-2", 2, 4, 2.5, 0.5)
    short, memory = _run("short", 1, 2, 3.0, 0.5), _run("memory", 1, 20, 12.0, 0.5)
    summary = summarise(one, two, short, memory, None, _commands())
    assert summary.dask_ratio is None
    assert [target.met for target in summary.targets][3] is None
    text = report_markdown(summary, [one, two, short, memory], _commands(), MACHINE, quick=True, seconds=1.0)
    assert "the LocalCluster within 15% of the local engine: **not measured** (Dask distributed is not" in text


def test_quick_bench_writes_a_consistent_report(tmp_path, capfd, gl):
    pytest.importorskip("distributed", reason="the test extra installs Dask distributed")
    assert main(["bench", "batch", "--quick", "--out", str(tmp_path)]) == 0
    text = (tmp_path / "bench-batch.md").read_text()
    data = json.loads((tmp_path / "bench-batch.json").read_text())  # allow_nan=False wrote it: finite

    assets, sample, short_jobs, memory_jobs = QUICK_SIZES
    runs = {run["name"]: run for run in data["runs"]}
    assert list(runs) == ["local-1", "local-2", "dask", "short", "memory"]
    expected = {"local-1": (1, assets), "local-2": (2, assets), "dask": (2, assets)}
    expected |= {"short": (1, short_jobs), "memory": (1, memory_jobs)}
    assert {name: (run["workers"], run["jobs"]) for name, run in runs.items()} == expected
    assert runs["local-1"]["worker_processes"] == runs["short"]["worker_processes"] == 1
    assert runs["memory"]["worker_processes"] == 1
    for run in runs.values():
        assert run["wall_s"] > 0 and run["jobs_per_s"] == pytest.approx(run["jobs"] / run["wall_s"])
        assert len(run["rss_mib"]) == run["jobs"] and min(run["rss_mib"]) > 0
        for stage, values in run["stage_s"].items():
            assert len(values) == run["jobs"] and all(math.isfinite(v) and v >= 0 for v in values), stage
        for job in range(run["jobs"]):  # a job's total holds its stages
            parts = sum(run["stage_s"][stage][job] for stage in ("digests", "apply", "preview", "validate"))
            assert 0 < parts <= run["stage_s"]["total"][job]
        assert all(run["stage_s"][stage][-1] > 0 for stage in ("apply", "preview", "validate"))

    one, two, short, memory = runs["local-1"], runs["local-2"], runs["short"], runs["memory"]
    summary = data["summary"]
    extra = memory["jobs"] - short["jobs"]
    marginal = (memory["wall_s"] - short["wall_s"]) / extra

    def work(run: dict) -> float:
        return sum(sum(run["stage_s"][stage]) for stage in ("apply", "preview", "validate"))

    assert summary["marginal_s"] == pytest.approx(marginal)
    assert summary["overhead_s"] == pytest.approx(marginal - (work(memory) - work(short)) / extra)
    assert sum(summary["overhead_parts_s"].values()) == pytest.approx(summary["overhead_s"])
    assert summary["scaling"] == pytest.approx(two["jobs_per_s"] / one["jobs_per_s"])
    assert summary["dask_ratio"] == pytest.approx(runs["dask"]["jobs_per_s"] / two["jobs_per_s"])
    early = summary["memory_early_job"]
    assert early == memory_jobs // 10
    assert summary["memory_ratio"] == pytest.approx(memory["rss_mib"][-1] / memory["rss_mib"][early - 1])
    assert summary["per_worker_per_hour"] == pytest.approx(3600 / marginal)
    assert data["fleet"]["per_hour"] == pytest.approx(FLEET_WORKERS * 3600 / marginal)

    commands = {timing["command"]: timing for timing in data["commands"]}
    assert list(commands) == ["apply", "preview", "validate"]
    per_job = 0.0
    for name, timing in commands.items():
        assert len(timing["wall_s"]) == len(timing["in_process_s"]) == sample
        # The in-process figure is the 1-worker batch's stage time for the same (last) assets.
        assert timing["in_process_s"] == one["stage_s"][name][-sample:]
        assert timing["start_up_s"] == pytest.approx(
            statistics.median(w - p for w, p in zip(timing["wall_s"], timing["in_process_s"], strict=True))
        )
        per_job += statistics.fmean(timing["wall_s"])
    assert summary["commands_per_job_s"] == pytest.approx(per_job)
    assert summary["commands_ratio"] == pytest.approx(per_job * two["jobs_per_s"])

    targets = data["targets"]
    assert len(targets) == 5
    lines = [line for line in text.split("## Targets", 1)[1].split("##", 1)[0].splitlines() if line.startswith("- ")]
    assert len(lines) == 5
    for line, target in zip(lines, targets, strict=True):
        assert all(math.isfinite(target[key]) for key in ("figure", "limit"))
        figure, limit = target["figure"], target["limit"]
        assert target["met"] == (figure <= limit if "at most" in target["name"] else figure >= limit)
        assert line.startswith(f"- {target['name']}: **{'met' if target['met'] else 'NOT met'}**, ")
    assert "Written by `extrutool bench batch --quick`" in text
    assert f"wrote {tmp_path / 'bench-batch.md'}" in capfd.readouterr().out
