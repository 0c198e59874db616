"""Benchmark and sweep scripts; each writes its tables into ``results/``."""
