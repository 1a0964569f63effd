"""``extrutool batch``: plans checked before any work, jobs that fail alone, the bake cache, resume
by content, kills and Ctrl-C that leave no partial file, and outputs equal to the commands'."""

from __future__ import annotations

import argparse
import importlib
import json
import os
import re
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from extrutool.batch.plan import APPLY_FIELDS, BAKE_FIELDS, LIMIT_FIELDS, PREVIEW_FIELDS, PlanError, load_plan
from extrutool.batch.runner import run, sweep_staged
from extrutool.commands.main import COMMANDS, main
from extrutool.core.images import write_image
from extrutool.demo import builtin
from tests import procedural
from tests.conftest import deliberately_invalid

REPO = Path(__file__).resolve().parents[1]
#: The names of staged and atomic temporary files (what must never be left behind).
STAGED = re.compile(r"^\..+\.tmp(\.\w+)?$")


def _shape(path: Path, size: int = 48) -> Path:
    y, x = np.mgrid[:size, :size]
    disc = ((x - size / 2 + 0.5) ** 2 + (y - size / 2 + 0.5) ** 2 <= (size / 3) ** 2).astype(np.uint8) * 255
    write_image(disc, path)
    return path


def _project(folder: Path, meshes: int = 3, plan: str | None = None) -> Path:
    """A plan folder: ``meshes`` quads as OBJ files, a shape, and the plan (default: bake, preview)."""
    (folder / "meshes").mkdir(parents=True)
    for number in range(meshes):
        builtin.write_obj(builtin.quad(1.0 + 0.1 * number, 1.0), folder / "meshes" / f"quad{number:02d}.obj")
    _shape(folder / "disc.png")
    plan_path = folder / "plan.toml"
    plan_path.write_text(
        textwrap.dedent(
            plan
            or """
            [defaults]
            depth = 0.05

            [[job]]
            input = "meshes/*.obj"
            shape = "disc.png"
            tiles = [2, 2]
            preview = { size = "48x48" }
            """
        )
    )
    return plan_path


def _cli(*argv: str | Path, timeout: float = 240) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "extrutool", *map(str, argv)],
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
        cwd=REPO,
    )


def _staged_files(folder: Path) -> list[Path]:
    return [p for p in folder.rglob("*") if STAGED.match(p.name)]


# A bad plan: one line naming the plan, the job and the field, exit 2, and no work done.

_BAD_PLANS = {
    "unknown field": (
        '[[job]]\ninput = "meshes/*.obj"\nshape = "disc.png"\ndepht = 0.1\n',
        "job 1: field 'depht'",
        "did you mean 'depth'",
    ),
    "wrong type": (
        '[[job]]\ninput = "meshes/*.obj"\nshape = "disc.png"\ndepth = "deep"\n',
        "job 1: field 'depth'",
        "must be a number",
    ),
    "negative depth": (
        '[[job]]\ninput = "meshes/*.obj"\nshape = "disc.png"\ndepth = -1\n',
        "field 'depth'",
        "positive",
    ),
    "missing depth": ('[[job]]\ninput = "meshes/*.obj"\nshape = "disc.png"\n', "job 1: field 'depth'", "missing"),
    "glob matches nothing": (
        '[defaults]\ndepth = 0.1\n[[job]]\ninput = "props/*.glb"\nshape = "disc.png"\n',
        "job 1: field 'input'",
        "matches no file",
    ),
    "shape and map": (
        '[defaults]\ndepth = 0.1\n[[job]]\ninput = "meshes/*.obj"\nshape = "disc.png"\nmap = "m.png"\n',
        "field 'shape'",
        "exactly one",
    ),
    "clashing outputs": (
        '[defaults]\ndepth = 0.1\n[[job]]\ninput = "meshes/*.obj"\nshape = "disc.png"\n'
        '[[job]]\ninput = "meshes/quad01.obj"\nshape = "disc.png"\ntiles = [3, 3]\n',
        "job 2: field 'output'",
        "job 2 meshes/quad01.obj and job 1 meshes/quad01.obj would both write quad01.glb",
    ),
    "fixed output for many": (
        '[defaults]\ndepth = 0.1\n[[job]]\ninput = "meshes/*.obj"\nshape = "disc.png"\noutput = "one"\n',
        "field 'output'",
        "{stem}",
    ),
    "output outside": (
        '[defaults]\ndepth = 0.1\n[[job]]\ninput = "meshes/quad00.obj"\nshape = "disc.png"\noutput = "../x"\n',
        "field 'output'",
        "inside the output folder",
    ),
    "unknown preview field": (
        '[defaults]\ndepth = 0.1\n[[job]]\ninput = "meshes/*.obj"\nshape = "disc.png"\npreview = { sise = "8x8" }\n',
        "job 1: field 'preview.sise'",
        "did you mean 'size'",
    ),
    "bad preview value": (
        '[defaults]\ndepth = 0.1\n[[job]]\ninput = "meshes/*.obj"\nshape = "disc.png"\npreview = { size = "0x8" }\n',
        "field 'preview.size'",
        "WIDTHxHEIGHT",
    ),
    "preview meaning": (
        '[defaults]\ndepth = 0.1\n[[job]]\ninput = "meshes/*.obj"\nshape = "disc.png"\n'
        "preview = { eye = [1, 1, 1], target = [1, 1, 1] }\n",
        "job 1: field 'preview'",
        "eye",
    ),
    "bad bake option": (
        '[defaults]\ndepth = 0.1\n[[job]]\ninput = "meshes/*.obj"\nshape = "disc.png"\nbake = { edt = "fast" }\n',
        "field 'bake.edt'",
        "exact",
    ),
    "unwrap option alone": (
        '[defaults]\ndepth = 0.1\n[[job]]\ninput = "meshes/*.obj"\nshape = "disc.png"\nresolution = 512\n',
        "field 'resolution'",
        "unwrap = true",
    ),
    "defaults error": (
        '[defaults]\ntiles = [0, 1]\n[[job]]\ninput = "meshes/*.obj"\nshape = "disc.png"\n',
        "defaults: field 'tiles'",
        "positive",
    ),
    "not toml": ("[[job]\n", "not valid TOML", ""),
    "no job": ("[defaults]\ndepth = 0.1\n", "job", "at least one [[job]]"),
    "unknown table": ('[jobs]\ninput = "x"\n', "top level: 'jobs'", "unknown table"),
    "absolute input": (
        '[defaults]\ndepth = 0.1\n[[job]]\ninput = "/etc/passwd"\nshape = "disc.png"\n',
        "field 'input'",
        "relative",
    ),
    "output onto its map": (
        '[defaults]\ndepth = 0.1\n[[job]]\ninput = "meshes/quad00.obj"\nmap = "../out/quad00.png"\npreview = true\n',
        "job 1: field 'output'",
        "quad00.png would overwrite a file the batch reads (job 1 meshes/quad00.obj's map)",
    ),
    "output onto its texture": (
        '[defaults]\ndepth = 0.1\n[[job]]\ninput = "../out/quad00.obj"\nshape = "disc.png"\npreview = true\n'
        'output = "{stem}-tex"\n',
        "job 1: field 'output'",
        "quad00-tex.png would overwrite a file the batch reads (job 1 ../out/quad00.obj's input "
        "../out/quad00.obj reads)",
    ),
    "placeholder": (
        '[defaults]\ndepth = 0.1\n[[job]]\ninput = "meshes/*.obj"\nshape = "disc.png"\noutput = "{stem}-{stem.x}"\n',
        "field 'output'",
        '"{dir}"',
    ),
    "control character": (
        '[defaults]\ndepth = 0.1\n[[job]]\ninput = "meshes/*.obj"\nshape = "disc.png"\noutput = "{stem}\\u0000"\n',
        "field 'output'",
        "control characters",
    ),
    "only outputs match": (
        '[defaults]\ndepth = 0.1\n[[job]]\ninput = "../out/*.glb"\nshape = "disc.png"\n',
        "field 'input'",
        "only files inside the output folder",
    ),
    "bad validate": (
        '[defaults]\ndepth = 0.1\n[[job]]\ninput = "meshes/*.obj"\nshape = "disc.png"\nvalidate = "strict"\n',
        "field 'validate'",
        '"errors"',
    ),
    "not a mesh": (
        '[defaults]\ndepth = 0.1\n[[job]]\ninput = "disc.png"\nshape = "disc.png"\n',
        "field 'input'",
        "not a mesh",
    ),
}


@pytest.mark.parametrize("case", sorted(_BAD_PLANS))
def test_a_bad_plan_is_one_line_naming_plan_job_and_field_before_any_work(tmp_path, capfd, case):
    text, where, problem = _BAD_PLANS[case]
    plan = _project(tmp_path / "project", plan=text)
    out = tmp_path / "out"
    if "../out/" in text:  # files the plan reads that sit where its outputs go
        out.mkdir()
        builtin.write_obj(builtin.quad(), out / "quad00.obj")
        (out / "quad00.obj").write_text("mtllib quad00.mtl\nusemtl m\n" + (out / "quad00.obj").read_text())
        (out / "quad00.mtl").write_text("newmtl m\nmap_Kd quad00-tex.png\n")
        _shape(out / "quad00-tex.png")
        _shape(out / "quad00.png")
        deliberately_invalid(out / "old.glb").write_bytes(b"")
    before = sorted(out.rglob("*")) if out.exists() else None
    status = main(["batch", str(plan), "-o", str(out)])
    _, err = capfd.readouterr()
    assert status == 2, err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert err.startswith(f"extrutool: error: {plan}: "), err
    assert where in err and problem in err, err
    after = sorted(out.rglob("*")) if out.exists() else None
    assert after == before, "a bad plan must stop the batch before any work"


def test_the_plan_takes_every_option_of_apply_bake_and_preview_by_its_long_name():
    """The plan's fields are the commands' flags (dashes as underscores), both ways."""

    def long_options(command: str, leave_out: set[str]) -> set[str]:
        parser = argparse.ArgumentParser()
        importlib.import_module(COMMANDS[command][0]).add_arguments(parser)
        names = {o[2:].replace("-", "_") for a in parser._actions for o in a.option_strings if o.startswith("--")}
        return names - leave_out - {"help"}

    limits = set(LIMIT_FIELDS)
    assert long_options("apply", {"map", "output"} | limits) == set(APPLY_FIELDS)
    assert long_options("bake", {"output", "atlas_padding"} | limits) == set(BAKE_FIELDS)
    assert long_options("preview", {"output", "orbit", "cameras", "sheet", "stats"} | limits) == set(PREVIEW_FIELDS)


@pytest.fixture
def project(tmp_path):
    return _project(tmp_path / "project")


def test_a_batch_writes_outputs_equal_to_the_commands(tmp_path, capfd, gl):
    """The same options through the plan and through bake, apply and preview give the same bytes."""
    plan = _project(
        tmp_path / "p",
        meshes=1,
        plan="""
        [[job]]
        input = "meshes/quad00.obj"
        shape = "disc.png"
        depth = 0.03
        tiles = [3, 2]
        outward = 1.5
        max_steps = 40
        floor = true
        double_sided = true
        color = [0.8, 0.4, 0.2]
        no_normal_map = true
        bake = { tileable = true, max_distance = 24, bits = 16 }
        preview = { size = "64x48", eye = [0.4, -0.9, 1.6], light = [[0, 0, 1], [1, 1, 1]], shadows = true, refine = 2 }
        validate = true
        """,
    )
    out = tmp_path / "out"
    assert main(["batch", str(plan), "-o", str(out), "--workers", "1"]) == 0, capfd.readouterr().err
    folder = plan.parent
    by_hand = tmp_path / "hand"
    by_hand.mkdir()
    steps = [
        ["bake", folder / "disc.png", "-o", by_hand / "map.png", "--tileable", "--max-distance", "24", "--bits", "16"],
        [
            "apply", folder / "meshes/quad00.obj", "-m", by_hand / "map.png", "-o", by_hand / "quad00.glb",
            "--depth", "0.03", "--tiles", "3,2", "--outward", "1.5", "--max-steps", "40", "--floor",
            "--double-sided", "--color", "0.8,0.4,0.2", "--no-normal-map",
        ],
        [
            "preview", by_hand / "quad00.glb", "-o", by_hand / "quad00.png", "--size", "64x48", "--eye",
            "0.4,-0.9,1.6", "--light", "0,0,1", "--light", "1,1,1", "--shadows", "--refine", "2",
        ],
    ]  # fmt: skip
    for step in steps:
        assert main([str(word) for word in step]) == 0, capfd.readouterr().err
    assert (out / "quad00.glb").read_bytes() == (by_hand / "quad00.glb").read_bytes()
    assert (out / "quad00.png").read_bytes() == (by_hand / "quad00.png").read_bytes()


def test_failing_jobs_are_reported_while_the_others_finish(tmp_path, capfd, gl):
    plan = _project(tmp_path / "p", meshes=3)
    meshes = plan.parent / "meshes"
    deliberately_invalid(meshes / "broken.glb").write_bytes(b"glTF\x02\x00\x00\x00garbage")
    (meshes / "truncated.obj").write_text("v 0 0 0\nv 1 0 0\nf 1 2 9\n")
    plan.write_text(
        plan.read_text()
        + '\n[[job]]\ninput = ["meshes/broken.glb", "meshes/gone.obj"]\nshape = "disc.png"\n'
        + '\n[[job]]\ninput = "meshes/quad00.obj"\nshape = "missing-shape.png"\noutput = "{stem}-missing"\n'
        + '\n[[job]]\ninput = "meshes/quad01.obj"\nmap = "missing-map.png"\noutput = "{stem}-no-map"\n'
    )
    out, report = tmp_path / "out", tmp_path / "report.json"
    status = main(["batch", str(plan), "-o", str(out), "--report", str(report), "--workers", "2"])
    err = capfd.readouterr().err
    assert status == 1, err
    data = json.loads(report.read_text())
    by_input = {(Path(j["input"]).name, j["job"]): j for j in data["jobs"]}
    assert data["totals"]["ok"] == 3 and data["totals"]["failed"] == 5, data["totals"]
    for name in ("quad00.obj", "quad01.obj", "quad02.obj"):
        job = by_input[(name, 1)]
        assert job["status"] == "ok" and job["error"] is None
        assert set(job["outputs"]) == {"glb", "png"} and all(Path(p).is_file() for p in job["outputs"].values())
        assert {"apply", "preview", "total"} <= set(job["timings"])
        assert job["inputs"] == {name: _sha256(plan.parent / "meshes" / name)}
    failures = {
        ("truncated.obj", 1): "truncated.obj",
        ("broken.glb", 2): "broken.glb",
        ("gone.obj", 2): "gone.obj: no such file",
        ("quad00.obj", 3): "missing-shape.png: no such file",
        ("quad01.obj", 4): "missing-map.png: no such file",
    }
    for key, fragment in failures.items():
        job = by_input[key]
        assert job["status"] == "failed" and fragment in job["error"] and job["exit_status"] in (1, 2), job
        assert f"extrutool: error: {job['label']}: " in err
    assert not (out / "broken.glb").exists() and not (out / "quad00-missing.glb").exists()
    assert "5 failed" in err.splitlines()[-1] and "3 ok" in err.splitlines()[-1]
    # Not a terminal: no progress bar, only the failures and the summary.
    assert all(line.startswith(("extrutool: error: ", "batch: ")) for line in err.splitlines()), err
    assert "Traceback" not in err


def _sha256(path: Path) -> str:
    import hashlib

    return hashlib.sha256(path.read_bytes()).hexdigest()


def _snapshot(folder: Path) -> dict[Path, tuple[int, int]]:
    outputs = [p for p in folder.glob("*") if p.suffix in (".glb", ".png") and not STAGED.match(p.name)]
    return {p: (p.stat().st_ino, p.stat().st_mtime_ns) for p in outputs}


def test_resume_skips_by_content_not_time_stamps(project, tmp_path, capfd, gl):
    out = tmp_path / "out"
    first = run(project, out, workers=1)
    assert first.totals["ok"] == 3 and first.totals["bakes"] == 1 and first.totals["bakes_cached"] == 0
    before = _snapshot(out)
    meshes = project.parent / "meshes"
    # A touched file (new time stamp, same bytes) is still up to date; a changed one is not.
    os.utime(meshes / "quad00.obj", (1, 1))
    changed = meshes / "quad01.obj"
    changed.write_text(changed.read_text().replace("v ", "v  ", 1))
    (out / "quad02.png").write_bytes(b"not the preview")  # an output changed by hand is redone
    again = run(project, out, workers=1, resume=True)
    statuses = {Path(j.input).name: j.status for j in again.jobs}
    assert statuses == {"quad00.obj": "skipped", "quad01.obj": "ok", "quad02.obj": "ok"}
    assert again.totals["bakes_cached"] == 1, "the shape was baked by the first batch"
    after = _snapshot(out)
    for name in ("quad00.glb", "quad00.png", "quad02.glb"):  # complete outputs are not written again
        assert after[out / name] == before[out / name], name
    assert after[out / "quad02.png"] != before[out / "quad02.png"]
    assert (out / "quad02.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # A changed option is a changed job; and the progress bar, asked for, shows the rate and the time left.
    project.write_text(project.read_text().replace("tiles = [2, 2]", "tiles = [3, 3]"))
    capfd.readouterr()
    third = run(project, out, workers=1, resume=True, progress=True)
    assert {j.status for j in third.jobs} == {"ok"}
    bar = capfd.readouterr().err
    assert re.search(r"4/4 \[\d+:\d\d<\d+:\d\d, +[\d.]+(s/job|job/s)\]", bar), bar
    # Without --resume every job runs.
    assert {j.status for j in run(project, out, workers=1).jobs} == {"ok"}


def test_the_bake_cache_is_content_addressed(tmp_path, gl):
    plan = _project(
        tmp_path / "p",
        meshes=2,
        plan="""
        [defaults]
        depth = 0.05
        preview = { size = "32x32" }
        [[job]]
        input = "meshes/*.obj"
        shape = "disc.png"
        [[job]]
        input = "meshes/*.obj"
        shape = "disc.png"
        output = "{stem}-tileable"
        bake = { tileable = true }
        """,
    )
    report = run(plan, tmp_path / "out", workers=1)
    assert report.totals["ok"] == 4 and report.totals["bakes"] == 2, report.totals  # 4 jobs, 2 distinct bakes
    maps = sorted((tmp_path / "out/.extrutool-cache/maps").iterdir())
    assert len(maps) == 2
    again = run(plan, tmp_path / "out", workers=1)
    assert again.totals["bakes_cached"] == 2 and sorted((tmp_path / "out/.extrutool-cache/maps").iterdir()) == maps
    # One warm worker ran every job: one GL context, and a job whose material another job of
    # the same map had drawn compiled nothing.
    assert len({job.worker for job in again.jobs}) == 1
    assert [job.renderer["contexts_created"] for job in again.jobs] == [1] * 4
    compiled = [job.renderer["programs_compiled"] for job in again.jobs]
    assert compiled[0] >= 1 and compiled[1] == compiled[0] and compiled[3] == compiled[2], compiled
    assert [job.renderer["frames_rendered"] for job in again.jobs] == [1, 2, 3, 4]
    _shape(plan.parent / "disc.png", size=40)  # a new shape under the old name is a new bake
    third = run(plan, tmp_path / "out", workers=1)
    assert third.totals["bakes_cached"] == 0 and len(list((tmp_path / "out/.extrutool-cache/maps").iterdir())) == 4


def _start_batch(plan: Path, out: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "extrutool", "batch", str(plan), "-o", str(out), *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=REPO,
        start_new_session=True,  # its own process group: the workers with it, as a terminal's job
    )


def _wait_for_outputs(out: Path, count: int, process: subprocess.Popen, timeout: float = 180) -> None:
    deadline = time.monotonic() + timeout
    while len(list(out.glob("*.png"))) < count:
        assert process.poll() is None, process.communicate()
        assert time.monotonic() < deadline, "the batch made no progress"
        time.sleep(0.05)


def _complete(path: Path) -> bool:
    from extrutool.core.images import read_image
    from extrutool.gltf.reader import read_gltf_file

    if path.suffix == ".glb":
        read_gltf_file(path)
    else:
        read_image(path)
    return True


def test_sigkill_then_resume_redoes_no_complete_output_and_leaves_no_partial_file(tmp_path, gl):
    plan = _project(tmp_path / "p", meshes=14)
    out = tmp_path / "out"
    process = _start_batch(plan, out, "--workers", "2")
    _wait_for_outputs(out, 3, process)
    os.killpg(process.pid, signal.SIGKILL)
    process.communicate()
    present = _snapshot(out)
    assert all(_complete(path) for path in present), "an output that exists is complete"
    assert len([p for p in present if p.suffix == ".glb"]) < 14, "the kill came too late to test anything"
    resume = ["batch", str(plan), "-o", str(out), "--resume", "--report", str(tmp_path / "resume.json")]
    result = _cli(*resume)
    assert result.returncode == 0, result.stderr
    after = _snapshot(out)
    for path, identity in present.items():
        assert after[path] == identity, f"{path.name} was complete before the kill and was written again"
    assert len([p for p in after if p.suffix == ".glb"]) == 14 and len([p for p in after if p.suffix == ".png"]) == 14
    assert _staged_files(out) == []
    report = json.loads((tmp_path / "resume.json").read_text())
    skipped = {Path(j["outputs"]["glb"]) for j in report["jobs"] if j["status"] == "skipped"}
    assert skipped == {p for p in present if p.suffix == ".glb" and p.with_suffix(".png") in present}


@pytest.mark.parametrize("stop", ["ctrl-c twice", "sigterm"])
def test_ctrl_c_or_sigterm_stops_cleanly_keeping_finished_jobs(tmp_path, gl, stop):
    plan = _project(tmp_path / "p", meshes=40)
    out, report = tmp_path / "out", tmp_path / "report.json"
    process = _start_batch(plan, out, "--workers", "2", "--report", str(report))
    _wait_for_outputs(out, 2, process)
    if stop == "sigterm":  # a CI timeout's or a scheduler's kill, to the batch alone
        process.send_signal(signal.SIGTERM)
    else:  # what a terminal's Ctrl-C sends, the whole foreground group, pressed twice
        os.killpg(process.pid, signal.SIGINT)
        time.sleep(0.01)
        os.killpg(process.pid, signal.SIGINT)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 130, err
    assert "Traceback" not in err, err
    assert err.splitlines()[-1].startswith("batch interrupted after "), err
    data = json.loads(report.read_text())
    assert data["interrupted"] is True and data["totals"]["cancelled"] > 0, data["totals"]
    assert data["totals"]["jobs"] == 40, "every job is in the report: done, or cancelled"
    finished = [j for j in data["jobs"] if j["status"] == "ok"]
    assert finished and data["totals"]["failed"] == 0
    for job in finished:
        assert all(_complete(Path(p)) for p in job["outputs"].values())
    assert _staged_files(out) == []
    assert {p.name for p in out.glob("*.glb")} == {Path(j["outputs"]["glb"]).name for j in finished}


def test_a_worker_that_dies_fails_only_its_own_job(tmp_path, capfd, gl):
    """A job that kills its worker process (as a crash in a native library would) is retried
    alone, then reported; the jobs that shared the pool with it finish."""
    plan = _project(tmp_path / "p", meshes=5)
    crash = tmp_path / "site"
    crash.mkdir()
    (crash / "sitecustomize.py").write_text(
        textwrap.dedent(
            """
            import os
            import extrutool.batch.job as job

            original = job.run_job

            def run_job(spec, *args, **kwargs):
                if spec.input.name == "quad02.obj":
                    os._exit(9)  # dies as a segfaulting library would: no exception, no result
                return original(spec, *args, **kwargs)

            job.run_job = run_job
            """
        )
    )
    env = {**os.environ, "PYTHONPATH": f"{crash}{os.pathsep}{REPO}"}
    result = subprocess.run(
        [sys.executable, "-m", "extrutool", "batch", str(plan), "-o", str(tmp_path / "out"), "--workers", "2"],
        capture_output=True,
        text=True,
        env=env,
        timeout=240,
        check=False,
    )
    assert result.returncode == 1, result.stderr
    errors = [line for line in result.stderr.splitlines() if line.startswith("extrutool: error:")]
    assert len(errors) == 1 and "job 1 meshes/quad02.obj" in errors[0] and "died" in errors[0], result.stderr
    assert sorted(p.name for p in (tmp_path / "out").glob("*.glb")) == [f"quad0{n}.glb" for n in (0, 1, 3, 4)]


def test_workers_that_die_at_start_fail_the_batch_at_once(tmp_path):
    """Workers that die before any job (an install they cannot import, a script without a main
    guard) fail every job with the reason after a bounded number of starts, not one start per job."""
    plan = _project(tmp_path / "p", meshes=30, plan='[[job]]\ninput = "meshes/*.obj"\nmap = "map.png"\ndepth = 0.05\n')
    from extrutool.baking.bake import bake
    from extrutool.baking.extrusion_map import save_map

    save_map(bake(plan.parent / "disc.png"), plan.parent / "map.png")
    site = tmp_path / "site"
    site.mkdir()
    starts = tmp_path / "starts.log"
    (site / "sitecustomize.py").write_text(
        textwrap.dedent(
            f"""
            import os, sys
            if "--multiprocessing-fork" in sys.argv:  # a spawned worker
                with open({str(starts)!r}, "a") as log:
                    log.write("start\\n")
                os._exit(1)
            """
        )
    )
    env = {**os.environ, "PYTHONPATH": f"{site}{os.pathsep}{REPO}"}
    command = ["batch", str(plan), "-o", str(tmp_path / "out"), "--workers", "2", "--report", str(tmp_path / "r.json")]
    result = subprocess.run(
        [sys.executable, "-m", "extrutool", *command], capture_output=True, text=True, env=env, timeout=240, check=False
    )
    assert result.returncode == 1, result.stderr
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["totals"]["failed"] == 30
    assert all("die before finishing any job" in job["error"] for job in report["jobs"])
    assert len(starts.read_text().splitlines()) <= 8, "one worker start per job, or near it"


def test_two_batches_cannot_write_one_folder(project, tmp_path, capfd):
    import fcntl

    out = tmp_path / "out"
    (out / ".extrutool-cache").mkdir(parents=True)
    with open(out / ".extrutool-cache/lock", "a+") as held:
        fcntl.flock(held, fcntl.LOCK_EX)
        held.write("pid 12345")
        held.flush()
        status = main(["batch", str(project), "-o", str(out)])
    err = capfd.readouterr().err
    assert status == 2 and "another batch (pid 12345) is writing into this folder" in err, err
    assert err.count("\n") == 1


def test_sweep_removes_only_staged_files(tmp_path):
    keep = [tmp_path / "a.txt", tmp_path / ".hidden", tmp_path / "x.tmp.txt", tmp_path / "sub" / "b.png"]
    staged = [tmp_path / ".a.txt.ab12cd_9.tmp.txt", tmp_path / "sub" / ".b.png.zz99zz99.tmp.png"]
    for path in keep + staged:
        path.parent.mkdir(exist_ok=True)
        path.write_bytes(b"x")
    assert sorted(sweep_staged(tmp_path)) == sorted(staged)
    assert all(p.exists() for p in keep)


def test_globs_skip_the_batchs_own_outputs(tmp_path):
    """A plan whose glob would match the output folder does not take earlier outputs as inputs."""
    plan = _project(tmp_path, plan='[defaults]\ndepth = 0.1\n[[job]]\ninput = "**/*.glb"\nshape = "disc.png"\n')
    (tmp_path / "out").mkdir()
    deliberately_invalid(tmp_path / "out" / "old.glb").write_bytes(b"")
    deliberately_invalid(tmp_path / "meshes" / "real.glb").write_bytes(b"")
    jobs = load_plan(plan, tmp_path / "out").jobs
    assert [job.input.name for job in jobs] == ["real.glb"]


def test_names_with_brackets_and_the_dir_placeholder(tmp_path):
    """Studio trees: a plan folder named with brackets, a file named with them, the same mesh
    name in two folders told apart by {dir}."""
    folder = tmp_path / "Props [WIP]"
    for relative in ("a/model.obj", "b/model.obj", "rock [lod0].obj"):
        (folder / relative).parent.mkdir(parents=True, exist_ok=True)
        builtin.write_obj(builtin.quad(), folder / relative)
    _shape(folder / "disc.png")
    plan = folder / "plan.toml"
    plan.write_text(
        '[defaults]\ndepth = 0.1\nshape = "disc.png"\n'
        '[[job]]\ninput = "**/model.obj"\noutput = "{dir}/{stem}"\n'
        '[[job]]\ninput = "rock [lod0].obj"\noutput = "{dir}/{stem}-x"\n'
    )
    jobs = load_plan(plan, tmp_path / "out").jobs
    assert [(job.label, str(job.output)) for job in jobs] == [
        ("job 1 a/model.obj", "a/model"),
        ("job 1 b/model.obj", "b/model"),
        ("job 2 rock [lod0].obj", "rock [lod0]-x"),
    ]
    plan.write_text(plan.read_text().replace('"{dir}/{stem}"', '"{stem}"'))
    with pytest.raises(PlanError, match=r"job 1 b/model.obj and job 1 a/model.obj would both write model.glb"):
        load_plan(plan, tmp_path / "out")


def test_what_an_asset_reads_is_part_of_its_digest(tmp_path):
    from extrutool.batch.digests import asset_digest

    obj = procedural.obj_quad(tmp_path / "crate.obj", "wood", "Kd 1 1 1\nmap_Kd wood.png")
    _shape(tmp_path / "wood.png")
    gltf = tmp_path / "scene.gltf"
    gltf.write_text(json.dumps({"asset": {"version": "2.0"}, "buffers": [{"uri": "scene%20data.bin", "byteLength": 4}],
                                "images": [{"uri": "wood.png"}, {"uri": "data:image/png;base64,AAAA"}]}))  # fmt: skip
    (tmp_path / "scene data.bin").write_bytes(b"1234")
    assert set(asset_digest(obj)) == {"crate.obj", "crate.mtl", "wood.png"}
    assert set(asset_digest(gltf)) == {"scene.gltf", "scene data.bin", "wood.png"}
    before = asset_digest(gltf)
    (tmp_path / "scene data.bin").write_bytes(b"1235")
    assert asset_digest(gltf)["scene data.bin"] != before["scene data.bin"]


def test_a_changed_buffer_beside_a_gltf_redoes_its_job(tmp_path, gl):
    import pygltflib

    from extrutool.extrude.apply import document_from_meshes

    plan = _project(tmp_path / "p", meshes=0, plan='[[job]]\ninput = "scene.gltf"\nshape = "disc.png"\ndepth = 0.05\n')
    glb = tmp_path / "quad.glb"
    glb.write_bytes(document_from_meshes([builtin.quad()]).to_glb())
    document = pygltflib.GLTF2().load(str(glb))
    buffer = plan.parent / "scene.bin"  # the buffer as a file beside the .gltf
    buffer.write_bytes(document.binary_blob())
    document.buffers[0].uri = "scene.bin"
    document.set_binary_blob(b"")
    document.save_json(str(plan.parent / "scene.gltf"))
    out = tmp_path / "out"
    assert [job.status for job in run(plan, out, workers=1).jobs] == ["ok"]
    assert [job.status for job in run(plan, out, workers=1, resume=True).jobs] == ["skipped"]
    data = bytearray(buffer.read_bytes())
    normals = document.bufferViews[document.accessors[document.meshes[0].primitives[0].attributes.NORMAL].bufferView]
    data[normals.byteOffset or 0] ^= 1  # the lowest bit of a normal: another (still valid) asset, the same .gltf
    buffer.write_bytes(bytes(data))
    again = run(plan, out, workers=1, resume=True)
    assert [job.status for job in again.jobs] != ["skipped"], "the .gltf did not change, its buffer did"


def test_an_output_that_fails_validation_is_not_published(tmp_path, gl):
    """A job whose output the validator finds fault with fails, leaves the folder as it was and
    drops its record, so --resume does not call the old output up to date; 'errors' lets
    warnings through."""
    plan = _project(
        tmp_path / "p",
        meshes=1,
        plan='[[job]]\ninput = "meshes/*.obj"\nshape = "disc.png"\ndepth = 0.05\nvalidate = true\n',
    )
    out = tmp_path / "out"
    assert [job.status for job in run(plan, out, workers=1).jobs] == ["ok"]
    published = (out / "quad00.glb").stat()
    site = tmp_path / "site"
    site.mkdir()
    (site / "sitecustomize.py").write_text(
        textwrap.dedent(
            """
            import dataclasses
            import extrutool.gltf.validate as validate

            original = validate.validate

            def one_warning(path, **options):  # as a stricter validator release would find
                return dataclasses.replace(original(path, **options), warnings=1)

            validate.validate = one_warning
            """
        )
    )
    env = {**os.environ, "PYTHONPATH": f"{site}{os.pathsep}{REPO}"}

    def batch(*extra: str) -> dict:
        command = ["batch", str(plan), "-o", str(out), "--workers", "1", "--report", str(tmp_path / "r.json"), *extra]
        subprocess.run(
            [sys.executable, "-m", "extrutool", *command], env=env, timeout=240, check=False, capture_output=True
        )
        return json.loads((tmp_path / "r.json").read_text())["jobs"][0]

    failed = batch()
    assert failed["status"] == "failed" and "1 warnings" in failed["error"] and failed["validation"]["warnings"] == 1
    assert (out / "quad00.glb").stat().st_mtime_ns == published.st_mtime_ns and _staged_files(out) == []
    assert not (out / ".extrutool-cache/records/quad00.json").exists()
    assert batch("--resume")["status"] == "failed", "the old output is not up to date with this validation"
    plan.write_text(plan.read_text().replace("validate = true", 'validate = "errors"'))
    assert batch("--resume")["status"] == "ok"


def test_workers_and_a_scheduler_are_one_line_before_any_work(project, tmp_path, capfd):
    out = tmp_path / "out"
    status = main(["batch", str(project), "-o", str(out), "--workers", "2", "--scheduler", "tcp://127.0.0.1:1"])
    err = capfd.readouterr().err
    assert status == 2 and err.count("\n") == 1 and "--workers is for local workers" in err, err
    assert not out.exists()


def test_the_documented_plan_reads_as_documented(tmp_path):
    """docs/batch.md's example plan is a valid plan: its jobs, outputs and merged defaults."""
    text = (REPO / "docs" / "batch.md").read_text()
    example = re.search(r"```toml\n(.*?)```", text, re.S).group(1)
    (tmp_path / "plan.toml").write_text(example)
    for relative in ("meshes/a.glb", "meshes/b.glb", "props/crate.obj", "props/barrel.obj"):
        (tmp_path / relative).parent.mkdir(exist_ok=True)
        deliberately_invalid(tmp_path / relative).write_bytes(b"")  # a plan reads no mesh
    (tmp_path / "shapes").mkdir()
    _shape(tmp_path / "shapes" / "bricks.png")
    plan = load_plan(tmp_path / "plan.toml", tmp_path / "out")
    assert [(job.label, str(job.output)) for job in plan.jobs] == [
        ("job 1 meshes/a.glb", "a"),
        ("job 1 meshes/b.glb", "b"),
        ("job 2 props/crate.obj", "crate-rivets"),
        ("job 2 props/barrel.obj", "barrel-rivets"),
    ]
    first, rivets = plan.jobs[0], plan.jobs[2]
    assert dict(first.apply) == {"depth": 0.05, "tiles": (4.0, 4.0)} and first.validate is True
    assert dict(first.preview or ()) == {"size": (512, 512)}, "preview = true takes the defaults' options"
    assert first.bake is not None and dict(first.bake.options) == {"tileable": True} and len(plan.bakes) == 1
    assert rivets.bake is None and rivets.preview == (("size", (512, 512)),)
    assert dict(rivets.apply) == {"depth": 0.02, "materials": ("metal",), "unwrap": (("resolution", 512),)}
