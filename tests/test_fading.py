"""Tests of u2dmarkov.fading (first cut; mpmath reference table follows)."""
import numpy as np
import pytest
from scipy import stats

from u2dmarkov import fading as fd


def test_marcum_matches_scipy_where_scipy_is_fine():
    a = np.linspace(0, 10, 11)[:, None]
    b = np.linspace(0, 12, 13)[None, :]
    ref = stats.ncx2.sf(b ** 2, 2, a ** 2)
    np.testing.assert_allclose(fd.marcum_q1(a, b), ref, rtol=1e-9, atol=1e-300)
    np.testing.assert_allclose(fd.marcum_q1_cdf(a, b), 1 - ref, rtol=1e-7, atol=1e-14)


def test_bad_input():
    with pytest.raises(ValueError, match="a must"):
        fd.marcum_q1(-1.0, 1.0)
    with pytest.raises(ValueError, match="fading"):
        fd.rice_sf(1.0, 1.0, fading="amplitude")
