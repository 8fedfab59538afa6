"""The reproduction layer: one module per paper figure / proposition check, on top of the
``u2dmarkov`` library (which never imports it).  Run it from a checkout with
``python3 -m analysis`` (:mod:`analysis.__main__`); each module exposes
``main(out_dir, quick, seed)``, and ``ANALYSES`` (in :mod:`analysis.registry`) lists them in
the order the command runs them.
"""
