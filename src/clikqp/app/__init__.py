"""The application built on the library: the `clikqp` command line and what it runs.

Scenario files (`scenario`), the catalog of what they can name (`catalog`, `registry`),
methods and jobs (`methods`), reports and figures (`report`, `plots`, `animation`), the
benchmark (`bench`) and the statistics over random cases (`sweep`). The library never
imports this package.
"""
