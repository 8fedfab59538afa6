"""Test configuration: a deterministic hypothesis profile for CI, and the doctest option
flags -- set here, not only in pyproject.toml, so that the doctests pass wherever the tests
run (e.g. against an installed wheel, from a folder without pyproject.toml)."""
import doctest
import os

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
