"""Small float32 neural networks in NumPy: stacked multilayer perceptrons.

What :mod:`u2dmarkov.learn.dqn`, :mod:`u2dmarkov.learn.coop` and :mod:`u2dmarkov.learn.pg`
train (their optimisers are :mod:`u2dmarkov.learn.optim`, their losses
:mod:`u2dmarkov.learn.losses`).  Reading order: the hidden-layer presets, :class:`MLPStack`
(``A`` networks evaluated together), :class:`MLP` (one network), the helpers.

Decisions:

* **Stacked networks.**  The ``A`` networks of a team (one per UAV) have the same layer
  sizes, so they are stored as one ``(A, n)`` parameter array and every layer is a view of
  shape ``(A, in + 1, out)``; a forward pass is one compiled kernel call per layer over the
  agent axis (no Python loop per agent) and one optimiser pass covers every agent's
  parameters.  Row ``k`` of the array is network ``k``'s flat
  parameter vector in the layout of a single :class:`MLP` (per layer the ``(in, out)``
  weights, then the ``out`` biases), so per-agent checkpoints keep their format.
* **Products in a fixed order, no BLAS** (:mod:`u2dmarkov.learn.dense`): every output of
  a layer, every gradient entry is one sum in ascending order of its terms, without fast
  math, so a network computes the same bits on every x86-64 machine, whatever its SIMD
  width, BLAS kernel or thread count (docs/decisions.md, D37).
* **Bias as a weight row.**  The biases of a layer follow its weights in memory, so
  ``[W; b]`` is one ``(in + 1, out)`` matrix, and every activation buffer carries a constant
  column of ones: the bias is the last term of each output's sum and its gradient is the
  last row of the weight gradient (no separate passes).
* **Checkpoints** of an :class:`MLP` (:meth:`MLP.save`) keep their format name
  ``"u2dmarkov.dqn.MLP"`` (older than this module); non-finite weights are refused on load.
* **Threads.**  The kernels are single-threaded; no BLAS is called.
"""
from __future__ import annotations

import math
import numbers
import os

import numpy as np

from ..util.checkpoint import CHECKPOINT_VERSION, atomic_savez, read_npz
from ..util.checks import as_rng
from .dense import forward_layer, input_grad_layer, transpose_layer, weight_grad_layer
from .learner import CheckedReader

__all__ = ["HIDDEN_PRESETS", "FLOAT_DTYPES", "as_hidden", "hidden_sizes", "MLPStack", "MLP"]

#: Hidden layers of the paper's Fig. 7(b), keyed by the number of hidden layers ``Z``.
HIDDEN_PRESETS = {0: (), 1: (250,), 3: (500, 250, 120), 5: (500, 500, 250, 250, 120)}

#: The float dtypes of networks and optimised parameters: float32 for learning, float64
#: for numerical checks.
FLOAT_DTYPES = (np.dtype(np.float32), np.dtype(np.float64))
_FMT_MLP = "u2dmarkov.dqn.MLP"   # the format name predates the split; kept for old files
_ALL = slice(None)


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


class _Workspace:
    """Activation buffers of an :class:`MLPStack` for one batch size.

    ``x`` is the input ``(A or 1, B, in + 1)`` whose last column is 1 (the bias input);
    ``acts[i]`` the output of layer ``i`` (hidden layers with a ones column as well),
    ``outs[i]`` its view without that column, ``deltas`` backward scratch, ``acc`` and
    ``idx`` the kernels' scratch.  ``shared``: one input batch for all networks (``x`` has
    a leading axis of 1).
    """

    def __init__(self, sizes, n_nets, batch, dtype, shared):
        self.shared = shared
        self.x = np.ones((1 if shared else n_nets, batch, sizes[0] + 1), dtype)
        last = len(sizes) - 2
        self.acts = [np.ones((n_nets, batch, s + (i < last)), dtype)
                     for i, s in enumerate(sizes[1:])]
        self.outs = [a[..., :s] for a, s in zip(self.acts, sizes[1:])]
        self.deltas = [np.empty((n_nets, batch, s), dtype) for s in sizes[1:-1]]
        self.acc = np.zeros(max(sizes), dtype)
        self.idx = np.zeros(max(sizes) + 1, np.int64)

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
    >>> from u2dmarkov.learn.networks import MLPStack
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
        self._offsets = np.cumsum([0] + [(a + 1) * b for a, b in zip(sizes[:-1], sizes[1:])])
        self._transposed = {}        # layer -> (A, out * in) scratch of W^T (backward)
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
        params = self.params[rows]
        last = len(self.layers) - 1
        for i, (n_in, n_out) in enumerate(zip(self.sizes[:-1], self.sizes[1:])):
            out = ws.acts[i][rows]
            forward_layer(inp, params, self._offsets[i], n_in, n_out, out, i < last,
                          ws.acc, ws.idx)
            inp = out
        return ws.outs[last][rows]

    def _backward(self, delta, rows=_ALL):
        """Kernel: ``delta`` = d(loss)/d(output) ``(R, B, output)`` (C-contiguous) of the
        last forward of networks ``rows``; fills their rows of :attr:`grad`."""
        ws = self._last
        params, grad = self.params[rows], self.grad[rows]
        for i in range(len(self.layers) - 1, -1, -1):
            n_in, n_out, off = self.sizes[i], self.sizes[i + 1], self._offsets[i]
            inp = ws.inputs(rows) if i == 0 else ws.acts[i - 1][rows]
            weight_grad_layer(inp, delta, off, n_in, n_out, grad, ws.idx)
            if i > 0:
                wt = self._transposed_buffer(i)[rows]
                transpose_layer(params, off, n_in, n_out, wt)
                prev = ws.deltas[i - 1][rows]
                input_grad_layer(delta, wt, n_in, n_out, inp, prev, ws.acc, ws.idx)
                delta = prev
        return self.grad

    def _transposed_buffer(self, i):
        buf = self._transposed.get(i)
        if buf is None:
            buf = self._transposed[i] = np.zeros(
                (self.n_nets, self.sizes[i] * self.sizes[i + 1]), self.dtype)
        return buf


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
    >>> from u2dmarkov.learn.networks import MLP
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
    if dt not in FLOAT_DTYPES:
        raise ValueError(f"dtype must be float32 or float64, got {dtype!r}")
    return dt


def _layer_views(flat, sizes):
    """Per layer the ``(A, in + 1, out)`` view ``[W; b]`` of the ``(A, n)`` array ``flat``."""
    views, off = [], 0
    for a, b in zip(sizes[:-1], sizes[1:]):
        views.append(flat[:, off:off + (a + 1) * b].reshape(flat.shape[0], a + 1, b))
        off += (a + 1) * b
    return views
