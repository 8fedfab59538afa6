"""Fig. 9: transmission-state maps of one UAV over the cell and over (L_BD, L_BT), and the
verdicts of the paper's Fig. 9 text and Section VIII conclusions.

The maps themselves are computed by :mod:`u2dmarkov.markov.maps` (its docstring states what is
mapped and the set-up) and drawn by :mod:`u2dmarkov.results.plotting`; this module checks the
claims and draws both set-ups: as the paper sets it up (competition, ``N = 10``) and with
the mapped UAV alone (``N = 1``), because with competition the others -- ``P_ts = 1`` to
double precision above their devices -- take every subchannel (see :func:`main`).
"""
from __future__ import annotations

import numpy as np

from analysis.common import Verdict, out_dir_or_default
from u2dmarkov import Params
from u2dmarkov.markov.maps import (DOMINANCE_THRESHOLD, FIG9A_DEVICE, FIG9A_TARGET, MIXED,  # noqa: F401
                            STATES, PlaneMap, classify, line_map, other_uav_devices, plane_map)
from u2dmarkov.results.plotting import STATE_COLORS, plot_line_map, plot_plane_map  # noqa: F401

__all__ = ["DOMINANCE_THRESHOLD", "STATES", "STATE_COLORS", "MIXED", "FIG9A_DEVICE",
           "FIG9A_TARGET", "CLAIM_HOLDS_FRACTION", "CLAIM_PARTLY_FRACTION",
           "classify", "other_uav_devices",
           "PlaneMap", "plane_map", "line_map", "region_verdict", "plot_plane_map",
           "plot_line_map", "main"]

#: A conclusion "holds" when the stated state dominates at least this fraction of its
#: region: 90 %, leaving room for the region's edge cells falling into the mixed zone.
CLAIM_HOLDS_FRACTION = 0.9
#: ... and "partly" holds when it dominates at least half of the region.
CLAIM_PARTLY_FRACTION = 0.5
#: ``P_ts`` this close to 1 is "numerically 1": a UAV hovering right above its device has
#: ``1 - P_ts`` of order 1e-13 or below, so rankings among such UAVs are rounding noise.
PTS_ONE_TOL = 1e-12


# --------------------------------------------------------------------------- verdicts
def region_verdict(claim, state_codes, region, state, figure_name="", source="", pts=None):
    """Verdict "``state`` dominates ``region``" from a map's state codes.

    ``holds`` if the stated state dominates at least :data:`CLAIM_HOLDS_FRACTION` of the
    region's points, ``partly`` if at least :data:`CLAIM_PARTLY_FRACTION`, else ``fails``.
    The numbers give the fraction of the region in each state (and mixed), and, if the
    mapped UAV's ``pts`` (``P_ts``) is given, the fraction of the region where it is within
    :data:`PTS_ONE_TOL` of 1 (``frac_pts_near_1``: where eq. (8)'s ranking against the
    other hovering UAVs, themselves at ``P_ts ~ 1``, rests on rounding-level differences).

    Examples
    --------
    >>> v = region_verdict("U2D near", np.array([0, 0, 0, 3]), np.array([1, 1, 1, 0], bool), 0)
    >>> v.verdict, v.numbers["frac_U2D"]
    ('holds', 1.0)
    """
    codes = np.asarray(state_codes)
    region = np.asarray(region, dtype=bool)
    if codes.shape != region.shape:
        raise ValueError(f"state_codes and region must have the same shape, got "
           f"{codes.shape} and {region.shape}")
    if state not in range(len(STATES)):
        raise ValueError(f"state must be one of 0, 1, 2 ({STATES}), got {state!r}")
    n = int(region.sum())
    if n == 0:
        raise ValueError("region contains no grid point; refine the grid")
    inside = codes[region]
    fr = {name: float(np.mean(inside == i)) for i, name in enumerate(STATES + ("mixed",))}
    f = fr[STATES[state]]
    verdict = ("holds" if f >= CLAIM_HOLDS_FRACTION else
               "partly" if f >= CLAIM_PARTLY_FRACTION else "fails")
    numbers_ = {"region_points": n, f"frac_{STATES[state]}": f}
    numbers_.update({f"frac_{k}": v for k, v in fr.items() if k != STATES[state]})
    if pts is not None:
        numbers_["frac_pts_near_1"] = float(np.mean(np.asarray(pts)[region]
                                                     >= 1.0 - PTS_ONE_TOL))
    return Verdict(claim, verdict, numbers_, figure_name, source)


def _with_pts(spec, d):
    """``region_verdict(*spec)`` with the map's ``P_ts`` for the tie diagnostic."""
    return region_verdict(*spec, pts=(d.pu + d.pc).to_numpy())


def _fig9a_verdicts(m, fig):
    d = m.df
    dev, p = m.meta["device"], m.params
    d_dev = np.hypot(d.x - dev[0], d.y - dev[1])
    d_bs = np.hypot(d.x, d.y)
    src = "Section VII (Fig. 9(a) text)"
    return [_with_pts(v, d) for v in (
        ("Fig. 9(a): U2D dominates with the UAV close to its device "
         "(within 75 m horizontally)", d.state, d_dev < 75.0, 0, fig, src),
        ("Fig. 9(a): cellular dominates with the UAV close to the BS "
         "(within 75 m horizontally)", d.state, d_bs < 75.0, 1, fig, src),
        ("Fig. 9(a): transmissions fail far from both device and BS "
         f"(> 350 m from each, inside the {p.cell_radius:g} m cell)",
         d.state, (d_dev > 350.0) & (d_bs > 350.0), 2, fig, src),
    )]


#: Regions of the three conclusions on the (L_BD, L_BT) plane [m].
CONCLUSION_REGIONS = {
    "close": "|L_BD - L_BT| < 50",
    "cellular": "L_BT < 150 and L_BD > 350",
    "failure": "L_BT > 350 and L_BD < 150",
}


def conclusion_verdicts(m, fig=""):
    """The paper's three conclusions (Section VIII) checked on a :func:`line_map`."""
    d = m.df
    src = "Section VIII, conclusions 1-3; Fig. 9(b)"
    return [_with_pts(v, d) for v in (
        ("U2D when device and target are close (" + CONCLUSION_REGIONS["close"]
         + " m)", d.state, np.abs(d.l_bd - d.l_bt) < 50.0, 0, fig, src),
        ("cellular when the target is near the BS and the device at the cell "
         "edge (" + CONCLUSION_REGIONS["cellular"] + " m)", d.state,
         (d.l_bt < 150.0) & (d.l_bd > 350.0), 1, fig, src),
        ("failure when the target is at the cell edge and the device near the "
         "BS (" + CONCLUSION_REGIONS["failure"] + " m)", d.state,
         (d.l_bt > 350.0) & (d.l_bd < 150.0), 2, fig, src),
    )]


# --------------------------------------------------------------------------- main
#: The two set-ups of :func:`main`: the paper's (the other UAVs compete, ``N = 10``) and
#: the mapped UAV alone (``N = 1``: no competition, the pure mode-selection structure).
SETUPS = (("", "with competition (N=10, K=2)", {}),
          ("_alone", "alone (N=1: no competition)", {"n_uavs": 1}))


def _label(verdicts, setup):
    for v in verdicts:
        v.claim = f"[{setup}] {v.claim}"
    return verdicts


def main(out_dir=None, quick=False, seed=0, show=True):
    """Fig. 9(a) and 9(b) maps, their CSVs and the verdicts of the paper's conclusions.

    Two set-ups each (:data:`SETUPS`): the paper's, where the other 9 UAVs hover over their
    own devices and compete for the subchannels, and the mapped UAV alone.  Hovering right
    above their devices the others have ``P_ts = 1`` to double precision, so with
    ``K T_t = 4 < 9`` they take every subchannel-frame: the mapped UAV is served only where
    its own ``P_ts`` is also 1 to rounding (a tie, which eq. (8) gives to the lower index, the
    mapped UAV) -- the numbers ``frac_pts_near_1`` report how much of each region that is.
    ``quick``: 61 x 61 grids instead of 201 x 201.
    """
    grid = 61 if quick else 201
    out_dir = out_dir_or_default(out_dir)
    verdicts = []
    for suffix, setup, change in SETUPS:
        p = Params().replace(**change)
        a = plane_map(grid=grid, params=p, seed=seed, show=show)
        plot_plane_map(a, out_dir, "fig9a_map" + suffix)
        b = line_map(grid=grid, params=p, seed=seed, show=show)
        plot_line_map(b, out_dir, "fig9b_map" + suffix)
        vs = _fig9a_verdicts(a, f"fig9a_map{suffix}.png") + conclusion_verdicts(
            b, f"fig9b_map{suffix}.png")
        verdicts += _label(vs, setup)
        if not suffix:
            verdicts.append(Verdict(
                f"a {grid}x{grid} Fig. 9(a) map with the inner chain at every point takes "
                "< 10 s", "holds" if a.seconds < 10.0 else "fails",
                {"seconds": a.seconds, "points_in_cell": len(a.df),
                 "mean_p_ss": float(a.df.ssp.mean()), "max_p_ss": float(a.df.ssp.max()),
                 "fig9b_p_ss": float(b.df.ssp.iloc[0])},
                "fig9a_map.png", "issue 4, performance"))
    return verdicts
