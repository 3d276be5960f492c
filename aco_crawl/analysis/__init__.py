"""Experiments and analysis: parameter study, benchmarks, plots."""
