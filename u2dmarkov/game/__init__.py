"""u2dmarkov.game: the multi-UAV lattice MDP, its fixed policies and its exact references.

Modules, lowest first (each imports only those before it, and lower layers):

* :mod:`~u2dmarkov.game.lattice`: the action order (``ACTIONS``, ``HOVER``,
  ``N_ACTIONS``), the availability rule and one UAV's :class:`~u2dmarkov.game.lattice.Lattice`;
* :mod:`~u2dmarkov.game.tables`: the per-move tables of the link quantities and their fill;
* :mod:`~u2dmarkov.game.observations`: what the agents observe (the joint or the local
  vector);
* :mod:`~u2dmarkov.game.env`: :class:`~u2dmarkov.game.env.LatticeEnv`, the PettingZoo
  parallel environment (:func:`~u2dmarkov.game.env.parallel_env`), and its experiment
  helpers;
* :mod:`~u2dmarkov.game.policies`: fixed policies and the greedy evaluation;
* :mod:`~u2dmarkov.game.wrappers`: adapters for outside learners (Stable-Baselines3 and
  MaskablePPO through SuperSuit; an SB3 model as a policy);
* :mod:`~u2dmarkov.game.optimum`: the exact single-UAV optimum;
* :mod:`~u2dmarkov.game.equilibrium`: exploitability, best-response dynamics and the
  cooperative references.

It imports :mod:`u2dmarkov.markov` and the layers below (docs/architecture.md).
"""
