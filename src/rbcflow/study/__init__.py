"""The study layer: sweeps of many runs, their table and the report.

``spec``, ``drafts``, ``naming`` and ``cluster`` (a sweep file into points), ``plan`` (its dry
run as a table), ``layout`` (the
sweep directory and each point's status), ``coordinator``, ``executors`` and ``child`` (running
the points locally or on Dask), ``table`` (results.csv and .parquet), ``data`` (the table read
for the report), ``figures/``, ``animation``, ``claims``, ``markdown`` and ``report``
(results.md). A run is a configuration in and a summary out: the study imports the run layer's
summary schema, cost model, speed probe and preflight, never the solver.
"""
