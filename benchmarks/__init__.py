"""Benchmarks (run by `make bench`); ``numpy_loop`` is the per-step baseline."""
