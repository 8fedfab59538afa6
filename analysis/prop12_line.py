"""Propositions 1-2 along the device-BS line (the paper's Fig. 5), and where they hold.

Geometry (paper Section VI-B.1, "without loss of generality" ``x^d = (x^d, 0, 0)``): the
BS is at the origin, the device at ``(D, 0, 0)`` with ``D`` the BS-device distance, and the
UAV flies at a fixed altitude ``h`` from above the device to above the BS,
``x = (D - L_2D, 0, h)``.  The paper's sentence defines ``L_2D`` both as "the 2D distance
from the BS to the UAV" and as "the distance from the mobile device to the UAV's
projection on the ground"; its proof (``||x - x^d||`` grows with ``L_2D``, and
``L_2D -> x^d`` is near the BS) fixes the second: **``L_2D`` [m] is the horizontal distance
from the device to the UAV's projection, in [0, D]**.  The model is rotation-invariant
about the BS, so the headline line uses the Fig. 9(a) device's distance ``|(-350, -150)| =
380.8 m``.

Claims checked on every line of a sweep over altitude, ``D``, ``R_th``, ``K_ri`` and the
fading convention (curves sampled on a dense grid of ``L_2D``):

(a) "P^u decreases and P^c increases monotonically" -- :func:`analysis.claims.is_monotone`
    with :data:`MONOTONE_TOL` (and strictly, ``tol = 0``).
(b) "P^c changes more sharply than P^u" -- primary measure: the 10-90 % transition width
    (:func:`analysis.claims.transition_width`, levels relative to each curve's own change
    along the line) of P^c is smaller than that of P^u; also reported: the largest
    ``|dP/dL_2D|`` (the proof's "absolute value of the slope").
(c) "there is a switching point" -- ``PU - PC`` (exact mode probabilities) changes sign
    exactly once, from U2D to cellular (:func:`analysis.claims.sign_change_roots`, roots of
    the continuous function, not stationary points: docs/errata.md, erratum 2); the crossing
    of ``P^u - P^c`` is reported beside it.
(d) "the UAV at the switching point is more likely to fail" -- literally: ``P_ts`` at the
    switching point is below ``P_ts`` at both ends of the line; and the stronger reading
    "the minimum of P_ts is at the switching point": the minimiser of ``P_ts``
    (:func:`analysis.claims.minimiser`) is interior and within :data:`GAP_TOL` of it.
    Both need (c).

Outputs: ``prop12_line.png/.csv`` (the headline line, both conventions),
``prop12_sweep.png/.csv.gz`` (verdict heat maps over (altitude, D), one row per line in the
table; gzip CSV at 10 significant digits) and ``prop12_counterexamples.png/.csv`` (one
failing line per failing claim).
"""
from __future__ import annotations

import itertools
import textwrap

import numpy as np
import pandas as pd

import u2dmarkov as um

from . import claims as C
from .common import MATH, PALETTE, Verdict, caption_for, figure, progress, save_figure

__all__ = ["main", "line_geometry", "line_curves", "analyse_lines", "CLAIMS",
           "MONOTONE_TOL", "TIE_TOL", "GAP_TOL", "HEADLINE_D"]

NAME = "prop12_line"
#: The Fig. 9(a) device's distance to the BS [m] and the headline altitude [m].
HEADLINE_D = float(np.hypot(350.0, 150.0))
HEADLINE_H = 100.0
#: A step back of at most 1e-6 in a success probability still counts as monotone: it is
#: invisible in any figure, would take ~1e12 transmissions to observe, and is far above
#: the STPs' rounding (~1e-15); the strict test (tol = 0) is reported beside it.
MONOTONE_TOL = 1e-6
#: Mode-probability differences within 1e-6 are ties, not a preference (same reasoning);
#: they carry no sign when sign changes are bracketed.
TIE_TOL = 1e-6
#: "At the switching point" means within one lattice pitch Delta = 25 m: the resolution
#: at which a UAV of the paper's MDP can place itself.
GAP_TOL = 25.0
#: Samples of L_2D per line (full / quick).
N_LINE_FULL, N_LINE_QUICK = 201, 61
#: The sweep (full / quick): altitude [m], BS-device distance [m], R_th [bit/s/Hz],
#: K_ri [dB] (40 dB added to probe the near-deterministic LoS limit), fading.
SWEEP_FULL = dict(h=(50.0, 75.0, 100.0, 125.0, 150.0), d=tuple(np.arange(50.0, 501.0, 50.0)),
                  r_th=(0.5, 1.0, 2.0, 3.0), k_db=(0.0, 5.0, 10.0, 15.0, 20.0, 30.0, 40.0),
                  fading=("paper", "power"))
SWEEP_QUICK = dict(h=(50.0, 100.0, 150.0), d=(100.0, 300.0, 500.0), r_th=(1.0, 2.0),
                   k_db=(0.0, 15.0, 40.0), fading=("paper", "power"))
#: Claim keys (CSV columns of the sweep) and their statements.
CLAIMS = {
    "a_monotone": "(a) P^u decreases and P^c increases monotonically (tol 1e-6)",
    "a_strict": "(a) ... strictly (tol 0)",
    "b_width": "(b) P^c sharper: narrower 10-90 % width",
    "b_slope": "(b) P^c sharper: larger max |slope|",
    "c_mode": "(c) one switching point of PU - PC",
    "c_stp": "(c) one switching point of P^u - P^c",
    "d_literal": "(d) P_ts at PU=PC switch < at both ends",
    "d_minimum": "(d) min of P_ts within 25 m of PU=PC switch",
    "d_literal_stp": "(d) P_ts at P^u=P^c switch < at both ends",
    "d_minimum_stp": "(d) min of P_ts within 25 m of P^u=P^c switch",
}


def line_geometry(l2d, h, d):
    """UAV and device positions on the device-BS line.

    Parameters
    ----------
    l2d : array_like
        Horizontal distance from the device to the UAV's projection [m], in [0, d].
    h : array_like
        UAV altitude [m].
    d : array_like
        BS-device distance [m] (device at ``(d, 0, 0)``, BS at the origin).

    Returns
    -------
    uav, device : ndarray, shape (..., 3)

    Examples
    --------
    >>> uav, dev = line_geometry(100.0, 50.0, 300.0)
    >>> uav.tolist(), dev.tolist()
    ([200.0, 0.0, 50.0], [300.0, 0.0, 0.0])
    """
    l2d, h, d = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (l2d, h, d)))
    if np.any(l2d < -1e-9 * np.maximum(d, 1)) or np.any(l2d > d * (1 + 1e-12) + 1e-9):
        raise ValueError("l2d must lie in [0, d]")
    zero = np.zeros_like(d)
    return np.stack([d - l2d, zero, h], axis=-1), np.stack([d, zero, zero], axis=-1)


def _stp_diff(l2d, h, d, params):
    uav, dev = line_geometry(l2d, h, d)
    return np.asarray(um.stp_u2d(uav, dev, params)) - np.asarray(um.stp_cellular(uav, dev, params))


def _mode_diff(l2d, h, d, params):
    uav, dev = line_geometry(l2d, h, d)
    pu, pc = um.mode_probabilities(uav, dev, params)
    return np.asarray(pu) - np.asarray(pc)


def _pts(l2d, h, d, params):
    uav, dev = line_geometry(l2d, h, d)
    return np.asarray(um.stp_total(uav, dev, params), dtype=float)


def line_curves(l2d, h, d, params, paper=False):
    """``P^u, P^c, PU, PC, P_ts`` (and the printed PU, PC if ``paper``) along lines.

    Examples
    --------
    >>> c = line_curves(np.array([0.0, 150.0]), 100.0, 300.0, um.Params())
    >>> bool(c["pu_stp"][0] > c["pu_stp"][1]), sorted(c)[:3]
    (True, ['PC', 'PU', 'pc_stp'])
    """
    uav, dev = line_geometry(l2d, h, d)
    out = dict(pu_stp=np.asarray(um.stp_u2d(uav, dev, params), dtype=float),
               pc_stp=np.asarray(um.stp_cellular(uav, dev, params), dtype=float))
    out["PU"], out["PC"] = (np.asarray(a, dtype=float)
                            for a in um.mode_probabilities(uav, dev, params))
    out["pts"] = 1.0 - (1.0 - out["pu_stp"]) * (1.0 - out["pc_stp"])
    if paper:
        out["PU_paper"], out["PC_paper"] = (np.asarray(a, dtype=float) for a in
                                            um.mode_probabilities(uav, dev, params, "paper"))
    return out


def _single_down(roots, n_lines):
    """Per line: exactly one root, going from positive (U2D) to negative; its location."""
    one = np.asarray(roots.count).reshape(-1) == 1
    x = np.full(n_lines, np.nan)
    down = np.zeros(n_lines, bool)
    for k in range(roots.x.size):   # one entry per root: a short loop over roots
        if one[roots.line[k]]:
            x[roots.line[k]] = roots.x[k]
            down[roots.line[k]] = not roots.up[k]
    return one & down, x


def analyse_lines(h, d, params, n_line):
    """Every claim on the lines ``(h, d)`` (flat arrays) under one ``params``.

    Returns a DataFrame, one row per line, with the measures and a bool column per key
    of :data:`CLAIMS`.  All lines are evaluated in one vectorised pass; roots and the
    minimiser are refined on the continuous functions.
    """
    h, d = np.asarray(h, float).ravel(), np.asarray(d, float).ravel()
    n = h.size
    grid = d[:, None] * np.linspace(0.0, 1.0, n_line)[None, :]
    c = line_curves(grid, h[:, None], d[:, None], params)
    args = (h, d)
    mono_u = C.max_violation(c["pu_stp"], "decreasing")
    mono_c = C.max_violation(c["pc_stp"], "increasing")
    w_u, w_c = C.transition_width(grid, c["pu_stp"]), C.transition_width(grid, c["pc_stp"])
    s_u, s_c = C.max_abs_slope(grid, c["pu_stp"]), C.max_abs_slope(grid, c["pc_stp"])
    r_mode = C.sign_change_roots(lambda x, h, d: _mode_diff(x, h, d, params), grid, args,
                                 atol=TIE_TOL, values=c["PU"] - c["PC"])
    r_stp = C.sign_change_roots(lambda x, h, d: _stp_diff(x, h, d, params), grid, args,
                                atol=TIE_TOL, values=c["pu_stp"] - c["pc_stp"])
    c_mode, x_mode = _single_down(r_mode, n)
    c_stp, x_stp = _single_down(r_stp, n)
    m = C.minimiser(lambda x, h, d: _pts(x, h, d, params), grid, args, values=c["pts"])
    pts_ends = np.minimum(c["pts"][:, 0], c["pts"][:, -1])
    d_cols = {}
    for tag, ok, xs in (("", c_mode, x_mode), ("_stp", c_stp, x_stp)):
        has = np.isfinite(xs)
        pts_star = np.full(n, np.nan)
        if has.any():
            pts_star[has] = _pts(xs[has], h[has], d[has], params)
        with np.errstate(invalid="ignore"):
            gap = np.abs(m.x - xs)
            d_cols.update({f"pts_at_switch{tag}": pts_star, f"gap_min_to_switch{tag}_m": gap,
                           f"d_literal{tag}": ok & (pts_star < pts_ends - TIE_TOL),
                           f"d_minimum{tag}": ok & m.interior & (gap <= GAP_TOL)})
    return pd.DataFrame(dict(
        h_m=h, d_m=d, r_th=params.r_th, k_db=params.rice_k_db, fading=params.fading,
        pu_max_rise=mono_u, pc_max_drop=mono_c,
        a_monotone=(mono_u <= MONOTONE_TOL) & (mono_c <= MONOTONE_TOL),
        a_strict=(mono_u == 0) & (mono_c == 0),
        width_pu_m=w_u, width_pc_m=w_c, b_width=w_c < w_u,
        slope_pu_per_m=s_u, slope_pc_per_m=s_c, b_slope=s_c > s_u,
        n_roots_mode=np.asarray(r_mode.count).reshape(-1), x_switch_mode_m=x_mode,
        c_mode=c_mode,
        n_roots_stp=np.asarray(r_stp.count).reshape(-1), x_switch_stp_m=x_stp, c_stp=c_stp,
        x_min_pts_m=m.x, pts_min=m.value, pts_min_interior=m.interior,
        pts_start=c["pts"][:, 0], pts_end=c["pts"][:, -1], **d_cols))


def sweep(grid, progress_bar=True):
    """Run :func:`analyse_lines` over the product of ``grid`` (a dict like SWEEP_FULL)."""
    base = um.Params()
    hh, dd = (a.ravel() for a in np.meshgrid(grid["h"], grid["d"], indexing="ij"))
    n_line = grid.get("n_line", N_LINE_FULL)
    combos = list(itertools.product(grid["r_th"], grid["k_db"], grid["fading"]))
    frames = [analyse_lines(hh, dd, base.replace(r_th=r, rice_k_db=k, fading=f), n_line)
              for r, k, f in progress(combos, "prop12 sweep", enable=progress_bar)]
    return pd.concat(frames, ignore_index=True)


# ---- figures ----------------------------------------------------------------------------
_CURVES = (("pu_stp", MATH["pu_stp"] + " (U2D STP)", PALETTE["blue"], "-", 1.2),
           ("pc_stp", MATH["pc_stp"] + " (cellular STP)", PALETTE["vermillion"], "-", 1.2),
           ("PU", MATH["PU"] + " (exact)", PALETTE["blue"], "-", 2.6),
           ("PC", MATH["PC"] + " (exact)", PALETTE["vermillion"], "-", 2.6),
           ("PU_paper", MATH["PU"] + " (Prop. 1 printed)", PALETTE["sky"], "--", 1.2),
           ("PC_paper", MATH["PC"] + " (Prop. 1 printed)", PALETTE["orange"], "--", 1.2),
           ("pts", MATH["pts"], "black", ":", 1.8))


#: Floor of the log-scale failure axis: below double-precision resolution of 1 - P_ts.
_LOG_FLOOR = 1e-17


def _draw_line(ax, l2d, curves, row, title):
    for key, label, color, ls, lw in _CURVES:
        if key in curves:
            ax.plot(l2d, curves[key], color=color, ls=ls, lw=lw, label=label, alpha=0.85)
    for col, label, ls in (("x_switch_mode_m", "switch PU=PC", "-"),
                           ("x_switch_stp_m", "switch $P^u$=$P^c$", "--"),
                           ("x_min_pts_m", "min $P_{ts}$", ":")):
        if np.isfinite(row[col]):
            ax.axvline(row[col], color="0.3", ls=ls, lw=1, label=f"{label}: {row[col]:.1f} m")
    ax.set(title=title, xlabel="$L_{2D}$: device to UAV projection [m]",
           ylabel="probability [-]", ylim=(-0.02, 1.02), xlim=(0, l2d[-1]))
    # P_ts is often 1 to many digits: its complement on a log axis shows where failure peaks
    ax2 = ax.twinx()
    ax2.semilogy(l2d, np.maximum(1.0 - curves["pts"], _LOG_FLOOR), color=PALETTE["purple"],
                 ls="-.", lw=1.0)
    ax2.set_ylabel("failure $1 - P_{ts}$ (purple, log) [-]", fontsize=7,
                   color=PALETTE["purple"])
    ax2.tick_params(axis="y", which="both", labelsize=6, colors=PALETTE["purple"])
    ax2.grid(False)


def _headline(out_dir, n_line):
    base = um.Params()
    fig, axes = figure(1, 2, figsize=(11, 4.3), sharey=True)
    frames, rows = [], {}
    l2d = np.linspace(0.0, HEADLINE_D, n_line)
    for ax, fading in zip(axes, ("paper", "power")):
        p = base.replace(fading=fading)
        row = analyse_lines([HEADLINE_H], [HEADLINE_D], p, n_line).iloc[0]
        rows[fading] = row
        cur = line_curves(l2d, HEADLINE_H, HEADLINE_D, p, paper=True)
        _draw_line(ax, l2d, cur, row, f"fading = {fading}")
        frames.append(pd.DataFrame(dict(fading=fading, l2d_m=l2d, h_m=HEADLINE_H,
                                        d_m=HEADLINE_D, **cur)))
    axes[0].legend(fontsize=6.5, loc="center left")
    axes[1].legend(fontsize=6.5, loc="center left")
    cap = caption_for(base, UAV_height=f"{HEADLINE_H:g} m",
                      BS_device=f"{HEADLINE_D:.1f} m (Fig. 9(a) device)",
                      path="UAV flies from above the device (L_2D=0) to above the BS")
    save_figure(fig, out_dir, NAME, caption=cap, df=pd.concat(frames, ignore_index=True))
    return rows


def _heatmaps(df, out_dir, grid):
    fig, axes = figure(2, 5, figsize=(17, 6.4), sharex=True, sharey=True)
    hs, ds = np.asarray(grid["h"]), np.asarray(grid["d"])
    g = df.groupby(["h_m", "d_m"])
    im = None
    for ax, (key, label) in zip(axes.ravel(), CLAIMS.items()):
        frac = g[key].mean().unstack("d_m").reindex(index=hs, columns=ds).to_numpy()
        im = ax.imshow(frac, origin="lower", aspect="auto", vmin=0, vmax=1, cmap="cividis",
                       extent=(-0.5, ds.size - 0.5, -0.5, hs.size - 0.5))
        for (i, j), v in np.ndenumerate(frac):    # dark text on the light end, light on dark
            ax.text(j, i, f"{v:.2f}", ha="center", va="center", fontsize=6,
                    color="black" if v >= 0.5 else "white")
        ax.set_title(f"{textwrap.fill(label, 48)}\nholds on {df[key].mean():.0%} of the sweep",
                     fontsize=8)
        ax.set_xticks(range(ds.size), [f"{v:g}" for v in ds], fontsize=6, rotation=90)
        ax.set_yticks(range(hs.size), [f"{v:g}" for v in hs], fontsize=7)
        ax.grid(False)
    for ax in axes[-1]:
        ax.set_xlabel("BS-device distance D [m]")
    for ax in axes[:, 0]:
        ax.set_ylabel("UAV altitude [m]")
    fig.colorbar(im, ax=axes, shrink=0.8, label="fraction of (R_th, K_ri, fading) where it holds")
    cap = (f"cells: fraction of R_th in {list(grid['r_th'])} bit/s/Hz x K_ri in "
           f"{list(grid['k_db'])} dB x fading in {list(grid['fading'])}; "
           f"{grid.get('n_line', N_LINE_FULL)} samples of L_2D per line; tolerances: "
           f"monotone {MONOTONE_TOL:g}, tie {TIE_TOL:g}, gap {GAP_TOL:g} m; "
           "P_u=10 dBm, P_b=41 dBm, N0=-85 dBm, f_c=2 GHz")
    save_figure(fig, out_dir, "prop12_sweep", caption=cap, df=df, table=".csv.gz")


def _closest_to_default(rows):
    score = (np.abs(np.log2(rows.r_th)) + np.abs(rows.k_db - 15) / 15
             + (rows.fading != "paper") + np.abs(rows.h_m - HEADLINE_H) / 50
             + np.abs(rows.d_m - HEADLINE_D) / 450)
    return rows.loc[score.idxmin()]


def _why(key, r):
    if key.startswith("a"):
        return f"P^u rises by {r.pu_max_rise:.2g}, P^c falls by {r.pc_max_drop:.2g}"
    if key.startswith("b"):
        return (f"widths P^u {r.width_pu_m:.3g} m, P^c {r.width_pc_m:.3g} m; max slopes "
                f"{r.slope_pu_per_m:.2g}, {r.slope_pc_per_m:.2g} /m")
    if key == "c_mode":
        return f"{r.n_roots_mode} sign changes of PU - PC"
    if key == "c_stp":
        return f"{r.n_roots_stp} sign changes of P^u - P^c"
    tag = "_stp" if key.endswith("_stp") else "_mode"
    at = r.pts_at_switch_stp if tag == "_stp" else r.pts_at_switch
    return (f"switch {r['x_switch' + tag + '_m']:.1f} m, min P_ts {r.x_min_pts_m:.1f} m; "
            f"P_ts there {at:.6g}, ends {r.pts_start:.6g}/{r.pts_end:.6g}")


def _counterexample_lines(df, failing):
    """The failing line closest to the defaults of each failing claim, grouped: one entry
    per distinct line, ``(row, [claims])`` (several claims often fail on the same line)."""
    groups = {}
    for key in failing:
        r = _closest_to_default(df[~df[key]])
        line = (r.h_m, r.d_m, r.r_th, r.k_db, r.fading)
        groups.setdefault(line, (r, []))[1].append(key)
    return list(groups.values())


def _counterexample_title(r, keys):
    lines = [textwrap.fill(("fails: " if i == 0 else "") + CLAIMS[k], 52)
             for i, k in enumerate(keys)]
    lines.append(f"h={r.h_m:g} m, D={r.d_m:g} m, R_th={r.r_th:g}, K={r.k_db:g} dB, {r.fading}")
    lines += [textwrap.fill(w, 52) for w in dict.fromkeys(_why(k, r) for k in keys)]
    return "\n".join(lines)


def _counterexamples(df, out_dir, n_line):
    failing = [k for k in CLAIMS if not df[k].all()]
    if not failing:
        return []
    groups = _counterexample_lines(df, failing)
    ncol = min(5, len(groups))
    nrow = -(-len(groups) // ncol)
    title_lines = max(_counterexample_title(r, keys).count("\n") + 1 for r, keys in groups)
    fig, axes = figure(nrow, ncol, figsize=(3.6 * ncol, (2.7 + 0.12 * title_lines) * nrow),
                       squeeze=False)
    frames = []
    for ax, (r, keys) in zip(axes.ravel(), groups):
        p = um.Params().replace(r_th=float(r.r_th), rice_k_db=float(r.k_db), fading=r.fading)
        l2d = np.linspace(0.0, r.d_m, n_line)
        cur = line_curves(l2d, r.h_m, r.d_m, p)
        _draw_line(ax, l2d, cur, r, _counterexample_title(r, keys))
        ax.title.set_fontsize(6.5)
        for key in keys:
            frames.append(pd.DataFrame(dict(claim=key, h_m=r.h_m, d_m=r.d_m, r_th=r.r_th,
                                            k_db=r.k_db, fading=r.fading, l2d_m=l2d, **cur)))
    order = {k: i for i, k in enumerate(failing)}
    frames.sort(key=lambda f: order[f.claim.iloc[0]])
    for ax in axes.ravel()[len(groups):]:
        ax.set_visible(False)
    axes.ravel()[0].legend(fontsize=5.5, loc="center left")
    save_figure(fig, out_dir, "prop12_counterexamples",
                caption="for each failing claim the failing line closest to the defaults (one "
                        "panel per line, with every claim that fails on it) "
                        "(R_th=1, K_ri=15 dB, paper fading, h=100 m, D=380.8 m); "
                        "P_u=10 dBm, P_b=41 dBm, N0=-85 dBm, f_c=2 GHz",
                df=pd.concat(frames, ignore_index=True))
    return failing


def _verdict_of(frac):
    return "holds" if frac == 1.0 else ("fails" if frac == 0.0 else "partly")


def main(out_dir=None, quick=False, seed=0):
    """Check Propositions 1-2 along the device-BS line and over the sweep.

    Parameters
    ----------
    out_dir : path, optional
        Output folder (default ``figures/``).
    quick : bool
        Coarse sweep (:data:`SWEEP_QUICK`, 61 samples per line).
    seed : int
        Unused (the analysis is deterministic); accepted for the common interface.

    Returns
    -------
    list of Verdict
    """
    grid = dict(SWEEP_QUICK if quick else SWEEP_FULL)
    grid["n_line"] = N_LINE_QUICK if quick else N_LINE_FULL
    head = _headline(out_dir, grid["n_line"])
    df = sweep(grid, progress_bar=not quick)
    _heatmaps(df, out_dir, grid)
    failing = _counterexamples(df, out_dir, grid["n_line"])
    return _verdicts(df, head, failing)


def _where(df, key):
    """Where a claim fails most: the parameter values with the lowest holding fraction."""
    out = []
    for col in ("r_th", "k_db", "fading", "h_m", "d_m"):
        f = df.groupby(col)[key].mean()
        out.append(f"{col}: " + ", ".join(f"{i}={v:.2f}" for i, v in f.items()))
    return " | ".join(out)


def _verdicts(df, head, failing):
    h0 = head["paper"]
    src = "paper Proposition 2 / Fig. 5; analysis/prop12_line.py"
    cx = "prop12_counterexamples.png"
    fig = lambda k: f"prop12_sweep.png{', ' + cx if k in failing else ''}"  # noqa: E731
    n = len(df)
    out = []

    def frac(k):
        return float(df[k].mean())

    k40 = df[df.k_db == df.k_db.max()]
    out.append(Verdict(
        "Prop. 2(a): P^u decreases and P^c increases monotonically with L_2D "
        f"(steps back <= {MONOTONE_TOL:g} tolerated)", _verdict_of(frac("a_monotone")),
        {"fraction of sweep": frac("a_monotone"), "lines": n,
         "fraction strict (tol 0)": frac("a_strict"),
         "max rise of P^u": float(df.pu_max_rise.max()),
         "max drop of P^c": float(df.pc_max_drop.max()),
         f"max rise of P^u at K={k40.k_db.iloc[0]:g} dB": float(k40.pu_max_rise.max()),
         f"max drop of P^c at K={k40.k_db.iloc[0]:g} dB": float(k40.pc_max_drop.max()),
         "by parameter": _where(df, "a_monotone")}, fig("a_monotone"), src))
    out.append(Verdict("Prop. 2(a), strictly (no step back at all)",
                       _verdict_of(frac("a_strict")),
                       {"fraction of sweep": frac("a_strict"),
                        "lines with 0 < step back <= tol":
                            int((df.a_monotone & ~df.a_strict).sum()),
                        "by parameter": _where(df, "a_strict")}, fig("a_strict"), src))
    out.append(Verdict(
        "Prop. 2(b): P^c changes more sharply with L_2D than P^u (measure: 10-90 % "
        "transition width of each curve's own change along the line; max |slope| beside it)",
        _verdict_of(frac("b_width")),
        {"fraction of sweep": frac("b_width"),
         "fraction of sweep (max |slope|)": frac("b_slope"),
         "headline width P^u [m]": float(h0.width_pu_m),
         "headline width P^c [m]": float(h0.width_pc_m),
         "headline max slope P^u [1/m]": float(h0.slope_pu_per_m),
         "headline max slope P^c [1/m]": float(h0.slope_pc_per_m),
         "by parameter": _where(df, "b_width")}, fig("b_width"), src))
    out.append(Verdict(
        "Prop. 2(c): along the line the UAV first prefers U2D, then after one switching "
        "point cellular (one sign change of PU - PC)", _verdict_of(frac("c_mode")),
        {"fraction of sweep": frac("c_mode"),
         "fraction of sweep (P^u - P^c)": frac("c_stp"),
         "lines with no sign change": int((df.n_roots_mode == 0).sum()),
         "lines with >= 2 sign changes": int((df.n_roots_mode >= 2).sum()),
         "headline switch PU=PC [m]": float(h0.x_switch_mode_m),
         "headline switch P^u=P^c [m]": float(h0.x_switch_stp_m),
         "headline switch PU=PC, power fading [m]": float(head["power"].x_switch_mode_m),
         "by parameter": _where(df, "c_mode")}, fig("c_mode"), src))
    for tag, ck, name in (("", "c_mode", "PU = PC"), ("_stp", "c_stp", "P^u = P^c")):
        ws = df[df[ck]]
        xcol = "x_switch_mode_m" if tag == "" else "x_switch_stp_m"
        sub = lambda col: float(ws[col].mean()) if len(ws) else float("nan")  # noqa: E731
        out.append(Verdict(
            f"Prop. 2(d): the UAV at the switching point ({name}) is more likely to fail than "
            "near the device or the BS (P_ts there below both ends)",
            _verdict_of(frac("d_literal" + tag)),
            {"fraction of sweep": frac("d_literal" + tag),
             "fraction of lines with that switching point": sub("d_literal" + tag),
             "headline P_ts at switch": float(h0["pts_at_switch" + tag]),
             "headline P_ts at ends": f"{h0.pts_start:.6g} / {h0.pts_end:.6g}",
             "by parameter": _where(df, "d_literal" + tag)}, fig("d_literal" + tag), src))
        out.append(Verdict(
            f"Prop. 2(d), strong reading: the minimum of P_ts is at the switching point "
            f"({name}, within {GAP_TOL:g} m)", _verdict_of(frac("d_minimum" + tag)),
            {"fraction of sweep": frac("d_minimum" + tag),
             "fraction of lines with that switching point": sub("d_minimum" + tag),
             "headline min P_ts at [m]": float(h0.x_min_pts_m),
             "headline min P_ts": float(h0.pts_min),
             "headline switch [m]": float(h0[xcol]),
             "headline gap [m]": float(h0["gap_min_to_switch" + tag + "_m"]),
             "median gap over lines with that switch [m]":
                 float(ws["gap_min_to_switch" + tag + "_m"].median()) if len(ws) else float("nan"),
             "by parameter": _where(df, "d_minimum" + tag)}, fig("d_minimum" + tag), src))
    return out
