"""The coverage-guided fuzzing campaign: each target's structure-aware mutator, fed back the
inputs that reach lines of extrutool no earlier input reached (measured with a line trace on
extrutool's own modules), for a time budget per target. It keeps

- a corpus of those inputs, greedily reduced to the smallest set that covers what they all
  cover, under tests/corpus/fuzz/corpus/<target>/ (replayed by tests/test_fuzz.py in CI);
- each failure under tests/corpus/fuzz/<target>/ (replayed too), and
- a report: docs/bench-fuzz.md and docs/bench-fuzz.json.

Run from the repository root (about ``--seconds`` per target; the corpus grows from the one
committed, so each campaign starts where the last one stopped)::

    python -m tests.fuzzing.campaign --seconds 60
    python -m tests.fuzzing.campaign --seconds 600 --target map-png --target scene-glb-json

It lives in tests/ with the generators it drives (``extrutool bench`` may not import tests/).
"""

from __future__ import annotations

import argparse
import json
import random
import shutil
import sys
import tempfile
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from . import harness
from .seeds import Case

EXTRUTOOL = str(harness.ROOT / "extrutool")
#: What the committed corpus may take in all, split evenly between the targets.
CORPUS_BYTES = 320_000


class LineCoverage:
    """The (file, line) pairs of extrutool's own code executed while it traces."""

    def __init__(self) -> None:
        self.lines: set[tuple[str, int]] = set()

    def _call(self, frame, event, arg):
        return self._line if frame.f_code.co_filename.startswith(EXTRUTOOL) else None

    def _line(self, frame, event, arg):
        if event == "line":
            self.lines.add((frame.f_code.co_filename, frame.f_lineno))
        return self._line

    def __enter__(self) -> LineCoverage:
        self.lines = set()
        sys.settrace(self._call)
        return self

    def __exit__(self, *exc) -> None:
        sys.settrace(None)


@dataclass
class Entry:
    case: Case
    lines: frozenset[tuple[str, int]]
    seed: bool = False

    @property
    def size(self) -> int:
        return sum(len(data) for data in self.case.values())


@dataclass
class TargetReport:
    name: str
    examples: int = 0
    seconds: float = 0.0
    outcomes: Counter = field(default_factory=Counter)
    reached: Counter = field(default_factory=Counter)
    seed_lines: int = 0
    start_lines: int = 0
    final_lines: int = 0
    new_inputs: int = 0
    corpus_entries: int = 0
    corpus_bytes: int = 0
    failures: list[str] = field(default_factory=list)

    def as_json(self, stages: list[str]) -> dict:
        return {
            "target": self.name,
            "examples": self.examples,
            "seconds": round(self.seconds, 1),
            "examples_per_second": round(self.examples / self.seconds, 1) if self.seconds else 0.0,
            "outcomes": dict(self.outcomes),
            "reached": {stage: self.reached[stage] for stage in stages},
            "lines_covered": {"seeds": self.seed_lines, "start": self.start_lines, "end": self.final_lines},
            "coverage_finds": self.new_inputs,
            "corpus": {"entries": self.corpus_entries, "bytes": self.corpus_bytes},
            "failures": self.failures,
        }


def _run(target: harness.Target, case: Case, folder: Path, probe: harness.Probe) -> tuple[harness.Result, frozenset]:
    with LineCoverage() as coverage:
        result = harness.run_case(target, case, folder, probe)
    return result, frozenset(coverage.lines)


def _failure_kind(verdict: harness.Verdict) -> str:
    """What tells one failure from another: the exception's type and message, or the oracle's."""
    return verdict.detail.split("/tmp")[0][:120]


def _reduced(entries: list[Entry], budget: int) -> list[Entry]:
    """The non-seed entries that, with the seeds, cover all their lines: picked greedily by new
    lines per byte, within ``budget`` bytes."""
    covered: set = set().union(*(entry.lines for entry in entries if entry.seed))
    pending = [entry for entry in entries if not entry.seed]
    chosen, spent = [], 0
    while pending:
        best = max(pending, key=lambda entry: len(entry.lines - covered) / (entry.size + 256))
        gain = len(best.lines - covered)
        if gain == 0:
            break
        pending.remove(best)
        if spent + best.size > budget:
            continue
        chosen.append(best)
        covered |= best.lines
        spent += best.size
    return chosen


def campaign(
    target: harness.Target, seconds: float, seed: int, budget: int, work: Path
) -> tuple[TargetReport, list[Entry]]:
    report = TargetReport(target.name)
    probe = harness.Probe(target.stages)
    rng = random.Random(f"campaign/{seed}/{target.name}")
    entries: list[Entry] = []
    covered: set = set()
    for case in target.seeds():
        result, lines = _run(target, case, work / "case", probe)
        entries.append(Entry(case, lines, seed=True))
        covered |= lines
    report.seed_lines = len(covered)
    folder = harness.CORPUS / target.name
    for path in harness.saved_cases(harness.CORPUS) if folder.is_dir() else []:
        if path.parent.name == target.name:
            case = harness.load_saved(path)
            _, lines = _run(target, case, work / "case", probe)
            entries.append(Entry(case, lines))
            covered |= lines
    report.start_lines = len(covered)
    # Failures already kept (the saved cases that still fail) are reported, not kept again.
    kept: dict[str, Path] = {}
    for path in harness.saved_cases(harness.SAVED):
        if path.parent.name == target.name:
            verdict = harness.run_case(target, harness.load_saved(path), work / "case").verdict
            if verdict.failed:
                kept.setdefault(_failure_kind(verdict), path)
    reported: set[str] = set()
    started = time.monotonic()
    while time.monotonic() - started < seconds:
        parent = rng.choice(entries)
        child = target.mutate(parent.case, rng)
        result, lines = _run(target, child, work / "case", probe)
        report.examples += 1
        report.outcomes[result.verdict.outcome] += 1
        report.reached.update(result.reached)
        if result.verdict.failed:
            kind = _failure_kind(result.verdict)
            if kind not in reported:  # one case per kind of failure
                reported.add(kind)
                saved = kept.get(kind) or harness.save_case(child, harness.SAVED / target.name, "crash")
                report.failures.append(f"{result.verdict.detail[:200]} ({saved.relative_to(harness.ROOT)})")
            continue
        if not lines <= covered:
            entries.append(Entry(child, lines))
            covered |= lines
            report.new_inputs += 1
    report.seconds = time.monotonic() - started
    report.final_lines = len(covered)
    shutil.rmtree(work / "case", ignore_errors=True)
    return report, _reduced(entries, budget)


def _write_corpus(name: str, kept: list[Entry]) -> tuple[int, int]:
    folder = harness.CORPUS / name
    if folder.exists():
        shutil.rmtree(folder)
    for entry in kept:
        harness.save_case(entry.case, folder, "cov")
    return len(kept), sum(entry.size for entry in kept)


def write_report(reports: list[dict], seed: int, seconds: float, folder: Path) -> Path:
    (folder / "bench-fuzz.json").write_text(
        json.dumps({"seed": seed, "seconds_per_target": seconds, "targets": reports}, indent=2) + "\n"
    )
    lines = [
        "# Fuzzing campaign",
        "",
        "Written by `python -m tests.fuzzing.campaign` (see [testing.md](testing.md#fuzzing)): each target's",
        "structure-aware mutator, guided by line coverage of extrutool's own code, for",
        f"{seconds:g} s per target (seed {seed}). *Reached* is the share of the campaign's examples that",
        "entered each stage of the reader; *lines* counts extrutool's lines executed by the seeds alone, by the",
        "committed corpus before the campaign, and after it; the corpus is what CI replays.",
        "",
        "| target | examples | examples/s | accepted | refused | failures | lines (seeds → start → end) | corpus |",
        "|---|---:|---:|---:|---:|---:|---|---:|",
    ]
    for report in reports:
        outcomes, lines_covered, corpus = report["outcomes"], report["lines_covered"], report["corpus"]
        lines.append(
            f"| {report['target']} | {report['examples']} | {report['examples_per_second']} | "
            f"{outcomes.get('accepted', 0)} | {outcomes.get('refused', 0)} | {outcomes.get('failure', 0)} | "
            f"{lines_covered['seeds']} → {lines_covered['start']} → {lines_covered['end']} | "
            f"{corpus['entries']} files, {corpus['bytes'] / 1000:.1f} kB |"
        )
    lines += ["", "## How deep the examples got", ""]
    for report in reports:
        shares = ", ".join(
            f"{stage} {count / max(report['examples'], 1):.0%}" for stage, count in report["reached"].items()
        )
        lines.append(f"- **{report['target']}**: {shares}")
    failures = [(report["target"], failure) for report in reports for failure in report["failures"]]
    lines += ["", "## Failures found", ""]
    lines += [f"- {name}: {failure}" for name, failure in failures] or ["None in this campaign."]
    path = folder / "bench-fuzz.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tests.fuzzing.campaign", description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="time per target (default %(default)s)")
    parser.add_argument("--target", action="append", choices=sorted(harness.targets()), help="only these (repeatable)")
    parser.add_argument("--seed", type=int, help="default: the run seed the tests use (git commit)")
    parser.add_argument("--report", default="docs", help="folder for bench-fuzz.md/.json (default %(default)s)")
    parser.add_argument("--no-corpus", action="store_true", help="leave tests/corpus/fuzz/corpus/ as it is")
    args = parser.parse_args(argv)
    targets = harness.targets()
    names = args.target or sorted(targets)
    seed = args.seed if args.seed is not None else harness.run_seed()[0]
    budget = CORPUS_BYTES // len(targets)
    previous = {}
    report_json = Path(args.report) / "bench-fuzz.json"
    if args.target and report_json.exists():  # a partial campaign keeps the other targets' rows
        previous = {row["target"]: row for row in json.loads(report_json.read_text())["targets"]}
    with tempfile.TemporaryDirectory(prefix="extrutool-fuzz-") as work:
        for name in names:
            target = targets[name]
            report, kept = campaign(target, args.seconds, seed, budget, Path(work))
            if not args.no_corpus:
                report.corpus_entries, report.corpus_bytes = _write_corpus(name, kept)
            sys.stderr.write(
                f"{name}: {report.examples} examples, lines {report.seed_lines} -> {report.start_lines} -> "
                f"{report.final_lines}, corpus {report.corpus_entries} ({report.corpus_bytes} bytes), "
                f"{len(report.failures)} failure kinds\n"
            )
            previous[name] = report.as_json([stage.label for stage in target.stages])
    rows = [previous[name] for name in sorted(previous)]
    sys.stderr.write(f"wrote {write_report(rows, seed, args.seconds, Path(args.report))}\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
