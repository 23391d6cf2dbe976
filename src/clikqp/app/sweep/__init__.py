"""`clikqp sweep`: the paper's comparison over many random arms, starts, curves and gains.

A sweep spec (TOML, `tasks/sweep_*.toml`, read by :mod:`clikqp.app.sweep.spec`) says how each run
is drawn from (seed, run index) (:mod:`clikqp.app.sweep.draw`); every run is a clikqp scenario
built in memory and read by the scenario reader, run by `methods.run_method` for each method
and solver (:mod:`clikqp.app.sweep.job`) on a local process pool or a Dask cluster
(:mod:`clikqp.app.sweep.runner`); rows stream to `runs.parquet` in chunks
(:mod:`clikqp.app.sweep.store`); `summary.csv`, `summary.md` and box plots follow
(:mod:`clikqp.app.sweep.summary`, :mod:`clikqp.app.sweep.plots`). See docs/sweep.md.
"""
