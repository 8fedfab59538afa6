"""Checkpoint files: ``.npz`` with JSON metadata, written atomically, read strictly.

Never pickle: arrays go through ``np.savez`` and are read with ``allow_pickle=False``; the
metadata is JSON in a ``uint8`` entry.  A write goes to a synced temp file in the same
folder and is renamed over the target (:mod:`u2dmarkov.util.files`), so a checkpoint is never
half-written.  Every problem on reading is a ``ValueError`` naming the file and what is
wrong, found before anything is allocated from the file's claims: each array's header is
read first and its size checked against the bytes the archive holds for it
(:func:`read_npz`), the JSON metadata is parsed with a bounded depth and no repeated keys
(:func:`u2dmarkov.util.checks.parse_json`), counts are bounded (:meth:`Reader.meta_get`) and
generator states are checked field by field (:func:`rng_from_state`).
"""
from __future__ import annotations

import json
import math
import os
import reprlib
import zipfile
import zlib

import numpy as np

from .checks import parse_json
from .files import atomic_writer

__all__ = ["CHECKPOINT_VERSION", "COUNT_MAX", "atomic_savez", "read_npz", "Reader",
           "rng_state", "rng_from_state"]

#: Version of the checkpoint layout written by this library (and the only one it reads).
CHECKPOINT_VERSION = 1
#: The largest count a checkpoint's metadata may hold (episodes, steps, updates, cursors):
#: far above any run (2^53, exact in a float64 and in JSON everywhere), far below the
#: int64 counters' overflow.
COUNT_MAX = 2 ** 53

#: Generators a checkpoint may hold: numpy's PCG64 family (``default_rng``'s), whose state
#: is a JSON object of integers.
_BIT_GENERATORS = ("PCG64", "PCG64DXSM")
_U128 = 2 ** 128


def rng_state(rng):
    return rng.bit_generator.state        # a dict of str/int, JSON-serialisable


def rng_from_state(state, reader, key="rng"):
    """A ``numpy.random.Generator`` from a state :func:`rng_state` wrote, checked field by
    field (``reader.fail`` names ``key`` and the field): a PCG64-family state is
    ``{"bit_generator", "state": {"state": 0 <= s < 2^128, "inc": odd, < 2^128},
    "has_uint32": 0 or 1, "uinteger": 0 <= u < 2^32}`` and nothing else."""
    if not isinstance(state, dict):
        reader.fail(f"metadata {key!r} is not a generator state (an object)")
    name = state.get("bit_generator")
    if name not in _BIT_GENERATORS:
        reader.fail(f"metadata {key!r}: unknown bit generator {name!r} (allowed: "
                    f"{', '.join(_BIT_GENERATORS)})")
    inner = state.get("state")
    if set(state) != {"bit_generator", "state", "has_uint32", "uinteger"} or \
            not isinstance(inner, dict) or set(inner) != {"state", "inc"}:
        reader.fail(f"metadata {key!r}: a {name} state has the fields bit_generator, "
                    f"state {{state, inc}}, has_uint32 and uinteger, got {sorted(state)}")
    for field, value, hi, text in (("state.state", inner["state"], _U128, "2^128"),
                                   ("state.inc", inner["inc"], _U128, "2^128"),
                                   ("has_uint32", state["has_uint32"], 2, "2"),
                                   ("uinteger", state["uinteger"], 2 ** 32, "2^32")):
        if not isinstance(value, int) or isinstance(value, bool) or not 0 <= value < hi:
            reader.fail(f"metadata {key!r}: {field} = {reprlib.repr(value)} is not an "
                        f"integer in [0, {text})")
    if inner["inc"] % 2 == 0:
        reader.fail(f"metadata {key!r}: state.inc = {inner['inc']!r} is even (a PCG "
                    f"increment is odd)")
    bg = getattr(np.random, name)()
    try:
        bg.state = state
    except (ValueError, TypeError, KeyError, OverflowError) as exc:
        reader.fail(f"metadata {key!r}: invalid generator state ({exc})")
    return np.random.Generator(bg)


def atomic_savez(path, meta, arrays):
    """Write ``arrays`` and JSON ``meta`` to ``path`` atomically and durably
    (:class:`u2dmarkov.util.files.atomic_writer`: a unique temp file, synced, then renamed)."""
    payload = {"meta": np.frombuffer(json.dumps(meta).encode("utf-8"), np.uint8)}
    payload.update(arrays)
    with atomic_writer(path, durable=True) as tmp:
        with open(tmp, "wb") as f:
            np.savez(f, **payload)


def read_npz(path, fmt):
    """All arrays of an ``.npz`` and its metadata, checking format and version.

    Before an array is read its header is: a plain (not object) dtype, and no more bytes
    than the archive stores for it, so a header claiming a huge shape is refused instead
    of allocated.
    """
    name = os.fspath(path)
    try:
        with np.load(name, allow_pickle=False) as z:
            _check_headers(z, name)
            arrays = {k: z[k] for k in z.files}
    except FileNotFoundError:
        raise
    except (zipfile.BadZipFile, zlib.error, ValueError, OSError, EOFError, KeyError,
            MemoryError) as exc:
        raise ValueError(f"checkpoint {name!r} is corrupt or truncated (not a readable .npz "
                         f"archive: {exc})") from None
    if "meta" not in arrays:
        raise ValueError(f"checkpoint {name!r} has no 'meta' entry: not a u2dmarkov "
                         f"checkpoint")
    meta = parse_json(arrays.pop("meta").tobytes(), f"checkpoint {name!r}: its metadata")
    if not isinstance(meta, dict) or meta.get("format") != fmt:
        got = meta.get("format") if isinstance(meta, dict) else meta
        raise ValueError(f"checkpoint {name!r} has format {got!r}, expected {fmt!r}")
    if meta.get("version") != CHECKPOINT_VERSION:
        raise ValueError(f"checkpoint {name!r} has version {meta.get('version')!r}; this "
                         f"library reads version {CHECKPOINT_VERSION}")
    return meta, arrays


def _check_headers(z, name):
    """Every array header of the open ``NpzFile`` ``z``: version 1 or 2, a dtype without
    objects, and ``shape x itemsize`` within the bytes the archive holds for the entry."""
    from numpy.lib import format as npy

    for info in z.zip.infolist():
        with z.zip.open(info) as f:
            version = npy.read_magic(f)
            if version not in ((1, 0), (2, 0)):
                raise ValueError(f"entry {info.filename!r}: .npy version {version}")
            read = npy.read_array_header_1_0 if version == (1, 0) else \
                npy.read_array_header_2_0
            shape, _, dtype = read(f)
        if dtype.hasobject:
            raise ValueError(f"entry {info.filename!r} holds Python objects")
        nbytes = math.prod(shape) * dtype.itemsize
        if nbytes > info.file_size:
            raise ValueError(f"entry {info.filename!r} claims shape {shape} of {dtype} "
                             f"({nbytes} bytes) but holds {info.file_size} bytes")


class Reader:
    """Checked access to a loaded checkpoint; every problem is a ``ValueError`` naming it."""

    def __init__(self, path, arrays):
        self.name = os.fspath(path)
        self.arrays = arrays

    def fail(self, message):
        raise ValueError(f"checkpoint {self.name!r}: {message}")

    def array(self, key, shape, dtype):
        if key not in self.arrays:
            self.fail(f"missing array {key!r}")
        arr = self.arrays[key]
        if arr.shape != tuple(shape):
            self.fail(f"array {key!r} has shape {arr.shape}, expected {tuple(shape)} "
                      f"(mismatched layer sizes or memory size?)")
        if arr.dtype != np.dtype(dtype):
            self.fail(f"array {key!r} has dtype {arr.dtype}, expected {np.dtype(dtype)}")
        return arr

    def meta_get(self, meta, key, kind, lo=None, hi=COUNT_MAX, *, prefix=""):
        """``meta[key]``, of type ``kind``; an ``int`` in ``[lo, hi]``.  Messages call it
        ``prefix + key``."""
        if not isinstance(meta, dict) or key not in meta:
            self.fail(f"missing metadata {prefix + key!r}")
        value = meta[key]
        if kind is int:
            ok = isinstance(value, int) and not isinstance(value, bool) and \
                (lo is None or value >= lo) and value <= hi
        else:
            ok = isinstance(value, kind)
        if not ok:
            bounds = (f" in [{lo}, {hi}]" if lo is not None else f" <= {hi}") \
                if kind is int else ""
            self.fail(f"metadata {prefix + key!r} = {reprlib.repr(value)} is not a valid "
                      f"{kind.__name__}{bounds}")
        return value

    def in_range(self, key, arr, lo, hi, rows=None):
        """``arr`` (an integer array of entry ``key``) unless a value is outside
        ``[lo, hi)`` (in its first ``rows`` rows, if given)."""
        part = arr if rows is None else arr[:rows]
        bad = (part < lo) | (part >= hi)
        if bad.any():
            idx = tuple(int(i) for i in np.argwhere(bad)[0])
            self.fail(f"array {key!r} holds {part[idx].item()!r} at index {idx}, outside "
                      f"[{lo}, {hi})")
        return arr

    def nonneg(self, key, arr):
        """``arr`` (a float array of entry ``key``) unless a value is negative."""
        bad = arr < 0
        if bad.any():
            idx = tuple(int(i) for i in np.argwhere(bad)[0])
            self.fail(f"array {key!r} holds {arr[idx].item()!r} at index {idx}; it must be "
                      f">= 0")
        return arr
