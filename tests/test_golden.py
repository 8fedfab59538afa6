"""Golden outputs: the library computes today what it computed when they were written.

``tests/data/golden/golden.py`` says what is pinned and how to regenerate it (only for a
deliberate change of behaviour).  What may still differ between machines (docs/decisions.md,
D37) decides how each part is compared:

* the pure arithmetic (the inner chain's absorption by recursion and by matrix, the focal
  absorption: compiled without fast-math, NumPy sums, no BLAS, no C library function) is
  equal bit for bit on every machine;
* everything else of the core calls the C library's ``exp``/``log`` (the model layer), and
  the sweep's rows come from it: bit for bit wherever glibc picks the same variant (the same
  glibc, with or without FMA, and the same NumPy and numba), whatever the CPU's SIMD width
  or the BLAS kernel; the Monte Carlo arrays also call NumPy's vectorised ``log2``, which
  has its own AVX-512 version, so they also need the same AVX-512 support;
* elsewhere the core is compared at :data:`CROSS_PLATFORM_RTOL`, and the sweep's numbers too
  (its other columns exactly).
"""
import importlib.util
import io
import json
import pathlib

import numpy as np

DATA = pathlib.Path(__file__).with_name("data")
_spec = importlib.util.spec_from_file_location("golden", DATA / "golden" / "golden.py")
golden = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(golden)

#: On another C library variant, transcendental functions may differ in the last bit or
#: two (glibc's FMA variants, measured: 1-10 ulp in 0.7 % of the link tables' entries);
#: through the kernel's sums of a few dozen terms that stays far below 1e-12 relative.
CROSS_PLATFORM_RTOL = 1e-12
#: Core arrays of pure arithmetic: the same bits on every x86-64 machine.
EVERYWHERE = ("absorption_", "focal_")
#: Core arrays that also call NumPy's vectorised transcendental functions on arrays.
NUMPY_SIMD = ("mc_",)


def _stored():
    return json.loads(golden.PLATFORM.read_text(encoding="utf-8"))


def libm_class(fingerprint) -> dict:
    """What still decides the last bits of the model layer (and hence of a sweep's rows):
    the glibc (its version and whether it picks its FMA variants: FMA and AVX2 usable), the
    NumPy and the numba builds.  Not the BLAS kernel, not the SIMD width."""
    features = set(fingerprint["cpu_features"])
    return {"machine": fingerprint["machine"], "libc": fingerprint["libc"],
            "fma": {"fma", "avx2"} <= features, "numpy": fingerprint["numpy"],
            "numba": fingerprint["numba"]}


def _bit_for_bit(name, stored, here):
    if name.startswith(EVERYWHERE) or stored == here:
        return True
    if libm_class(stored) != libm_class(here):
        return False
    avx512 = "avx512f" in stored["cpu_features"], "avx512f" in here["cpu_features"]
    return not name.startswith(NUMPY_SIMD) or avx512[0] == avx512[1]


def test_core_outputs_equal_the_golden_ones():
    new = golden.compute()
    with np.load(golden.CORE) as z:
        ref = {k: z[k] for k in z.files}
    assert sorted(ref) == sorted(new)
    stored, here = _stored(), golden.platform_fingerprint()
    exact = [k for k in ref if _bit_for_bit(k, stored, here)]
    assert any(k.startswith(EVERYWHERE) for k in exact)
    assert golden.differing({k: ref[k] for k in exact}, {k: new[k] for k in exact}) == []
    for k in sorted(set(ref) - set(exact)):
        np.testing.assert_allclose(new[k], ref[k], rtol=CROSS_PLATFORM_RTOL,
                                   atol=CROSS_PLATFORM_RTOL, err_msg=k)


def test_differing_finds_a_changed_bit():
    """The comparison itself can fail: one ulp in one entry is found."""
    a = {"x": np.array([0.1, 0.2])}
    b = {"x": np.array([0.1, np.nextafter(0.2, 1.0)])}
    assert golden.differing(a, b) == ["x"]
    assert golden.differing(a, {"x": a["x"].astype(np.float32)}) == ["x"]
    assert golden.differing(a, {}) == ["x"]


def test_what_is_compared_bit_for_bit_follows_the_libm_class():
    """Another BLAS kernel or SIMD width keeps the comparison exact; another glibc variant
    leaves only the pure arithmetic exact."""
    base = {"machine": "x86_64", "libc": ["glibc", "2.36"], "numpy": "2.4.6", "numba": "0.68.1",
            "cpu_features": ["avx", "avx2", "fma", "sse4_2"], "blas": [["openblas", "0.3.30",
                                                                         "Haswell"]]}
    skylake = {**base, "cpu_features": [*base["cpu_features"], "avx512f"],
               "blas": [["openblas", "0.3.30", "SkylakeX"]]}
    old = {**base, "cpu_features": ["avx", "sse4_2"], "blas": [["openblas", "0.3.30",
                                                                "Sandybridge"]]}
    assert _bit_for_bit("env_n3_rewards", base, skylake)
    assert not _bit_for_bit("mc_reward", base, skylake)
    assert not _bit_for_bit("env_n3_rewards", base, old)
    assert _bit_for_bit("absorption_0_matrix_u2d", base, old)


def test_quick_sweep_table_equals_the_golden_one(tmp_path):
    table = golden.sweep_table(tmp_path / "sweep")
    if libm_class(_stored()) == libm_class(golden.platform_fingerprint()):
        assert table.to_csv(index=False) == golden.SWEEP.read_text(encoding="utf-8")
        return
    import pandas as pd

    ref = pd.read_csv(io.StringIO(golden.SWEEP.read_text(encoding="utf-8")))
    assert list(table.columns) == list(ref.columns) and len(table) == len(ref)
    for col in ref.columns:
        if ref[col].dtype.kind == "f":
            np.testing.assert_allclose(table[col], ref[col], rtol=CROSS_PLATFORM_RTOL,
                                       atol=CROSS_PLATFORM_RTOL, err_msg=col)
        else:
            assert table[col].tolist() == ref[col].tolist(), col
