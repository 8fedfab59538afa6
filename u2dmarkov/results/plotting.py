"""Figures of the library's commands: the shared style, saving, captions, and the plots
of :mod:`u2dmarkov.markov.maps` and of ``u2dmarkov train``.

Importing this module imports matplotlib (whatever backend the user has; figures are only
ever saved, never shown); nothing else in the library does, so commands that draw nothing
stay light.
Figures are written with :func:`save_figure`: atomically, under a unique temporary name,
with the caption under the plot and the tidy table behind it beside it (``.csv`` or
``.csv.gz``, :func:`u2dmarkov.util.files.save_table`).  No ``plt.show()``.

Colours are colour-blind safe: lines and categories use the Okabe-Ito palette
(:data:`PALETTE`, the default colour cycle of :func:`figure`), continuous maps viridis /
cividis, signed maps the blue-red ``RdBu_r``; no red-green pairs.
"""
from __future__ import annotations

import contextvars
import io
from contextlib import contextmanager
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from cycler import cycler
from matplotlib.ticker import MaxNLocator

from ..util.files import atomic_write_bytes, save_table
from ..markov.maps import ROOT_XTOL, STATES

__all__ = ["PALETTE", "BS_STYLE", "DEVICE_STYLE", "TARGET_STYLE", "STATE_COLORS",
           "ALGO_STYLES", "algo_style", "all_failure", "figure",
           "integer_ticks", "caption_for", "fit_titles", "render_rgb", "save_figure", "draft_pngs",
           "plot_plane_map", "plot_line_map",
           "plot_switching", "plot_training_curve", "plot_comparison"]

#: The Okabe-Ito palette (distinguishable under the common colour-vision deficiencies).
PALETTE = {"blue": "#0072B2", "orange": "#E69F00", "green": "#009E73",
           "vermillion": "#D55E00", "purple": "#CC79A7", "sky": "#56B4E9",
           "yellow": "#F0E442", "black": "#000000", "grey": "#999999"}
#: Markers for the BS, the device and the target, the same in every map (black edges, so
#: they show on every colour of a map).
BS_STYLE = dict(marker="^", color="black", markeredgecolor="white", markersize=9,
                linestyle="none", label="BS")
DEVICE_STYLE = dict(marker="s", color=PALETTE["sky"], markeredgecolor="black", markersize=8,
                    linestyle="none", label="device")
TARGET_STYLE = dict(marker="*", color=PALETTE["yellow"], markeredgecolor="black",
                    markersize=13, linestyle="none", label="target")
#: Colours of the states of :data:`u2dmarkov.markov.maps.STATES` (U2D, cellular, failure) and of
#: "mixed".
STATE_COLORS = (PALETTE["blue"], PALETTE["orange"], PALETTE["purple"], "0.85")

#: One style per algorithm of a sweep, the same in every figure that shows it (Figs. 6 and
#: 7 of the reproduction, ``u2dmarkov compare``): its name, colour, marker and line style
#: (the legend label is the name with the algo's key, as in the tables: :func:`algo_style`).  Learners are solid lines with markers; the fixed policies, the exact
#: optimum and the references are lines without markers.  :func:`algo_style` reads it.
ALGO_STYLES = {
    "dqn": dict(name="multi-agent DQN", color=PALETTE["vermillion"], marker="o", ls="-"),
    "shared_dqn": dict(name="parameter-shared DQN", color=PALETTE["purple"], marker="D",
                       ls="-"),
    "vdn": dict(name="VDN", color=PALETTE["green"], marker="v", ls="-"),
    "pg": dict(name="policy gradient", color=PALETTE["blue"], marker="s", ls="-"),
    "iql": dict(name="single-agent Q-learning", color=PALETTE["orange"], marker="^",
                ls="-"),
    "vi": dict(name="exact optimum", color="black", marker="", ls="-"),
    "ppo": dict(name="SB3 PPO", color="#8C6D00", marker="P", ls="-"),
    "maskable-ppo": dict(name="SB3 MaskablePPO", color="#5A3D8A", marker="X", ls="-"),
    "hover": dict(name="hover baseline", color=PALETTE["grey"], marker="", ls="--"),
    "to-target": dict(name="fly-to-target baseline", color="black", marker="", ls=":"),
    "coop-ascent": dict(name="cooperative lower reference", color=PALETTE["sky"],
                        marker="", ls="-."),
    "coop-bound": dict(name="cooperative upper bound", color=PALETTE["sky"], marker="",
                       ls="--", lw=2.2),
}


def algo_style(algo) -> dict:
    """The plotting keywords of ``algo`` from :data:`ALGO_STYLES`: ``label`` (its name and
    its key, ``"policy gradient [pg]"``), ``color``, ``marker``, ``ls`` and maybe ``lw``; a
    new dict.  An algo not in the table is labelled by its key, with a grey dash-dot line.

    Examples
    --------
    >>> s = algo_style("pg")
    >>> s["label"], s["color"] == PALETTE["blue"], s["marker"]
    ('policy gradient [pg]', True, 's')
    >>> algo_style("mine")["label"]
    'mine'
    """
    style = dict(ALGO_STYLES.get(algo, dict(name=None, color="0.4", marker="x", ls="-.")))
    name = style.pop("name")
    style["label"] = f"{name} [{algo}]" if name else str(algo)
    return style


_RC = {"figure.dpi": 110, "savefig.dpi": 110, "font.size": 9, "axes.grid": True,
       "grid.alpha": 0.3, "axes.spines.top": False, "axes.spines.right": False,
       "legend.frameon": False, "image.cmap": "viridis",
       "axes.prop_cycle": cycler(color=[PALETTE[c] for c in (
           "blue", "vermillion", "green", "orange", "purple", "sky", "black", "yellow")])}


def figure(*args, **kwargs):
    """``plt.subplots`` under the shared style."""
    with plt.rc_context(_RC):
        return plt.subplots(*args, constrained_layout=True, **kwargs)


def integer_ticks(axis):
    """Integer ticks only on ``axis`` (``ax.xaxis``): for counts such as K."""
    axis.set_major_locator(MaxNLocator(integer=True))


def caption_for(params, **extra) -> str:
    """A one-line caption with the parameters that matter for a figure."""
    items = [f"K_ri={params.rice_k_db:g} dB" if params.rice_k_model == "constant"
             else "K_ri=K(h)", f"fading={params.fading}", f"R_th={params.r_th:g} bit/s/Hz",
             f"P_u={params.p_uav_dbm:g} dBm", f"P_b={params.p_bs_dbm:g} dBm",
             f"N0={params.noise_dbm:g} dBm", f"f_c={params.fc_ghz:g} GHz"]
    items += [f"{k}={v}" for k, v in extra.items()]
    return ", ".join(items)


def _wrap_wide_titles(fig):
    """Wrap every axes title wider than its axes (extents of the last draw) onto more
    lines; returns how many were wrapped."""
    import textwrap

    wrapped = 0
    for ax in fig.axes:
        t = ax.title
        text = t.get_text()
        if not text or not t.get_visible():
            continue
        width = t.get_window_extent().width
        room = ax.get_window_extent().width
        if width <= room * 1.02 or room <= 0:
            continue
        longest = max(len(line) for line in text.splitlines())
        chars = max(8, int(longest * room / width * 0.95))
        t.set_text("\n".join(textwrap.fill(line, chars) for line in text.splitlines()))
        wrapped += 1
    return wrapped


def fit_titles(fig, max_rounds=3, draw=None):
    """Wrap every axes title wider than its axes onto more lines, so that no title runs
    over a neighbouring colour bar or panel; returns the number of titles wrapped.

    Each round draws the figure (``draw``, default ``Figure.draw_without_rendering``: the
    layout engine and the text extents, no pixels) and wraps what is too wide; the last
    draw is of the final titles."""
    draw = draw or fig.draw_without_rendering
    wrapped = 0
    for _ in range(max_rounds):
        draw()
        n = _wrap_wide_titles(fig)
        wrapped += n
        if not n:
            return wrapped
    draw()
    return wrapped


#: Colours of a saved figure: a 256-colour palette (median cut).  Plots and maps drawn with
#: the colour maps used here lose nothing visible, and the PNGs are ~60 % smaller (all
#: figures of the reproduction: 2.37 MB -> 0.91 MB), which keeps ``figures/`` small.
PNG_COLORS = 256
#: White margin around a saved figure's content [inches] (matplotlib's ``pad_inches``).
PAD_INCHES = 0.1
#: Font size of a caption [pt].
CAPTION_SIZE = 7


def _wrapped_caption(fig, caption):
    """``caption`` broken into lines that fit the figure's width (measured with the
    figure's renderer, no layout)."""
    import textwrap

    from matplotlib.font_manager import FontProperties

    renderer = fig.canvas.get_renderer()
    room = 0.97 * fig.bbox.width
    out = []
    for line in caption.splitlines() or [""]:
        width = renderer.get_text_width_height_descent(
            line, FontProperties(size=CAPTION_SIZE), ismath=False)[0]
        out.append(line if width <= room else
                   textwrap.fill(line, max(20, int(len(line) * room / width))))
    return "\n".join(out)


def render_rgb(fig, caption=None):
    """The figure as it is saved: an ``(h, w, 3)`` uint8 array, ``caption`` under the
    plot, cropped to what is drawn with a white margin of :data:`PAD_INCHES`.

    The figure is laid out with constrained layout (set if it has another engine or none),
    the caption is its ``supxlabel`` (so the layout makes room for it; a figure's own
    ``supxlabel`` is replaced), and it is rendered once: the Agg render is also the pass
    whose extents :func:`fit_titles` checks, and a second render happens only when a
    title had to be wrapped.  (``savefig(bbox_inches="tight")`` lays a figure out twice
    more and encodes a PNG that would be decoded again.)"""
    from matplotlib.layout_engine import ConstrainedLayoutEngine

    if not isinstance(fig.get_layout_engine(), ConstrainedLayoutEngine):
        fig.set_layout_engine("constrained")
    if caption:
        fig.supxlabel(_wrapped_caption(fig, caption), fontsize=CAPTION_SIZE)
    fit_titles(fig, draw=fig.canvas.draw)
    rgb = np.asarray(fig.canvas.buffer_rgba())[..., :3]
    ink = np.any(rgb != 255, axis=-1)
    rows, cols = np.flatnonzero(ink.any(axis=1)), np.flatnonzero(ink.any(axis=0))
    if rows.size:
        rgb = rgb[rows[0]:rows[-1] + 1, cols[0]:cols[-1] + 1]
    pad = int(round(PAD_INCHES * fig.dpi))
    return np.pad(rgb, ((pad, pad), (pad, pad), (0, 0)), constant_values=255)


#: Whether PNGs are written in draft form (:func:`draft_pngs`).
_DRAFT = contextvars.ContextVar("u2dmarkov_draft_pngs", default=False)


@contextmanager
def draft_pngs(enabled=True):
    """Within this context :func:`save_figure` writes full-colour PNGs at zlib level 1
    instead of :data:`PNG_COLORS`-colour palette images at level 9: the same pixels (no
    palette at all), ~0.2 s less CPU per figure, files ~2-4x larger.  For quick runs, whose
    figures are looked at, not kept (``python3 -m analysis --quick``)."""
    token = _DRAFT.set(bool(enabled))
    try:
        yield
    finally:
        _DRAFT.reset(token)


def _compact_png(rgb):
    """The image as an opaque :data:`PNG_COLORS`-colour palette PNG (every figure is drawn
    on an opaque white background), with zlib at its best; in :func:`draft_pngs` the
    full-colour image at zlib level 1."""
    from PIL import Image

    im = Image.fromarray(np.ascontiguousarray(rgb), "RGB")
    out = io.BytesIO()
    if _DRAFT.get():
        im.save(out, format="PNG", compress_level=1)
    else:
        im.quantize(PNG_COLORS, method=Image.Quantize.MEDIANCUT).save(out, format="PNG",
                                                                      optimize=True)
    return out.getvalue()


def save_figure(fig, out_dir, name, caption=None, df=None, table=".csv") -> Path:
    """Save ``fig`` as ``out_dir/<name>.png`` (with ``caption`` under it,
    :func:`render_rgb`) and ``df`` as ``out_dir/<name><table>`` (``table`` ``".csv"`` or
    ``".csv.gz"``); both atomic, under unique temporary names.  ``out_dir`` is created.
    Titles wider than their axes are wrapped (:func:`fit_titles`).  Returns the PNG path."""
    d = Path(out_dir)
    d.mkdir(parents=True, exist_ok=True)
    path = d / f"{name}.png"
    try:
        rgb = render_rgb(fig, caption)
    finally:
        plt.close(fig)
    atomic_write_bytes(path, _compact_png(rgb))
    if df is not None:
        save_table(df, d / f"{name}{table}")
    return path


def _state_image(ax, codes2d, extent):
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    cmap = ListedColormap(STATE_COLORS).with_extremes(bad="white")
    ax.imshow(np.ma.masked_invalid(codes2d), origin="lower", extent=extent, cmap=cmap,
              vmin=-0.5, vmax=3.5, interpolation="nearest")
    return [Patch(color=c, label=l) for c, l in zip(STATE_COLORS, STATES + ("mixed",))]


def _to_image(values, mask_shape, inside):
    img = np.full(mask_shape, np.nan)
    img[inside] = values
    return img


def all_failure(m) -> bool:
    """Whether every point of map ``m`` (:func:`u2dmarkov.markov.maps.plane_map` or
    ``line_map``) is dominated by failure while other UAVs compete (``n_uavs > 1``): the
    paper's competition (N = 10, K = 2, the map's defaults) does that, and only a UAV
    alone (``n_uavs = 1``) gives the paper's Fig. 9(a).  The figures then say so over
    their legend, and ``u2dmarkov map`` says it on stdout."""
    return (m.params.n_uavs > 1 and len(m.df) > 0
            and bool((m.df.state == STATES.index("failure")).all()))


def _state_legend(fig, handles, m):
    """The figure's legend over the panels; when the map is failure everywhere
    (:func:`all_failure`) its title says why and what gives the paper's Fig. 9(a)."""
    note = None
    if all_failure(m):
        note = (f"Failure everywhere: {m.params.n_uavs - 1} other UAVs compete for the "
                f"K = {m.params.n_subchannels} subchannels. A UAV alone (n_uavs = 1) gives "
                "the set-up of the paper's Fig. 9(a).")
    leg = fig.legend(handles=handles, fontsize=8, loc="outside upper center", ncol=9,
                     title=note, title_fontsize=9)
    if note:
        leg.get_title().set_color(PALETTE["vermillion"])


def plot_plane_map(m, out_dir=".", name="fig9a_map", table=".csv.gz"):
    """Fig. 9(a) figure: dominant state, ``p^u_ts``, ``p^c_ts``, ``p_tf``, ``p_ss``, valid."""
    ax_x, ax_y = m.axes
    xx, yy = np.meshgrid(ax_x, ax_y)
    inside = np.hypot(xx, yy) <= m.params.cell_radius
    extent = (ax_x[0], ax_x[-1], ax_y[0], ax_y[-1])
    d = m.df
    fig, axs = figure(2, 3, figsize=(13, 8.2))
    handles = _state_image(axs[0, 0], _to_image(d.state.to_numpy(float), xx.shape, inside),
             extent)
    axs[0, 0].set_title(f"dominant state\n(>= {m.threshold:g}; else mixed)")
    panels = [("u2d", "p^u_ts: U2D success"), ("cellular", "p^c_ts: cellular success"),
              ("failed", "p_tf: failure"), ("ssp", "p_ss: sensing success (eq. 10)"),
              ("valid", "valid: p_ss (p^u_ts + p^c_ts)")]
    for ax, (col, title) in zip(axs.flat[1:], panels):
        im = ax.imshow(_to_image(d[col].to_numpy(), xx.shape, inside), origin="lower",
                       extent=extent, vmin=0, vmax=1)
        ax.set_title(title)
    fig.colorbar(im, ax=axs, shrink=0.6, label="probability (every map but the first)")
    dev, tgt = m.meta["device"], m.meta["target"]
    for ax in axs.flat:
        ax.plot(0, 0, **BS_STYLE)
        ax.plot(dev[0], dev[1], **DEVICE_STYLE)
        ax.plot(tgt[0], tgt[1], **TARGET_STYLE)
        ax.plot(m.other_devices[:, 0], m.other_devices[:, 1], "x", color="black",
                markersize=5, linestyle="none", label="other UAVs (hovering)")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_aspect("equal")
        ax.grid(False)
    h0, _ = axs[0, 0].get_legend_handles_labels()
    _state_legend(fig, handles + h0, m)
    cap = ("Fig. 9(a): transmission part of UAV 0 (uav_0) hovering at each point (inner chain); "
           + _others_text(m) + caption_for(
               m.params, N=m.params.n_uavs, K=m.params.n_subchannels,
               T_t=m.params.t_trans, h=f"{m.meta['altitude']:g} m", method=m.meta["method"],
               grid=f"{len(ax_x)}x{len(ax_y)}"))
    return save_figure(fig, out_dir, name, cap, d, table)


def plot_line_map(m, out_dir=".", name="fig9b_map", table=".csv.gz"):
    """Fig. 9(b) figure: dominant state and the three probabilities over (L_BD, L_BT)."""
    ax_x, ax_y = m.axes
    shape = (len(ax_y), len(ax_x))
    extent = (ax_x[0], ax_x[-1], ax_y[0], ax_y[-1])
    d = m.df
    fig, axs = figure(2, 2, figsize=(10, 8.4))
    handles = _state_image(axs[0, 0], d.state.to_numpy(float).reshape(shape), extent)
    axs[0, 0].set_title(f"dominant state (>= {m.threshold:g}; else mixed)")
    panels = [("u2d", "p^u_ts: U2D success"), ("cellular", "p^c_ts: cellular success"),
              ("failed", "p_tf: failure")]
    for ax, (col, title) in zip(axs.flat[1:], panels):
        im = ax.imshow(d[col].to_numpy().reshape(shape), origin="lower", extent=extent,
                       vmin=0, vmax=1)
        ax.set_title(title)
    fig.colorbar(im, ax=axs, shrink=0.6, label="probability (every map but the first)")
    r = m.params.cell_radius
    for ax in axs.flat:
        ax.plot([0, r], [0, r], "--", color="white", lw=1.5)
        ax.plot(0, 0, **{**BS_STYLE, "label": "BS (L = 0)"})
        ax.plot([50, r], [0, r - 50], ":", color="black", lw=1)
        ax.plot([0, r - 50], [50, r], ":", color="black", lw=1)
        for (x0, x1, y0, y1) in ((350, r, 0, 150), (0, 150, 350, r)):
            ax.add_patch(_rect(x0, x1, y0, y1))
        ax.set_xlabel("L_BD: BS-device distance [m]")
        ax.set_ylabel("L_BT: BS-target distance [m] (UAV above target)")
        ax.set_aspect("equal")
        ax.grid(False)
    from matplotlib.lines import Line2D

    # the diagonal is white on the maps: its legend sample in grey (white is invisible there)
    h0 = [Line2D([], [], ls="--", color="0.45", lw=1.5, label="L_BD = L_BT (white on the maps)"),
          Line2D([], [], ls=":", color="black", lw=1, label="regions of conclusions 1-3"),
          *axs[0, 0].get_legend_handles_labels()[0]]
    _state_legend(fig, handles + h0, m)
    cap = ("Fig. 9(b): UAV 0 (uav_0) hovering over its target; BS, device, target collinear on the ray "
           f"at {m.meta['ray_deg']:g} deg; " + _others_text(m) + "dotted: regions of conclusions 1-3 (band |L_BD-L_BT| < 50 m, two corner boxes). "
           + caption_for(m.params, N=m.params.n_uavs, K=m.params.n_subchannels,
           T_t=m.params.t_trans, h=f"{m.meta['altitude']:g} m",
           method=m.meta["method"], grid=f"{len(ax_x)}x{len(ax_y)}"))
    return save_figure(fig, out_dir, name, cap, d, table)


def _others_text(m):
    n = m.params.n_uavs - 1
    if n == 0:
        return "no other UAVs (no competition). "
    return (f"{n} other UAVs compete, hovering over seeded random devices "
            f"(seed={m.meta['seed']}). ")


def _rect(x0, x1, y0, y1):
    from matplotlib.patches import Rectangle

    return Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, ls=":", lw=1.2, ec="black")


def _fitted_range(values, step=0.05):
    """``(lo, hi)``: the range of ``values`` widened to multiples of ``step`` (a colour
    scale fitted to the data, with round ends); ``(0, 1)`` without finite values.

    Examples
    --------
    >>> _fitted_range([0.68, 0.83, 1.0])
    (0.65, 1.0)
    """
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if not v.size:
        return 0.0, 1.0
    lo, hi = np.floor(v.min() / step) * step, np.ceil(v.max() / step) * step
    if hi - lo < step:
        lo, hi = lo - step / 2, hi + step / 2
    return round(float(lo), 10), round(float(hi), 10)


def plot_switching(df, params, altitude, n_grid, out_dir=".", name="switching_map",
                   table=".csv"):
    """Map of the switching fraction over device positions, and fraction against ``L_BD``.

    The colour scale is fitted to the fractions found (:func:`_fitted_range`); devices
    without a switch are their own category (vermillion crosses on the map, and in a
    strip of their own under the fractions on the right), never a fraction of 0."""
    from matplotlib.patches import Circle

    with plt.rc_context(_RC):
        fig = plt.figure(figsize=(11.5, 5), layout="constrained")
        axd = fig.subplot_mosaic([["map", "frac"], ["map", "none"]],
                                 height_ratios=[10, 1], gridspec_kw=dict(hspace=0))
    a0, a1, a2 = axd["map"], axd["frac"], axd["none"]
    r = params.cell_radius
    sw = df[df.has_switch]
    nos = df[~df.has_switch]
    lo, hi = _fitted_range(sw.fraction)
    sc = a0.scatter(sw.x, sw.y, c=sw.fraction, cmap="viridis", vmin=lo, vmax=hi, s=18,
                    marker="s", label="device with a switch (colour: its fraction)")
    fig.colorbar(sc, ax=a0, label="switching point L_2D / L_BD [-]")
    a0.plot(nos.x, nos.y, "x", color=PALETTE["vermillion"], ms=5, ls="none",
            label=f"no switch ({len(nos)} devices)")
    a0.add_patch(Circle((0, 0), r, fill=False, ls="--", color="0.5"))
    a0.plot(0, 0, **BS_STYLE)
    a0.set(xlabel="device x [m]", ylabel="device y [m]", xlim=(-1.05 * r, 1.05 * r),
           ylim=(-1.05 * r, 1.05 * r),
           title="where $\\mathbb{P}^u - \\mathbb{P}^c$ changes sign on the device-BS line")
    a0.set_aspect("equal")
    a0.legend(fontsize=7, loc="upper right", frameon=True)
    a1.plot(sw.l_bd, sw.fraction, "o", ms=3, label="first sign change")
    multi = df[df.n_sign_changes > 1]
    a1.plot(multi.l_bd, multi.fraction, "o", mfc="none", mec=PALETTE["vermillion"], ms=6,
            label="more than one sign change")
    pad = 0.05 * (hi - lo)
    a1.set(ylim=(lo - pad, hi + pad), ylabel="switching point L_2D / L_BD [-]",
           title="switching fraction against L_BD")
    a1.tick_params(axis="x", labelbottom=False)
    a1.legend(fontsize=7, loc="upper right")
    # no switch: a category of its own, in a strip under the fractions (no value)
    a2.sharex(a1)
    a2.plot(nos.l_bd, np.zeros(len(nos)), "x", color=PALETTE["vermillion"], ms=5, ls="none")
    a2.set(ylim=(-1, 1), yticks=[0], xlabel="BS-device distance L_BD [m]")
    a2.set_yticklabels([f"no switch\n({len(nos)})"], fontsize=7)
    a2.grid(False, axis="y")
    cap = (f"Single UAV at {altitude:g} m on the device-BS segment; roots of PU - PC by brentq "
           f"(xtol {ROOT_XTOL} m) on brackets of a {n_grid}-point scan. "
           + caption_for(params))
    return save_figure(fig, out_dir, name, cap, df, table)


def plot_training_curve(table, final, params, algo, seed, max_cycles, out_dir,
                        name="training_curve", unit="episode"):
    """Training curve of ``u2dmarkov train``: per-episode total return, its moving average
    and the final greedy utility (``table`` has columns ``episode`` and ``total``)."""
    fig, ax = figure(figsize=(6, 3.8))
    x, y = table.episode.to_numpy(), table.total.to_numpy()
    ax.plot(x, y, color=PALETTE["grey"], lw=0.7, label="training episode (discounted, total)")
    w = max(1, len(y) // 20)
    if len(y) >= w > 1:
        ax.plot(x[w - 1:], np.convolve(y, np.ones(w) / w, mode="valid"),
                color=PALETTE["vermillion"],
                label=f"moving average ({w})")
    ax.axhline(final, color="k", ls="--", lw=0.8, label=f"final greedy utility {final:.3f}")
    ax.set(xlabel=unit, ylabel="total utility",
           title=f"u2dmarkov train --algo {algo} (seed {seed})")
    ax.legend(fontsize=7)
    return save_figure(fig, out_dir, name, caption_for(params, N=params.n_uavs,
                                                       K=params.n_subchannels, C=max_cycles))


def _group_label(cols, key):
    return ", ".join(f"{c} = {v}" for c, v in zip(cols, key)) or "all runs"


def plot_comparison(summary, bands, group_cols, out_dir, name, caption=None, algos=None):
    """The figure of ``u2dmarkov compare``: per group a panel of greedy-evaluation curves
    (mean over topologies of the seed means, the band its 95 % interval over seeds; the
    deterministic algos as horizontal lines at their utility), and a last panel of the
    final utilities with their 95 % intervals (thin: topologies random; thick: topologies
    fixed; a hollow marker: exact).  ``summary`` is
    :func:`u2dmarkov.results.summary.summarize` by ``("algo", *group_cols)``, ``bands``
    :func:`~u2dmarkov.results.summary.curve_bands` by the same; saved with
    :func:`save_figure` (``summary`` as the table beside it); ``algos`` orders the
    algos (default: their order in ``summary``).  Returns the PNG path."""
    groups = (list(summary.groupby(list(group_cols), sort=True).groups) if group_cols
              else [()])
    groups = [g if isinstance(g, tuple) else (g,) for g in groups]
    algos = [a for a in (algos or dict.fromkeys(summary.algo)) if a in set(summary.algo)]
    styles = {a: algo_style(a) for a in algos}
    n = len(groups) + 1
    cols = min(n, 3)
    fig, axs = figure((n + cols - 1) // cols, cols, figsize=(4.6 * cols,
                                                              3.6 * ((n + cols - 1) // cols)),
                      squeeze=False)
    axs = axs.ravel()
    for ax, key in zip(axs, groups):
        _comparison_curves(ax, summary, bands, group_cols, key, styles)
    _comparison_finals(axs[len(groups)], summary, group_cols, groups, styles)
    for ax in axs[n:]:
        ax.axis("off")
    return save_figure(fig, out_dir, name, caption, summary)


def _where(df, cols, key):
    m = np.ones(len(df), dtype=bool)
    for c, v in zip(cols, key):
        m &= (df[c] == v).to_numpy()
    return df[m]


def _comparison_curves(ax, summary, bands, group_cols, key, styles):
    s, b = _where(summary, group_cols, key), _where(bands, group_cols, key)
    for algo, st in styles.items():
        g = b[b.algo == algo].sort_values("episode")
        if len(g):
            ax.plot(g.episode, g["mean"], color=st["color"], marker=st["marker"] or "o",
                    ms=3, ls=st["ls"], label=st["label"])
            ax.fill_between(g.episode, g.fixed_low, g.fixed_high, color=st["color"],
                            alpha=0.2, lw=0)
        elif len(s[s.algo == algo]) and bool(s[s.algo == algo].exact.iloc[0]):
            ax.axhline(float(s[s.algo == algo]["mean"].iloc[0]), color=st["color"],
                       ls=st["ls"] if st["ls"] != "-" else "--", lw=st.get("lw", 1.2),
                       label=f"{st['label']} (exact)")
    ax.set(xlabel="episode", ylabel="greedy total utility", title=_group_label(group_cols,
                                                                               key))
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)


def _comparison_finals(ax, summary, group_cols, groups, styles):
    width = 0.8 / max(1, len(styles))
    for j, (algo, st) in enumerate(styles.items()):
        color = st["color"]
        for i, key in enumerate(groups):
            r = _where(summary[summary.algo == algo], group_cols, key)
            if not len(r):
                continue
            r = r.iloc[0]
            x = i - 0.4 + width * (j + 0.5)
            if np.isfinite(r.random_low):
                ax.plot([x, x], [r.random_low, r.random_high], color=color, lw=1)
            if np.isfinite(r.fixed_low):
                ax.plot([x, x], [r.fixed_low, r.fixed_high], color=color, lw=4, alpha=0.6)
            ax.plot(x, r["mean"], st["marker"] or "o", color=color,
                    mfc="white" if r.exact else color, label=st["label"] if i == 0 else None)
    ax.set_xticks(range(len(groups)), [_group_label(group_cols, k) for k in groups],
                  rotation=30 if len(groups) > 3 else 0, fontsize=7)
    ax.set(ylabel="final total utility", title="final utility: mean, 95 % intervals "
           "(thin: topologies random; thick: fixed; hollow: exact)")
    ax.legend(fontsize=7)
