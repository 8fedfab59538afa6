"""The products of the dense layers of :mod:`u2dmarkov.learn.networks` in a fixed summation
order, compiled with numba: a network's outputs, gradients and hence its training are the
same bits on every x86-64 machine.

Why not BLAS: a float32 GEMM's sums are split and ordered by the BLAS kernel, which OpenBLAS
picks by CPU (``OPENBLAS_CORETYPE``), and by the thread count; a DQN run then ends with other
weights on another machine (docs/decisions.md, D37).

The kernels (validated inputs, no checks) work on the stacked layout of
:class:`~u2dmarkov.learn.networks.MLPStack`: ``p`` is the C-contiguous ``(A, n)`` array of
the ``A`` networks' flat parameters and layer ``[W; b]`` is the ``(n_in + 1, n_out)`` block
at offset ``off`` of each row (the bias is the last row, its input the constant 1).
Every output is one sum over the reduction index in ascending order, one IEEE product and
one IEEE addition per term (numba without fast-math: no reassociation, no fused
multiply-add), so neither the SIMD width nor the CPU changes a bit.  The loops are in
"axpy form": the innermost loop runs over the output columns, which vectorises without
reordering any sum.  Terms whose input is exactly zero (ReLU zeros, the zero entries of a
TD gradient) are skipped: for finite weights adding ``0 * w`` changes no bit of a sum
that starts at ``+0``, so skipping is exact, and it halves the work of the hidden layers.

Scratch buffers (``acc`` of the largest width, ``idx`` int64 of the largest width + 1) are
the caller's, so the kernels allocate nothing.
"""
from __future__ import annotations

import numba

__all__ = ["forward_layer", "weight_grad_layer", "input_grad_layer", "transpose_layer"]

#: Compiled like the library's other kernels (cached, IEEE division) and without
#: ``fastmath``: that is what fixes the order and the rounding of every sum.
_JIT = dict(cache=True, nogil=True, error_model="numpy")
#: Input rows per cache block of :func:`forward_layer` and of :func:`weight_grad_layer`
#: (measured at the DQN's layer sizes; any value gives the same bits).
_FORWARD_CHUNK = 32
_GRAD_CHUNK = 16


@numba.njit(**_JIT)
def _nonzero(v, lo, hi, idx):                                         # pragma: no cover
    """``idx[:m]``: the indices ``lo <= i < hi`` with ``v[i] != 0``, ascending; returns
    ``m``."""
    m = 0
    for i in range(lo, hi):
        idx[m] = i
        m += v[i] != 0
    return m


@numba.njit(**_JIT)
def forward_layer(x, p, off, n_in, n_out, y, relu, acc, idx):        # pragma: no cover
    """``y[a, b, :n_out] = g(sum_i x[a', b, i] W_a[i, :])`` over ``i = 0 .. n_in`` in order
    (validated inputs, no checks): ``x`` ``(A or 1, B, >= n_in + 1)`` with ``x[..., n_in]
    = 1`` (``a' = 0`` for a shared input), ``y`` ``(A, B, >= n_out)``; ``g`` is ReLU
    (``0`` where the sum is ``< 0``; NaN stays NaN) if ``relu``, else the identity.

    The inputs go in chunks of :data:`_FORWARD_CHUNK`, each chunk's weight rows used by
    every batch row while they are in cache; the sums still run over ``i`` in order."""
    shared = x.shape[0] == 1
    for a in range(p.shape[0]):
        xa = x[0] if shared else x[a]
        pa = p[a]
        ya = y[a]
        for b in range(x.shape[1]):
            for o in range(n_out):
                ya[b, o] = 0
        for i0 in range(0, n_in + 1, _FORWARD_CHUNK):
            i1 = min(i0 + _FORWARD_CHUNK, n_in + 1)
            for b in range(x.shape[1]):
                xb = xa[b]
                m = _nonzero(xb, i0, i1, idx)
                if m == 0:
                    continue
                yb = ya[b]
                for o in range(n_out):
                    acc[o] = yb[o]
                for j in range(m):
                    i = idx[j]
                    v = xb[i]
                    w = pa[off + i * n_out:off + (i + 1) * n_out]
                    for o in range(n_out):
                        acc[o] = acc[o] + v * w[o]
                for o in range(n_out):
                    yb[o] = acc[o]
        if relu:
            for b in range(x.shape[1]):
                yb = ya[b]
                for o in range(n_out):
                    if yb[o] < 0:
                        yb[o] = 0


@numba.njit(**_JIT)
def weight_grad_layer(x, d, off, n_in, n_out, g, idx):               # pragma: no cover
    """``G_a[i, o] = sum_b x[a', b, i] d[a, b, o]`` over ``b`` in order, into the layer's
    block of ``g`` (``(A, n)``, the gradients' layout of ``p``) for ``i = 0 .. n_in`` (the
    last row: the bias gradient) (validated inputs, no checks).  The rows ``i`` go in
    chunks of :data:`_GRAD_CHUNK` that stay in cache while every ``b`` adds to them."""
    shared = x.shape[0] == 1
    for a in range(g.shape[0]):
        xa = x[0] if shared else x[a]
        da = d[a]
        ga = g[a]
        for k in range(off, off + (n_in + 1) * n_out):
            ga[k] = 0
        for i0 in range(0, n_in + 1, _GRAD_CHUNK):
            i1 = min(i0 + _GRAD_CHUNK, n_in + 1)
            for b in range(x.shape[1]):
                xb = xa[b]
                db = da[b]
                m = _nonzero(xb, i0, i1, idx)
                for j in range(m):
                    i = idx[j]
                    v = xb[i]
                    gi = ga[off + i * n_out:off + (i + 1) * n_out]
                    for o in range(n_out):
                        gi[o] = gi[o] + v * db[o]


@numba.njit(**_JIT)
def input_grad_layer(d, wt, n_in, n_out, act, prev, acc, idx):       # pragma: no cover
    """``prev[a, b, i] = sum_o d[a, b, o] W_a[i, o]`` over ``o`` in order where
    ``act[a, b, i] > 0``, else 0 (the ReLU derivative of the layer's input ``act``), for
    ``i < n_in``; ``wt`` ``(A, n_out * n_in)`` holds ``W_a`` transposed
    (:func:`transpose_layer`) (validated inputs, no checks)."""
    for a in range(d.shape[0]):
        wa = wt[a]
        for b in range(d.shape[1]):
            db = d[a, b]
            m = _nonzero(db, 0, n_out, idx)
            for i in range(n_in):
                acc[i] = 0
            for j in range(m):
                o = idx[j]
                v = db[o]
                w = wa[o * n_in:(o + 1) * n_in]
                for i in range(n_in):
                    acc[i] = acc[i] + v * w[i]
            ab = act[a, b]
            pb = prev[a, b]
            for i in range(n_in):
                pb[i] = acc[i] if ab[i] > 0 else 0


@numba.njit(**_JIT)
def transpose_layer(p, off, n_in, n_out, wt):                        # pragma: no cover
    """``wt[a]`` = the layer's weights ``W_a`` (without the bias row) transposed, ``(n_out,
    n_in)`` flat (validated inputs, no checks)."""
    for a in range(p.shape[0]):
        pa = p[a]
        wa = wt[a]
        for i in range(n_in):
            row = pa[off + i * n_out:off + (i + 1) * n_out]
            for o in range(n_out):
                wa[o * n_in + i] = row[o]
