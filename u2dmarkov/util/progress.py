"""Progress bars on stderr (tqdm), shared by every long computation and command."""
from __future__ import annotations

__all__ = ["progress"]


def progress(iterable, desc, total=None, enable=True):
    """A tqdm progress bar over ``iterable`` on stderr; silent when ``enable`` is false.

    ``iterable`` may be ``range(0)`` with ``total`` given, for a bar advanced by hand with
    ``bar.update(n)``.  (Note: tqdm's ``update`` returns whether it redrew -- never use its
    return value as a "stop" signal.)
    """
    from tqdm.auto import tqdm

    return tqdm(iterable, desc=desc, total=total, disable=not enable, leave=False)
