"""u2dmarkov.util, the lowest layer: what every other layer shares, knowing nothing of the model.

* :mod:`~u2dmarkov.util.checks`: the one vocabulary of value and array checks at the public
  boundary (``as_int``, ``as_real``, ``as_positions``, ...);
* :mod:`~u2dmarkov.util.jit`: the numba settings of every compiled kernel;
* :mod:`~u2dmarkov.util.files`, :mod:`~u2dmarkov.util.checkpoint`: atomic writes, output
  folders checked before the work, tables, checkpoint files;
* :mod:`~u2dmarkov.util.signals`: SIGINT and SIGTERM around a command's critical sections;
* :mod:`~u2dmarkov.util.progress`, :mod:`~u2dmarkov.util.version`.

It imports no other layer (docs/architecture.md).
"""
