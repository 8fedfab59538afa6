"""u2dmarkov.cli, the top layer: the ``u2dmarkov`` command.

:mod:`~u2dmarkov.cli.main` builds the parser and dispatches to one module per command
(:mod:`~u2dmarkov.cli.maps`, :mod:`~u2dmarkov.cli.chain`, :mod:`~u2dmarkov.cli.train`,
:mod:`~u2dmarkov.cli.sweep`) by plain imports; :mod:`~u2dmarkov.cli.common` holds what they
share.  Building the parser imports no numba, SciPy, matplotlib or learning code.
"""
