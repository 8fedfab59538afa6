"""Checkpoint files: ``.npz`` with JSON metadata, written atomically, read strictly.

Never pickle: arrays go through ``np.savez`` and are read with ``allow_pickle=False``; the
metadata is JSON in a ``uint8`` entry.  A write goes to a synced temp file in the same
folder and is renamed over the target (:mod:`u2dmarkov.util.files`), so a checkpoint is never
half-written.  Every problem on reading is a ``ValueError`` naming the file and what is
wrong.
"""
from __future__ import annotations

import json
import os
import zipfile
import zlib

import numpy as np

from .files import atomic_writer

__all__ = ["CHECKPOINT_VERSION", "atomic_savez", "read_npz", "Reader", "rng_state",
           "rng_from_state"]

#: Version of the checkpoint layout written by this library (and the only one it reads).
CHECKPOINT_VERSION = 1

_BIT_GENERATORS = ("PCG64", "PCG64DXSM", "Philox", "SFC64", "MT19937")


def rng_state(rng):
    return rng.bit_generator.state        # a dict of str/int, JSON-serialisable


def rng_from_state(state, reader):
    name = state.get("bit_generator")
    if name not in _BIT_GENERATORS:
        reader.fail(f"unknown bit generator {name!r} (allowed: {_BIT_GENERATORS})")
    bg = getattr(np.random, name)()
    try:
        bg.state = state
    except (ValueError, TypeError, KeyError) as exc:
        reader.fail(f"invalid rng state ({exc})")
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
    """All arrays of an ``.npz`` and its metadata, checking format and version."""
    name = os.fspath(path)
    try:
        with np.load(name, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except FileNotFoundError:
        raise
    except (zipfile.BadZipFile, zlib.error, ValueError, OSError, EOFError, KeyError) as exc:
        raise ValueError(f"checkpoint {name!r} is corrupt or truncated (not a readable .npz "
                         f"archive: {exc})") from exc
    if "meta" not in arrays:
        raise ValueError(f"checkpoint {name!r} has no 'meta' entry: not a u2dmarkov "
                         f"checkpoint")
    try:
        meta = json.loads(arrays.pop("meta").tobytes().decode("utf-8"))
    except (ValueError, UnicodeDecodeError) as exc:
        raise ValueError(f"checkpoint {name!r}: unreadable metadata ({exc})") from exc
    if not isinstance(meta, dict) or meta.get("format") != fmt:
        got = meta.get("format") if isinstance(meta, dict) else meta
        raise ValueError(f"checkpoint {name!r} has format {got!r}, expected {fmt!r}")
    if meta.get("version") != CHECKPOINT_VERSION:
        raise ValueError(f"checkpoint {name!r} has version {meta.get('version')!r}; this "
                         f"library reads version {CHECKPOINT_VERSION}")
    return meta, arrays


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

    def meta_get(self, meta, key, kind, lo=None):
        if key not in meta:
            self.fail(f"missing metadata {key!r}")
        value = meta[key]
        if kind is int:
            ok = isinstance(value, int) and not isinstance(value, bool) and \
                (lo is None or value >= lo)
        else:
            ok = isinstance(value, kind)
        if not ok:
            self.fail(f"metadata {key!r} = {value!r} is not a valid {kind.__name__}"
                      + (f" >= {lo}" if lo is not None else ""))
        return value
