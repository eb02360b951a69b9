"""``chahan bench``: the thesis's Table 1 reproduced, and how far the models scale.

    table1.run(Table1Plan.full())   # rows beside the thesis's (thesis.TABLE1)
    scale.run(ScalePlan.full())     # the three models against size, the engine alone

Modules: ``machine`` (what ran it), ``thesis`` (the thesis's measured figures), ``timing``
(repeats, median and spread, the power-law fit), ``workloads`` (the timed loops),
``table1`` and ``scale`` (the two benches), ``output`` (CSV, JSON, PNG, Markdown).
The files are documented in docs/bench.md. Benchmarks are never timed assertions.
"""
