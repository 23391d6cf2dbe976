"""Benchmarks of clikqp (not tests): see benchmarks/README.md."""
