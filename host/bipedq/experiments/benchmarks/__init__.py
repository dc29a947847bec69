"""Benchmarks run by `bipedq bench` (one module each)."""
