"""Many runs at once: a sweep is a list of tasks (one scene, one combination of settings
each), run in this process or on a Dask cluster, one row per task, streamed to Parquet.

- :mod:`.spec` reads a sweep file (TOML) into tasks;
- :mod:`.task` runs one task through :mod:`uwcover.pipeline` and returns its row (the task
  function Dask workers import);
- :mod:`.execute` runs tasks in-process or on a ``distributed`` cluster, as they finish;
- :mod:`.store` writes the rows to Parquet as they come, and reads back what a resumed sweep
  has done;
- :mod:`.studies` are ``uwcover estimate`` and ``uwcover stats`` as small sweeps.

Dask and pyarrow are the optional ``study`` extra: nothing here imports them until a sweep
goes to a cluster or to a file.
"""
