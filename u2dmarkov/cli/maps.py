"""``u2dmarkov map`` and ``u2dmarkov switching``: the Fig. 9 maps of one UAV over the cell.

::

    u2dmarkov map       [--device X,Y] [--target X,Y] [--altitude H] [--grid N] [--seed S]
                        [--threshold T] [--method exact|paper] [--name STEM] [--out DIR]
    u2dmarkov switching [--device X,Y] [--altitude H] [--grid N] [--samples M]
                        [--method exact|paper] [--name STEM] [--out DIR]

``map`` draws the Fig. 9(a)-style transmission-state map (:func:`u2dmarkov.markov.maps.plane_map`)
and writes ``STEM.png`` and its table ``STEM.csv.gz``; ``switching`` finds where PU - PC
changes sign along device-BS lines (:func:`u2dmarkov.markov.maps.switching_table`), for one
``--device`` (printed) or a grid of devices (``STEM.png`` and ``STEM.csv``).  Sizes are
bounded by :data:`MAX_MAP_GRID`, :data:`MAX_SWITCH_GRID` and :data:`MAX_SAMPLES`, and a
map's work with the other UAVs, the frames and the grid by the library's
:data:`u2dmarkov.markov.mapwork.MAP_MAX_WORK` (checked before ``--out`` is touched).  Options
the command would ignore are refused: the model parameters of the learning problem
(``--discount``, ``--delta``, the altitude band, ``--v-max``) for both, ``--seed`` of a map
with ``--n-uavs 1`` (no other UAVs), and for ``switching`` (one UAV alone, PU - PC given a
subchannel) ``--n-uavs``, ``--n-subchannels``, ``--t-trans`` and the sensing parameters,
and beside ``--device`` (one point printed) ``--grid``, ``--name``, ``--out``.
"""
from __future__ import annotations

import time

from ..util.checks import as_file_stem, as_in_cell, as_int, as_real
from .common import (LEARNING_FIELDS, SENSING_FIELDS, add_common, output_dir, point,
                     refuse_options, settings)

__all__ = ["add_map_arguments", "run_map", "add_switching_arguments", "run_switching",
           "MAX_MAP_GRID", "MAX_SWITCH_GRID", "MAX_SAMPLES", "TABLE", "SWITCH_TABLE"]

#: ``map --grid`` at most 1001 points per axis: 786 000 points in the disc, ~30 s and
#: ~0.5 GB here (201 takes 1.1 s); a figure cannot show more.
MAX_MAP_GRID = 1001
#: ``switching --grid`` at most 201 (31 000 devices, one root search each: ~2 min here with
#: the default samples) and ``--samples`` at most 201 scan points per line (the scan only
#: brackets the roots, which brentq then refines to ROOT_XTOL).
MAX_SWITCH_GRID = 201
MAX_SAMPLES = 201
#: The table of ``map`` (a 201 x 201 grid by default): gzip CSV at 10 significant digits
#: (u2dmarkov.util.files.save_table); ``switching`` writes plain CSV (one row per device).
TABLE, SWITCH_TABLE = ".csv.gz", ".csv"

_MAP_DEFAULTS = dict(device=(-350.0, -150.0, 0.0), target=(50.0, -200.0, 0.0),
                     altitude=100.0, grid=201, seed=0, threshold=0.6, method="exact",
                     name="map")
_SWITCH_DEFAULTS = dict(device=None, altitude=100.0, grid=41, samples=41, method="exact",
                        name="switching")


# --------------------------------------------------------------------------- map
def add_map_arguments(p):
    """The options of ``u2dmarkov map``."""
    p.add_argument("--device", type=point, help="the UAV's device X,Y [m] (default -350,-150)")
    p.add_argument("--target", type=point, help="its sensing target X,Y [m] (default 50,-200)")
    p.add_argument("--altitude", type=float, help="UAV altitude [m] (default 100)")
    p.add_argument("--grid", type=int,
                   help=f"points per axis, 3..{MAX_MAP_GRID} (default 201); with --n-uavs "
                        f"and --t-trans the map's work is at most 5e9 element operations, "
                        f"~30-45 s (u2dmarkov.markov.mapwork.MAP_MAX_WORK)")
    p.add_argument("--seed", type=int, help="seed of the other UAVs' devices (default 0)")
    p.add_argument("--threshold", type=float,
                   help="dominance threshold in (0.5, 1]; below it 'mixed' (default 0.6)")
    p.add_argument("--method", choices=("exact", "paper"), help="Proposition 1 form")
    p.add_argument("--name", help="output file stem inside --out (default: map; at most "
                                  "227 bytes, so that STEM.csv.gz and its temporary name fit "
                                  "in 255)")
    add_common(p)


def run_map(args):
    """Run ``u2dmarkov map``; returns the exit status."""
    refuse_options(args, LEARNING_FIELDS, "to the map (it reads no lattice, speed or "
                   "discount)")
    s, params = settings(args, _MAP_DEFAULTS, points=("device", "target"))
    name = as_file_stem(s["name"], s.name("name"), (".png", TABLE))
    grid = as_int(s["grid"], s.name("grid"), 3, MAX_MAP_GRID,
                  why="786 000 points in the cell, ~30 s")
    as_in_cell(s["device"], s.name("device"), params.cell_radius)
    as_in_cell(s["target"], s.name("target"), params.cell_radius)
    altitude = as_real(s["altitude"], s.name("altitude"))
    seed = as_int(s["seed"], s.name("seed"))
    if params.n_uavs == 1:
        refuse_options(args, ("seed",), "with --n-uavs 1 (it draws the other UAVs' devices)")
    threshold = as_real(s["threshold"], s.name("threshold"))

    from ..markov.mapwork import check_map_work, disc_points

    check_map_work(params, disc_points(grid))          # before --out is touched (light)
    out = output_dir(args.out, (name + ".png", name + TABLE))

    from ..markov.maps import STATES, plane_map
    from ..results.plotting import all_failure, plot_plane_map

    m = plane_map(s["device"], s["target"], altitude, params, grid, seed, threshold,
                  s["method"], show=not args.quiet)
    path = plot_plane_map(m, out, name, table=TABLE)
    counts = [float((m.df.state == k).mean()) for k in range(len(STATES) + 1)]
    print(f"{grid}x{grid} map, {len(m.df)} points in the cell, {m.seconds:.2f} s")
    for label, f in zip(STATES + ("mixed",), counts):
        print(f"  {label:9s} dominates {100 * f:5.1f} % of the cell")
    if all_failure(m):
        print(f"note: failure everywhere: {params.n_uavs - 1} other UAVs compete for K = "
              f"{params.n_subchannels} subchannels; --n-uavs 1 maps the UAV alone (the "
              "paper's Fig. 9(a))")
    print(f"wrote {path} and {out / (name + TABLE)}")
    return 0


# --------------------------------------------------------------------------- switching
def add_switching_arguments(p):
    """The options of ``u2dmarkov switching``."""
    p.add_argument("--device", type=point,
                   help="one device X,Y [m]: print its switching point instead of a map")
    p.add_argument("--altitude", type=float, help="UAV altitude [m] (default 100)")
    p.add_argument("--grid", type=int,
                   help=f"device grid points per axis, 2..{MAX_SWITCH_GRID} (default 41)")
    p.add_argument("--samples", type=int,
                   help=f"scan points on each device-BS line before brentq, "
                        f"3..{MAX_SAMPLES} (default 41)")
    p.add_argument("--method", choices=("exact", "paper"), help="Proposition 1 form")
    p.add_argument("--name", help="output file stem inside --out (default: switching; at "
                                  "most 230 bytes, so that STEM.png and its temporary name "
                                  "fit in 255)")
    add_common(p)


#: What the switching points never read: they are a lone UAV's PU - PC given a subchannel.
_SWITCH_UNUSED = ("n_uavs", "n_subchannels", "t_trans", *SENSING_FIELDS, *LEARNING_FIELDS)


def run_switching(args):
    """Run ``u2dmarkov switching``; returns the exit status."""
    refuse_options(args, _SWITCH_UNUSED, "to switching points (one UAV alone, PU - PC given "
                   "a subchannel)")
    s, params = settings(args, _SWITCH_DEFAULTS, points=("device",))
    alt = as_real(s["altitude"], s.name("altitude"))
    samples = as_int(s["samples"], s.name("samples"), 3, MAX_SAMPLES,
                     why="the scan only brackets the roots")
    if s["device"] is not None:
        refuse_options(args, ("grid", "name", "out"), "with --device (one device's switching "
                       "point is printed, no file written)")
        as_in_cell(s["device"], s.name("device"), params.cell_radius)
        return _one_device(s["device"], alt, params, samples, s["method"])
    grid = as_int(s["grid"], s.name("grid"), 2, MAX_SWITCH_GRID, why="31 000 devices, ~2 min")
    name = as_file_stem(s["name"], s.name("name"), (".png", SWITCH_TABLE))
    out = output_dir(args.out, (name + ".png", name + SWITCH_TABLE))

    from ..markov import maps as sm
    from ..results.plotting import plot_switching

    t0 = time.perf_counter()
    df = sm.switching_table(sm.device_grid(grid, params.cell_radius), alt, params, samples,
                            s["method"], show=not args.quiet)
    path = plot_switching(df, params, alt, samples, out, name, table=SWITCH_TABLE)
    nums = sm.switching_summary(df)
    print(f"{len(df)} devices in {time.perf_counter() - t0:.1f} s: "
          f"{100 * nums['frac_with_switch']:.1f} % have a switching point (sign change of "
          "PU - PC along the device-BS line)")
    print("  " + ", ".join(f"{k} = {x:.4g}" for k, x in nums.items()))
    print(f"wrote {path} and {out / (name + SWITCH_TABLE)}")
    return 0


def _one_device(device, altitude, params, samples, method):
    from ..markov.maps import switching_point

    l2d, frac, n = switching_point(device, altitude, params, samples, method)
    if n == 0:
        print(f"device {device[:2]}: PU - PC does not change sign on the "
              "device-BS line (no switching point)")
    else:
        print(f"device {device[:2]}: switching point at L_2D = {l2d:.2f} m from the "
              f"device = {frac:.4f} of L_BD ({n} sign change(s) on the scan)")
    return 0
