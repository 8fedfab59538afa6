"""u2dmarkov: cellular UAV-to-device communications, after Wu, Zhang, Wu and Song.

Formulas broadcast like ``scipy.special``; ``docs/model.md`` gives every formula by the
paper's equation number.  The package is layered, and its subpackages are the layers;
imports run one way only, from a layer to the ones below it (``docs/architecture.md``)::

    util < model < markov < game < learn < runs < results < cli

* :mod:`u2dmarkov.util`: value checks, compiler settings, files, checkpoints, progress;
* :mod:`u2dmarkov.model`: ``Params``, the channel, fading and sensing formulas and the one
  compiled per-cycle link kernel (eqs. 1-6, Proposition 1);
* :mod:`u2dmarkov.markov`: the inner and outer Markov chain, ``cycle()``, the Monte Carlo
  of the protocol and the Fig. 9 maps;
* :mod:`u2dmarkov.game`: the multi-UAV lattice MDP (a PettingZoo parallel env), fixed
  policies and the exact references;
* :mod:`u2dmarkov.learn`: the learners and the one training entry point;
* :mod:`u2dmarkov.runs`: sweeps of runs on any executor, with their folders;
* :mod:`u2dmarkov.results`: figures and tables of results;
* :mod:`u2dmarkov.cli`: the ``u2dmarkov`` command.

The names below are the stable public interface.  They are imported on first use (PEP
562), so ``import u2dmarkov`` and the command's ``--help`` stay light.
"""
from importlib import import_module

from .util.version import __version__

#: Every public name of the package root and the module that defines it.
_EXPORTS = {
    "model.params": ("Params",),
    "model.channel": ("los_probability", "pathloss_free_space", "pathloss_ground",
                      "pathloss_los", "pathloss_nlos"),
    "model.marcum": ("marcum_q1", "marcum_q1_cdf"),
    "model.fading": ("rate_pdf_los", "rate_pdf_nlos", "rayleigh_cdf", "rayleigh_pdf",
                     "rayleigh_sf", "rice_cdf", "rice_pdf", "rice_sf"),
    "model.sensing": ("cycle_positions", "ssp_cycle", "ssp_frame"),
    "model.link": ("LinkState", "link_state", "CycleState", "cycle_state"),
    "model.transmission": ("mode_probabilities", "rate_sf_cellular", "rate_sf_u2d", "stp_air",
                           "stp_cellular", "stp_ground", "stp_total", "stp_u2d", "outage_u2d",
                           "outage_cellular", "outage_total"),
    "markov.inner": ("Absorption", "absorption", "allocate"),
    "markov.matrix": ("format_matrix", "inner_transition_matrices", "matrix_dataframe",
                      "matrix_nbytes", "state_labels"),
    "markov.focal": ("focal_absorption",),
    "markov.cycle": ("CycleResult", "cycle", "utility"),
    "markov.simulate": ("ChainEstimate", "simulate_chain", "ProtocolEstimate",
                        "simulate_protocol"),
    "model.topology": ("Topology", "make_topology", "random_topology", "uniform_disc"),
    "game.env": ("LatticeEnv",),
}
_HOME = {name: module for module, names in _EXPORTS.items() for name in names}

__all__ = [name for names in _EXPORTS.values() for name in names]


def __getattr__(name):
    module = _HOME.get(name)
    if module is None:
        raise AttributeError(f"module 'u2dmarkov' has no attribute {name!r}")
    value = getattr(import_module(f".{module}", __name__), name)
    globals()[name] = value             # later lookups skip this function
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
