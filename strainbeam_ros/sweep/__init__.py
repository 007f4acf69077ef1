"""Parameter sweeps of a case on a Dask cluster: `strainbeam sweep SPEC.yaml`.

    spec.py     the sweep spec (YAML) -> points: each one a resolved case (YAML text, overrides applied),
                the kind of run and its options, and a hash of the three
    tasks.py    one point on a worker: the same core entry points the CLI's modes / static / flutter /
                simulate call; returns one row of figures (never raises for a failed point)
    runner.py   the client side: a LocalCluster on 127.0.0.1 or an existing scheduler, submission with
                retries, the progress bar, results.parquet rewritten after every point, re-runs that skip
                the points already done

dask and pyarrow are imported by runner.py only, so nothing else in the project pays for them.
See docs/sweeps.md.
"""
