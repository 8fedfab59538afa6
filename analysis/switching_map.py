"""Switching-point map: where along the device-BS line the preferred mode changes, for every
device position, and the verdict on Proposition 2.  The computation (and its decisions) is
:func:`u2dmarkov.markov.maps.switching_table`; the figure :func:`u2dmarkov.results.plotting.plot_switching`.
"""
from __future__ import annotations

import numpy as np  # noqa: F401 (doctest)
import pandas as pd  # noqa: F401 (doctest)

from analysis.common import Verdict, out_dir_or_default
from u2dmarkov import Params
from u2dmarkov.markov.maps import (MIN_DEVICE_DISTANCE, ROOT_XTOL, device_grid, line_uav,  # noqa: F401
                            mode_gap, switching_point, switching_summary, switching_table)
from u2dmarkov.results.plotting import plot_switching

__all__ = ["switching_verdict", "main"]


def switching_verdict(df, figure_name="switching_map.png"):
    """"A switching point exists for every device position": holds iff all devices have one.

    ``partly`` when at least half do.

    Examples
    --------
    >>> d = pd.DataFrame(dict(has_switch=[True, True, False], n_sign_changes=[1, 2, 0],
    ...                       fraction=[0.4, 0.5, np.nan], l_bd=[100.0, 200.0, 50.0]))
    >>> v = switching_verdict(d)
    >>> v.verdict, round(v.numbers["frac_with_switch"], 3)
    ('partly', 0.667)
    """
    if len(df) == 0:
        raise ValueError("no device positions to judge")
    nums = switching_summary(df)
    f = nums["frac_with_switch"]
    verdict = "holds" if f == 1.0 else "partly" if f >= 0.5 else "fails"
    return Verdict("a switching point (sign change of PU - PC along the device-BS line) "
                   "exists for every device position", verdict, nums, figure_name,
                   "Proposition 2; docs/errata.md, erratum 2")


def main(out_dir=None, quick=False, seed=0, show=True):
    """Switching-point map over the cell (``quick``: 13 x 13 devices, else 41 x 41)."""
    p = Params()
    n, samples, altitude = (13, 21, 100.0) if quick else (41, 41, 100.0)
    df = switching_table(device_grid(n, p.cell_radius), altitude, p, samples, show=show)
    plot_switching(df, p, altitude, samples, out_dir_or_default(out_dir))
    return [switching_verdict(df)]
