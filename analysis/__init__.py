"""One module per paper figure / proposition check; each exposes ``main(out_dir, quick, seed)``.

``ANALYSES`` (in :mod:`analysis.registry`) lists them in the order ``u2dmarkov reproduce`` runs them.
"""
