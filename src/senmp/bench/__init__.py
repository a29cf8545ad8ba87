"""Benchmarks: seeded repeated runs of an experiment, with peer methods on the same task.

The peers (neat-python, CMA-ES from ``cma``) are optional: ``pip install 'senmp[bench]'``.
"""
