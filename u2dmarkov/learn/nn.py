"""Small float32 neural-network layer in NumPy: stacked MLPs, Adam/SGD, losses, schedules.

What :mod:`u2dmarkov.learn.dqn`, :mod:`u2dmarkov.learn.coop` (and the policy-gradient baseline) train
with.  Reading order: :class:`DivergenceError`, the networks (:class:`MLPStack`, ``A``
networks evaluated together, and :class:`MLP`, one network), the optimisers
(:class:`Adam`, :class:`SGD`), losses, schedules, the checkpoint reader.

Decisions:

* **Stacked networks.**  The ``A`` networks of a team (one per UAV) have the same layer
  sizes, so they are stored as one ``(A, n)`` parameter array and every layer is a view of
  shape ``(A, in + 1, out)``; a forward pass is one :func:`numpy.matmul` per layer over the
  agent axis (a BLAS GEMM per network, no Python loop per agent) and one optimiser pass
  covers every agent's parameters.  Row ``k`` of the array is network ``k``'s flat
  parameter vector in the layout of a single :class:`MLP` (per layer the ``(in, out)``
  weights, then the ``out`` biases), so per-agent checkpoints keep their format.
* **Bias as a GEMM row.**  The biases of a layer follow its weights in memory, so
  ``[W; b]`` is one ``(in + 1, out)`` matrix, and every activation buffer carries a constant
  column of ones: the bias is added by the GEMM itself and its gradient is the last row of
  the weight-gradient GEMM (no separate passes).
* **Fused optimiser kernels.**  Adam and SGD update every parameter in one pass compiled
  with numba (instead of a dozen NumPy passes); the same pass flushes small moments and
  checks that gradients and new parameters are finite.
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
* **Threads.**  This module never changes BLAS thread settings; on a shared machine limit
  BLAS to one thread (``OPENBLAS_NUM_THREADS=1`` or ``threadpoolctl``).
"""
from __future__ import annotations

from abc import ABC, abstractmethod
import math
import numbers
import os
from dataclasses import dataclass

import numba
import numpy as np

from ..util.checks import LR_MAX, as_choice, as_int, as_lr, as_real, as_rng
from ..util.checkpoint import CHECKPOINT_VERSION, Reader, atomic_savez, read_npz

__all__ = ["HIDDEN_PRESETS", "as_hidden", "hidden_sizes", "DivergenceError", "MLPStack", "MLP",
           "Adam", "SGD", "mse_loss", "huber_loss", "LinearSchedule", "ExponentialSchedule"]

#: Hidden layers of the paper's Fig. 7(b), keyed by the number of hidden layers ``Z``.
HIDDEN_PRESETS = {0: (), 1: (250,), 3: (500, 250, 120), 5: (500, 500, 250, 250, 120)}

_FLOAT_DTYPES = (np.dtype(np.float32), np.dtype(np.float64))
_FMT_MLP = "u2dmarkov.dqn.MLP"   # the format name predates the split; kept for old files
_ALL = slice(None)
#: numba flags of the fused kernels: ``reassoc`` lets the finiteness accumulators
#: vectorise (their order does not matter: they are sums of zeros, or NaN); ``contract``
#: allows fused multiply-adds.  No flag assumes finite values.
_FASTMATH = {"reassoc", "contract"}


class DivergenceError(FloatingPointError):
    """Training produced a non-finite loss, gradient or parameter (NaN or infinity).

    Raised by the optimisers and the DQN trainers instead of carrying on with NaN weights.
    It is a :class:`FloatingPointError`, hence an :class:`ArithmeticError`.
    """


def as_hidden(hidden, name="hidden"):
    """Hidden layers as a config stores them: a key of :data:`HIDDEN_PRESETS` (an ``int``)
    or a tuple of widths, each an integer >= 1 (``()``: no hidden layer); a list is
    accepted for a tuple.  ``TypeError`` for other types, ``ValueError`` for other values.

    Examples
    --------
    >>> as_hidden(3), as_hidden([64, 32])
    (3, (64, 32))
    """
    if isinstance(hidden, numbers.Integral) and not isinstance(hidden, (bool, np.bool_)):
        if int(hidden) not in HIDDEN_PRESETS:
            raise ValueError(f"{name} must be one of {tuple(HIDDEN_PRESETS)} (a preset) or a "
                             f"tuple of widths >= 1, got {hidden!r}")
        return int(hidden)
    if isinstance(hidden, (tuple, list)) and all(
            isinstance(h, numbers.Integral) and not isinstance(h, (bool, np.bool_)) and h >= 1
            for h in hidden):
        return tuple(int(h) for h in hidden)
    raise (ValueError if isinstance(hidden, (tuple, list)) else TypeError)(
        f"{name} must be a preset in {tuple(HIDDEN_PRESETS)} or a tuple of widths >= 1, "
        f"got {hidden!r}")


def hidden_sizes(hidden) -> tuple:
    """The widths of a validated ``hidden`` (:func:`as_hidden`): the preset resolved."""
    return HIDDEN_PRESETS[hidden] if isinstance(hidden, int) else tuple(hidden)


# =======================================================================================
# Networks
# =======================================================================================
class _Workspace:
    """Activation buffers of an :class:`MLPStack` for one batch size.

    ``x`` is the input ``(A or 1, B, in + 1)`` whose last column is 1 (the bias input);
    ``acts[i]`` the output of layer ``i`` (hidden layers with a ones column as well),
    ``outs[i]`` its view without that column, ``deltas``/``relu`` backward scratch.
    ``shared``: one input batch for all networks (``x`` has a leading axis of 1).
    """

    def __init__(self, sizes, n_nets, batch, dtype, shared):
        self.shared = shared
        self.x = np.ones((1 if shared else n_nets, batch, sizes[0] + 1), dtype)
        last = len(sizes) - 2
        self.acts = [np.ones((n_nets, batch, s + (i < last)), dtype)
                     for i, s in enumerate(sizes[1:])]
        self.outs = [a[..., :s] for a, s in zip(self.acts, sizes[1:])]
        self.deltas = [np.empty((n_nets, batch, s), dtype) for s in sizes[1:-1]]
        self.relu = [np.empty((n_nets, batch, s), bool) for s in sizes[1:-1]]

    def inputs(self, rows):
        """The input rows ``rows`` (all of them for a shared input)."""
        return self.x if self.shared else self.x[rows]


class MLPStack:
    """``A`` multilayer perceptrons with equal layer sizes, stored and evaluated together.

    ReLU hidden layers, linear output.  The parameters are one ``(A, n)`` array
    :attr:`params` (gradients in :attr:`grad`); row ``k`` is network ``k``'s flat vector
    in :class:`MLP`'s layout.  Per layer :attr:`layers` holds the ``(A, in + 1, out)`` views
    ``[W; b]``, :attr:`weights` the ``(A, in, out)`` and :attr:`biases` the ``(A, out)``
    parts.  Network ``k`` is initialised from ``rngs[k]`` exactly as ``MLP(sizes,
    rngs[k])``: hidden layers He-uniform ``U(+-sqrt(6 / fan_in))``, the linear output layer
    Glorot-uniform ``U(+-sqrt(6 / (fan_in + fan_out)))``, biases 0.

    Parameters
    ----------
    sizes : tuple of int
        ``(input, *hidden, output)``, at least two entries, each >= 1.
    rngs : sequence of numpy.random.Generator
        One generator per network (``A = len(rngs)``); no global randomness.
    dtype : {numpy.float32, numpy.float64}, optional
        float32 for learning; float64 only for numerical checks.

    Examples
    --------
    >>> import numpy as np
    >>> from u2dmarkov.learn.nn import MLPStack
    >>> nets = MLPStack((4, 8, 3), [np.random.default_rng(k) for k in range(5)])
    >>> nets.params.shape, nets.layers[0].shape
    ((5, 67), (5, 5, 8))
    >>> nets.forward(np.ones((2, 4))).shape        # one batch of 2 for all five networks
    (5, 2, 3)
    >>> grad = nets.backward(np.ones((5, 2, 3), np.float32))
    >>> bool(np.allclose(nets.grad_biases[-1], 2.0))
    True
    """

    def __init__(self, sizes, rngs, *, dtype=np.float32):
        rngs = list(rngs) if not isinstance(rngs, np.random.Generator) else [rngs]
        if not rngs:
            raise ValueError("rngs must hold at least one numpy.random.Generator")
        rngs = [as_rng(r, f"rngs[{k}]") for k, r in enumerate(rngs)]
        self._allocate(_as_sizes(sizes), len(rngs), _as_float_dtype(dtype))
        last = len(self.weights) - 1
        for k, rng in enumerate(rngs):
            for i, w in enumerate(self.weights):
                fan_in, fan_out = w.shape[1:]
                limit = math.sqrt(6.0 / (fan_in + fan_out)) if i == last else \
                    math.sqrt(6.0 / fan_in)
                w[k] = rng.uniform(-limit, limit, size=(fan_in, fan_out))

    def _allocate(self, sizes, n_nets, dtype, params=None, grad=None):
        self.sizes = sizes
        self.dtype = dtype
        self.n_nets = n_nets
        n = sum((a + 1) * b for a, b in zip(sizes[:-1], sizes[1:]))
        self.params = np.zeros((n_nets, n), dtype) if params is None else params
        self.grad = np.zeros((n_nets, n), dtype) if grad is None else grad
        self.layers = _layer_views(self.params, sizes)
        self.grad_layers = _layer_views(self.grad, sizes)
        self.weights = [w[:, :-1] for w in self.layers]
        self.biases = [w[:, -1] for w in self.layers]
        self.grad_weights = [w[:, :-1] for w in self.grad_layers]
        self.grad_biases = [w[:, -1] for w in self.grad_layers]
        self._workspaces = {}
        self._last = None

    @classmethod
    def _blank(cls, sizes, n_nets=1, dtype=np.float32):
        net = cls.__new__(cls)
        net._allocate(_as_sizes(sizes), n_nets, _as_float_dtype(dtype))
        return net

    def _rows_view(self, rows) -> "MLPStack":
        """The networks ``rows`` (a slice) as a stack sharing this one's arrays."""
        view = MLPStack.__new__(MLPStack)
        view._allocate(self.sizes, self.params[rows].shape[0], self.dtype,
                       self.params[rows], self.grad[rows])
        return view

    @property
    def n_params(self) -> int:
        """Number of scalar parameters of one network."""
        return self.params.shape[1]

    def __repr__(self):
        return (f"MLPStack(sizes={self.sizes}, n_nets={self.n_nets}, dtype={self.dtype.name}, "
                f"n_params={self.n_params} each)")

    def copy(self, dtype=None) -> "MLPStack":
        """An independent copy (optionally in another float dtype)."""
        net = MLPStack._blank(self.sizes, self.n_nets, self.dtype if dtype is None else dtype)
        net.params[...] = self.params
        return net

    def copy_from(self, other: "MLPStack", rows=_ALL) -> None:
        """Overwrite the parameters of networks ``rows`` with ``other``'s, in place."""
        if not isinstance(other, MLPStack) or other.sizes != self.sizes or \
                other.n_nets != self.n_nets:
            raise ValueError(f"can only copy from an MLPStack of {self.n_nets} networks of "
                             f"sizes {self.sizes}, got {other!r}")
        np.copyto(self.params[rows], other.params[rows])

    # ---- forward / backward -----------------------------------------------------------
    def forward(self, x) -> np.ndarray:
        """Outputs ``(A, B, output)`` for inputs ``x``: ``(A, B, input)`` (one batch per
        network) or ``(B, input)`` (the same batch for every network).

        Returns a new array; the activations are kept for :meth:`backward`.
        """
        arr = np.asarray(x, dtype=self.dtype)
        n_in = self.sizes[0]
        shared = arr.ndim == 2
        if arr.ndim not in (2, 3) or arr.shape[-1] != n_in or arr.shape[-2] < 1 or \
                (not shared and arr.shape[0] != self.n_nets):
            raise ValueError(f"x must have shape ({self.n_nets}, B, {n_in}) or (B, {n_in}), "
                             f"got {arr.shape}")
        ws = self._workspace(arr.shape[-2], shared)
        ws.x[..., :n_in] = arr
        return self._forward(ws).copy()

    def backward(self, grad_out) -> np.ndarray:
        """Gradient of ``sum(grad_out * forward(x))`` w.r.t. :attr:`params`, for the last
        ``x``; fills and returns :attr:`grad` (overwritten by the next call)."""
        ws = self._last
        if ws is None:
            raise ValueError("backward needs a preceding forward(x)")
        g = np.asarray(grad_out, dtype=self.dtype)
        if g.shape != ws.outs[-1].shape:
            raise ValueError(f"grad_out must have the shape of the last output "
                             f"{ws.outs[-1].shape}, got {g.shape}")
        return self._backward(np.ascontiguousarray(g))

    def _workspace(self, batch, shared=False):
        key = (batch, shared)
        ws = self._workspaces.get(key)
        if ws is None:
            if len(self._workspaces) >= 8:
                self._workspaces.clear()
            ws = self._workspaces[key] = _Workspace(self.sizes, self.n_nets, batch,
                                                    self.dtype, shared)
        return ws

    def _forward(self, ws, rows=_ALL):
        """Kernel: networks ``rows`` on ``ws.x`` (filled by the caller); returns a view of
        the outputs ``(R, B, output)``."""
        self._last = ws
        inp = ws.inputs(rows)
        last = len(self.layers) - 1
        for i, layer in enumerate(self.layers):
            out = ws.outs[i][rows]
            np.matmul(inp, layer[rows], out=out)
            if i < last:
                np.maximum(out, 0.0, out=out)
            inp = ws.acts[i][rows]
        return out

    def _backward(self, delta, rows=_ALL):
        """Kernel: ``delta`` = d(loss)/d(output) ``(R, B, output)`` of the last forward of
        networks ``rows``; fills their rows of :attr:`grad`."""
        ws = self._last
        for i in range(len(self.layers) - 1, -1, -1):
            inp = ws.inputs(rows) if i == 0 else ws.acts[i - 1][rows]
            np.matmul(inp.transpose(0, 2, 1), delta, out=self.grad_layers[i][rows])
            if i > 0:
                prev = ws.deltas[i - 1][rows]
                np.matmul(delta, self.weights[i][rows].transpose(0, 2, 1), out=prev)
                mask = ws.relu[i - 1][rows]
                np.greater(ws.outs[i - 1][rows], 0.0, out=mask)   # ReLU'(z) = [a > 0]
                np.multiply(prev, mask, out=prev)
                delta = prev
        return self.grad


class MLP:
    """Multilayer perceptron: ReLU hidden layers, linear output, float32 by default.

    All weights and biases live in one flat array :attr:`params` (and the gradients in
    :attr:`grad`), with per-layer views :attr:`weights` (shape ``(in, out)``) and
    :attr:`biases`, so an optimiser updates the whole net in one pass.  Hidden layers use
    He-uniform initialisation ``U(+-sqrt(6 / fan_in))``, the linear output layer
    Glorot-uniform ``U(+-sqrt(6 / (fan_in + fan_out)))``; biases start at 0.  It is an
    :class:`MLPStack` of one network.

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
    >>> from u2dmarkov.learn.nn import MLP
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
        rng = as_rng(rng)
        self._bind(MLPStack(sizes, [rng], dtype=dtype))

    def _bind(self, stack):
        self.stack = stack
        self.sizes, self.dtype = stack.sizes, stack.dtype
        self.params, self.grad = stack.params[0], stack.grad[0]
        self.weights = [w[0] for w in stack.weights]
        self.biases = [b[0] for b in stack.biases]
        self.grad_weights = [w[0] for w in stack.grad_weights]
        self.grad_biases = [b[0] for b in stack.grad_biases]
        return self

    @classmethod
    def _of(cls, stack, row):
        """Network ``row`` of ``stack`` as an :class:`MLP` sharing its arrays."""
        return cls.__new__(cls)._bind(stack._rows_view(slice(row, row + 1)))

    @classmethod
    def _blank(cls, sizes, dtype=np.float32):
        return cls.__new__(cls)._bind(MLPStack._blank(sizes, 1, dtype))

    @property
    def n_params(self) -> int:
        """Number of scalar parameters (weights and biases)."""
        return self.params.size

    def __repr__(self):
        return f"MLP(sizes={self.sizes}, dtype={self.dtype.name}, n_params={self.n_params})"

    def copy(self, dtype=None) -> "MLP":
        """An independent copy (optionally in another float dtype, e.g. float64 for checks)."""
        return MLP.__new__(MLP)._bind(self.stack.copy(dtype))

    def copy_from(self, other: "MLP") -> None:
        """Overwrite these parameters with ``other``'s (same layer sizes), in place."""
        if not isinstance(other, MLP) or other.sizes != self.sizes:
            raise ValueError(f"can only copy from an MLP with sizes {self.sizes}, got "
                             f"{getattr(other, 'sizes', type(other).__name__)}")
        np.copyto(self.params, other.params)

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
        out = self.stack.forward(arr2)[0]
        return out[0] if single else out

    def backward(self, grad_out) -> np.ndarray:
        """Gradient of ``sum(grad_out * forward(x))`` w.r.t. :attr:`params`, for the last ``x``.

        Fills and returns :attr:`grad` (flat; per-layer views in :attr:`grad_weights`,
        :attr:`grad_biases`).  The array is overwritten by the next call.
        """
        ws = self.stack._last
        if ws is None:
            raise ValueError("backward needs a preceding forward(x)")
        g = np.asarray(grad_out, dtype=self.dtype)
        expected = ws.outs[-1].shape[1:]
        if g.ndim == 1 and expected[0] == 1:
            g = g[None, :]
        if g.shape != expected:
            raise ValueError(f"grad_out must have the shape of the last output {expected}, "
                             f"got {g.shape}")
        self.stack._backward(np.ascontiguousarray(g)[None])
        return self.grad

    # ---- weights on disk -----------------------------------------------------------------
    def save(self, path) -> None:
        """Write the weights to ``path`` (``.npz``, atomically; no pickle)."""
        meta = {"format": _FMT_MLP, "version": CHECKPOINT_VERSION, "sizes": list(self.sizes),
                "dtype": self.dtype.name}
        atomic_savez(path, meta, {"params": self.params})

    @classmethod
    def load(cls, path, sizes=None) -> "MLP":
        """Read weights written by :meth:`save`; ``sizes`` (optional) must then match.

        Non-finite weights are refused (``ValueError`` naming the file and the array).
        """
        meta, arrays = read_npz(path, _FMT_MLP)
        reader = CheckedReader(path, arrays)
        saved = tuple(reader.meta_get(meta, "sizes", list))
        if sizes is not None and tuple(sizes) != saved:
            raise ValueError(f"checkpoint {os.fspath(path)!r}: layer sizes {saved} do not match "
                             f"the expected {tuple(sizes)}")
        dtype = reader.meta_get(meta, "dtype", str)
        try:
            net = cls._blank(saved, dtype)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"checkpoint {os.fspath(path)!r}: {exc}") from exc
        net.params[...] = reader.array("params", net.params.shape, net.dtype)
        return net


def _as_sizes(sizes):
    try:
        out = tuple(sizes)
    except TypeError:
        raise TypeError(f"sizes must be a tuple (input, *hidden, output), got {sizes!r}") from None
    if len(out) < 2 or any(isinstance(s, bool) or not isinstance(s, (int, np.integer)) or s < 1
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
    """Per layer the ``(A, in + 1, out)`` view ``[W; b]`` of the ``(A, n)`` array ``flat``."""
    views, off = [], 0
    for a, b in zip(sizes[:-1], sizes[1:]):
        views.append(flat[:, off:off + (a + 1) * b].reshape(flat.shape[0], a + 1, b))
        off += (a + 1) * b
    return views


# =======================================================================================
# Optimisers: one fused pass over 1-D (one parameter vector) or 2-D (rows) arrays
# =======================================================================================
@numba.njit(cache=True, fastmath=_FASTMATH, error_model="numpy")
def _adam_kernel(p, g, m, v, b1, c1, b2, c2, step, eps_hat, thr, zero, bad):   # pragma: no cover
    """Adam on rows ``r`` of the 2-D arrays: ``m = b1 m + c1 g``, ``v = b2 v + c2 g^2``,
    ``p -= step[r] m / (sqrt(v) + eps_hat[r])``; moments below ``thr`` flushed to 0;
    ``bad[r] = (sum 0 g, sum 0 p)``: 0, or NaN if a gradient / new parameter is not finite."""
    for r in range(p.shape[0]):
        s = step[r]
        e = eps_hat[r]
        bg = zero
        bp = zero
        for i in range(p.shape[1]):
            gi = g[r, i]
            mi = b1 * m[r, i] + c1 * gi
            vi = b2 * v[r, i] + c2 * (gi * gi)
            pi = p[r, i] - s * (mi / (np.sqrt(vi) + e))
            m[r, i] = mi if abs(mi) >= thr else zero
            v[r, i] = vi if vi >= thr else zero
            p[r, i] = pi
            bg += gi * zero
            bp += pi * zero
        bad[r, 0] = bg
        bad[r, 1] = bp


@numba.njit(cache=True, fastmath=_FASTMATH, error_model="numpy")
def _sgd_kernel(p, g, buf, mom, lr, thr, zero, bad):                 # pragma: no cover
    """SGD on rows ``r``: ``buf = mom buf + g`` (``buf`` unused if ``mom == 0``),
    ``p -= lr[r] buf``; ``bad`` as in :func:`_adam_kernel`."""
    for r in range(p.shape[0]):
        s = lr[r]
        bg = zero
        bp = zero
        for i in range(p.shape[1]):
            gi = g[r, i]
            if mom != zero:
                bi = mom * buf[r, i] + gi
                buf[r, i] = bi if abs(bi) >= thr else zero
                gi = bi
            pi = p[r, i] - s * gi
            p[r, i] = pi
            bg += g[r, i] * zero
            bp += pi * zero
        bad[r, 0] = bg
        bad[r, 1] = bp


def _check_params_array(params):
    if not isinstance(params, np.ndarray) or params.ndim not in (1, 2) or \
            params.dtype not in _FLOAT_DTYPES or not params.flags.c_contiguous or \
            not params.flags.writeable or params.size == 0:
        raise TypeError("params must be a writeable, contiguous, non-empty 1-D or 2-D "
                        "float32/float64 ndarray (e.g. MLP.params or MLPStack.params), got "
                        + (f"{params.dtype} array of shape {params.shape}"
                           if isinstance(params, np.ndarray) else type(params).__name__))
    return params


def _check_threshold(threshold, dtype):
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
        self.flush_threshold = _check_threshold(flush_threshold, params.dtype)
        self._rows2 = params.reshape(-1, params.shape[-1])   # (rows, n) view
        self._t = np.zeros(self._rows2.shape[0], np.int64)
        self._bad = np.zeros((self._rows2.shape[0], 2), params.dtype)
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
        if np.isfinite(bad).all():
            return
        first = np.flatnonzero(~np.isfinite(bad).all(axis=1))
        rows_idx = np.arange(self._t.size)[rows][first].tolist()
        what = "gradient" if not np.isfinite(bad[first[0], 0]) else "new parameters"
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
    >>> from u2dmarkov.learn.nn import Adam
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
        c1 = 1.0 - self.beta1 ** t
        sqrt_c2 = np.sqrt(1.0 - self.beta2 ** t)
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
    >>> from u2dmarkov.learn.nn import SGD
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
    if as_choice(kind, "optimizer", _OPTIMIZERS) == "adam":
        return Adam(params, lr, betas, eps, flush_threshold)
    return SGD(params, lr, momentum, flush_threshold)


_OPTIMIZERS = ("adam", "sgd")


# =======================================================================================
# Losses: (value, d value / d pred), both means over the (last) batch axis
# =======================================================================================
def mse_loss(pred, target):
    """Mean squared error ``mean((pred - target)**2)`` and its gradient ``2 (pred - target) / n``.

    Examples
    --------
    >>> from u2dmarkov.learn.nn import mse_loss
    >>> value, grad = mse_loss([1.0, 3.0], [0.0, 0.0])
    >>> value, grad.tolist()
    (5.0, [1.0, 3.0])
    """
    p, t = _loss_inputs(pred, target)
    value, grad = _loss(p.ravel() - t.ravel(), "mse", 1.0)
    return float(value), grad.reshape(p.shape)


def huber_loss(pred, target, delta=1.0):
    """Huber loss ``mean(0.5 d**2 if |d| <= delta else delta (|d| - delta/2))``.

    ``d = pred - target``.

    Returns ``(value, gradient)``; the gradient is ``clip(d, -delta, delta) / n``.
    With ``delta = 1`` it is PyTorch's ``smooth_l1_loss``.

    Examples
    --------
    >>> from u2dmarkov.learn.nn import huber_loss
    >>> value, grad = huber_loss([0.5, 3.0], [0.0, 0.0])
    >>> value, grad.tolist()
    (1.3125, [0.25, 0.5])
    """
    p, t = _loss_inputs(pred, target)
    value, grad = _loss(p.ravel() - t.ravel(), "huber",
                        as_real(delta, "delta", 0.0, lo_open=True))
    return float(value), grad.reshape(p.shape)


def _loss_inputs(pred, target):
    p = np.asarray(pred, dtype=np.result_type(np.asarray(pred).dtype, np.float32))
    t = np.asarray(target, dtype=p.dtype)
    if p.shape != t.shape or p.size == 0:
        raise ValueError(f"pred and target must have the same non-empty shape, got "
                         f"{p.shape} and {t.shape}")
    return p, t


def _loss(d, kind, delta):
    """Kernel: the mean loss of the errors ``d`` over their last axis (one value per
    leading index) and its gradient with respect to ``d``."""
    n = d.shape[-1]
    if kind == "mse":
        return np.einsum("...i,...i->...", d, d) / n, d * (2.0 / n)
    a = np.abs(d)
    quad = np.minimum(a, delta)
    value = np.einsum("...i,...i->...", quad, a - 0.5 * quad) / n   # 0.5 a^2 or delta (a - delta/2)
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
    >>> from u2dmarkov.learn.nn import LinearSchedule
    >>> eps = LinearSchedule(1.0, 0.1, 100)
    >>> eps(0), eps(50), eps(100), eps(10_000)
    (1.0, 0.55, 0.1, 0.1)
    """

    start: float
    end: float
    steps: int

    def __post_init__(self):
        as_real(self.start, "start")
        as_real(self.end, "end")
        as_int(self.steps, "steps", 0)

    def __call__(self, t) -> float:
        if t >= self.steps:
            return float(self.end)
        return self.start + (max(t, 0) / self.steps) * (self.end - self.start)


@dataclass(frozen=True)
class ExponentialSchedule:
    """``initial * rate ** t``: exponential decay by the factor ``rate`` per step.

    Examples
    --------
    >>> from u2dmarkov.learn.nn import ExponentialSchedule
    >>> lr = ExponentialSchedule(1e-3, 0.5)
    >>> lr(0), lr(2)
    (0.001, 0.00025)
    """

    initial: float
    rate: float

    def __post_init__(self):
        as_real(self.initial, "initial", 0.0, lo_open=True)
        as_real(self.rate, "rate", 0.0, 1.0, lo_open=True)

    def __call__(self, t) -> float:
        return self.initial * self.rate ** max(t, 0)

    @property
    def half_life(self) -> float:
        """Steps until the value halves (``inf`` for ``rate == 1``)."""
        return math.inf if self.rate == 1.0 else math.log(0.5) / math.log(self.rate)


# =======================================================================================
# Checkpoint reading: finite arrays only
# =======================================================================================
class CheckedReader(Reader):
    """A :class:`~u2dmarkov.util.checkpoint.Reader` that refuses non-finite float arrays.

    A checkpoint written by a run that diverged would otherwise load and carry NaN weights
    into every later run.
    """

    def array(self, key, shape, dtype, finite=True):
        arr = super().array(key, shape, dtype)
        if finite and arr.dtype.kind == "f":
            bad = ~np.isfinite(arr)
            if bad.any():
                idx = tuple(int(i) for i in np.argwhere(bad)[0])
                self.fail(f"array {key!r} holds {int(bad.sum())} non-finite value(s) "
                          f"({arr[idx]!r} at index {idx}): the run that wrote it diverged; "
                          f"resume from an earlier checkpoint with a smaller learning rate")
        return arr
