"""Every cache gives back exactly what was stored (issue 17, item 3; docs/decisions.md D42).

The caches: the learning runs of Fig. 8 and Props. 3-4 (``fig8_runs[_quick]/``,
``prop34_runs[_quick]/``, :func:`analysis.learning_common.cached_evaluation`), their tables
read back by ``from_stored`` when ``python3 -m analysis`` does not train, and the verdicts
of ``report.json`` merged into the next run.  The analyses themselves (a rerun from the
cache, ``from_stored``) are held in tests/test_learning_analyses.py; here the readers and
writers, on any input, and against a pandas whose float parser is off by an ulp.
"""
import math
import types

import numpy as np
import pandas as pd
import pytest
from hypothesis import given
from hypothesis import strategies as st

from analysis import common
from analysis import learning_common as L
from u2dmarkov.util import files

FLOATS = st.floats(allow_nan=True, allow_infinity=True, width=64)


def _bits(a):
    """The bytes of the floats ``a``, every NaN as one NaN (a CSV cell holds no payload)."""
    a = np.asarray(a, dtype=float)
    return np.where(np.isnan(a), np.nan, a).tobytes()


@given(st.lists(st.tuples(FLOATS, st.one_of(st.none(), st.integers(-2 ** 62, 2 ** 62)),
                          st.sampled_from(["dqn", "exact", "a,b", ""])), min_size=1,
                max_size=30))
def test_load_table_gives_back_every_number_written(rows):
    """save_table, load_table: every float bit for bit (infinities, -0.0, subnormals; NaN),
    integers with gaps as Int64, and the table saved again is the same bytes."""
    import tempfile
    from pathlib import Path

    df = pd.DataFrame({"x": [r[0] for r in rows],
                       "seed": pd.array([r[1] for r in rows], dtype="Int64"),
                       "label": [r[2] or "x" for r in rows]})
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "t.csv"
        files.save_table(df, path)
        back = files.load_table(path)
        assert _bits(back.x) == _bits(df.x)
        assert back.seed.astype(object).where(back.seed.notna(), None).tolist() == \
            [r[1] for r in rows]
        files.save_table(back, Path(d) / "again.csv")
        assert (Path(d) / "again.csv").read_bytes() == path.read_bytes()


def _ulp_off_read_csv(real):
    """pandas.read_csv with a float converter that is one ulp off on every float cell: a
    pandas whose default C converter is not correctly rounded (the cache must not
    depend on it)."""
    def read_csv(*args, **kwargs):
        df = real(*args, **kwargs)
        for c in df.columns:
            if df[c].dtype.kind == "f":
                df[c] = np.nextafter(df[c].to_numpy(), np.inf)
        return df
    return read_csv


def test_caches_do_not_depend_on_the_pandas_float_parser(tmp_path, monkeypatch):
    """A run computed, then read back from its cache under a pandas whose float parser is
    an ulp off: the same trajectory and utilities, bit for bit (the cells are parsed by
    Python's float).  With pandas.read_csv's floats, every number moved."""
    rng = np.random.default_rng(7)
    ev = types.SimpleNamespace(trajectory=rng.uniform(-500, 500, (9, 2, 3)),
                               utilities=rng.uniform(0, 10, 2))
    monkeypatch.setattr(pd, "read_csv", _ulp_off_read_csv(pd.read_csv))
    first = L.cached_evaluation(tmp_path / "run.csv", lambda: ev)
    again = L.cached_evaluation(tmp_path / "run.csv", lambda: pytest.fail("recomputed"))
    for got in (first, again):
        assert _bits(got[0]) == _bits(ev.trajectory) and _bits(got[1]) == _bits(ev.utilities)


def test_the_first_run_gets_what_a_rerun_from_the_cache_gets(tmp_path):
    """The computed run and the cached one: the same bits and the same memory layout (a
    Fortran-ordered trajectory computed, a C-ordered one read back, changed a Prop. 3
    number by an ulp before prism_distance stopped using a matrix product)."""
    tr = np.asfortranarray(np.random.default_rng(3).uniform(-500, 500, (7, 3, 3)))
    ev = types.SimpleNamespace(trajectory=tr, utilities=np.array([1 / 3, 0.1 + 0.2, 2.0]))
    first = L.cached_evaluation(tmp_path / "run.csv", lambda: ev)
    again = L.cached_evaluation(tmp_path / "run.csv", lambda: pytest.fail("recomputed"))
    for a, b in zip(first, again):
        assert a.tobytes() == b.tobytes() and a.shape == b.shape and a.dtype == b.dtype
        assert a.flags.c_contiguous and b.flags.c_contiguous


def test_as_stored_is_what_from_stored_reads(tmp_path):
    """An analysis's verdicts come from ``as_stored(df)``, ``from_stored``'s from
    ``load_table`` of the file: the same frame."""
    df = pd.DataFrame({"x": [0.1 + 0.2, math.nan, 1e-310], "seed": pd.array([1, None, 2], "Int64"),
                       "ok": [True, False, True], "policy": ["dqn", "exact", "dqn"]})
    files.save_table(df, tmp_path / "t.csv")
    a, b = L.as_stored(df), files.load_table(tmp_path / "t.csv")
    pd.testing.assert_frame_equal(a, b, check_exact=True)
    assert a.to_csv(index=False) == (tmp_path / "t.csv").read_text()


def test_report_json_gives_back_the_numbers_of_the_verdicts(tmp_path):
    """report.json (merged into every later run) holds each verdict number as the number
    it is: floats by repr, NumPy scalars as Python numbers (they came back as strings)."""
    numbers = {"f": 52.71417787131241, "tiny": 5e-324, "nan": math.nan,
               "f32": np.float32(0.1), "i64": np.int64(3), "b": np.bool_(True),
               "text": "[0.1, 0.2]"}
    v = common.Verdict("claim", "holds", dict(numbers), analysis="a")
    common.write_report([v], tmp_path)
    (back,) = common.read_report(tmp_path)
    want = {"f": 52.71417787131241, "tiny": 5e-324, "f32": float(np.float32(0.1)), "i64": 3,
            "b": True, "text": "[0.1, 0.2]"}
    got = dict(back.numbers)
    assert math.isnan(got.pop("nan"))
    assert got == want and [type(got[k]) for k in want] == [type(x) for x in want.values()]
