"""u2dmarkov.markov: the nested Markov chain of the sense-and-send protocol (Sections III-IV).

* :mod:`~u2dmarkov.markov.inputs`, :mod:`~u2dmarkov.markov.inner`,
  :mod:`~u2dmarkov.markov.matrix`: the inner chain by the forward recursion (eqs. 13-14)
  and by explicit matrices (Table II), with the allocation of eq. 8;
* :mod:`~u2dmarkov.markov.focal`: the same chain seen from one UAV;
* :mod:`~u2dmarkov.markov.cycle`: ``cycle()``, the reward and the utility (the outer chain);
* :mod:`~u2dmarkov.markov.simulate`: the Monte Carlo of the chain and of the whole protocol;
* :mod:`~u2dmarkov.markov.mapwork`, :mod:`~u2dmarkov.markov.maps`: the work of a Fig. 9 map
  counted before it is done, the maps and switching points.

It imports only :mod:`u2dmarkov.model` and :mod:`u2dmarkov.util` (docs/architecture.md).
"""
