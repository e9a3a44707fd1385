"""Benchmark maintainers' tools: compute the stored A* references (docs/design.md §8).

``python -m baselines.run_references --suite test --workers 2`` computes metric A* and
effort A* (C0, C1, C2 at eta = 0) on a suite and stores the results under
``attgym/data/references/<suite>-v<version>/``; see ``baselines/README.md``.
"""
