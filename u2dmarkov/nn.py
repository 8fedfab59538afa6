"""Small float32 neural-network layer in NumPy: MLP, Adam/SGD, losses, schedules.

What :mod:`u2dmarkov.dqn` (and the policy-gradient baseline) train with; see that module's
docstring for the decisions (subnormal flushing, speed).  Reading order: validation
helpers, :class:`MLP`, :class:`Adam`, :class:`SGD`, losses, schedules.
"""
from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
import os

import numpy as np

from .checkpoint import CHECKPOINT_VERSION, Reader, atomic_savez, read_npz

__all__ = ["MLP", "Adam", "SGD", "mse_loss", "huber_loss", "LinearSchedule",
           "ExponentialSchedule"]

_FLOAT_DTYPES = (np.dtype(np.float32), np.dtype(np.float64))
_FMT_MLP = "u2dmarkov.dqn.MLP"   # the format name predates the split; kept for old files
_MAX_FLUSH_PERIOD = 64


# ---------------------------------------------------------------------------------------
# small validation helpers (ValueError naming the argument, the value and what is allowed)
# ---------------------------------------------------------------------------------------
def _check_int(name, value, lo, hi=None):
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ValueError(f"{name} must be an integer >= {lo}, got {value!r}")
    if value < lo or (hi is not None and value > hi):
        rng = f">= {lo}" if hi is None else f"in [{lo}, {hi}]"
        raise ValueError(f"{name} must be an integer {rng}, got {value!r}")
    return int(value)


def _check_real(name, value, lo=-math.inf, hi=math.inf, lo_open=False, hi_open=False):
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite real number, got {value!r}")
    bad_lo = value <= lo if lo_open else value < lo
    bad_hi = value >= hi if hi_open else value > hi
    if bad_lo or bad_hi:
        interval = f"{'(' if lo_open else '['}{lo}, {hi}{')' if hi_open else ']'}"
        raise ValueError(f"{name} must be in {interval}, got {value!r}")
    return float(value)


def _check_choice(name, value, allowed):
    if value not in allowed:
        raise ValueError(f"{name} must be one of {allowed}, got {value!r}")
    return value


def _check_rng(rng, name="rng"):
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"{name} must be a numpy.random.Generator "
                         f"(e.g. np.random.default_rng(0)), got {type(rng).__name__}")
    return rng


def _as_mask(mask, n_actions, name="mask"):
    """A bool vector of length ``n_actions`` with at least one True (0/1 ints accepted)."""
    arr = np.asarray(mask)
    if arr.dtype != np.bool_:
        if arr.dtype.kind not in "iu" or not np.isin(arr, (0, 1)).all():
            raise ValueError(f"{name} must be boolean (available actions), got dtype "
                             f"{arr.dtype} with values {np.unique(arr)[:5]!r}")
        arr = arr.astype(bool)
    if arr.shape != (n_actions,):
        raise ValueError(f"{name} must have shape ({n_actions},), got {arr.shape}")
    if not arr.any():
        raise ValueError(f"{name} has no available action (all False); "
                         f"at least one action must be allowed")
    return arr


def _as_obs(obs, obs_dim, name="obs"):
    arr = np.asarray(obs, dtype=np.float64)
    if arr.shape != (obs_dim,):
        raise ValueError(f"{name} must be a vector of shape ({obs_dim},), got {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} must be finite, got {arr!r}")
    return arr


# =======================================================================================
# Network
# =======================================================================================
class _Workspace:
    """Preallocated activations and backward buffers for one batch size."""

    def __init__(self, sizes, batch, dtype):
        self.x = None                                       # input of the last forward
        self.acts = [np.empty((batch, s), dtype) for s in sizes[1:]]
        self.deltas = [np.empty((batch, s), dtype) for s in sizes[1:-1]]
        self.relu_mask = [np.empty((batch, s), dtype) for s in sizes[1:-1]]


class MLP:
    """Multilayer perceptron: ReLU hidden layers, linear output, float32 by default.

    All weights and biases live in one flat array :attr:`params` (and the gradients in
    :attr:`grad`), with per-layer views :attr:`weights` (shape ``(in, out)``) and
    :attr:`biases`, so an optimiser updates the whole net in a few vectorised passes.
    Hidden layers use He-uniform initialisation ``U(+-sqrt(6 / fan_in))``, the linear
    output layer Glorot-uniform ``U(+-sqrt(6 / (fan_in + fan_out)))``; biases start at 0.

    Parameters
    ----------
    sizes : tuple of int
        ``(input, *hidden, output)``, at least two entries, each >= 1; e.g.
        ``(obs_dim, *HIDDEN_PRESETS[3], 27)``.
    rng : numpy.random.Generator
        Source of the initial weights (required; no global randomness).
    dtype : {numpy.float32, numpy.float64}, optional
        float32 for learning; float64 only for numerical checks.

    Examples
    --------
    >>> import numpy as np
    >>> from u2dmarkov.dqn import MLP
    >>> net = MLP((4, 8, 3), np.random.default_rng(0))
    >>> net.n_params, net.params.dtype
    (67, dtype('float32'))
    >>> q = net.forward(np.ones((5, 4)))
    >>> q.shape
    (5, 3)
    >>> grad = net.backward(np.ones((5, 3), np.float32))   # d(sum q) / d(params)
    >>> grad.shape, bool(np.allclose(net.grad_biases[-1], 5.0))
    ((67,), True)
    """

    def __init__(self, sizes, rng, *, dtype=np.float32):
        _check_rng(rng)
        self._allocate(_as_sizes(sizes), _as_float_dtype(dtype))
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases)):
            fan_in, fan_out = w.shape
            limit = math.sqrt(6.0 / (fan_in + fan_out)) if i == last else math.sqrt(6.0 / fan_in)
            w[...] = rng.uniform(-limit, limit, size=w.shape)
            b[...] = 0.0

    def _allocate(self, sizes, dtype):
        self.sizes = sizes
        self.dtype = dtype
        n = sum(a * b + b for a, b in zip(sizes[:-1], sizes[1:]))
        self.params = np.zeros(n, dtype)
        self.grad = np.zeros(n, dtype)
        self.weights, self.biases = _layer_views(self.params, sizes)
        self.grad_weights, self.grad_biases = _layer_views(self.grad, sizes)
        self._workspaces = {}
        self._last = None

    @classmethod
    def _blank(cls, sizes, dtype=np.float32):
        net = cls.__new__(cls)
        net._allocate(_as_sizes(sizes), _as_float_dtype(dtype))
        return net

    @property
    def n_params(self) -> int:
        """Number of scalar parameters (weights and biases)."""
        return self.params.size

    def __repr__(self):
        return f"MLP(sizes={self.sizes}, dtype={self.dtype.name}, n_params={self.n_params})"

    def copy(self, dtype=None) -> "MLP":
        """An independent copy (optionally in another float dtype, e.g. float64 for checks)."""
        net = MLP._blank(self.sizes, self.dtype if dtype is None else dtype)
        net.params[...] = self.params
        return net

    def copy_from(self, other: "MLP") -> None:
        """Overwrite these parameters with ``other``'s (same layer sizes), in place."""
        if not isinstance(other, MLP) or other.sizes != self.sizes:
            raise ValueError(f"can only copy from an MLP with sizes {self.sizes}, got "
                             f"{getattr(other, 'sizes', type(other).__name__)}")
        np.copyto(self.params, other.params)

    # ---- forward / backward -----------------------------------------------------------
    def forward(self, x) -> np.ndarray:
        """Outputs for a batch ``x`` of shape ``(B, input)`` (or one input vector).

        Returns a new array of shape ``(B, output)`` (or ``(output,)``).  The activations
        are kept so that :meth:`backward` can follow.
        """
        arr = np.asarray(x, dtype=self.dtype)
        single = arr.ndim == 1
        arr2 = arr[None, :] if single else arr
        if arr2.ndim != 2 or arr2.shape[1] != self.sizes[0] or arr2.shape[0] < 1:
            raise ValueError(f"x must have shape (B, {self.sizes[0]}) or ({self.sizes[0]},), "
                             f"got {arr.shape}")
        out = self._forward(np.ascontiguousarray(arr2), self._workspace(arr2.shape[0])).copy()
        return out[0] if single else out

    def backward(self, grad_out) -> np.ndarray:
        """Gradient of ``sum(grad_out * forward(x))`` w.r.t. :attr:`params`, for the last ``x``.

        Fills and returns :attr:`grad` (flat; per-layer views in :attr:`grad_weights`,
        :attr:`grad_biases`).  The array is overwritten by the next call.
        """
        ws = self._last
        if ws is None:
            raise ValueError("backward needs a preceding forward(x)")
        g = np.asarray(grad_out, dtype=self.dtype)
        expected = ws.acts[-1].shape
        if g.ndim == 1 and expected[0] == 1:
            g = g[None, :]
        if g.shape != expected:
            raise ValueError(f"grad_out must have the shape of the last output {expected}, "
                             f"got {g.shape}")
        return self._backward(np.ascontiguousarray(g))

    def _workspace(self, batch):
        ws = self._workspaces.get(batch)
        if ws is None:
            if len(self._workspaces) >= 8:
                self._workspaces.clear()
            ws = self._workspaces[batch] = _Workspace(self.sizes, batch, self.dtype)
        return ws

    def _forward(self, x, ws):
        """Kernel: ``x`` is C-contiguous ``(B, input)`` of :attr:`dtype`; returns a view."""
        ws.x = x
        self._last = ws
        inp = x
        last = len(self.weights) - 1
        for i, (w, b, act) in enumerate(zip(self.weights, self.biases, ws.acts)):
            np.matmul(inp, w, out=act)
            np.add(act, b, out=act)
            if i < last:
                np.maximum(act, 0.0, out=act)
            inp = act
        return inp

    def _backward(self, delta):
        """Kernel: ``delta`` is d(loss)/d(output) ``(B, output)``; fills :attr:`grad`."""
        ws = self._last
        for i in range(len(self.weights) - 1, -1, -1):
            inp = ws.x if i == 0 else ws.acts[i - 1]
            np.matmul(inp.T, delta, out=self.grad_weights[i])
            np.sum(delta, axis=0, out=self.grad_biases[i])
            if i > 0:
                prev = ws.deltas[i - 1]
                np.matmul(delta, self.weights[i].T, out=prev)
                mask = ws.relu_mask[i - 1]
                np.greater(inp, 0.0, out=mask)              # ReLU'(z) = [z > 0] = [a > 0]
                np.multiply(prev, mask, out=prev)
                delta = prev
        return self.grad

    # ---- weights on disk -----------------------------------------------------------------
    def save(self, path) -> None:
        """Write the weights to ``path`` (``.npz``, atomically; no pickle)."""
        meta = {"format": _FMT_MLP, "version": CHECKPOINT_VERSION, "sizes": list(self.sizes),
                "dtype": self.dtype.name}
        atomic_savez(path, meta, {"params": self.params})

    @classmethod
    def load(cls, path, sizes=None) -> "MLP":
        """Read weights written by :meth:`save`; ``sizes`` (optional) must then match."""
        meta, arrays = read_npz(path, _FMT_MLP)
        reader = Reader(path, arrays)
        saved = tuple(reader.meta_get(meta, "sizes", list))
        if sizes is not None and tuple(sizes) != saved:
            raise ValueError(f"checkpoint {os.fspath(path)!r}: layer sizes {saved} do not match "
                             f"the expected {tuple(sizes)}")
        dtype = reader.meta_get(meta, "dtype", str)
        try:
            net = cls._blank(saved, dtype)
        except ValueError as exc:
            raise ValueError(f"checkpoint {os.fspath(path)!r}: {exc}") from exc
        net.params[...] = reader.array("params", net.params.shape, net.dtype)
        return net


def _as_sizes(sizes):
    try:
        out = tuple(sizes)
    except TypeError:
        raise ValueError(f"sizes must be a tuple (input, *hidden, output), got {sizes!r}") from None
    if len(out) < 2 or any(isinstance(s, bool) or not isinstance(s, numbers.Integral) or s < 1
                           for s in out):
        raise ValueError(f"sizes must be (input, *hidden, output) with >= 2 integers >= 1, "
                         f"got {sizes!r}")
    return tuple(int(s) for s in out)


def _as_float_dtype(dtype):
    try:
        dt = np.dtype(dtype)
    except TypeError:
        dt = None
    if dt not in _FLOAT_DTYPES:
        raise ValueError(f"dtype must be float32 or float64, got {dtype!r}")
    return dt


def _layer_views(flat, sizes):
    weights, biases, off = [], [], 0
    for a, b in zip(sizes[:-1], sizes[1:]):
        weights.append(flat[off:off + a * b].reshape(a, b))
        off += a * b
        biases.append(flat[off:off + b])
        off += b
    return weights, biases


# =======================================================================================
# Optimisers (in place on a flat float parameter array)
# =======================================================================================
def _flush_period(threshold, decay, dtype):
    """Steps between flushes so that pure decay cannot carry ``threshold`` below normal."""
    if threshold == 0.0:
        return 0
    if decay <= 0.0:
        return _MAX_FLUSH_PERIOD
    steps = math.log(float(np.finfo(dtype).tiny) / threshold) / math.log(decay)
    return int(max(1, min(_MAX_FLUSH_PERIOD, steps // 2)))


def _flush_small(arr, threshold, tmp, flags):
    """Set entries with ``|x| < threshold`` (zeros, subnormals, near-subnormals) to 0."""
    np.abs(arr, out=tmp)
    np.less(tmp, threshold, out=flags)
    np.copyto(arr, 0.0, where=flags)


def _check_params_array(params):
    if not isinstance(params, np.ndarray) or params.ndim != 1 or params.dtype not in _FLOAT_DTYPES \
            or not params.flags.c_contiguous or not params.flags.writeable:
        raise ValueError("params must be a writeable, contiguous 1-D float32/float64 ndarray "
                         "(e.g. MLP.params), got "
                         + (f"{params.dtype} array of shape {params.shape}"
                            if isinstance(params, np.ndarray) else type(params).__name__))
    return params


def _check_threshold(threshold, dtype):
    tiny = float(np.finfo(dtype).tiny)
    t = _check_real("flush_threshold", threshold, 0.0, 1e-10)
    if 0.0 < t <= tiny:
        raise ValueError(f"flush_threshold must be 0 (off) or in ({tiny:g}, 1e-10], got {t!r}")
    return t


class Adam:
    """Adam (Kingma & Ba), in place, with PyTorch's epsilon convention.

    ``m = b1 m + (1-b1) g``, ``v = b2 v + (1-b2) g**2``, then
    ``p -= lr * m_hat / (sqrt(v_hat) + eps)`` with ``m_hat = m / (1 - b1**t)``,
    ``v_hat = v / (1 - b2**t)``.  It is evaluated as
    ``p -= (lr sqrt(c2) / c1) * m / (sqrt(v) + eps sqrt(c2))`` (``c1, c2`` the bias
    corrections), the same number in fewer passes.  Every ``flush_every`` steps moments with
    ``|x| < flush_threshold`` are set to 0 (module docstring: subnormals).

    Parameters
    ----------
    params : ndarray
        Flat float array updated in place (e.g. :attr:`MLP.params`).
    lr : float
        Default learning rate (a per-step ``lr`` may be passed to :meth:`step`).
    betas : (float, float)
        ``(beta1, beta2)`` in [0, 1).
    eps : float
        > 0, added to ``sqrt(v_hat)``.
    flush_threshold : float
        0 disables flushing; otherwise in ``(finfo.tiny, 1e-10]``.

    Examples
    --------
    >>> import numpy as np
    >>> from u2dmarkov.dqn import Adam
    >>> p = np.array([1.0, -2.0], np.float32)
    >>> opt = Adam(p, lr=0.1)
    >>> opt.step(np.array([0.5, -3.0], np.float32))   # first step moves each entry by ~lr
    >>> p.round(6).tolist()
    [0.9, -1.9]
    >>> opt.t
    1
    """

    def __init__(self, params, lr=1e-3, betas=(0.9, 0.999), eps=1e-8, flush_threshold=1e-30):
        self.params = _check_params_array(params)
        self.lr = _check_real("lr", lr, 0.0, lo_open=True)
        if len(tuple(betas)) != 2:
            raise ValueError(f"betas must be a pair (beta1, beta2), got {betas!r}")
        self.beta1 = _check_real("betas[0]", betas[0], 0.0, 1.0, hi_open=True)
        self.beta2 = _check_real("betas[1]", betas[1], 0.0, 1.0, hi_open=True)
        self.eps = _check_real("eps", eps, 0.0, lo_open=True)
        self.flush_threshold = _check_threshold(flush_threshold, params.dtype)
        self.flush_every = _flush_period(self.flush_threshold, min(self.beta1, self.beta2),
                                         params.dtype)
        self.m = np.zeros_like(params)
        self.v = np.zeros_like(params)
        self.t = 0
        self._tmp = np.empty_like(params)
        self._flags = np.empty(params.shape, bool)

    def step(self, grad, lr=None) -> None:
        """One update with gradient ``grad`` (same shape/dtype as the parameters)."""
        g = _check_grad(grad, self.params)
        lr = self.lr if lr is None else _check_real("lr", lr, 0.0, lo_open=True)
        self.t += 1
        c1 = 1.0 - self.beta1 ** self.t
        sqrt_c2 = math.sqrt(1.0 - self.beta2 ** self.t)
        _adam_kernel(self.params, g, self.m, self.v, self._tmp, self.beta1, self.beta2,
                     lr * sqrt_c2 / c1, self.eps * sqrt_c2)
        if self.flush_every and self.t % self.flush_every == 0:
            self.flush()

    def flush(self) -> None:
        """Set moments with ``|x| < flush_threshold`` to 0 now."""
        if self.flush_threshold > 0.0:
            _flush_small(self.m, self.flush_threshold, self._tmp, self._flags)
            _flush_small(self.v, self.flush_threshold, self._tmp, self._flags)

    def state_arrays(self) -> dict:
        """The optimiser's arrays (``m``, ``v``) for a checkpoint."""
        return {"m": self.m, "v": self.v}


def _adam_kernel(p, g, m, v, tmp, b1, b2, step, eps_hat):
    np.multiply(m, b1, out=m)                 # m = b1 m + (1 - b1) g
    np.multiply(g, 1.0 - b1, out=tmp)
    np.add(m, tmp, out=m)
    np.multiply(v, b2, out=v)                 # v = b2 v + (1 - b2) g^2
    np.multiply(g, g, out=tmp)
    np.multiply(tmp, 1.0 - b2, out=tmp)
    np.add(v, tmp, out=v)
    np.sqrt(v, out=tmp)                       # p -= step m / (sqrt(v) + eps_hat)
    np.add(tmp, eps_hat, out=tmp)
    np.divide(m, tmp, out=tmp)
    np.multiply(tmp, step, out=tmp)
    np.subtract(p, tmp, out=p)


class SGD:
    """Stochastic gradient descent with optional (heavy-ball) momentum, in place.

    ``buf = momentum * buf + g``; ``p -= lr * buf`` (``buf = g`` when ``momentum = 0``).
    The momentum buffer is flushed like Adam's moments.

    Examples
    --------
    >>> import numpy as np
    >>> from u2dmarkov.dqn import SGD
    >>> p = np.array([1.0, 2.0], np.float32)
    >>> SGD(p, lr=0.5).step(np.array([1.0, -1.0], np.float32))
    >>> p
    array([0.5, 2.5], dtype=float32)
    """

    def __init__(self, params, lr=1e-3, momentum=0.0, flush_threshold=1e-30):
        self.params = _check_params_array(params)
        self.lr = _check_real("lr", lr, 0.0, lo_open=True)
        self.momentum = _check_real("momentum", momentum, 0.0, 1.0, hi_open=True)
        self.flush_threshold = _check_threshold(flush_threshold, params.dtype)
        self.flush_every = (_flush_period(self.flush_threshold, self.momentum, params.dtype)
                            if self.momentum > 0 else 0)
        self.buf = np.zeros_like(params)
        self.t = 0
        self._tmp = np.empty_like(params)
        self._flags = np.empty(params.shape, bool)

    def step(self, grad, lr=None) -> None:
        """One update with gradient ``grad``."""
        g = _check_grad(grad, self.params)
        lr = self.lr if lr is None else _check_real("lr", lr, 0.0, lo_open=True)
        self.t += 1
        if self.momentum > 0.0:
            np.multiply(self.buf, self.momentum, out=self.buf)
            np.add(self.buf, g, out=self.buf)
            g = self.buf
        np.multiply(g, lr, out=self._tmp)
        np.subtract(self.params, self._tmp, out=self.params)
        if self.flush_every and self.t % self.flush_every == 0:
            self.flush()

    def flush(self) -> None:
        """Set momentum entries with ``|x| < flush_threshold`` to 0 now."""
        if self.flush_threshold > 0.0:
            _flush_small(self.buf, self.flush_threshold, self._tmp, self._flags)

    def state_arrays(self) -> dict:
        """The optimiser's arrays (``buf``) for a checkpoint."""
        return {"buf": self.buf}


def _check_grad(grad, params):
    if not isinstance(grad, np.ndarray) or grad.shape != params.shape or grad.dtype != params.dtype:
        raise ValueError(f"grad must be an ndarray of shape {params.shape} and dtype "
                         f"{params.dtype}, got "
                         + (f"{grad.dtype} {grad.shape}" if isinstance(grad, np.ndarray)
                            else type(grad).__name__))
    return grad


# =======================================================================================
# Losses: (value, d value / d pred), both means over the batch
# =======================================================================================
def mse_loss(pred, target):
    """Mean squared error ``mean((pred - target)**2)`` and its gradient ``2 (pred - target) / n``.

    Examples
    --------
    >>> from u2dmarkov.dqn import mse_loss
    >>> value, grad = mse_loss([1.0, 3.0], [0.0, 0.0])
    >>> value, grad.tolist()
    (5.0, [1.0, 3.0])
    """
    p, t = _loss_inputs(pred, target)
    return _mse(p - t)


def huber_loss(pred, target, delta=1.0):
    """Huber loss ``mean(0.5 d**2 if |d| <= delta else delta (|d| - delta/2))``.

    ``d = pred - target``.

    Returns ``(value, gradient)``; the gradient is ``clip(d, -delta, delta) / n``.
    With ``delta = 1`` it is PyTorch's ``smooth_l1_loss``.

    Examples
    --------
    >>> from u2dmarkov.dqn import huber_loss
    >>> value, grad = huber_loss([0.5, 3.0], [0.0, 0.0])
    >>> value, grad.tolist()
    (1.3125, [0.25, 0.5])
    """
    p, t = _loss_inputs(pred, target)
    return _huber(p - t, _check_real("delta", delta, 0.0, lo_open=True))


def _loss_inputs(pred, target):
    p = np.asarray(pred, dtype=np.result_type(np.asarray(pred).dtype, np.float32))
    t = np.asarray(target, dtype=p.dtype)
    if p.shape != t.shape or p.size == 0:
        raise ValueError(f"pred and target must have the same non-empty shape, got "
                         f"{p.shape} and {t.shape}")
    return p, t


def _mse(d):
    n = d.size
    return float(np.dot(d.ravel(), d.ravel())) / n, d * (2.0 / n)


def _huber(d, delta):
    n = d.size
    a = np.abs(d)
    quad = np.minimum(a, delta)
    value = float(np.sum(quad * (a - 0.5 * quad))) / n   # 0.5 a^2 or delta (a - delta/2)
    return value, np.clip(d, -delta, delta) * (1.0 / n)


_LOSSES = ("mse", "huber")


# =======================================================================================
# Schedules
# =======================================================================================
@dataclass(frozen=True)
class LinearSchedule:
    """``start`` -> ``end`` linearly over ``steps`` steps, then constant ``end``.

    Examples
    --------
    >>> from u2dmarkov.dqn import LinearSchedule
    >>> eps = LinearSchedule(1.0, 0.1, 100)
    >>> eps(0), eps(50), eps(100), eps(10_000)
    (1.0, 0.55, 0.1, 0.1)
    """

    start: float
    end: float
    steps: int

    def __post_init__(self):
        _check_real("start", self.start)
        _check_real("end", self.end)
        _check_int("steps", self.steps, 0)

    def __call__(self, t) -> float:
        if t >= self.steps:
            return float(self.end)
        return self.start + (max(t, 0) / self.steps) * (self.end - self.start)


@dataclass(frozen=True)
class ExponentialSchedule:
    """``initial * rate ** t``: exponential decay by the factor ``rate`` per step.

    Examples
    --------
    >>> from u2dmarkov.dqn import ExponentialSchedule
    >>> lr = ExponentialSchedule(1e-3, 0.5)
    >>> lr(0), lr(2)
    (0.001, 0.00025)
    """

    initial: float
    rate: float

    def __post_init__(self):
        _check_real("initial", self.initial, 0.0, lo_open=True)
        _check_real("rate", self.rate, 0.0, 1.0, lo_open=True)

    def __call__(self, t) -> float:
        return self.initial * self.rate ** max(t, 0)

    @property
    def half_life(self) -> float:
        """Steps until the value halves (``inf`` for ``rate == 1``)."""
        return math.inf if self.rate == 1.0 else math.log(0.5) / math.log(self.rate)
