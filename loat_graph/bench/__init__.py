"""Measurements of the benchmark itself: fidelity to AI2-THOR and simulator speed.

Used by ``scripts/fidelity.py`` and ``scripts/bench.py``; the reports live in docs/fidelity.md and
docs/benchmarks.md.
"""
