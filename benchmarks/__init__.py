"""Benchmarks (`make bench`): each bench_*.py module's run() returns rows with a same-run baseline."""
