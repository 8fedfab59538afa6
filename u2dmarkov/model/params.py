"""Simulation parameters: the paper's Table III as one frozen, validated dataclass.

Every field carries its unit and domain in its docstring.  Construction validates
every field and raises :class:`ValueError` (or :class:`TypeError` for a value of
the wrong kind) naming the field, the value and what is allowed.

Decisions beyond the paper (docs/decisions.md; docs/errata.md, errata 8 and 9):

* ``rice_k_db = 15`` -- the paper never gives the Rician factor; 15 dB is the only
  value TR 36.777 Annex B.1 gives for UMi-AV (Alternative 3).  ``rice_k_model =
  "height"`` uses the UMa-AV Alternative-2 mean ``K_dB(h) = 4.217 lg h + 5.787``
  at the UAV height instead.
* ``fading = "paper"`` reproduces the paper's convention (amplitude linearly in the
  SNR, Rayleigh with sigma = 1); ``"power"`` is the physically consistent one.
* ``delta = 25`` -- Table III's rounding of ``T_c t_f v_max / sqrt(3) = 24.94`` m.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..util.checks import (as_choice, as_ground_positions, as_int, as_positions, as_real,
                           broadcast, refuse)

__all__ = ["Params", "H_MODEL_MIN", "H_MODEL_MAX", "dbm_to_mw", "FADING_CONVENTIONS",
           "RICE_K_MODELS", "POWER_DBM_RANGE", "NOISE_DBM_RANGE", "FC_GHZ_RANGE", "R_TH_MAX",
           "RICE_K_DB_RANGE", "RICE_K_HEIGHT", "CELL_RADIUS_MAX", "DEFAULT", "as_params",
           "as_uav_positions", "as_cycle_geometry"]

#: UMi-AV model validity in UAV height [m]: ``22.5 < h <= 300`` (TR 36.777 Table B-1).
H_MODEL_MIN = 22.5
H_MODEL_MAX = 300.0

FADING_CONVENTIONS = ("paper", "power")
RICE_K_MODELS = ("constant", "height")


def dbm_to_mw(p_dbm):
    """Convert a power from dBm to mW: ``10 ** (p_dbm / 10)``."""
    return 10.0 ** (p_dbm / 10.0)


#: Domains of the fields that enter the link budget, chosen so that every mean SNR
#: ``P - N_0 - L`` stays within double range with a wide margin at any valid geometry
#: (the kernels are tested at these bounds): transmit powers and noise in dBm, the carrier
#: in GHz, the rate threshold in bit/s/Hz (``2^(2 R_th)`` must stay finite).
POWER_DBM_RANGE = (-60.0, 80.0)
NOISE_DBM_RANGE = (-200.0, 0.0)
FC_GHZ_RANGE = (0.1, 100.0)
R_TH_MAX = 50.0
RICE_K_DB_RANGE = (-30.0, 60.0)
#: The largest cell radius [m]: 10 km, twenty times the paper's 500 m and far beyond the
#: small cells the UMi-AV model describes, so that every geometry of the cell (the maps'
#: grids, the lattice, distances and path losses) is finite and computable (a radius of
#: 1e308 m made the maps' axes overflow to NaN).
CELL_RADIUS_MAX = 10_000.0
#: ``rice_k_model = "height"``: ``K_dB(h) = slope lg h + offset`` (TR 36.777 UMa-AV,
#: Alternative 2 mean); the compiled kernel evaluates the same constants.
RICE_K_HEIGHT = (4.217, 5.787)


def _int_field(name, value, lo):
    as_int(value, f"Params.{name}", lo)


def _real_field(name, value, lo=-math.inf, hi=math.inf, **open_ends):
    """A finite real in [lo, hi] (ends open per ``open_ends``), message naming the field."""
    as_real(value, f"Params.{name}", lo, hi, **open_ends)


@dataclass(frozen=True)
class Params:
    """Parameters of the system (Table III of the paper plus the decided gaps).

    All fields are keyword arguments with the paper's values as defaults.  The
    instance is immutable; use :meth:`replace` for a modified copy.

    Examples
    --------
    >>> from u2dmarkov import Params
    >>> p = Params()
    >>> p.n_uavs, p.n_subchannels, p.t_cycle
    (10, 2, 4)
    >>> Params(n_subchannels=0)
    Traceback (most recent call last):
    ...
    ValueError: Params.n_subchannels must be an integer >= 1, got 0
    """

    n_uavs: int = 10
    """Number of UAVs ``N`` [-], integer >= 1."""
    n_subchannels: int = 2
    """Number of subchannels ``K`` [-], integer >= 1 (``K >= N`` allowed: no competition)."""
    p_uav_dbm: float = 10.0
    """UAV transmit power ``P^u`` [dBm], in ``POWER_DBM_RANGE`` = [-60, 80]."""
    p_bs_dbm: float = 41.0
    """BS transmit power ``P^b`` [dBm], in ``POWER_DBM_RANGE`` = [-60, 80]."""
    noise_dbm: float = -85.0
    """Noise power ``N_0`` [dBm], in ``NOISE_DBM_RANGE`` = [-200, 0]."""
    fc_ghz: float = 2.0
    """Carrier frequency ``f_c`` [GHz], in ``FC_GHZ_RANGE`` = [0.1, 100]."""
    h_bs: float = 10.0
    """BS antenna height ``H_0`` [m], in (0, 22.5]: below every UAV height of the UMi-AV
    model (22.5, 300] m, so no UAV can sit at the antenna (the model assumes 10 m)."""
    sensing_factor: float = 5e-4
    """Sensing factor ``lambda`` [1/(s m)], > 0 (eq. 1)."""
    frame_s: float = 2.0
    """Frame duration ``t_f`` [s], > 0."""
    r_th: float = 1.0
    """QoS rate threshold ``R_th`` [bit/s/Hz], in (0, 50]."""
    t_sense: int = 2
    """Frames in the sensing part ``T_s`` [-], integer >= 1."""
    t_trans: int = 2
    """Frames in the transmission part ``T_t`` [-], integer >= 1."""
    discount: float = 0.9
    """Discount factor ``rho`` [-], in [0, 1]."""
    delta: float = 25.0
    """Lattice pitch ``Delta`` [m], > 0 (Table III rounds 24.94 m to 25 m)."""
    h_min: float = 50.0
    """Minimum UAV flying altitude [m], in (22.5, 300] and < ``h_max``."""
    h_max: float = 150.0
    """Maximum UAV flying altitude [m], in (22.5, 300] and > ``h_min``."""
    h_start: float = 100.0
    """Initial UAV altitude, above its device [m], in [``h_min``, ``h_max``]."""
    v_max: float = 5.4
    """Maximum UAV speed ``v_max`` [m/s], > 0."""
    cell_radius: float = 500.0
    """Radius of the circular cell around the BS [m], in (0, ``CELL_RADIUS_MAX``] =
    (0, 10 000]."""
    rice_k_db: float = 15.0
    """Rician factor of the LoS air-to-ground link ``K_ri`` [dB], in [-30, 60].

    Not given in the paper; 15 dB is TR 36.777 Annex B.1, Alternative 3 (UMi-AV).
    Used when ``rice_k_model == "constant"``."""
    fading: str = "paper"
    """Fading convention: ``"paper"`` (amplitude in the SNR, as printed) or ``"power"``."""
    rice_k_model: str = "constant"
    """``"constant"`` (``rice_k_db`` everywhere) or ``"height"``
    (``K_dB(h) = 4.217 lg h + 5.787``, TR 36.777 UMa-AV Alternative 2 mean)."""

    def __post_init__(self):
        for name in ("n_uavs", "n_subchannels", "t_sense", "t_trans"):
            _int_field(name, getattr(self, name), 1)
        for name in ("p_uav_dbm", "p_bs_dbm"):
            _real_field(name, getattr(self, name), *POWER_DBM_RANGE)
        _real_field("noise_dbm", self.noise_dbm, *NOISE_DBM_RANGE)
        _real_field("fc_ghz", self.fc_ghz, *FC_GHZ_RANGE)
        _real_field("h_bs", self.h_bs, 0.0, H_MODEL_MIN, lo_open=True,
                    what=f"in (0, {H_MODEL_MIN}] m (below every UAV height of the model)")
        _real_field("r_th", self.r_th, 0.0, R_TH_MAX, lo_open=True)
        for name in ("sensing_factor", "frame_s", "delta", "v_max"):
            _real_field(name, getattr(self, name), 0.0, lo_open=True)
        _real_field("cell_radius", self.cell_radius, 0.0, CELL_RADIUS_MAX, lo_open=True)
        _real_field("discount", self.discount, 0.0, 1.0)
        for name in ("h_min", "h_max", "h_start"):
            _real_field(name, getattr(self, name), H_MODEL_MIN, H_MODEL_MAX, lo_open=True,
                        what=f"a UAV height in the UMi-AV model's range ({H_MODEL_MIN}, "
                             f"{H_MODEL_MAX}] m")
        if not self.h_min < self.h_max:
            raise ValueError(f"Params.h_min must be < h_max, got h_min={self.h_min!r}, "
                             f"h_max={self.h_max!r}")
        if not self.h_min <= self.h_start <= self.h_max:
            raise ValueError(f"Params.h_start must be in [h_min, h_max] = [{self.h_min!r}, "
                             f"{self.h_max!r}], got {self.h_start!r}")
        _real_field("rice_k_db", self.rice_k_db, *RICE_K_DB_RANGE)
        as_choice(self.fading, "Params.fading", FADING_CONVENTIONS)
        as_choice(self.rice_k_model, "Params.rice_k_model", RICE_K_MODELS)

    # ---- derived quantities (never stored, always consistent) ----
    @property
    def t_cycle(self) -> int:
        """Frames per cycle ``T_c = T_s + T_t`` [-]."""
        return self.t_sense + self.t_trans

    @property
    def p_uav_mw(self) -> float:
        """UAV transmit power [mW]."""
        return dbm_to_mw(self.p_uav_dbm)

    @property
    def p_bs_mw(self) -> float:
        """BS transmit power [mW]."""
        return dbm_to_mw(self.p_bs_dbm)

    @property
    def noise_mw(self) -> float:
        """Noise power [mW]."""
        return dbm_to_mw(self.noise_dbm)

    @property
    def bs_position(self):
        """BS position ``x0 = (0, 0, H_0)`` [m] as a tuple."""
        return (0.0, 0.0, float(self.h_bs))

    @property
    def delta_from_speed(self) -> float:
        """The paper's unrounded pitch ``T_c t_f v_max / sqrt(3)`` [m] (24.94 m for Table III)."""
        return self.t_cycle * self.frame_s * self.v_max / math.sqrt(3.0)

    def rice_k_linear(self, h):
        """Linear Rician factor at UAV height ``h`` [m] (array-like, broadcast).

        ``10 ** (rice_k_db / 10)`` for the constant model, ``10 ** ((4.217 lg h + 5.787) / 10)``
        for the height model.
        """
        h = np.asarray(h, dtype=float)
        if self.rice_k_model == "constant":
            k_db = np.full_like(h, self.rice_k_db)
        else:
            k_db = RICE_K_HEIGHT[0] * np.log10(h) + RICE_K_HEIGHT[1]
        out = 10.0 ** (k_db / 10.0)
        return out[()] if out.ndim == 0 else out

    def replace(self, **changes) -> "Params":
        """A validated copy with ``changes`` applied."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        """The fields as a plain dict (JSON-serialisable)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "Params":
        """Build from a dict; unknown keys raise ``ValueError`` naming them."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise ValueError(f"unknown Params field(s) {unknown}; allowed: {sorted(names)}")
        return cls(**d)


#: The default parameters (Table III), shared: ``Params`` is immutable.
DEFAULT = Params()


# --------------------------------------------------------------------------- checks
def as_params(params) -> Params:
    """``params`` itself if it is a :class:`~u2dmarkov.Params`, ``Params()`` for ``None``.

    Examples
    --------
    >>> as_params(None) is DEFAULT
    True
    >>> as_params({"n_uavs": 2})
    Traceback (most recent call last):
    ...
    TypeError: params must be a u2dmarkov.Params, got dict
    """
    if params is None:
        return DEFAULT
    if not isinstance(params, Params):
        raise TypeError(f"params must be a u2dmarkov.Params, got {type(params).__name__}")
    return params


def as_uav_positions(x, name="uav") -> np.ndarray:
    """UAV positions ``(..., 3)`` with heights in the UMi-AV range (22.5, 300] m."""
    arr = as_positions(x, name)
    h = arr[..., 2]
    bad = ~((h > H_MODEL_MIN) & (h <= H_MODEL_MAX))
    if bad.any():
        refuse(f"{name} heights", h, bad,
               f"in the UMi-AV model's range ({H_MODEL_MIN}, {H_MODEL_MAX}] m")
    return arr


def as_cycle_geometry(start, end, devices, targets, params, batch=True):
    """Validate and broadcast the four ``(..., N, 3)`` arrays of a cycle.

    UAV heights must be in the model's range, devices and targets on the ground, the four
    must broadcast, the UAV axis must have ``params.n_uavs`` entries; with ``batch=False``
    no leading dimensions are allowed.  Returns the broadcast arrays.
    """
    start = as_uav_positions(start, "start")
    end = as_uav_positions(end, "end")
    devices = as_ground_positions(devices, "devices")
    targets = as_ground_positions(targets, "targets")
    shape = "(..., N, 3)" if batch else "(N, 3)"
    try:
        start, end, devices, targets = broadcast(start, end, devices, targets)
    except ValueError as exc:
        raise ValueError(f"start, end, devices and targets must broadcast to {shape}, got "
                         f"{[np.shape(a) for a in (start, end, devices, targets)]}") from exc
    if start.ndim < 2 or (not batch and start.ndim != 2):
        raise ValueError(f"start, end, devices and targets must broadcast to {shape} with a "
                         f"UAV axis{'' if batch else ' and no batch dimensions'}, "
                         f"got shape {start.shape}")
    n = start.shape[-2]
    if n != params.n_uavs:
        raise ValueError(f"the UAV axis has N={n} UAVs but params.n_uavs={params.n_uavs}; "
                         "use params.replace(n_uavs=N)")
    return start, end, devices, targets
