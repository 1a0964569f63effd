"""``extrutool batch``: a plan of many jobs on warm workers, locally or on a Dask cluster."""

from __future__ import annotations

import argparse
import sys

from extrutool.commands import arguments

_workers = arguments.bounded(int, lambda v: v >= 1, "must be at least 1")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("plan", metavar="PLAN", help="the batch plan, a TOML file (docs/batch.md)")
    parser.add_argument(
        "-o", "--output", required=True, metavar="OUTDIR", help="folder for the outputs (made if need be)"
    )
    parser.add_argument("--workers", type=_workers, metavar="N", help="local worker processes (default: one per core)")
    parser.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run on the Dask distributed cluster whose scheduler is at ADDRESS (tcp://HOST:PORT); its "
        "workers need extrutool and see the plan's folder and OUTDIR at the same paths",
    )
    parser.add_argument(
        "--resume",
        action="store_true",
        help="skip jobs whose outputs are up to date with their inputs, options and extrutool version "
        "(content hashes, not time stamps)",
    )
    parser.add_argument("--report", metavar="FILE.json", help="write the report: every job's status, error, timings")


def run(args: argparse.Namespace) -> int:
    from extrutool.batch.runner import BatchInterrupted, summary
    from extrutool.batch.runner import run as run_batch

    try:
        report = run_batch(
            args.plan,
            args.output,
            workers=args.workers,
            scheduler=args.scheduler,
            resume=args.resume,
            report=args.report,
        )
    except BatchInterrupted as interrupted:
        report = interrupted.report  # what was done is said, as after a finished batch
    for failed in report.failed:
        print(f"extrutool: error: {failed.label}: {failed.error}", file=sys.stderr)
    for result in report.jobs:
        for warning in result.warnings:
            print(f"extrutool: warning: {result.label}: {warning}", file=sys.stderr)
    print(summary(report) + (f"; report: {args.report}" if args.report else ""), file=sys.stderr)
    return report.exit_status
