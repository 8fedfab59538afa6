"""u2dmarkov.learn: the learners of the lattice MDP and the one training entry point.

Modules, lowest first (each imports only those before it, and lower layers):

* :mod:`~u2dmarkov.learn.learner`: the learner protocol (configurations, statistics, the
  greedy policy, checkpoints and their finite-array reader);
* :mod:`~u2dmarkov.learn.dense`, :mod:`~u2dmarkov.learn.networks`,
  :mod:`~u2dmarkov.learn.optim`, :mod:`~u2dmarkov.learn.losses`: the layers' products in a
  fixed order (the same bits on every machine), stacked MLPs, the fused Adam/SGD, the TD
  losses and the schedules;
* :mod:`~u2dmarkov.learn.replay`, :mod:`~u2dmarkov.learn.qlearning`: replay memories and the
  deep Q-learning core (epsilon-greedy, TD target and loss, the stacked learners);
* :mod:`~u2dmarkov.learn.dqn` (Algorithm 1), :mod:`~u2dmarkov.learn.coop` (shared DQN, VDN),
  :mod:`~u2dmarkov.learn.pg` (REINFORCE), :mod:`~u2dmarkov.learn.tabular` (tabular IQL);
* :mod:`~u2dmarkov.learn.training`: :func:`~u2dmarkov.learn.training.train`, the one entry
  point, with the loop it runs and the exact references.
"""
