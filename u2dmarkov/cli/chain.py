"""``u2dmarkov chain``: the inner chain's absorption for given PU/PC or a geometry.

::

    u2dmarkov chain [--pu JSON --pc JSON | --uav X,Y,Z --dev X,Y ...] [--matrix]
                    [--algorithm recursion|matrix] [Params options ...]

Prints, per UAV, the per-frame PU and PC and the absorption probabilities
(:func:`u2dmarkov.markov.inner.absorption`); ``--matrix`` also prints the explicit
transition matrices with state labels (``N <=`` :data:`MATRIX_PRINT_MAX_UAVS`; without
``--pu/--pc`` the paper's example size with :data:`EXAMPLE_PU`, :data:`EXAMPLE_PC`).  At
most :data:`MAX_FRAMES` frames come from the command line; the chain's work is bounded by
the library itself (:data:`u2dmarkov.markov.inputs.CHAIN_MAX_WORK`).  ``--pu``/``--pc`` are
JSON (nested at most :data:`u2dmarkov.util.checks.JSON_MAX_DEPTH` levels, no repeated keys).

Options the chain would ignore are refused: with ``--pu/--pc``, and for the example of
``--matrix``, every model parameter but ``--n-subchannels`` (``--n-uavs``, ``--t-trans``:
the shape of the arrays says N and T_t); for a geometry (``--uav/--dev``) ``--n-uavs`` (N
is the number of ``--uav``) and the parameters of sensing and of the learning problem,
which the transmission chain never reads.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import reprlib

from ..model.params import Params
from ..util.checks import as_in_cell, parse_json
from .common import (LEARNING_FIELDS, SENSING_FIELDS, add_common, point, point_value,
                     refuse_options, settings)

__all__ = ["add_arguments", "run", "EXAMPLE_PU", "EXAMPLE_PC", "MATRIX_PRINT_MAX_UAVS",
           "MAX_FRAMES"]

#: Illustrative per-frame probabilities of ``chain --matrix`` without ``--pu/--pc``: the
#: paper's example size N = 3, K = 1, T_t = 2 (the paper prints no numbers).
EXAMPLE_PU = [[0.3, 0.5, 0.1], [0.6, 0.2, 0.4]]
EXAMPLE_PC = [[0.2, 0.3, 0.1], [0.1, 0.2, 0.3]]
#: ``--matrix`` prints 3^N rows a frame: keep it readable.
MATRIX_PRINT_MAX_UAVS = 4
#: At most 256 frames T_t given on the command line (the table printed has two columns per
#: frame; a longer chain is a job for ``u2dmarkov.absorption`` from Python).  The chain's
#: work is bounded by the library itself (``inner.CHAIN_MAX_WORK``: a runaway is refused in
#: well under a second, with the limit and the alternatives in the message).
MAX_FRAMES = 256

_DEFAULTS = dict(pu=None, pc=None, uavs=None, devices=None, algorithm="recursion")
_PARAM_FIELDS = tuple(f.name for f in dataclasses.fields(Params))


def _json_matrix(text):
    try:
        return parse_json(text, "the value")
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected a JSON array like [[0.3,0.5],[0.6,0.2]] "
                                         f"(frames x UAVs), got {reprlib.repr(text)}: {exc}")


def add_arguments(p):
    """The options of ``u2dmarkov chain``."""
    p.add_argument("--pu", type=_json_matrix, help="PU per frame and UAV, JSON (T_t x N)")
    p.add_argument("--pc", type=_json_matrix, help="PC per frame and UAV, JSON (T_t x N)")
    p.add_argument("--uav", dest="uavs", type=point, action="append",
                   help="a hovering UAV X,Y,Z [m] (repeat; with --dev per UAV)")
    p.add_argument("--dev", dest="devices", type=point, action="append",
                   help="that UAV's device X,Y [m] (repeat, same order as --uav)")
    p.add_argument("--algorithm", choices=("recursion", "matrix"),
                   help="inner-chain algorithm (default recursion)")
    p.add_argument("--matrix", action="store_true",
                   help="print the explicit transition matrices with state labels "
                        f"(N <= {MATRIX_PRINT_MAX_UAVS}; without --pu/--pc: the paper's "
                        "example size N=3, K=1, T_t=2 with illustrative values)")
    add_common(p, out=False)


def _check_chain_size(t_t):
    if t_t > MAX_FRAMES:
        raise ValueError(f"the inner chain has {t_t} frames; at most {MAX_FRAMES} on the "
                         "command line (use u2dmarkov.absorption from Python)")


def _shape(matrix, key):
    if not (isinstance(matrix, list) and matrix and all(isinstance(r, list) for r in matrix)):
        raise ValueError(f"--{key} must be a JSON array of frames, each an array of UAVs "
                         f"(T_t x N), got {json.dumps(matrix)[:60]}")
    return len(matrix), len(matrix[0])


def _probabilities(s, params, args):
    """``(pu, pc, k)`` of the command line, checked: given, from a geometry (the mode
    probabilities of hovering UAVs, every frame alike), or the example of ``--matrix``."""
    geometry = s["uavs"] is not None or s["devices"] is not None
    given = s["pu"] is not None or s["pc"] is not None
    if geometry and given:
        raise ValueError("give either --pu/--pc or --uav/--dev, not both")
    _refuse_unused(args, geometry, given)
    k = params.n_subchannels
    if geometry:
        dev = s.name("devices", "--dev")
        uavs = [point_value(u, s.name("uavs", "--uav")) for u in (s["uavs"] or [])]
        devs = [as_in_cell(point_value(d, dev), dev, params.cell_radius)
                for d in (s["devices"] or [])]
        if len(uavs) != len(devs) or not uavs:
            raise ValueError(f"give one --dev per --uav, got {len(uavs)} --uav and "
                             f"{len(devs)} --dev")
        _check_chain_size(params.t_trans)

        import numpy as np

        from ..model.transmission import mode_probabilities

        pu, pc = mode_probabilities(np.array(uavs), np.array(devs), params)
        return (np.tile(np.atleast_1d(pu), (params.t_trans, 1)),
                np.tile(np.atleast_1d(pc), (params.t_trans, 1)), k)
    if given:
        if s["pu"] is None or s["pc"] is None:
            raise ValueError("give both --pu and --pc")
        _check_chain_size(_shape(s["pu"], "pu")[0])
        _shape(s["pc"], "pc")
        return s["pu"], s["pc"], k
    if args.matrix:
        return EXAMPLE_PU, EXAMPLE_PC, (k if args.param_n_subchannels else 1)
    raise ValueError("give --pu and --pc, or --uav/--dev pairs, or --matrix")


#: The Params fields each way of giving the chain reads: the geometry's mode
#: probabilities read the link budget, K and T_t (N is the number of --uav); given
#: --pu/--pc, or the example of --matrix, only K.
_ONLY_K = tuple(f for f in _PARAM_FIELDS if f != "n_subchannels")
_NOT_GEOMETRY = ("n_uavs", *SENSING_FIELDS, *LEARNING_FIELDS)


def _refuse_unused(args, geometry, given):
    """Options the chain would ignore are refused (module docstring)."""
    if geometry:
        refuse_options(args, _NOT_GEOMETRY, "to the chain of a geometry (N is the number "
                       "of --uav; the chain reads the link budget, --n-subchannels and "
                       "--t-trans)")
    elif given:
        refuse_options(args, _ONLY_K, "with --pu/--pc (N and T_t are the arrays' shape; of "
                       "the model's parameters only --n-subchannels applies)")
    else:
        refuse_options(args, _ONLY_K, "to the example of --matrix (N = 3, T_t = 2 with "
                       "illustrative values; of the model's parameters only "
                       "--n-subchannels applies)")


def run(args):
    """Run ``u2dmarkov chain`` (module docstring); returns the exit status."""
    s, params = settings(args, _DEFAULTS)
    pu, pc, k = _probabilities(s, params, args)

    import numpy as np
    import pandas as pd

    from ..markov.inner import absorption
    from ..markov.matrix import format_matrix, inner_transition_matrices, state_labels

    res = absorption(pu, pc, k, algorithm=s["algorithm"])
    pu, pc = np.asarray(pu, dtype=float), np.asarray(pc, dtype=float)
    t_t, n = pu.shape
    if args.matrix and n > MATRIX_PRINT_MAX_UAVS:
        raise ValueError(f"--matrix prints 3^N rows a frame; N must be <= "
                         f"{MATRIX_PRINT_MAX_UAVS}, got {n}")
    table = {"UAV": np.arange(n)}
    for t in range(t_t):
        table[f"PU(t={t + 1})"] = pu[t]
        table[f"PC(t={t + 1})"] = pc[t]
    table.update({"p^u_ts": res.u2d, "p^c_ts": res.cellular, "p_tf": res.failed})
    print(f"inner chain: N = {n} UAVs, K = {k} subchannels, T_t = {t_t} frames "
          f"({res.algorithm}); allocation by PU + PC, ties to the lower index")
    print(pd.DataFrame(table).to_string(index=False, float_format=lambda x: f"{x:.6f}"))
    if args.matrix:
        labels = state_labels(n)
        for t, mat in enumerate(inner_transition_matrices(pu, pc, k)):
            print(f"\nframe {t + 1} (T_s + {t + 1}): row state -> next state: probability")
            print(format_matrix(mat, labels))
    return 0
