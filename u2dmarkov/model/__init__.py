"""u2dmarkov.model: the formulas of the paper's Section II, vectorised, and the one compiled
per-point link kernel.

* :mod:`~u2dmarkov.model.params`: ``Params`` (Table III) and the checks that know it;
* :mod:`~u2dmarkov.model.marcum`, :mod:`~u2dmarkov.model.fading`,
  :mod:`~u2dmarkov.model.channel`, :mod:`~u2dmarkov.model.sensing`: Marcum Q, fading laws,
  the UMi-AV channel, sensing (eqs. 1-4, 9-10);
* :mod:`~u2dmarkov.model.kernel` and :mod:`~u2dmarkov.model.link`: the compiled kernel and the
  one builder of the per-frame and per-cycle link state;
* :mod:`~u2dmarkov.model.transmission`: STPs, outages, rates, mode selection (eqs. 4-6,
  Proposition 1);
* :mod:`~u2dmarkov.model.reference` (slow independent references),
  :mod:`~u2dmarkov.model.topology`, :mod:`~u2dmarkov.model.scenario`.

It imports only :mod:`u2dmarkov.util` (docs/architecture.md).
"""
