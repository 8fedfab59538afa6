"""Golden outputs: the library computes today what it computed when they were written.

``tests/data/golden/golden.py`` says what is pinned and how to regenerate it (only for a
deliberate change of behaviour).  On the platform that wrote the files (CPU features,
libm, NumPy/BLAS build, numba: ``platform.json``) every array and every row must be equal
bit for bit.  On another platform the core is compared at :data:`CROSS_PLATFORM_RTOL`,
and the sweep (whose DQN rows depend on the BLAS kernel's summation order) is skipped.
"""
import importlib.util
import json
import pathlib

import numpy as np
import pytest

DATA = pathlib.Path(__file__).with_name("data")
_spec = importlib.util.spec_from_file_location("golden", DATA / "golden" / "golden.py")
golden = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(golden)

#: On another CPU or libm, transcendental functions may differ in the last bit or two
#: (glibc's FMA variants, NumPy's AVX-512 exp/log); through the kernel's sums of a few
#: dozen terms that stays far below 1e-12 relative.
CROSS_PLATFORM_RTOL = 1e-12


def _same_platform():
    stored = json.loads(golden.PLATFORM.read_text(encoding="utf-8"))
    return stored == golden.platform_fingerprint()


def test_core_outputs_equal_the_golden_ones():
    new = golden.compute()
    with np.load(golden.CORE) as z:
        ref = {k: z[k] for k in z.files}
    assert sorted(ref) == sorted(new)
    if _same_platform():
        assert golden.differing(ref, new) == []
    else:
        for k in ref:
            np.testing.assert_allclose(new[k], ref[k], rtol=CROSS_PLATFORM_RTOL,
                                       atol=CROSS_PLATFORM_RTOL, err_msg=k)


def test_differing_finds_a_changed_bit():
    """The comparison itself can fail: one ulp in one entry is found."""
    a = {"x": np.array([0.1, 0.2])}
    b = {"x": np.array([0.1, np.nextafter(0.2, 1.0)])}
    assert golden.differing(a, b) == ["x"]
    assert golden.differing(a, {"x": a["x"].astype(np.float32)}) == ["x"]
    assert golden.differing(a, {}) == ["x"]


def test_quick_sweep_table_equals_the_golden_one(tmp_path):
    if not _same_platform():
        pytest.skip("golden sweep written on another platform: its DQN rows depend on the "
                    "BLAS kernel's summation order")
    table = golden.sweep_table(tmp_path / "sweep")
    assert table.to_csv(index=False) == golden.SWEEP.read_text(encoding="utf-8")
