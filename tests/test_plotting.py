"""The figure style: titles fit their axes, colour maps and colours are colour-blind safe
(a scan of every plotting source), integer ticks, whole PNG files."""
import ast
import re
from pathlib import Path

import numpy as np
import pytest

from u2dmarkov.results import plotting

ROOT = Path(__file__).resolve().parents[1]
#: Every file that draws: the library's plots (the module under test, checkout or wheel)
#: and the reproduction layer's figures.
PLOTTING_SOURCES = [Path(plotting.__file__)] + sorted(
    p for p in (ROOT / "analysis").glob("*.py")
    if not p.name.startswith(("bench_", "timing", "__")))
#: Colour maps allowed: perceptually uniform and colour-blind safe (viridis, cividis) and the
#: blue-red diverging map for signed errors (no red-green pair).
ALLOWED_CMAPS = {"viridis", "cividis", "RdBu", "RdBu_r"}


def _string_constants(tree):
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            yield node.value


@pytest.mark.parametrize("path", PLOTTING_SOURCES, ids=lambda p: p.name)
def test_colour_maps_and_colours_are_colour_blind_safe(path):
    tree = ast.parse(path.read_text(encoding="utf-8"))
    for node in ast.walk(tree):
        if isinstance(node, ast.keyword) and node.arg == "cmap" and \
                isinstance(node.value, ast.Constant):
            assert node.value.value in ALLOWED_CMAPS, (path.name, node.value.value)
        if isinstance(node, ast.Dict):
            for k, v in zip(node.keys, node.values):
                if isinstance(k, ast.Constant) and k.value == "image.cmap":
                    assert v.value in ALLOWED_CMAPS
    # matplotlib's named colours (tab:red, tab:green, red, lime) are not used: PALETTE
    # (whose key "green" is Okabe-Ito's bluish green) instead
    bad = [s for s in _string_constants(tree) if re.fullmatch(r"tab:\w+", s)
           or s in ("red", "lime", "darkgreen", "forestgreen")]
    assert not bad, (path.name, bad)


def test_palette_is_okabe_ito():
    assert plotting.PALETTE["blue"] == "#0072B2" and plotting.PALETTE["orange"] == "#E69F00"
    assert set(plotting.STATE_COLORS[:3]) <= set(plotting.PALETTE.values())


def test_long_titles_are_wrapped_inside_their_axes(tmp_path):
    fig, axs = plotting.figure(1, 3, figsize=(9, 3))
    for ax in axs:
        im = ax.imshow([[0, 1], [1, 0]])
        fig.colorbar(im, ax=ax)
    axs[1].set_title("a title that is much too long for the narrow panel it stands over")
    axs[2].set_title("short")
    assert plotting.fit_titles(fig) >= 1
    fig.canvas.draw()
    for ax in axs:
        t, a = ax.title.get_window_extent(), ax.get_window_extent()
        assert t.width <= 1.02 * a.width, ax.title.get_text()
    assert axs[2].title.get_text() == "short"
    path = plotting.save_figure(fig, tmp_path, "t")
    data = path.read_bytes()
    assert data.startswith(b"\x89PNG") and data.endswith(b"IEND\xaeB`\x82")


def test_integer_ticks():
    fig, ax = plotting.figure()
    ax.plot([1, 2, 3, 4, 5], [0, 1, 0, 1, 0])
    plotting.integer_ticks(ax.xaxis)
    fig.canvas.draw()
    ticks = ax.get_xticks()
    assert all(float(t).is_integer() for t in ticks)


#: A saved figure's colours differ from the full-colour render by at most this on average
#: (0-255 scale; measured 0.26 on a viridis gradient with a red line): nothing visible.
PNG_MEAN_ERROR_TOL = 1.0
#: ... and 99 % of the channel values by at most this (measured 7: the anti-aliased line).
PNG_P99_ERROR_TOL = 12.0


def test_saved_png_is_a_compact_palette_image_close_to_the_render(tmp_path):
    import io

    from PIL import Image

    import matplotlib.pyplot as plt

    from u2dmarkov.results.plotting import PNG_COLORS, render_rgb, save_figure

    def draw():
        fig, ax = plt.subplots(figsize=(4, 3))
        ax.imshow(np.linspace(0, 1, 400).reshape(20, 20), cmap="viridis")
        ax.plot([0, 19], [0, 19], "r-")
        return fig

    fig = draw()
    raw = render_rgb(fig, "a caption").astype(float)
    buf = io.BytesIO()
    Image.fromarray(raw.astype(np.uint8)).save(buf, format="PNG")
    plt.close(fig)
    path = save_figure(draw(), tmp_path, "gradient", "a caption")
    with Image.open(path) as im:
        assert im.mode == "P" and len(im.getcolors(PNG_COLORS)) <= PNG_COLORS
        saved = np.asarray(im.convert("RGB"), dtype=float)
    assert saved.shape == raw.shape
    err = np.abs(saved - raw)
    assert err.mean() <= PNG_MEAN_ERROR_TOL and np.percentile(err, 99) <= PNG_P99_ERROR_TOL
    assert path.stat().st_size < len(buf.getvalue())


def test_a_saved_figure_is_cropped_to_its_content_with_the_caption_below(tmp_path):
    """The caption is laid out under the plot (inside the saved image, nothing cut off)
    and the white margin around the content is PAD_INCHES on every side."""
    from PIL import Image

    fig, ax = plotting.figure(figsize=(6, 3))
    ax.plot([0, 1], [0, 1])
    ax.set_title("a title")
    caption = "a long caption " * 30
    path = plotting.save_figure(fig, tmp_path, "c", caption)
    with Image.open(path) as im:
        rgb = np.asarray(im.convert("RGB"))
    ink = np.any(rgb != 255, axis=-1)
    rows, cols = np.flatnonzero(ink.any(axis=1)), np.flatnonzero(ink.any(axis=0))
    pad = round(plotting.PAD_INCHES * 110)
    assert rows[0] == pad and cols[0] == pad
    assert rgb.shape[0] - 1 - rows[-1] == pad and rgb.shape[1] - 1 - cols[-1] == pad
    # the caption (wrapped into several lines: a tall band of text at the bottom) is there
    assert fig.get_supxlabel().count("\n") >= 2
    label = next(t for t in fig.texts if t.get_text() == fig.get_supxlabel())
    label = label.get_window_extent()
    axes = ax.get_window_extent()
    assert label.y1 < axes.y0   # below the plot, not over it


def _captured(monkeypatch):
    """Figures passed to save_figure, kept open (not saved)."""
    figs = []
    monkeypatch.setattr(plotting, "save_figure", lambda fig, *a, **k: figs.append(fig))
    return figs


def test_the_compare_figure_and_fig6_draw_every_algo_in_the_one_style_table(monkeypatch):
    """`u2dmarkov compare --plot` and Fig. 6 take an algo's colour, marker and name from
    ALGO_STYLES (they differed: PG blue in one figure, green in another); an exact algo is
    a line without an interval."""
    import pandas as pd
    from matplotlib.colors import to_hex

    from analysis import fig6_utility as F6

    figs = _captured(monkeypatch)
    summary = pd.DataFrame(dict(algo=["pg", "hover"], mean=[15.0, 14.0], exact=[False, True],
                                random_low=[14.0, np.nan], random_high=[16.0, np.nan],
                                fixed_low=[14.5, np.nan], fixed_high=[15.5, np.nan]))
    bands = pd.DataFrame(dict(algo="pg", episode=[1, 2], mean=[14.0, 15.0],
                              fixed_low=[13.0, 14.0], fixed_high=[15.0, 16.0]))
    plotting.plot_comparison(summary, bands, [], ".", "c")
    lines = {ln.get_label(): ln for ln in figs[-1].axes[0].get_lines()}
    pg, hover = plotting.algo_style("pg"), plotting.algo_style("hover")
    assert to_hex(lines[pg["label"]].get_color()) == to_hex(plotting.ALGO_STYLES["pg"]["color"])
    assert lines[pg["label"]].get_marker() == "s"
    assert to_hex(lines[hover["label"] + " (exact)"].get_color()) == to_hex(
        plotting.ALGO_STYLES["hover"]["color"])
    # Fig. 6: the same names and colours; the exact baseline without error bars
    monkeypatch.setattr(F6, "save_figure", lambda fig, *a, **k: figs.append(fig))
    table = pd.DataFrame(dict(quantity="total_utility", algo=["pg", "pg", "hover", "hover"],
                              K=[1, 2, 1, 2], mean=[10.0, 12.0, 9.0, 11.0],
                              exact=[False, False, True, True],
                              fixed_low=[9.0, 11.0, np.nan, np.nan],
                              fixed_high=[11.0, 13.0, np.nan, np.nan]))
    rows = pd.DataFrame(dict(algo=["pg", "hover"], seed=pd.array([0, None], dtype="Int64"),
                             topology_seed=[0, 0]))          # the runs behind the table
    F6._plot(table, rows, F6.sweep_spec(True), ".", "f6", True)
    ax = figs[-1].axes[0]
    labels = {ln.get_label(): ln for ln in ax.get_lines()}
    bars = {c.get_label(): c for c in ax.containers}
    assert to_hex(bars[pg["label"]].lines[0].get_color()) == to_hex(
        plotting.ALGO_STYLES["pg"]["color"])
    assert to_hex(labels[hover["label"] + " (exact)"].get_color()) == to_hex(
        plotting.ALGO_STYLES["hover"]["color"])
    assert set(bars) == {pg["label"]}                   # no error bars on the exact side


def test_switching_map_fits_its_colour_scale_and_draws_no_switch_apart(monkeypatch):
    """The colour scale spans the fractions found (0.65-0.95 for 0.68-0.91, not 0-1), and
    devices without a switch are not drawn as a fraction of 0 on the fraction axis."""
    import pandas as pd

    from u2dmarkov import Params

    figs = _captured(monkeypatch)
    df = pd.DataFrame(dict(x=[100.0, 200.0, 10.0], y=[0.0, 0.0, 0.0],
                           fraction=[0.68, 0.91, np.nan], has_switch=[True, True, False],
                           l_bd=[100.0, 200.0, 10.0], n_sign_changes=[1, 1, 0]))
    plotting.plot_switching(df, Params(), 100.0, 21)
    fig = figs[-1]
    m, frac, none = fig.axes[0], fig.axes[1], fig.axes[2]
    sc = m.collections[0]
    assert (sc.norm.vmin, sc.norm.vmax) == (0.65, 0.95)
    assert frac.get_ylim()[0] > 0.6                     # no room for a fake 0
    ys = np.concatenate([ln.get_ydata() for ln in frac.get_lines()])
    assert np.all(ys > 0.6)
    assert len(none.get_lines()[0].get_xdata()) == 1 and "no switch" in \
        none.get_yticklabels()[0].get_text()
