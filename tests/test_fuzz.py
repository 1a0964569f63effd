"""Fuzzing the readers with structure-aware mutations of valid files (tests/fuzzing/): PNG chunks
and map metadata, glTF JSON at every schema path and the accessor data behind it, GLB chunk
tables, Draco and meshopt streams, OBJ and MTL lines. A reader may accept the input or refuse it
with an InputError or UsageError that hides no bug; an InternalError, any other exception, or a
refusal that is an ImportError (or the like) in disguise is a failure (tests/fuzzing/harness.py).

Each target also states how deep its examples must get (at least half of the map examples reach
the metadata parsers, at least half of the glTF examples reach accessor decoding, ...), and the
figures are printed. The run's seed is the git commit's (so each commit tries new inputs),
printed at the start; ``EXTRUTOOL_FUZZ_SEED=<seed>`` repeats a run exactly, and
``EXTRUTOOL_FUZZ_RUNS=<n>`` gives every target n examples. A failure is saved under
tests/corpus/fuzz/<target>/ for committing; every saved case, and the coverage-guided
campaign's corpus (``python -m tests.fuzzing.campaign``, tests/corpus/fuzz/corpus/), is
replayed here.
"""

from __future__ import annotations

import base64
import dataclasses
import os
import random
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from extrutool.core.errors import InputError, InternalError, UsageError

from .formats import glb_table_problem
from .fuzzing import harness, mutators, seeds

TARGETS = harness.targets()
SEED, SEED_SOURCE = harness.run_seed()
#: Examples per target in the normal run: the slower readers (pygltflib's parse of a whole glTF
#: dominates) get fewer, so that all of them together take about half a minute on 2 cores.
EXAMPLES = {
    "image-png": 150,
    "map-png": 150,
    "scene-glb-json": 80,
    "scene-gltf-json": 60,
    "scene-glb-chunks": 80,
    "document-glb-json": 60,
    "scene-compressed": 100,
    "document-compressed": 60,
    "mesh-obj": 100,
    "document-obj": 100,
}
RUNS = os.environ.get("EXTRUTOOL_FUZZ_RUNS")


def _examples(name: str) -> int:
    return int(RUNS) if RUNS else EXAMPLES[name]


def _say(config: pytest.Config, line: str) -> None:
    """A line in the run's output even while output is captured (the depth figures and the
    seed belong in CI logs)."""
    reporter = config.pluginmanager.get_plugin("terminalreporter")
    capture = config.pluginmanager.get_plugin("capturemanager")
    if reporter is None or capture is None:  # under xdist's workers, for one
        sys.stdout.write(line + "\n")
        return
    with capture.global_and_fixture_disabled():
        reporter.ensure_newline()
        reporter.write_line(line)


@pytest.fixture(scope="module", autouse=True)
def _announce_seed(pytestconfig):
    _say(pytestconfig, f"fuzz seed {SEED} ({SEED_SOURCE}); repeat with EXTRUTOOL_FUZZ_SEED={SEED}")


def _reproduce(name: str) -> str:
    return f"EXTRUTOOL_FUZZ_SEED={SEED} python -m pytest tests/test_fuzz.py -k 'target and {name}'"


def test_every_target_has_its_figures():
    assert set(EXAMPLES) == set(TARGETS)


@pytest.mark.parametrize("name", sorted(TARGETS))
def test_target_accepts_or_refuses_and_gets_deep(name, tmp_path, pytestconfig):
    target = TARGETS[name]
    run = harness.fuzz(target, SEED, _examples(name), tmp_path)
    outcomes = ", ".join(f"{count} {outcome}" for outcome, count in sorted(run.outcomes.items()))
    _say(pytestconfig, f"{name}: {run.examples} examples ({outcomes})")
    for line in run.depth_lines():
        _say(pytestconfig, "  " + line)
    if run.failures:
        shown = []
        for index, case, verdict in run.failures[:5]:
            saved = harness.save_case(case, harness.SAVED / name, "crash")
            main = next(iter(case.values()))
            shown.append(
                f"example {index}: {verdict.detail[:300]}\n  kept as {saved.relative_to(harness.ROOT)}"
                f"\n  base64 of its first 2 KiB: {base64.b64encode(main[:2048]).decode()}"
            )
        raise AssertionError(
            f"{name}: {len(run.failures)} of {run.examples} examples failed (seed {SEED}; repeat with "
            f"{_reproduce(name)}; commit the kept cases, which test_saved_fuzz_cases_stay_fixed replays):\n"
            + "\n".join(shown)
        )
    assert not run.depth_problems(), run.depth_problems()


# --- the harness itself ---------------------------------------------------------------------------


def test_a_fuzzer_that_stops_at_the_door_fails_its_depth_check(tmp_path):
    """Whole-file byte edits of a map (what this file did before) seldom get past the PNG
    decoder: the same depth requirement the map target meets rejects them."""
    door = dataclasses.replace(TARGETS["map-png"], mutate=mutators.byte_mutator)
    run = harness.fuzz(door, SEED, 60, tmp_path)
    assert run.depth_problems(), run.depth_lines()
    glb = dataclasses.replace(TARGETS["scene-glb-json"], mutate=mutators.byte_mutator)
    run = harness.fuzz(glb, SEED, 30, tmp_path)
    assert any("accessor decoding" in problem for problem in run.depth_problems()), run.depth_lines()


def _raising(error: BaseException):
    def reader(path: Path) -> None:
        raise error

    return reader


def _chained_refusal() -> InputError:
    try:
        try:
            raise AttributeError("'NoneType' object has no attribute 'faces'")
        except AttributeError:
            raise InputError("not a readable obj mesh (bad data)", "x.obj") from None
    except InputError as refusal:
        return refusal


@pytest.mark.parametrize(
    ("error", "outcome"),
    [
        (InputError("bad header", "x.png"), "refused"),
        (UsageError("unsupported mesh type .xyz", "x.xyz"), "refused"),
        (InternalError("ImportError: no trimesh", "x.obj"), "failure"),
        (ValueError("could not convert string to float: 'abc'"), "failure"),
        (RecursionError("maximum recursion depth exceeded"), "failure"),
        (MemoryError(), "failure"),
        (InputError("not a readable obj mesh (No module named 'charset_normalizer')", "x.obj"), "failure"),
        (InputError("not a readable mesh (AttributeError)", "x.obj"), "failure"),
        (_chained_refusal(), "failure"),
    ],
    ids=lambda value: type(value).__name__ if isinstance(value, BaseException) else value,
)
def test_verdicts(error, outcome, tmp_path):
    assert harness.verdict_of(_raising(error), tmp_path / "x").outcome == outcome


def test_verdict_of_a_reader_that_returns_is_accepted(tmp_path):
    assert harness.verdict_of(lambda path: None, tmp_path / "x").outcome == "accepted"


def _obj_case(tmp_path: Path) -> Path:
    return harness.write_case(seeds.obj_seeds()[0], tmp_path / "obj")


@pytest.mark.parametrize("reader", ["mesh", "document"])
def test_an_import_error_inside_trimesh_is_a_failure_not_a_refusal(reader, tmp_path, monkeypatch):
    import trimesh.exchange.load

    path = _obj_case(tmp_path)
    assert harness.verdict_of(harness.reader_for(reader), path).outcome == "accepted"

    def broken(*args, **kwargs):
        raise ModuleNotFoundError("No module named 'charset_normalizer'", name="charset_normalizer")

    monkeypatch.setitem(trimesh.exchange.load.mesh_loaders, "obj", broken)
    verdict = harness.verdict_of(harness.reader_for(reader), path)
    assert verdict.failed, verdict


BROKEN_TRIMESH = """
import sys
import trimesh.exchange.load

def broken(*args, **kwargs):
    raise ModuleNotFoundError("No module named 'charset_normalizer'", name="charset_normalizer")

trimesh.exchange.load.mesh_loaders["obj"] = broken
from extrutool.commands.main import main
sys.exit(main(sys.argv[1:]))
"""


def test_an_import_error_inside_trimesh_exits_3_at_the_cli(tmp_path):
    """End to end, as a user meets a broken install: ``extrutool apply x.obj`` (``preview``
    reads only glTF) with trimesh's OBJ loader failing to import says "internal error" and exits
    3, not 1 (a bad file), and writes nothing."""
    path = _obj_case(tmp_path)
    out = tmp_path / "out.glb"
    command = [sys.executable, "-c", BROKEN_TRIMESH, "apply", str(path), "-m", str(seeds.CORPUS / "good" / "map.png")]
    command += ["-o", str(out), "--depth", "0.05"]
    done = subprocess.run(command, capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert done.returncode == 3, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "internal error" in lines[0] and "ModuleNotFoundError" in lines[0], done.stderr
    assert not out.exists()


def test_mutators_take_their_own_output():
    """A campaign feeds mutated inputs back to the mutators: whatever they made, they mutate
    again without raising (a crash of the fuzzer would pass for one of the reader)."""
    for name, target in TARGETS.items():
        for index in range(20):
            rng = random.Random(index)
            case = target.seeds()[index % len(target.seeds())]
            for _ in range(6):
                case = target.mutate(case, rng)
                assert next(iter(case)).startswith("input."), name


def test_examples_follow_the_seed():
    target = TARGETS["scene-glb-json"]
    assert harness.example(target, 7, 3) == harness.example(target, 7, 3)
    assert any(harness.example(target, 7, i) != harness.example(target, 8, i) for i in range(5))


def test_the_seed_comes_from_the_environment_or_the_commit(monkeypatch):
    monkeypatch.setenv("EXTRUTOOL_FUZZ_SEED", "0x2a")
    assert harness.run_seed() == (42, "EXTRUTOOL_FUZZ_SEED")
    monkeypatch.delenv("EXTRUTOOL_FUZZ_SEED")
    head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=harness.ROOT, capture_output=True, text=True)
    if head.returncode == 0:
        assert harness.run_seed()[0] == int(head.stdout.strip()[:12], 16)
    else:
        assert harness.run_seed() == (harness.FIXED_SEED, "fixed (not a git checkout)")


def test_the_glb_oracle_reads_the_chunk_table():
    """The oracle the chunk-table target checks acceptances against, on tables made by hand."""
    good = seeds.gltf_seeds()[0]["input.glb"]
    assert glb_table_problem(good) is None
    longer = good[:8] + (len(good) + 4).to_bytes(4, "little") + good[12:]
    assert glb_table_problem(longer) == "header length is not the file's length"
    json_length = int.from_bytes(good[12:16], "little")
    bin_at = 20 + json_length
    past = bytearray(good)
    past[bin_at : bin_at + 4] = (int.from_bytes(good[bin_at : bin_at + 4], "little") + 4).to_bytes(4, "little")
    assert glb_table_problem(bytes(past)) == "chunk b'BIN\\x00' runs past the end"
    swapped = good[:16] + b"BIN\0" + good[20:]
    assert glb_table_problem(swapped) == "first chunk is not JSON"


def test_the_seeds_are_valid_and_use_every_feature(tmp_path):
    """Every seed is accepted by its target's reader, and together they reach every stage the
    targets name (a sparse accessor, the extras, textures, Draco and meshopt decoding, MTL
    materials): a mutation of a seed can only get as deep as the seed itself."""
    for name, target in TARGETS.items():
        reached: set[str] = set()
        probe = harness.Probe(target.stages)
        for number, case in enumerate(target.seeds()):
            result = harness.run_case(target, case, tmp_path / name / str(number), probe)
            assert result.verdict.outcome == "accepted", (name, number, result.verdict)
            reached |= result.reached
        shutil.rmtree(tmp_path / name)  # the seeds are checked here, not by the session's validator
        assert reached == {stage.label for stage in target.stages}, (name, reached)


# --- replays --------------------------------------------------------------------------------------


def _replay(case_path: Path, folder_name: str, tmp_path: Path) -> None:
    case = harness.load_saved(case_path)
    path = harness.write_case(case, tmp_path / "case")
    verdict = harness.verdict_of(harness.reader_for(folder_name), path)
    shutil.rmtree(path.parent)
    assert not verdict.failed, verdict.detail
    target = TARGETS.get(folder_name)
    if verdict.outcome == "accepted" and target is not None and target.must_refuse is not None:
        assert target.must_refuse(case) is None, target.must_refuse(case)


@pytest.mark.parametrize("case", harness.saved_cases(harness.SAVED), ids=lambda p: f"{p.parent.name}/{p.name}")
def test_saved_fuzz_cases_stay_fixed(case, tmp_path):
    _replay(case, case.parent.name, tmp_path)


def _corpus() -> list[Path]:
    return harness.saved_cases(harness.CORPUS) if harness.CORPUS.is_dir() else []


@pytest.mark.parametrize("case", _corpus(), ids=lambda p: f"{p.parent.name}/{p.name}")
def test_campaign_corpus_replays(case, tmp_path):
    """The coverage-guided campaign's finds: inputs that reached code no earlier input did."""
    _replay(case, case.parent.name, tmp_path)


def test_there_are_saved_cases_to_replay():
    """The replays above are not vacuous: the crashes fuzzing found while the readers were
    written, and a corpus for every target."""
    assert harness.saved_cases(harness.SAVED)
    assert {path.parent.name for path in _corpus()} == set(TARGETS)
