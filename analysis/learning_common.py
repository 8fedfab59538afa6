"""What the learning experiments (Figs. 6-8, Propositions 3-4) share: the quick-mode
settings, the one call that trains a learner for a figure (:func:`run`) and the geometric
tests of Propositions 3 and 4.  The learner protocol (:func:`u2dmarkov.learn.training.train`), the
total utility and the best-response fraction live in :mod:`u2dmarkov.learn.training`
(re-exported here).

Definitions (the first three from :mod:`u2dmarkov.learn.training`):

* **Total utility** of a policy: the sum over UAVs of the discounted return
  ``sum_{c<C} rho^c r_i^(c)`` of one greedy episode of ``C = env.max_cycles`` cycles from the
  start positions (:func:`u2dmarkov.game.policies.evaluate`).
* **Training curve**: the total discounted return of each *training* episode (with the
  learner's exploration: epsilon-greedy for DQN/IQL, sampled actions for PG).
* **Best-response fraction** of UAV ``i`` (:func:`best_response_fraction`): its utility under
  the learned joint policy divided by the exact optimum of its own ``C``-cycle problem with the
  other UAVs following the *learned* trajectories
  (``solve_uav(env, i, others=learned trajectory, horizon=C)``).  It is in [0, 1] by
  construction; for ``N = 1`` it is the fraction of the true optimum.
* **Prism test** (Proposition 3, :func:`prism_distance`): a point is inside the
  BS-device-target prism *up to one lattice step* if the horizontal distance from its
  projection to the closed triangle (BS, device, target) is at most ``Delta`` (the triangle
  may be degenerate: then it is the longest segment); the altitude band ``[h_min, h_max]``
  is the prism's height and every lattice point satisfies it.
* **Settling test** (Proposition 4, :func:`settling`): over the last ``L = SETTLE_CYCLES``
  positions of a trajectory the UAV visits at most ``M = SETTLE_MAX_POINTS`` distinct points,
  pairwise adjacent on the lattice (every coordinate differs by at most one ``Delta``):
  "fixed" if it visits one point, "to-and-fro" if 2..M, else "wanders".
* **Switching cycle** (Fig. 8, :func:`sign_changes`): a cycle ``c`` where ``PU - PC`` at the
  cycle-start position changes sign relative to cycle ``c - 1`` (differences within
  ``TIE_TOL`` carry no sign).

Quick mode (CI): ``QUICK_PARAMS`` shrinks the cell to ``QUICK_RADIUS = 100`` m (lattices of
~250 points instead of ~6300, so the move tables fill in about a second) and the episodes to
``QUICK_CYCLES = 10`` cycles; each analysis states its own quick settings.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from u2dmarkov import Params
from u2dmarkov.learn.training import (ALGOS, TrainResult, best_response_fraction, learner_config,
                                train, with_subchannels)

__all__ = ["ALGOS", "QUICK_RADIUS", "QUICK_CYCLES", "QUICK_PARAMS", "SETTLE_CYCLES",
           "SETTLE_MAX_POINTS", "TIE_TOL", "TrainResult", "train", "learner_config", "run",
           "with_subchannels", "best_response_fraction", "prism_distance", "in_prism",
           "settling", "sign_changes", "convergence_episode", "limit_cycle", "cached_evaluation",
           "as_stored", "interval_numbers"]

#: Quick-mode cell radius [m]: ~50 lattice points a layer, 5 layers.
QUICK_RADIUS = 100.0
#: Quick-mode episode length [cycles].
QUICK_CYCLES = 10
#: Table III with the quick cell.
QUICK_PARAMS = Params(cell_radius=QUICK_RADIUS)
#: Proposition 4 window ``L`` [cycles] and the largest number ``M`` of points it may visit:
#: 10 of the 30 cycles of Fig. 8 (a third of the episode, after the ~10 cycles it takes to
#: cross 250 m); M = 4 admits the paper's Fig. 4(c) pair and small loops, not a wander.
SETTLE_CYCLES = 10
SETTLE_MAX_POINTS = 4
#: ``|PU - PC| <= 1e-9`` is a tie (no preference): far below any visible difference and far
#: above the ~1e-15 rounding of the mode probabilities.
TIE_TOL = 1e-9
#: Convergence: the moving average stays within 5 % of its final value (a visible change
#: of a learning curve is larger; the curves' episode-to-episode noise is smaller).
CONVERGENCE_REL = 0.05


# --------------------------------------------------------------------------- training
def run(env, algo, episodes, seed, *, hidden=None, lr=None, eval_every=None) -> TrainResult:
    """Train ``algo`` for ``episodes`` episodes of ``env`` as the figures do: a budget of
    ``episodes * env.max_cycles`` environment steps, configured by
    :func:`u2dmarkov.learn.training.learner_config` (what ``u2dmarkov train --episodes`` runs),
    evaluated every ``eval_every`` episodes."""
    budget = episodes * env.max_cycles
    cfg = learner_config(algo, budget, hidden=hidden, lr=lr)
    return train(cfg, env, budget, seed,
                 eval_every=None if eval_every is None else eval_every * env.max_cycles)


def cached_evaluation(path, compute):
    """The greedy team trajectory ``(C + 1, N, 3)`` [m] and per-UAV utilities ``(N,)`` of
    one run, always as read from the table ``path``: if no earlier call stored it,
    ``compute()`` (returning a :class:`u2dmarkov.game.policies.Evaluation`) is stored there
    first, atomically (columns ``cycle, uav, x_m, y_m, z_m, utility``; ``repr`` precision),
    so an interrupted analysis resumes where it stopped.  The first run and a rerun from
    the cache get the same arrays, bit for bit and in the same memory layout, by
    construction (the file is read back by :func:`u2dmarkov.util.files.load_table`, exactly;
    docs/decisions.md D42).  The caller names ``path`` by everything that determines the
    run."""
    import pandas as pd

    from u2dmarkov.util.files import load_table, save_table

    path = Path(path)
    if not path.is_file():
        ev = compute()
        tr = np.asarray(ev.trajectory, dtype=float)
        c, n = tr.shape[:2]
        path.parent.mkdir(parents=True, exist_ok=True)
        flat = tr.reshape(-1, 3)
        save_table(pd.DataFrame({"cycle": np.repeat(np.arange(c), n),
                                 "uav": np.tile(np.arange(n), c), "x_m": flat[:, 0],
                                 "y_m": flat[:, 1], "z_m": flat[:, 2],
                                 "utility": np.tile(np.asarray(ev.utilities, float), c)}), path)
    t = load_table(path).sort_values(["cycle", "uav"])
    n = int(t.uav.max()) + 1
    tr = np.ascontiguousarray(t[["x_m", "y_m", "z_m"]].to_numpy(dtype=float)).reshape(-1, n, 3)
    return tr, np.ascontiguousarray(t[t.cycle == 0].utility.to_numpy(dtype=float))


def as_stored(df):
    """``df`` as :func:`u2dmarkov.util.files.load_table` reads it back from the CSV table
    :func:`u2dmarkov.util.files.save_table` writes: the same numbers, the types a stored
    table has.  An analysis computes its verdicts from this, as its ``from_stored`` does
    from the file, so the two are equal bit for bit by construction (D42)."""
    from u2dmarkov.util.files import parse_table

    return parse_table(df.to_csv(index=False))


def interval_numbers(diff, name) -> dict:
    """A REPORT row's numbers for a :class:`u2dmarkov.results.stats.Difference` (one
    reading): ``{name: estimate, name + " (95 % CI, runs)": diff.text(4)}``; for a
    :class:`~u2dmarkov.results.stats.Comparison` both readings, ``name + ", topologies
    random"`` and ``name + ", topologies fixed"``."""
    from u2dmarkov.results.stats import Comparison

    if isinstance(diff, Comparison):
        return {name: round(float(diff.fixed.estimate), 4),
                f"{name}, topologies random": diff.random.text(4),
                f"{name}, topologies fixed": diff.fixed.text(4)}
    return {name: round(float(diff.estimate), 4),
            f"{name} ({round(100 * diff.confidence)} % CI, runs)": diff.text(4)}


# --------------------------------------------------------------------------- geometry
def _segment_distance(p, a, b):
    """Horizontal distance of points ``p`` (..., 2) to the segment ``a``-``b``."""
    # written out, not as `@`: a matrix product may sum in another order for another memory
    # layout (a trajectory read from its cache is laid out differently from the computed
    # one), which moved a cached result by an ulp
    ab = b - a
    den = ab[0] * ab[0] + ab[1] * ab[1]
    rel = p - a
    dot = rel[..., 0] * ab[0] + rel[..., 1] * ab[1]
    t = np.zeros(p.shape[:-1]) if den == 0.0 else np.clip(dot / den, 0.0, 1.0)
    return np.hypot(*np.moveaxis(p - (a + t[..., None] * ab), -1, 0))


def prism_distance(points, device, target, bs=(0.0, 0.0)):
    """Horizontal distance [m] of ``points`` ``(..., 2 or 3)`` to the closed triangle with
    vertices ``bs``, ``device``, ``target`` (0 inside; a degenerate triangle is its longest
    segment).

    Examples
    --------
    >>> prism_distance([[1.0, 1.0, 100.0], [20.0, 0.0, 50.0]], [10.0, 0.0], [0.0, 10.0])
    array([ 0., 10.])
    """
    p = np.asarray(points, dtype=float)[..., :2]
    a, b, c = (np.asarray(v, dtype=float)[:2] for v in (bs, device, target))
    d = np.minimum(np.minimum(_segment_distance(p, a, b), _segment_distance(p, b, c)),
                   _segment_distance(p, c, a))

    def cross(u, v, q):
        return (v[0] - u[0]) * (q[..., 1] - u[1]) - (v[1] - u[1]) * (q[..., 0] - u[0])
    s1, s2, s3 = cross(a, b, p), cross(b, c, p), cross(c, a, p)
    area = cross(a, b, c[None])[0]
    inside = ((s1 >= 0) & (s2 >= 0) & (s3 >= 0)) | ((s1 <= 0) & (s2 <= 0) & (s3 <= 0))
    return np.where(inside & (area != 0.0), 0.0, d)


def in_prism(points, device, target, tol, bs=(0.0, 0.0)):
    """Whether each point is within ``tol`` [m] (horizontally) of the BS-device-target
    triangle (Proposition 3 up to ``tol``; the altitude band holds on the lattice)."""
    return prism_distance(points, device, target, bs) <= tol


def settling(trajectory, delta, window=SETTLE_CYCLES, max_points=SETTLE_MAX_POINTS):
    """Classify the tail of a trajectory ``(C + 1, 3)`` [m] (Proposition 4).

    Returns ``"fixed"`` (the last ``window`` positions are one point), ``"to-and-fro"`` (2 to
    ``max_points`` distinct points, every pair within one lattice step ``delta`` in each
    coordinate) or ``"wanders"``.

    Examples
    --------
    >>> settling([[0, 0, 0], [25, 0, 0], [0, 0, 0], [25, 0, 0]], 25.0, window=3)
    'to-and-fro'
    >>> settling([[0, 0, 0], [25, 0, 0], [50, 0, 0]], 25.0, window=3)
    'wanders'
    """
    tr = np.asarray(trajectory, dtype=float)
    if tr.ndim != 2 or tr.shape[1] != 3 or len(tr) < window:
        raise ValueError(f"trajectory must have shape (>= {window}, 3), got {tr.shape}")
    k = np.rint(tr[-window:] / delta).astype(np.int64)
    pts = np.unique(k, axis=0)
    if len(pts) == 1:
        return "fixed"
    adjacent = np.abs(pts[:, None, :] - pts[None, :, :]).max() <= 1
    return "to-and-fro" if adjacent and len(pts) <= max_points else "wanders"


def limit_cycle(next_index, policy, start):
    """The cycle a stationary deterministic policy ends in: lattice indices of the periodic
    part of ``start -> next_index[start, policy[start]] -> ...`` (a finite functional graph
    always ends in one)."""
    seen, path, k = {}, [], int(start)
    while k not in seen:
        seen[k] = len(path)
        path.append(k)
        k = int(next_index[k, policy[k]])
    return np.array(path[seen[k]:])


def sign_changes(diff, tol=TIE_TOL):
    """Indices ``c`` where ``diff[c]`` has the opposite sign of the last signed entry before
    it (entries with ``|diff| <= tol`` are ties and carry no sign).

    Examples
    --------
    >>> sign_changes([0.3, 0.1, 0.0, -0.2, -0.1, 0.4])
    [3, 5]
    """
    d = np.asarray(diff, dtype=float)
    out, last = [], 0
    for c, x in enumerate(d):
        s = 0 if abs(x) <= tol else (1 if x > 0 else -1)
        if s != 0:
            if last != 0 and s != last:
                out.append(c)
            last = s
    return out


def convergence_episode(curve, window=None, rel=CONVERGENCE_REL):
    """First episode after which the moving average (``window``, default 10 % of the
    episodes, at least 1) stays within ``rel`` of its final value."""
    y = np.asarray(curve, dtype=float)
    w = window or max(1, len(y) // 10)
    ma = np.convolve(y, np.ones(w) / w, mode="valid")
    final = ma[-1]
    bad = np.abs(ma - final) > rel * abs(final)
    idx = np.flatnonzero(bad)
    return int((idx[-1] + 1 if idx.size else 0) + w)
