"""Optimisers for the networks of :mod:`u2dmarkov.learn.networks`: Adam and SGD, each one
fused pass compiled with numba, over 1-D (one parameter vector) or 2-D (independent rows)
arrays.

Reading order: :class:`DivergenceError`, the compiled kernels, the shared base, :class:`Adam`,
:class:`SGD`, :func:`make_optimizer`.

Decisions:

* **Fused optimiser kernels.**  Adam and SGD update every parameter in one pass compiled
  with numba (instead of a dozen NumPy passes); the same pass flushes small moments and
  checks that gradients and new parameters are finite.
* **The same bits on every machine.**  The kernels are compiled without fast-math: no
  fused multiply-add (which a CPU with FMA would use and one without would not) and no
  reordering; the finiteness checks are integer flags, which vectorise without any
  reassociation of floats.  The bias corrections ``beta ** t`` are products in a fixed
  order (:func:`u2dmarkov.util.portable.int_power`), not ``pow`` (docs/decisions.md, D37).
* **Subnormals.**  When ReLU units die their gradients are exactly zero and Adam's moments
  decay geometrically (``m`` by ``beta1`` per step) into subnormal floats, which makes every
  pass over them tens of times slower.  The optimisers set moments with ``|x| <
  flush_threshold`` (default 1e-30) to zero in every step (it costs nothing inside the fused
  pass), so no subnormal ever appears through decay; values below 1e-30 contribute less
  than ``lr * 1e-22`` to a step, so the trajectory is unchanged for practical purposes.
* **Divergence.**  A non-finite gradient or parameter stops the optimiser step with
  :class:`DivergenceError` (a :class:`FloatingPointError`); checkpoints holding non-finite
  arrays are refused on load.  After the error the optimised arrays hold the failed step:
  continue from an earlier checkpoint, with a smaller learning rate.
* **Learning rates** are bounded, ``0 < lr <= 1`` (:data:`u2dmarkov.util.checks.LR_MAX`
  says why), so an absurd value is refused before any work.
"""
from __future__ import annotations

from abc import ABC, abstractmethod

import numba
import numpy as np

from ..util.checks import LR_MAX, as_choice, as_lr, as_real
from ..util.portable import int_power
from .networks import FLOAT_DTYPES

__all__ = ["DivergenceError", "OPTIMIZERS", "Adam", "SGD", "make_optimizer",
           "as_flush_threshold"]

#: The optimisers :func:`make_optimizer` makes (a configuration's ``optimizer`` field).
OPTIMIZERS = ("adam", "sgd")
_ALL = slice(None)
#: Options of the fused kernels: cached, IEEE division, no fast-math (module docstring).
_JIT = dict(cache=True, nogil=True, error_model="numpy")


class DivergenceError(FloatingPointError):
    """Training produced a non-finite loss, gradient or parameter (NaN or infinity).

    Raised by the optimisers and the deep learners instead of carrying on with NaN weights.
    It is a :class:`FloatingPointError`, hence an :class:`ArithmeticError`.
    """


@numba.njit(**_JIT)
def _adam_kernel(p, g, m, v, b1, c1, b2, c2, step, eps_hat, thr, zero, bad):   # pragma: no cover
    """Adam on rows ``r`` of the 2-D arrays: ``m = b1 m + c1 g``, ``v = b2 v + c2 g^2``,
    ``p -= step[r] m / (sqrt(v) + eps_hat[r])``; moments below ``thr`` flushed to 0;
    ``bad[r] = (gradient not finite, new parameter not finite)`` as 0/1."""
    for r in range(p.shape[0]):
        s = step[r]
        e = eps_hat[r]
        bg = 0
        bp = 0
        for i in range(p.shape[1]):
            gi = g[r, i]
            mi = b1 * m[r, i] + c1 * gi
            vi = b2 * v[r, i] + c2 * (gi * gi)
            pi = p[r, i] - s * (mi / (np.sqrt(vi) + e))
            m[r, i] = mi if abs(mi) >= thr else zero
            v[r, i] = vi if vi >= thr else zero
            p[r, i] = pi
            bg |= (gi - gi) != zero          # inf - inf and NaN - NaN are NaN
            bp |= (pi - pi) != zero
        bad[r, 0] = bg
        bad[r, 1] = bp


@numba.njit(**_JIT)
def _sgd_kernel(p, g, buf, mom, lr, thr, zero, bad):                 # pragma: no cover
    """SGD on rows ``r``: ``buf = mom buf + g`` (``buf`` unused if ``mom == 0``),
    ``p -= lr[r] buf``; ``bad`` as in :func:`_adam_kernel`."""
    for r in range(p.shape[0]):
        s = lr[r]
        bg = 0
        bp = 0
        for i in range(p.shape[1]):
            gi = g[r, i]
            if mom != zero:
                bi = mom * buf[r, i] + gi
                buf[r, i] = bi if abs(bi) >= thr else zero
                gi = bi
            pi = p[r, i] - s * gi
            p[r, i] = pi
            bg |= (g[r, i] - g[r, i]) != zero
            bp |= (pi - pi) != zero
        bad[r, 0] = bg
        bad[r, 1] = bp


def _check_params_array(params):
    if not isinstance(params, np.ndarray) or params.ndim not in (1, 2) or \
            params.dtype not in FLOAT_DTYPES or not params.flags.c_contiguous or \
            not params.flags.writeable or params.size == 0:
        raise TypeError("params must be a writeable, contiguous, non-empty 1-D or 2-D "
                        "float32/float64 ndarray (e.g. MLP.params or MLPStack.params), got "
                        + (f"{params.dtype} array of shape {params.shape}"
                           if isinstance(params, np.ndarray) else type(params).__name__))
    return params


def as_flush_threshold(threshold, dtype):
    """``threshold`` as an optimiser's ``flush_threshold`` for parameters of ``dtype``: 0
    (flushing off) or in ``(finfo(dtype).tiny, 1e-10]``; ``TypeError``/``ValueError``
    naming ``flush_threshold`` otherwise.

    Examples
    --------
    >>> as_flush_threshold(1e-30, np.float32)
    1e-30
    """
    tiny = float(np.finfo(dtype).tiny)
    t = as_real(threshold, "flush_threshold", 0.0, 1e-10)
    if 0.0 < t <= tiny:
        raise ValueError(f"flush_threshold must be 0 (off) or in ({tiny:g}, 1e-10], got {t!r}")
    return t


class _Optimizer(ABC):
    """What Adam and SGD share: rows, step counters, per-row learning rates, the
    divergence check."""

    def __init__(self, params, lr, flush_threshold):
        self.params = _check_params_array(params)
        self.lr = as_lr(lr, "lr")
        self.flush_threshold = as_flush_threshold(flush_threshold, params.dtype)
        self._rows2 = params.reshape(-1, params.shape[-1])   # (rows, n) view
        self._t = np.zeros(self._rows2.shape[0], np.int64)
        self._bad = np.zeros((self._rows2.shape[0], 2), np.int8)
        self._scalar = params.dtype.type

    @property
    def t(self):
        """Steps taken: an ``int`` for 1-D parameters, one count per row for 2-D."""
        return int(self._t[0]) if self.params.ndim == 1 else self._t

    @t.setter
    def t(self, value):
        self._t[...] = value

    def _prepare(self, grad, lr, rows):
        g = _check_grad(grad, self.params).reshape(self._rows2.shape)
        if rows is None:
            rows = _ALL
        elif not isinstance(rows, slice) or self.params.ndim != 2:
            raise TypeError(f"rows must be a slice of the rows of 2-D parameters, got {rows!r}")
        n_rows = self._t[rows].size
        lr = np.broadcast_to(np.asarray(self.lr if lr is None else lr, dtype=float),
                             (n_rows,)) if np.ndim(lr) == 0 else np.asarray(lr, dtype=float)
        if lr.shape != (n_rows,):
            raise ValueError(f"lr must be a scalar or one value per row ({n_rows}), got "
                             f"shape {lr.shape}")
        ok = (lr >= 0.0) & (lr <= LR_MAX)            # per step 0 is allowed (decayed away)
        if not ok.all():
            k = int(np.flatnonzero(~ok)[0])
            raise ValueError(f"lr{'' if lr.size == 1 else f'[{k}]'} must be in [0, {LR_MAX:g}] "
                             f"for a step, got {lr[k]!r}")
        self._t[rows] += 1
        return g, lr, rows

    def _check_finite(self, rows, bad):
        if not bad.any():
            return
        first = np.flatnonzero(bad.any(axis=1))
        rows_idx = np.arange(self._t.size)[rows][first].tolist()
        what = "gradient" if bad[first[0], 0] else "new parameters"
        where = f" in row(s) {rows_idx}" if self.params.ndim == 2 else ""
        raise DivergenceError(f"{type(self).__name__} step {int(self._t[rows][first[0]])}: "
                              f"non-finite {what}{where} (NaN or inf); the parameters now "
                              f"hold the failed step")

    @abstractmethod
    def state_arrays(self) -> dict:
        """The optimiser's arrays for a checkpoint."""


class Adam(_Optimizer):
    """Adam (Kingma & Ba), in place, with PyTorch's epsilon convention.

    ``m = b1 m + (1-b1) g``, ``v = b2 v + (1-b2) g**2``, then
    ``p -= lr * m_hat / (sqrt(v_hat) + eps)`` with ``m_hat = m / (1 - b1**t)``,
    ``v_hat = v / (1 - b2**t)``.  It is evaluated as
    ``p -= (lr sqrt(c2) / c1) * m / (sqrt(v) + eps sqrt(c2))`` (``c1, c2`` the bias
    corrections), the same number in one fused pass.  Moments with ``|x| <
    flush_threshold`` are set to 0 in every step (module docstring: subnormals).  A
    non-finite gradient or new parameter raises :class:`DivergenceError`.

    Parameters
    ----------
    params : ndarray
        Float array updated in place: 1-D (e.g. :attr:`MLP.params`) or 2-D, whose rows are
        independent parameter vectors with their own step counts (e.g.
        :attr:`MLPStack.params`, one row per network).
    lr : float
        Default learning rate, in ``(0, 1]`` (a per-step ``lr`` may be passed to
        :meth:`step`).
    betas : (float, float)
        ``(beta1, beta2)`` in [0, 1).
    eps : float
        > 0, added to ``sqrt(v_hat)``.
    flush_threshold : float
        0 disables flushing; otherwise in ``(finfo.tiny, 1e-10]``.

    Examples
    --------
    >>> import numpy as np
    >>> from u2dmarkov.learn.optim import Adam
    >>> p = np.array([1.0, -2.0], np.float32)
    >>> opt = Adam(p, lr=0.1)
    >>> opt.step(np.array([0.5, -3.0], np.float32))   # first step moves each entry by ~lr
    >>> p.round(6).tolist()
    [0.9, -1.9]
    >>> opt.t
    1
    """

    def __init__(self, params, lr=1e-3, betas=(0.9, 0.999), eps=1e-8, flush_threshold=1e-30):
        super().__init__(params, lr, flush_threshold)
        if not isinstance(betas, (tuple, list)) or len(betas) != 2:
            raise ValueError(f"betas must be a pair (beta1, beta2), got {betas!r}")
        self.beta1 = as_real(betas[0], "betas[0]", 0.0, 1.0, hi_open=True)
        self.beta2 = as_real(betas[1], "betas[1]", 0.0, 1.0, hi_open=True)
        self.eps = as_real(eps, "eps", 0.0, lo_open=True)
        self.m = np.zeros_like(params)
        self.v = np.zeros_like(params)
        self._m2, self._v2 = (a.reshape(self._rows2.shape) for a in (self.m, self.v))

    def step(self, grad, lr=None, rows=None) -> None:
        """One update with gradient ``grad`` (shape and dtype of the parameters).

        ``lr``: a scalar or one value per updated row; ``rows``: a slice of the rows of 2-D
        parameters to update (the others, their moments and step counts are untouched).
        """
        g, lr, rows = self._prepare(grad, lr, rows)
        t = self._t[rows]
        c1 = 1.0 - int_power(self.beta1, t)
        sqrt_c2 = np.sqrt(1.0 - int_power(self.beta2, t))
        f = self._scalar
        bad = self._bad[rows]
        _adam_kernel(self._rows2[rows], g[rows], self._m2[rows], self._v2[rows],
                     f(self.beta1), f(1.0 - self.beta1),
                     f(self.beta2), f(1.0 - self.beta2), (lr * sqrt_c2 / c1).astype(f),
                     (self.eps * sqrt_c2).astype(f), f(self.flush_threshold), f(0.0), bad)
        self._check_finite(rows, bad)

    def flush(self) -> None:
        """Set moments with ``|x| < flush_threshold`` to 0 now (every step does it too)."""
        for arr in (self.m, self.v):
            arr[np.abs(arr) < self.flush_threshold] = 0.0

    def state_arrays(self) -> dict:
        """The optimiser's arrays (``m``, ``v``) for a checkpoint."""
        return {"m": self.m, "v": self.v}


class SGD(_Optimizer):
    """Stochastic gradient descent with optional (heavy-ball) momentum, in place.

    ``buf = momentum * buf + g``; ``p -= lr * buf`` (``buf = g`` when ``momentum = 0``).
    The momentum buffer is flushed like Adam's moments; parameters as in :class:`Adam`.

    Examples
    --------
    >>> import numpy as np
    >>> from u2dmarkov.learn.optim import SGD
    >>> p = np.array([1.0, 2.0], np.float32)
    >>> SGD(p, lr=0.5).step(np.array([1.0, -1.0], np.float32))
    >>> p
    array([0.5, 2.5], dtype=float32)
    """

    def __init__(self, params, lr=1e-3, momentum=0.0, flush_threshold=1e-30):
        super().__init__(params, lr, flush_threshold)
        self.momentum = as_real(momentum, "momentum", 0.0, 1.0, hi_open=True)
        self.buf = np.zeros_like(params)

    def step(self, grad, lr=None, rows=None) -> None:
        """One update with gradient ``grad`` (``lr``, ``rows`` as in :meth:`Adam.step`)."""
        g, lr, rows = self._prepare(grad, lr, rows)
        f = self._scalar
        bad = self._bad[rows]
        _sgd_kernel(self._rows2[rows], g[rows], self.buf.reshape(self._rows2.shape)[rows],
                    f(self.momentum), lr.astype(f), f(self.flush_threshold), f(0.0), bad)
        self._check_finite(rows, bad)

    def flush(self) -> None:
        """Set momentum entries with ``|x| < flush_threshold`` to 0 now."""
        self.buf[np.abs(self.buf) < self.flush_threshold] = 0.0

    def state_arrays(self) -> dict:
        """The optimiser's arrays (``buf``) for a checkpoint."""
        return {"buf": self.buf}


def _check_grad(grad, params):
    if not isinstance(grad, np.ndarray) or grad.shape != params.shape or grad.dtype != params.dtype:
        raise TypeError(f"grad must be an ndarray of shape {params.shape} and dtype "
                        f"{params.dtype}, got "
                        + (f"{grad.dtype} {grad.shape}" if isinstance(grad, np.ndarray)
                           else type(grad).__name__))
    return np.ascontiguousarray(grad)


def make_optimizer(kind, params, lr, *, betas=(0.9, 0.999), eps=1e-8, momentum=0.0,
                   flush_threshold=1e-30):
    """``Adam(params, lr, betas, eps, flush_threshold)`` for ``kind="adam"``, else
    ``SGD(params, lr, momentum, flush_threshold)``."""
    if as_choice(kind, "optimizer", OPTIMIZERS) == "adam":
        return Adam(params, lr, betas, eps, flush_threshold)
    return SGD(params, lr, momentum, flush_threshold)

