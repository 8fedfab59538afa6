"""Proposition 1 across the cell: the printed formula's error against the exact one.

The UAV flies at 100 m over the cell plane; the device is the paper's Fig. 9(a) device
``(-350, -150, 0)``.  At every grid point inside the cell disc we evaluate the mode
probabilities given a subchannel with ``method="exact"`` (the event probabilities) and
``method="paper"`` (Proposition 1 as printed, docs/errata.md, erratum 1) and map
``PU_paper - PU_exact`` and ``PC_paper - PC_exact``.  Both forms give ``PU + PC = P_ts``,
so the two maps are each other's negative; both are drawn because each is a claim.

A seeded Monte Carlo of the protocol rule (:func:`u2dmarkov.model.reference.mode_probabilities_mc`,
rates drawn per link, independent of the quadrature) at the point of largest error and at
points uniform in the disc confirms which form is right: the exact values must lie within
:data:`Z_BOUND` standard errors of the Monte Carlo, and the printed ones outside it
wherever their error exceeds ``2 * Z_BOUND`` standard errors.

Outputs ``prop1_error.png`` (default fading convention), ``prop1_error.csv.gz`` (both
conventions, one row per grid point in the disc; gzip CSV at 10 significant digits; the
errors are ``pu_paper - pu_exact`` and ``pc_paper - pc_exact``, not stored twice) and
``prop1_error_mc.csv`` (one row per Monte Carlo point, method and quantity).
"""
from __future__ import annotations

import numpy as np
import pandas as pd
from matplotlib.patches import Circle

import u2dmarkov as um
from u2dmarkov.model.reference import mode_probabilities_mc
from u2dmarkov.model.topology import uniform_disc

from .common import BS_STYLE, DEVICE_STYLE, Verdict, caption_for, figure, save_csv, save_figure

__all__ = ["main", "error_map", "mc_check", "NAME", "DEVICE", "UAV_HEIGHT", "Z_BOUND",
           "PRACTICAL_TOL", "NUMERIC_TOL"]

NAME = "prop1_error"
#: The paper's Fig. 9(a) device [m] and the UAV altitude of the map [m].
DEVICE = (-350.0, -150.0, 0.0)
UAV_HEIGHT = 100.0
#: Grid points per axis over [-R, R]^2 (full / quick).
GRID_FULL, GRID_QUICK = 201, 41
#: Monte Carlo points (besides the point of largest error) and draws per point.
MC_POINTS_FULL, MC_POINTS_QUICK = 12, 4
MC_DRAWS_FULL, MC_DRAWS_QUICK = 400_000, 50_000
#: z-bound of every Monte Carlo comparison: two-sided P(|Z| > 4) = 6.3e-5 per test, so
#: with at most 13 points x 2 quantities x 2 conventions = 52 tests the family-wise
#: false-alarm rate is below 0.4 %.
Z_BOUND = 4.0
#: Errors below this are the quadrature's, not the formula's: the mode-probability
#: integral is held to ~1e-8 (u2dmarkov.model.transmission), so 1e-6 leaves a factor 100.
NUMERIC_TOL = 1e-6
#: An error of one percentage point in a success probability is one a reader of the
#: paper's figures would see and a trajectory optimiser would act on.
PRACTICAL_TOL = 1e-2


def error_map(params, n_grid, device=DEVICE, height=UAV_HEIGHT):
    """Exact and printed ``(PU, PC)`` on an ``n_grid`` x ``n_grid`` grid over the cell.

    Parameters
    ----------
    params : Params
    n_grid : int
        Points per axis over ``[-R, R]`` (R the cell radius) [-], >= 2.
    device : array_like, shape (3,)
        Device position [m].
    height : float
        UAV altitude [m].

    Returns
    -------
    dict
        ``x``, ``y`` (axes [m]), ``inside`` (bool mask of the disc, shape (n, n), index
        ``[iy, ix]``) and ``pu_exact``, ``pc_exact``, ``pu_paper``, ``pc_paper`` (NaN
        outside the disc).

    Examples
    --------
    >>> m = error_map(um.Params(), 3)
    >>> bool(m["inside"][1, 1]), bool(np.isnan(m["pu_paper"][0, 0]))
    (True, True)
    """
    if isinstance(n_grid, bool) or not isinstance(n_grid, (int, np.integer)) or n_grid < 2:
        raise ValueError(f"n_grid must be an integer >= 2, got {n_grid!r}")
    r = params.cell_radius
    x = np.linspace(-r, r, n_grid)
    xx, yy = np.meshgrid(x, x)
    inside = np.hypot(xx, yy) <= r * (1 + 1e-12)
    uav = np.stack([xx[inside], yy[inside], np.full(inside.sum(), float(height))], axis=-1)
    out = dict(x=x, y=x, inside=inside)
    for method in ("exact", "paper"):
        pu, pc = um.mode_probabilities(uav, np.asarray(device, float), params, method=method)
        for key, val in (("pu", pu), ("pc", pc)):
            full = np.full(inside.shape, np.nan)
            full[inside] = val
            out[f"{key}_{method}"] = full
    return out


def _z(p_mc, p_model, n):
    """z-score of a Monte Carlo frequency against a model value.

    The standard error is the binomial one under the model value, its variance floored
    at ``1/n`` so a model value within ~1/n of 0 or 1 cannot make a single hit look like
    a many-sigma deviation (the normal approximation fails there anyway).
    """
    var = np.maximum(p_model * (1.0 - p_model), 1.0 / n)
    return (p_mc - p_model) / np.sqrt(var / n)


def mc_check(points, params, device, n_draws, rng):
    """Monte Carlo ``(PU, PC)`` at ``points`` against both forms, with z-scores.

    Parameters
    ----------
    points : array_like, shape (m, 3)
        UAV positions [m].
    params : Params
    device : array_like, shape (3,)
    n_draws : int
        Draws per point.
    rng : numpy.random.Generator

    Returns
    -------
    pandas.DataFrame
        One row per point, method and quantity: ``x_m, y_m, method, quantity, p_model,
        p_mc, mc_se, z, error_vs_exact, error_in_se``.
    """
    points = np.asarray(points, dtype=float)
    rows = []
    for k, pt in enumerate(points):
        pu_mc, pc_mc, se_u, se_c = mode_probabilities_mc(pt, device, params, n_draws, rng)
        ex = um.mode_probabilities(pt, device, params, method="exact")
        pa = um.mode_probabilities(pt, device, params, method="paper")
        for q, p_mc, se, e, a in (("PU", pu_mc, se_u, ex[0], pa[0]),
                                  ("PC", pc_mc, se_c, ex[1], pa[1])):
            for method, val in (("exact", e), ("paper", a)):
                err = float(val - e)
                sd = float(np.sqrt(max(e * (1 - e), 1.0 / n_draws) / n_draws))
                rows.append(dict(point=k, x_m=pt[0], y_m=pt[1], h_m=pt[2], draws=n_draws,
                                 method=method, quantity=q, p_model=float(val),
                                 p_mc=float(p_mc), mc_se=float(se),
                                 z=float(_z(p_mc, float(val), n_draws)),
                                 error_vs_exact=err, error_in_se=abs(err) / sd))
    return pd.DataFrame(rows)


def _summary(m):
    inside = m["inside"]
    eu = (m["pu_paper"] - m["pu_exact"])[inside]
    ec = (m["pc_paper"] - m["pc_exact"])[inside]
    iy, ix = np.nonzero(inside)
    k = int(np.argmax(np.abs(eu)))
    return dict(max_abs_err_u=float(np.max(np.abs(eu))), mean_abs_err_u=float(np.mean(np.abs(eu))),
                max_err_u=float(eu.max()), min_err_u=float(eu.min()),
                max_abs_err_c=float(np.max(np.abs(ec))), mean_abs_err_c=float(np.mean(np.abs(ec))),
                area_frac_above_practical=float(np.mean(np.abs(eu) > PRACTICAL_TOL)),
                argmax=(float(m["x"][ix[k]]), float(m["y"][iy[k]])))


def _plot(m, params, mc, out_dir, device, n_grid):
    fig, axes = figure(1, 2, figsize=(10, 4.4))
    r = params.cell_radius
    err = {"U2D: $\\mathbb{P}^u_{paper} - \\mathbb{P}^u_{exact}$": m["pu_paper"] - m["pu_exact"],
           "cellular: $\\mathbb{P}^c_{paper} - \\mathbb{P}^c_{exact}$":
               m["pc_paper"] - m["pc_exact"]}
    vmax = max(float(np.nanmax(np.abs(e))) for e in err.values()) or 1.0
    pts = mc[(mc.method == "exact") & (mc.quantity == "PU")]
    for ax, (title, e) in zip(axes, err.items()):
        im = ax.imshow(e, origin="lower", extent=(-r, r, -r, r), cmap="RdBu_r",
                       vmin=-vmax, vmax=vmax, interpolation="nearest")
        ax.add_patch(Circle((0, 0), r, fill=False, color="0.4", lw=0.8))
        ax.plot(0, 0, **BS_STYLE)
        ax.plot(device[0], device[1], **DEVICE_STYLE)
        ax.plot(pts.x_m, pts.y_m, "kx", ms=5, label="Monte Carlo points")
        ax.set(title=title, xlabel="x [m]", ylabel="y [m]", aspect="equal",
               xlim=(-r, r), ylim=(-r, r))
        ax.grid(False)
        fig.colorbar(im, ax=ax, shrink=0.85, label="error of the printed formula [-]")
    axes[0].legend(loc="lower right", fontsize=7)
    dev = "(" + ", ".join(f"{v:g}" for v in device) + ") m"
    cap = caption_for(params, UAV_height=f"{UAV_HEIGHT:g} m", device=dev,
                      grid=f"{n_grid}x{n_grid}") + \
        "; both forms give PU + PC = P_ts, so the cellular error is minus the U2D error"
    return save_figure(fig, out_dir, NAME, caption=cap)


def main(out_dir=None, quick=False, seed=0):
    """Map Proposition 1's error over the cell and confirm it by Monte Carlo.

    Parameters
    ----------
    out_dir : path, optional
        Where ``prop1_error.png`` / ``.csv`` / ``_mc.csv`` go (default ``figures/``).
    quick : bool
        Coarse grid (41 x 41) and fewer Monte Carlo points and draws.
    seed : int
        Seed of the Monte Carlo (the sampled points and the draws).

    Returns
    -------
    list of Verdict
    """
    n_grid = GRID_QUICK if quick else GRID_FULL
    n_pts = MC_POINTS_QUICK if quick else MC_POINTS_FULL
    n_draws = MC_DRAWS_QUICK if quick else MC_DRAWS_FULL
    rng = np.random.default_rng(seed)
    device = np.asarray(DEVICE)
    base = um.Params()
    frames, mcs, summaries, maps = [], [], {}, {}
    random_pts = uniform_disc(n_pts, base.cell_radius, rng)
    random_pts[:, 2] = UAV_HEIGHT
    for fading in ("paper", "power"):
        p = base.replace(fading=fading)
        m = error_map(p, n_grid, device)
        maps[fading] = m
        s = summaries[fading] = _summary(m)
        inside = m["inside"]
        xx, yy = np.meshgrid(m["x"], m["y"])
        frames.append(pd.DataFrame(dict(
            fading=fading, x_m=xx[inside], y_m=yy[inside], h_m=UAV_HEIGHT,
            **{k: m[k][inside] for k in ("pu_exact", "pc_exact", "pu_paper", "pc_paper")})))
        pts = np.vstack([[s["argmax"][0], s["argmax"][1], UAV_HEIGHT], random_pts])
        mc = mc_check(pts, p, device, n_draws, rng)
        mc.insert(0, "fading", fading)
        mcs.append(mc)
    df = pd.concat(frames, ignore_index=True)
    mc = pd.concat(mcs, ignore_index=True)
    save_csv(mc, out_dir, f"{NAME}_mc")
    _plot(maps[base.fading], base, mc[mc.fading == base.fading], out_dir, device, n_grid)
    save_csv(df, out_dir, NAME, table=".csv.gz")
    return _verdicts(summaries, mc, base.fading)


def _verdicts(summaries, mc, default_fading):
    fig = f"{NAME}.png"
    exact, paper = mc[mc.method == "exact"], mc[mc.method == "paper"]
    detectable = paper[paper.error_in_se > 2 * Z_BOUND]
    detected = detectable[np.abs(detectable.z) > Z_BOUND]
    at_max = paper[(paper.point == 0) & (paper.quantity == "PU")]
    worst = max(s["max_abs_err_u"] for s in summaries.values())
    if worst > PRACTICAL_TOL and len(detectable) and len(detected) == len(detectable):
        verdict = "fails"
    elif worst <= NUMERIC_TOL:
        verdict = "holds"
    else:
        verdict = "partly"
    nums = {}
    for f, s in summaries.items():
        nums[f"max |PU err| ({f})"] = s["max_abs_err_u"]
        nums[f"mean |PU err| over disc ({f})"] = s["mean_abs_err_u"]
        nums[f"max |PC err| ({f})"] = s["max_abs_err_c"]
        nums[f"signed PU err range ({f})"] = f"[{s['min_err_u']:.4g}, {s['max_err_u']:.4g}]"
        nums[f"disc fraction |err| > {PRACTICAL_TOL:g} ({f})"] = s["area_frac_above_practical"]
        nums[f"argmax (x, y) [m] ({f})"] = "(%.0f, %.0f)" % s["argmax"]
        nums[f"MC z of printed PU at argmax ({f})"] = float(
            at_max[at_max.fading == f].z.iloc[0])
    nums["MC points with printed error > 2 z-bound SE"] = len(detectable)
    nums[f"... of which |z| > {Z_BOUND:g}"] = len(detected)
    v1 = Verdict("Proposition 1 (as printed) gives the mode probabilities PU, PC "
                 "(UAV at 100 m over the cell, Fig. 9(a) device)", verdict, nums, fig,
                 "paper Proposition 1; analysis/prop1_error.py")
    zmax = float(np.max(np.abs(exact.z)))
    v2 = Verdict("The exact mode probabilities agree with a Monte Carlo of the protocol rule",
                 "holds" if zmax <= Z_BOUND else "fails",
                 {"max |z| (exact)": zmax, "z-bound": Z_BOUND, "tests": len(exact),
                  "draws per point": int(exact.draws.iloc[0])},
                 fig, "docs/decisions.md, D3 (mode selection); analysis/prop1_error.py")
    return [v1, v2]
