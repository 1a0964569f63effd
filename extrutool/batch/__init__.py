"""Batches: one plan of many jobs (bake, apply, preview, validate) on warm workers, locally or on
a Dask cluster, resumable by content hash, with one report (``extrutool batch``; docs/batch.md).

    report = extrutool.batch.run("plan.toml", "out", workers=4, resume=True)
    report.exit_status, report.totals
"""

from __future__ import annotations

from extrutool.batch.plan import Job, Plan, PlanError, load_plan
from extrutool.batch.runner import BatchInterrupted, BatchReport, run

__all__ = ["BatchInterrupted", "BatchReport", "Job", "Plan", "PlanError", "load_plan", "run"]
