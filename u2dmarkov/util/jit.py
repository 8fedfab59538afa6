"""Compiler settings of every numba kernel of the package (all layers use the same ones)."""
from __future__ import annotations

__all__ = ["JIT_OPTIONS"]

#: Options of every compiled kernel of the library: cached on disk (the first call in a
#: fresh checkout compiles, see the README), IEEE semantics for division (``inf``/``nan``
#: instead of Python's ``ZeroDivisionError``; the kernels never produce them from valid
#: input), no fast-math (results are reproducible to the last bit across batch sizes).
JIT_OPTIONS = dict(cache=True, nogil=True, error_model="numpy")
