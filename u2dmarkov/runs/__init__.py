"""Sweeps: many learner runs from one spec, on any ``concurrent.futures`` executor, resumable.

* :mod:`u2dmarkov.runs.spec`: the spec (a TOML/JSON table), validated before any work, the
  runs it expands to and their seeds (:class:`~u2dmarkov.runs.spec.SweepSpec`,
  :func:`~u2dmarkov.runs.spec.load_spec`, :func:`~u2dmarkov.runs.spec.run_seed`);
* :mod:`u2dmarkov.runs.execute`: one run in a worker and every run of a spec on an
  executor or a dask client (:func:`~u2dmarkov.runs.execute.train_run`,
  :func:`~u2dmarkov.runs.execute.run_task`, :func:`~u2dmarkov.runs.execute.run_sweep`),
  and the local pool that never outlives its sweep
  (:func:`~u2dmarkov.runs.execute.local_pool`, :func:`~u2dmarkov.runs.execute.stop_pool`);
* :mod:`u2dmarkov.runs.folder`: the sweep folder -- ``runs.csv`` under its lock, the
  curves, ``spec.json``, resuming, and the validation (and repair) of a folder when it is
  opened (:func:`~u2dmarkov.runs.folder.prepare_folder`,
  :func:`~u2dmarkov.runs.folder.scan_runs`, :func:`~u2dmarkov.runs.folder.finished_keys`,
  :func:`~u2dmarkov.runs.folder.read_runs`).

``u2dmarkov sweep`` (:mod:`u2dmarkov.cli.sweep`) is the command; ``docs/sweeps.md`` the guide.
"""
