"""Benchmarks (``extrutool bench ...``) and the analytic scenes they and the tests share."""
