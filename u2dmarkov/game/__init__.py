"""u2dmarkov.game: the multi-UAV trajectory problem (Section V) and its exact references.

* :mod:`~u2dmarkov.game.env`: ``LatticeEnv``, the lattice MDP as a PettingZoo parallel env;
* :mod:`~u2dmarkov.game.policies`: the policy protocol, hover and fly-to-target, the greedy
  evaluation every learner is judged by;
* :mod:`~u2dmarkov.game.optimum`, :mod:`~u2dmarkov.game.equilibrium`: the exact optimum of
  one UAV with the others fixed, iterated best response, exploitability and the
  cooperative references.

It imports :mod:`u2dmarkov.markov` and the layers below (docs/architecture.md).
"""
