"""u2dmarkov: cellular UAV-to-device communications, after Wu, Zhang, Wu and Song.

Formulas broadcast like ``scipy.special``; modules follow the paper's sections
(``params``, ``channel``, ``fading``, ``marcum``, ``sensing``, ``link``, ``transmission``,
``chain``, ``simulate``, ``env``, ``policies``, ``optimum``, ``equilibrium``, ``dqn``,
``coop``, ``tabular``, ``pg``); ``docs/model.md`` gives every formula by the paper's
equation number.  The per-cycle arithmetic is one compiled kernel
(:mod:`u2dmarkov.link`) that every consumer calls; argument checks live in
:mod:`u2dmarkov.validation`.  The learning layer lives in the submodules
:mod:`u2dmarkov.env`, :mod:`u2dmarkov.policies`, :mod:`u2dmarkov.optimum`,
:mod:`u2dmarkov.equilibrium` and the learners (:mod:`u2dmarkov.dqn`, :mod:`u2dmarkov.coop`,
:mod:`u2dmarkov.tabular`, :mod:`u2dmarkov.pg`) (it imports the
chain; the chain never imports it); :class:`LatticeEnv` is imported on first use, so
``import u2dmarkov`` (and the ``u2dmarkov`` command's parser) stays free of it.
"""
from .params import Params
from .channel import (los_probability, pathloss_free_space, pathloss_ground, pathloss_los,
                      pathloss_nlos)
from .marcum import marcum_q1, marcum_q1_cdf
from .fading import (rate_pdf_los, rate_pdf_nlos, rayleigh_cdf, rayleigh_pdf, rayleigh_sf,
                     rice_cdf, rice_pdf, rice_sf)
from .sensing import cycle_positions, ssp_cycle, ssp_frame
from .link import CycleState, LinkState, cycle_state, link_state
from .transmission import (mode_probabilities, outage_cellular, outage_total, outage_u2d,
                           rate_sf_cellular, rate_sf_u2d, stp_air, stp_cellular, stp_ground,
                           stp_total, stp_u2d)
from .chain import (Absorption, CycleResult, absorption, allocate, cycle, focal_absorption,
                    format_matrix, inner_transition_matrices, matrix_dataframe, matrix_nbytes,
                    state_labels, utility)
from .simulate import ChainEstimate, ProtocolEstimate, simulate_chain, simulate_protocol
from .topology import Topology, make_topology, random_topology, uniform_disc

__version__ = "0.2.0.dev0"

__all__ = [
    "Params",
    "los_probability", "pathloss_free_space", "pathloss_ground", "pathloss_los", "pathloss_nlos",
    "marcum_q1", "marcum_q1_cdf", "rate_pdf_los", "rate_pdf_nlos", "rayleigh_cdf",
    "rayleigh_pdf", "rayleigh_sf", "rice_cdf", "rice_pdf", "rice_sf",
    "cycle_positions", "ssp_cycle", "ssp_frame",
    "LinkState", "link_state", "CycleState", "cycle_state",
    "mode_probabilities", "rate_sf_cellular", "rate_sf_u2d", "stp_air", "stp_cellular",
    "stp_ground", "stp_total", "stp_u2d", "outage_u2d", "outage_cellular", "outage_total",
    "Absorption", "absorption", "allocate", "focal_absorption", "format_matrix",
    "inner_transition_matrices", "matrix_dataframe", "matrix_nbytes", "state_labels",
    "CycleResult", "cycle", "utility",
    "ChainEstimate", "simulate_chain", "ProtocolEstimate", "simulate_protocol",
    "Topology", "make_topology", "random_topology", "uniform_disc", "LatticeEnv",
]


def __getattr__(name):          # PEP 562: the learning layer on first use
    if name == "LatticeEnv":
        from .env import LatticeEnv

        return LatticeEnv
    raise AttributeError(f"module 'u2dmarkov' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | {"LatticeEnv"})
