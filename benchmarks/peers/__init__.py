"""Benchmark against the peers (pink, mink, placo) on the Panda problem: `python -m
benchmarks.peers` (or `benchmarks/bench_peers.py`). See benchmarks/README.md."""
