"""Golden records of every preset: its resolved config and its first outer
iteration's metrics (tests/test_golden.py; `python -m tests.golden.update`
writes them)."""
