"""Pure verdict logic: monotonicity, transition widths, sign-change roots, minimisers.

Every function here takes sampled curves (or an elementwise callable and a grid) and
returns numbers; none knows about the wireless model, so each is tested on constructed
curves whose answer is known (``tests/test_claims.py``).  Curves are sampled on the last
axis; leading axes are independent lines (a sweep), processed in one vectorised pass.

Root finding and minimisation refine a bracket found on a dense grid with SciPy's
elementwise bracketing solvers (:func:`scipy.optimize.elementwise.find_root`, Chandrupatla's
method: the guarantees of ``brentq`` -- convergence to a root inside any valid sign-change
bracket of a continuous function -- vectorised over many brackets at once; and
:func:`scipy.optimize.elementwise.find_minimum` on a three-point bracket), so a sweep of
thousands of lines costs a handful of vectorised model evaluations rather than thousands
of scalar ones.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import elementwise

__all__ = ["DIRECTIONS", "ROOT_XTOL", "max_violation", "is_monotone", "transition_width",
           "max_abs_slope", "sign_change_brackets", "sign_change_roots", "Roots",
           "minimiser", "Minimum"]

DIRECTIONS = ("increasing", "decreasing")

#: Absolute tolerance on a refined root or minimiser, in the grid's unit (metres in the
#: analyses): 1 mm, five orders below the 25 m lattice pitch that a UAV can resolve, and
#: reached in a few Chandrupatla steps from a grid-spacing bracket.
ROOT_XTOL = 1e-3


def _curve(y, name="y", min_len=2):
    y = np.asarray(y, dtype=float)
    if y.ndim < 1 or y.shape[-1] < min_len:
        raise ValueError(f"{name} must have at least {min_len} samples on its last axis, "
                         f"got shape {y.shape}")
    if not np.all(np.isfinite(y)):
        raise ValueError(f"{name} must be finite, got non-finite values")
    return y


def _direction(direction):
    if direction not in DIRECTIONS:
        raise ValueError(f"direction must be one of {DIRECTIONS}, got {direction!r}")
    return 1.0 if direction == "increasing" else -1.0


def max_violation(y, direction):
    """Largest single step of ``y`` against ``direction`` (0 if it never goes back).

    .. math:: v = \\max\\bigl(0, \\max_i\\, -s\\,(y_{i+1} - y_i)\\bigr), \\quad
              s = +1 \\text{ (increasing)}, -1 \\text{ (decreasing)}

    Parameters
    ----------
    y : array_like, shape (..., n)
        Sampled curve(s), n >= 2, finite.
    direction : {"increasing", "decreasing"}

    Returns
    -------
    v : ndarray or float, shape (...)
        In the unit of ``y``, >= 0.

    Examples
    --------
    >>> float(max_violation([0, 1, 0.5, 2], "increasing"))
    0.5
    """
    s = _direction(direction)
    y = _curve(y)
    v = np.maximum(0.0, np.max(-s * np.diff(y, axis=-1), axis=-1))
    return v if v.ndim else float(v)


def is_monotone(y, direction, tol=0.0):
    """Whether ``y`` is monotone in ``direction`` up to steps back of at most ``tol``.

    ``tol = 0`` is the strict (non-strict-inequality) test: ``y`` never moves against
    ``direction``; flat stretches are allowed.

    Parameters
    ----------
    y : array_like, shape (..., n)
    direction : {"increasing", "decreasing"}
    tol : float
        Largest step back tolerated, >= 0, in the unit of ``y``.

    Returns
    -------
    ok : bool or ndarray of bool, shape (...)

    Examples
    --------
    >>> is_monotone([3, 2, 2, 1], "decreasing"), is_monotone([0, 1, 0.9], "increasing")
    (True, False)
    >>> is_monotone([0, 1, 0.9], "increasing", tol=0.2)
    True
    """
    if not (np.isscalar(tol) and np.isfinite(tol) and tol >= 0):
        raise ValueError(f"tol must be a finite number >= 0, got {tol!r}")
    ok = np.asarray(max_violation(y, direction)) <= tol
    return ok if ok.ndim else bool(ok)


def transition_width(x, y, lo=0.1, hi=0.9):
    """Width in ``x`` of the ``lo``-to-``hi`` part of a curve's change between its ends.

    The levels are fractions of the change from the first to the last sample,
    ``y_q = y_0 + q (y_{n-1} - y_0)``; ``x_q`` is where the curve first reaches ``y_q``
    (linear interpolation between samples; it exists by the intermediate value theorem,
    whatever the curve does in between).  A curve whose ends are equal makes no
    transition: its width is ``inf``.

    .. math:: w = |x_{hi} - x_{lo}|

    Parameters
    ----------
    x : array_like, shape (..., n)
        Strictly increasing abscissae (broadcast with ``y``).
    y : array_like, shape (..., n)
    lo, hi : float
        Fractions with ``0 <= lo < hi <= 1``.

    Returns
    -------
    w : ndarray or float, shape (...)
        In the unit of ``x``.

    Examples
    --------
    >>> x = np.linspace(0, 1, 101)
    >>> round(float(transition_width(x, x)), 6)         # a straight line: 0.9 - 0.1
    0.8
    >>> float(transition_width(x, np.ones_like(x)))
    inf
    """
    if not (0.0 <= lo < hi <= 1.0):
        raise ValueError(f"need 0 <= lo < hi <= 1, got lo={lo!r}, hi={hi!r}")
    y = _curve(y)
    x = _curve(x, "x")
    x, y = np.broadcast_arrays(x, y)
    if np.any(np.diff(x, axis=-1) <= 0):
        raise ValueError("x must be strictly increasing along its last axis")
    y0, y1 = y[..., :1], y[..., -1:]
    span = y1 - y0
    with np.errstate(divide="ignore", invalid="ignore"):
        u = np.where(span != 0, (y - y0) / span, 0.0)   # 0 at the start, 1 at the end
    w = np.abs(_first_reach(x, u, hi) - _first_reach(x, u, lo))
    w = np.where(span[..., 0] != 0, w, np.inf)
    return w if w.ndim else float(w)


def _first_reach(x, u, q):
    """First ``x`` where ``u`` (starting at 0, ending at 1) reaches ``q``, interpolated."""
    reached = u >= q
    j = np.argmax(reached, axis=-1)                  # first sample at or past the level
    jm = np.maximum(j - 1, 0)
    take = lambda a, k: np.take_along_axis(a, k[..., None], axis=-1)[..., 0]  # noqa: E731
    u0, u1, x0, x1 = take(u, jm), take(u, j), take(x, jm), take(x, j)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(u1 > u0, (q - u0) / (u1 - u0), 1.0)
    return np.where(j == 0, take(x, j), x0 + np.clip(t, 0.0, 1.0) * (x1 - x0))


def max_abs_slope(x, y):
    """Largest ``|dy/dx|`` between consecutive samples (finite differences).

    Examples
    --------
    >>> float(max_abs_slope([0, 1, 2, 4], [0, 1, 1, 5]))
    2.0
    """
    y = _curve(y)
    x = _curve(x, "x")
    x, y = np.broadcast_arrays(x, y)
    if np.any(np.diff(x, axis=-1) <= 0):
        raise ValueError("x must be strictly increasing along its last axis")
    s = np.max(np.abs(np.diff(y, axis=-1) / np.diff(x, axis=-1)), axis=-1)
    return s if s.ndim else float(s)


def sign_change_brackets(y, atol=0.0):
    """Indices ``(line, i, j)`` of the sign changes of sampled curves.

    A sample with ``|y| <= atol`` has no sign (a tie, not a crossing).  Between two
    consecutive *signed* samples ``i < j`` (ties between them skipped) of opposite sign
    the curve changes sign, so a continuous curve has a root in ``(x_i, x_j)``.  A curve
    that touches zero and turns back has no sign change.

    Parameters
    ----------
    y : array_like, shape (..., n)
    atol : float
        Tie tolerance, >= 0.

    Returns
    -------
    line : ndarray of int, shape (m,)
        Flat index of the line (into ``y.shape[:-1]``, C order) of each sign change.
    i, j : ndarray of int, shape (m,)
        Sample indices bracketing it.
    up : ndarray of bool, shape (m,)
        True where the curve goes from negative to positive.

    Examples
    --------
    >>> line, i, j, up = sign_change_brackets([1, 0, -1, -2, 3])
    >>> i.tolist(), j.tolist(), up.tolist()
    ([0, 3], [2, 4], [False, True])
    """
    if not (np.isscalar(atol) and np.isfinite(atol) and atol >= 0):
        raise ValueError(f"atol must be a finite number >= 0, got {atol!r}")
    y = _curve(y)
    flat = y.reshape(-1, y.shape[-1])
    sgn = np.where(flat > atol, 1, np.where(flat < -atol, -1, 0))
    line, idx = np.nonzero(sgn)                      # signed samples, row-major order
    same_line = line[1:] == line[:-1]
    change = same_line & (sgn[line[1:], idx[1:]] != sgn[line[:-1], idx[:-1]])
    k = np.nonzero(change)[0]
    return line[k], idx[k], idx[k + 1], sgn[line[k + 1], idx[k + 1]] > 0


@dataclass(frozen=True)
class Roots:
    """Sign-change roots of a batch of lines (flat arrays, one entry per root)."""

    x: np.ndarray      #: root location, in the grid's unit
    line: np.ndarray   #: flat index of its line
    up: np.ndarray     #: True where the function goes from negative to positive
    count: np.ndarray  #: number of roots per line, shape ``grid.shape[:-1]``


def _line_args(args, batch_shape, line):
    out = []
    for a in args:
        a = np.broadcast_to(np.asarray(a, dtype=float), batch_shape).reshape(-1)
        out.append(a[line])
    return tuple(out)


def _grid(grid):
    grid = _curve(grid, "grid")
    if np.any(np.diff(grid, axis=-1) <= 0):
        raise ValueError("grid must be strictly increasing along its last axis")
    return grid


def _eval_on_grid(f, grid, args, values):
    if values is not None:
        values = np.broadcast_to(_curve(values, "values"), grid.shape)
        return values
    a = tuple(np.asarray(v, dtype=float)[..., None] for v in args)
    return _curve(np.broadcast_to(f(grid, *a), grid.shape), "f(grid)")


def sign_change_roots(f, grid, args=(), atol=0.0, values=None, xtol=ROOT_XTOL):
    """Every sign change of a continuous ``f`` on ``grid``, refined to a root.

    ``f`` is sampled on ``grid`` (or ``values`` are used), sign changes are bracketed by
    :func:`sign_change_brackets`, and each bracket is refined on ``f`` itself (not on the
    samples) by :func:`scipy.optimize.elementwise.find_root`.  Roots are sign changes,
    not stationary points (docs/errata.md, erratum 2).

    Parameters
    ----------
    f : callable
        Elementwise ``f(x, *args) -> array``.
    grid : array_like, shape (..., n)
        Strictly increasing along the last axis; leading axes are independent lines.
    args : tuple of array_like
        Per-line parameters of ``f``, each broadcastable to ``grid.shape[:-1]``.
    atol : float
        Tie tolerance of the bracketing (see :func:`sign_change_brackets`).
    values : array_like, optional
        ``f`` already sampled on ``grid`` (saves one evaluation).
    xtol : float
        Absolute tolerance on each root.

    Returns
    -------
    Roots

    Examples
    --------
    >>> r = sign_change_roots(lambda x: (x - 1) * (x - 2), np.linspace(0, 3, 7))
    >>> np.round(r.x, 6).tolist(), r.up.tolist(), int(r.count)
    ([1.0, 2.0], [False, True], 2)
    """
    grid = _grid(grid)
    batch = grid.shape[:-1]
    y = _eval_on_grid(f, grid, args, values)
    line, i, j, up = sign_change_brackets(y, atol)
    flat_grid = grid.reshape(-1, grid.shape[-1])
    xl, xr = flat_grid[line, i], flat_grid[line, j]
    if line.size:
        res = elementwise.find_root(f, (xl, xr), args=_line_args(args, batch, line),
                                    tolerances=dict(xatol=xtol, xrtol=0.0))
        if not np.all(res.success):
            raise RuntimeError("find_root failed on a valid bracket (f not continuous?)")
        x = np.asarray(res.x, dtype=float)
    else:
        x = np.zeros(0)
    count = np.bincount(line, minlength=int(np.prod(batch))).reshape(batch)
    return Roots(x=x, line=line, up=up, count=count if count.ndim else int(count))


@dataclass(frozen=True)
class Minimum:
    """Global minimiser on the grid of each line, refined locally."""

    x: np.ndarray         #: minimiser, shape ``grid.shape[:-1]``
    value: np.ndarray     #: ``f`` there
    interior: np.ndarray  #: False where the smallest sample is an end of the grid


def minimiser(f, grid, args=(), values=None, xtol=ROOT_XTOL):
    """Minimiser of ``f`` on each line: smallest sample, refined in its neighbours' bracket.

    The smallest sample ``i`` (first one on ties) of each line gives the three-point
    bracket ``(x_{i-1}, x_i, x_{i+1})``, refined by
    :func:`scipy.optimize.elementwise.find_minimum` when it is a valid bracket (one of
    its inequalities strict).  Where the smallest sample is an end of the grid the
    minimum is at that end (``interior=False``); where the bracket is flat the sample
    is kept.  Resolution: a minimum narrower than the grid spacing may be missed.

    Parameters
    ----------
    f, grid, args, values, xtol
        As in :func:`sign_change_roots`.

    Returns
    -------
    Minimum

    Examples
    --------
    >>> m = minimiser(lambda x: (x - 0.3) ** 2, np.linspace(0, 1, 11))
    >>> round(float(m.x), 6), bool(m.interior)
    (0.3, True)
    """
    grid = _grid(grid)
    batch = grid.shape[:-1]
    y = _eval_on_grid(f, grid, args, values)
    n = grid.shape[-1]
    g = grid.reshape(-1, n)
    v = y.reshape(-1, n)
    i = np.argmin(v, axis=-1)
    rows = np.arange(g.shape[0])
    x, val = g[rows, i].copy(), v[rows, i].copy()
    interior = (i > 0) & (i < n - 1)
    il, ir = np.maximum(i - 1, 0), np.minimum(i + 1, n - 1)
    valid = interior & ((v[rows, il] > val) | (v[rows, ir] > val))
    k = np.nonzero(valid)[0]
    if k.size:
        res = elementwise.find_minimum(f, (g[k, il[k]], g[k, i[k]], g[k, ir[k]]),
                                       args=_line_args(args, batch, k),
                                       tolerances=dict(xatol=xtol, xrtol=0.0))
        better = np.asarray(res.f_x) <= val[k]
        x[k] = np.where(better, res.x, x[k])
        val[k] = np.where(better, res.f_x, val[k])
    shape = lambda a: a.reshape(batch) if batch else a[0].item()  # noqa: E731
    return Minimum(x=shape(x), value=shape(val), interior=shape(interior))
