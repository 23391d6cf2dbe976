"""Time one full clikqp control step against a hand-written floor and against pink.

Run it as ``python -m benchmarks.step`` (or ``python benchmarks/bench_step.py``) from the
repository root; ``--help`` lists the options and ``benchmarks/README.md`` what is measured.
Modules: ``problem`` (arms, scenarios, sampled targets), ``floor`` (the step with the least
possible Python, independent of clikqp's code), ``clikqp_runner``, ``pink_runner``,
``competitors`` (the runners timed beside clikqp and the floor), ``timing`` (interleaved
blocks), ``check`` (lockstep agreement), ``configuration`` (one record), ``report`` and
``cli``.  This package is a benchmark, not a test.
"""
