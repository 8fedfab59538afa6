"""Test configuration: a deterministic hypothesis profile for CI, the doctest option
flags -- set here, not only in pyproject.toml, so that the doctests pass wherever the tests
run (e.g. against an installed wheel, from a folder without pyproject.toml) -- and helpers of
the learning tests (central differences, generator clones) as fixtures."""
import doctest
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

settings.register_profile(
    "ci", derandomize=True, max_examples=60, deadline=None, print_blob=True,
    suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("dev", max_examples=100, deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "dev"))

#: Option flags of every doctest (pyproject.toml's ``doctest_optionflags`` says the same
#: for runs from the repository root; tests/test_packaging.py keeps the two equal).
#: NUMBER is pytest's: floats compare to the precision written in the docstring.
DOCTEST_FLAGS = ("NORMALIZE_WHITESPACE", "NUMBER")


def pytest_collection_modifyitems(session, config, items):
    """Turn :data:`DOCTEST_FLAGS` on for every example of every collected doctest."""
    flags = [doctest.register_optionflag(name) for name in DOCTEST_FLAGS]  # existing values
    for item in items:
        test = getattr(item, "dtest", None)
        if isinstance(test, doctest.DocTest):
            for example in test.examples:
                for flag in flags:
                    example.options.setdefault(flag, True)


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
