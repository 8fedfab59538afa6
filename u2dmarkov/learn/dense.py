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
reordering any sum, and it adds four terms per pass, ``acc = (((acc + t0) + t1) + t2) +
t3``, still in order, so each partial sum is loaded and stored once per four terms.
Terms whose input is exactly zero (ReLU zeros, the zero entries of a TD gradient) are
skipped: for finite weights adding ``0 * w`` changes no bit of a sum that starts at
``+0`` (it never becomes ``-0``), so skipping is exact, and it halves the work of the
hidden layers.  Hence any loop order or blocking that keeps each sum's order gives the
same bits; the one here was measured fastest at the DQN's sizes (``analysis.bench_dqn``).

Scratch buffers (``acc`` of the largest width, ``idx`` int64 of the largest width + 1) are
the caller's, so the kernels allocate nothing.
"""
from __future__ import annotations

import numba

__all__ = ["forward_layer", "weight_grad_layer", "input_grad_layer", "transpose_layer"]

#: Compiled like the library's other kernels (cached, IEEE division) and without
#: ``fastmath``: that is what fixes the order and the rounding of every sum.
_JIT = dict(cache=True, nogil=True, error_model="numpy")


@numba.njit(inline="always", **_JIT)
def _nonzero(v, n, idx):                                              # pragma: no cover
    """``idx[:m]``: the indices ``i < n`` with ``v[i] != 0``, ascending; returns ``m``."""
    m = 0
    for i in range(n):
        idx[m] = i
        m += v[i] != 0
    return m


@numba.njit(inline="always", **_JIT)
def _add_terms(acc, v, rows, row_len, idx, m, base):                  # pragma: no cover
    """``acc[:row_len] += v[i] * rows[base + i row_len : ...]`` for ``i = idx[0], ...,
    idx[m - 1]`` in that order, four terms per pass."""
    j = 0
    while j + 4 <= m:
        i0, i1, i2, i3 = idx[j], idx[j + 1], idx[j + 2], idx[j + 3]
        v0, v1, v2, v3 = v[i0], v[i1], v[i2], v[i3]
        w0 = rows[base + i0 * row_len:base + (i0 + 1) * row_len]
        w1 = rows[base + i1 * row_len:base + (i1 + 1) * row_len]
        w2 = rows[base + i2 * row_len:base + (i2 + 1) * row_len]
        w3 = rows[base + i3 * row_len:base + (i3 + 1) * row_len]
        for o in range(row_len):
            acc[o] = acc[o] + v0 * w0[o] + v1 * w1[o] + v2 * w2[o] + v3 * w3[o]
        j += 4
    while j < m:
        i = idx[j]
        vi = v[i]
        w = rows[base + i * row_len:base + (i + 1) * row_len]
        for o in range(row_len):
            acc[o] = acc[o] + vi * w[o]
        j += 1


@numba.njit(**_JIT)
def forward_layer(x, p, off, n_in, n_out, y, relu, acc, idx):        # pragma: no cover
    """``y[a, b, :n_out] = g(sum_i x[a', b, i] W_a[i, :])`` over ``i = 0, ..., n_in`` in order
    (validated inputs, no checks): ``x`` ``(A or 1, B, >= n_in + 1)`` with ``x[..., n_in]
    = 1`` (``a' = 0`` for a shared input), ``y`` ``(A, B, >= n_out)``; ``g`` is ReLU
    (``0`` where the sum is ``< 0``; NaN stays NaN) if ``relu``, else the identity."""
    shared = x.shape[0] == 1
    for a in range(p.shape[0]):
        xa = x[0] if shared else x[a]
        pa = p[a]
        for b in range(x.shape[1]):
            xb = xa[b]
            m = _nonzero(xb, n_in + 1, idx)
            for o in range(n_out):
                acc[o] = 0
            _add_terms(acc, xb, pa, n_out, idx, m, off)
            yb = y[a, b]
            for o in range(n_out):
                s = acc[o]
                yb[o] = 0 if relu and s < 0 else s


@numba.njit(**_JIT)
def weight_grad_layer(x, d, off, n_in, n_out, g, idx):               # pragma: no cover
    """``G_a[i, o] = sum_b x[a', b, i] d[a, b, o]`` over ``b`` in order, into the layer's
    block of ``g`` (``(A, n)``, the gradients' layout of ``p``) for ``i = 0, ..., n_in`` (the
    last row: the bias gradient) (validated inputs, no checks).  Four batch rows per pass
    over the rows ``i`` that any of them has a non-zero input for."""
    shared = x.shape[0] == 1
    batch = x.shape[1]
    for a in range(g.shape[0]):
        xa = x[0] if shared else x[a]
        da = d[a]
        ga = g[a]
        for k in range(off, off + (n_in + 1) * n_out):
            ga[k] = 0
        b = 0
        while b + 4 <= batch:
            x0, x1, x2, x3 = xa[b], xa[b + 1], xa[b + 2], xa[b + 3]
            d0, d1, d2, d3 = da[b], da[b + 1], da[b + 2], da[b + 3]
            m = 0
            for i in range(n_in + 1):
                idx[m] = i
                m += (x0[i] != 0) | (x1[i] != 0) | (x2[i] != 0) | (x3[i] != 0)
            for j in range(m):
                i = idx[j]
                v0, v1, v2, v3 = x0[i], x1[i], x2[i], x3[i]
                gi = ga[off + i * n_out:off + (i + 1) * n_out]
                for o in range(n_out):
                    gi[o] = gi[o] + v0 * d0[o] + v1 * d1[o] + v2 * d2[o] + v3 * d3[o]
            b += 4
        while b < batch:
            xb = xa[b]
            db = da[b]
            m = _nonzero(xb, n_in + 1, idx)
            for j in range(m):
                i = idx[j]
                v = xb[i]
                gi = ga[off + i * n_out:off + (i + 1) * n_out]
                for o in range(n_out):
                    gi[o] = gi[o] + v * db[o]
            b += 1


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
            m = _nonzero(db, n_out, idx)
            for i in range(n_in):
                acc[i] = 0
            _add_terms(acc, db, wa, n_in, idx, m, 0)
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
