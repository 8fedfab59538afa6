"""Test configuration: a deterministic hypothesis profile for CI; helpers of the learning
tests (central differences, generator clones) as fixtures."""
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

settings.register_profile(
    "ci", derandomize=True, max_examples=60, deadline=None, print_blob=True,
    suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("dev", max_examples=100, deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "dev"))


def _numeric_grad(f, params, idx, h):
    """Central differences ``(f(p + h e_i) - f(p - h e_i)) / 2h`` at the entries ``idx`` of
    ``params`` (perturbed in place and restored)."""
    out = np.empty(len(idx))
    for j, i in enumerate(idx):
        old = params[i]
        params[i] = old + h
        fp = f()
        params[i] = old - h
        fm = f()
        params[i] = old
        out[j] = (fp - fm) / (2 * h)
    return out


def _clone_rng(rng):
    """An independent generator in ``rng``'s current state."""
    bg = type(rng.bit_generator)()
    bg.state = rng.bit_generator.state
    return np.random.Generator(bg)


@pytest.fixture
def numeric_grad():
    return _numeric_grad


@pytest.fixture
def clone_rng():
    return _clone_rng
