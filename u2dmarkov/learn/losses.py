"""Losses and schedules of the learners: the TD losses (mean squared error, Huber) with their
gradients, and the epsilon and learning-rate schedules.

Every loss is a mean over the (last) batch axis and comes with its gradient with respect to
the prediction: ``(value, d value / d pred)``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..util.checks import as_int, as_real
from ..util.portable import int_power

__all__ = ["LOSSES", "mse_loss", "huber_loss", "loss_and_grad", "LinearSchedule",
           "ExponentialSchedule"]

#: The losses of :func:`loss_and_grad` (a configuration's ``loss`` field).
LOSSES = ("mse", "huber")


# =======================================================================================
# Losses: (value, d value / d pred), both means over the (last) batch axis
# =======================================================================================
def mse_loss(pred, target):
    """Mean squared error ``mean((pred - target)**2)`` and its gradient ``2 (pred - target) / n``.

    Examples
    --------
    >>> from u2dmarkov.learn.losses import mse_loss
    >>> value, grad = mse_loss([1.0, 3.0], [0.0, 0.0])
    >>> value, grad.tolist()
    (5.0, [1.0, 3.0])
    """
    p, t = _loss_inputs(pred, target)
    value, grad = loss_and_grad(p.ravel() - t.ravel(), "mse", 1.0)
    return float(value), grad.reshape(p.shape)


def huber_loss(pred, target, delta=1.0):
    """Huber loss ``mean(0.5 d**2 if |d| <= delta else delta (|d| - delta/2))``.

    ``d = pred - target``.

    Returns ``(value, gradient)``; the gradient is ``clip(d, -delta, delta) / n``.
    With ``delta = 1`` it is PyTorch's ``smooth_l1_loss``.

    Examples
    --------
    >>> from u2dmarkov.learn.losses import huber_loss
    >>> value, grad = huber_loss([0.5, 3.0], [0.0, 0.0])
    >>> value, grad.tolist()
    (1.3125, [0.25, 0.5])
    """
    p, t = _loss_inputs(pred, target)
    value, grad = loss_and_grad(p.ravel() - t.ravel(), "huber",
                                as_real(delta, "delta", 0.0, lo_open=True))
    return float(value), grad.reshape(p.shape)


def _loss_inputs(pred, target):
    p = np.asarray(pred, dtype=np.result_type(np.asarray(pred).dtype, np.float32))
    t = np.asarray(target, dtype=p.dtype)
    if p.shape != t.shape or p.size == 0:
        raise ValueError(f"pred and target must have the same non-empty shape, got "
                         f"{p.shape} and {t.shape}")
    return p, t


def loss_and_grad(d, kind, delta):
    """Kernel of the losses (validated inputs, no checks): the mean loss ``kind`` (one of
    :data:`LOSSES`, Huber threshold ``delta``) of the errors ``d = pred - target`` over their
    last axis, one value per leading index, and its gradient with respect to ``d``.  What
    :func:`mse_loss`, :func:`huber_loss` and the learners' TD losses compute.

    Examples
    --------
    >>> value, grad = loss_and_grad(np.array([[1.0, 3.0]]), "mse", 1.0)
    >>> value.tolist(), grad.tolist()
    ([5.0], [[1.0, 3.0]])
    """
    n = d.shape[-1]
    if kind == "mse":
        return np.einsum("...i,...i->...", d, d) / n, d * (2.0 / n)
    a = np.abs(d)
    quad = np.minimum(a, delta)
    value = np.einsum("...i,...i->...", quad, a - 0.5 * quad) / n   # 0.5 a^2 or delta (a - delta/2)
    return value, np.clip(d, -delta, delta) * (1.0 / n)


# =======================================================================================
# Schedules
# =======================================================================================
@dataclass(frozen=True)
class LinearSchedule:
    """``start`` -> ``end`` linearly over ``steps`` steps, then constant ``end``.

    Examples
    --------
    >>> from u2dmarkov.learn.losses import LinearSchedule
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

    ``t`` is a step count (an integer, or an integer array for one value per entry; below
    0 counts as 0); the power is :func:`u2dmarkov.util.portable.int_power`, the same bits
    on every machine.

    Examples
    --------
    >>> from u2dmarkov.learn.losses import ExponentialSchedule
    >>> lr = ExponentialSchedule(1e-3, 0.5)
    >>> lr(0), lr(2)
    (0.001, 0.00025)
    """

    initial: float
    rate: float

    def __post_init__(self):
        as_real(self.initial, "initial", 0.0, lo_open=True)
        as_real(self.rate, "rate", 0.0, 1.0, lo_open=True)

    def __call__(self, t):
        t = max(t, 0) if np.ndim(t) == 0 else np.maximum(t, 0)
        return self.initial * int_power(self.rate, t)

    @property
    def half_life(self) -> float:
        """Steps until the value halves (``inf`` for ``rate == 1``)."""
        return math.inf if self.rate == 1.0 else math.log(0.5) / math.log(self.rate)
