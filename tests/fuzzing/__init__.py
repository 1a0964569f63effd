"""Structure-aware fuzzing of extrutool's readers (tests/test_fuzz.py runs it; the coverage-guided
campaign is ``python -m tests.fuzzing.campaign``). See docs/testing.md, "Fuzzing"."""
