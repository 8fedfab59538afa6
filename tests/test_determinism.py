"""The same run seed gives the same bits on any x86-64 machine (docs/decisions.md, D37).

Other machines are emulated on this one, each in a subprocess that runs this file as a
script (``python3 tests/test_determinism.py probe``): short training runs of every learner
family, one tiny sweep of every sweep algorithm (learners, ``vi``, the fixed policies, the
cooperative references, the exploitability), and the learners' kernels on fixed inputs.
Every emulation must give the bits of this process:

* OpenBLAS core types (``OPENBLAS_CORETYPE``: Haswell, Sandybridge, Prescott), i.e. other
  BLAS kernels; checked to take effect (threadpoolctl names the kernel);
* numba compiling for a CPU without AVX or FMA (``NUMBA_CPU_NAME=generic``, in its own
  cache folder, shared by the generic runs: compiling every kernel costs ~15 s of CPU);
* NumPy without its dispatched SIMD paths (``NPY_DISABLE_CPU_FEATURES``, every target
  this CPU has, e.g. ``X86_V3``: NumPy's float32 ``exp``/``log`` differ there).

glibc's own choice (``GLIBC_TUNABLES=glibc.cpu.hwcaps=-AVX2,-FMA,...``: the C library's
``exp``, ``log``, ``pow`` without FMA differ in the last bit for ~0.07 % of arguments) is
emulated too: the learners' own arithmetic must not notice it, but the model layer's
link tables call the C library and differ there by a few ulp -- the documented tolerance,
and a strict xfail that flips once the model stops calling it.
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

HERE = Path(__file__).resolve()
ROOT = HERE.parents[1]
#: Columns of a runs table that measure time (left out of the comparison).
_TIME_COLUMNS = ("train_seconds", "seconds", "cpu_seconds")
#: The learners' short runs: N = 3 in a 100 m cell, 8-cycle episodes, 96 steps (the deep
#: learners update from step 50 on), small networks.
_RUNS = {"dqn": (16, 8), "shared_dqn": (16,), "vdn": (16,), "pg": (16,), "iql": None}
_BUDGET = 96
#: A sweep of every sweep algorithm on one topology and seed.
_SWEEP = {"algos": ["dqn", "shared_dqn", "vdn", "pg", "iql", "vi", "hover", "to-target",
                    "coop-ascent", "coop-bound"],
          "seeds": 1, "topology_seeds": 1, "budget": 64, "max_cycles": 8, "hidden": 1,
          "exploitability": True, "eval_every": 4,
          "params": {"n_uavs": 3, "n_subchannels": 2, "cell_radius": 100.0}}
#: Inputs where glibc's exp with and without FMA differ (found by search; used to check
#: that the glibc emulation takes effect).
_LIBM_PROBE = np.random.default_rng(0).uniform(-30.0, 30.0, 20000)
#: The model's link tables under glibc's non-FMA libm: measured 2e-15 relative at most.
LIBM_TABLE_RTOL = 1e-13


def _digest(*arrays) -> str:
    h = hashlib.sha256()
    for a in arrays:
        a = np.ascontiguousarray(a)
        h.update(str((a.dtype, a.shape)).encode())
        h.update(a.tobytes())
    return h.hexdigest()[:16]


# --------------------------------------------------------------------------- the kernels
def _sequential(terms):
    """``sum_k terms[k]`` in float32, in order ``k = 0, 1, ...``: the reference of every
    output of the dense kernels."""
    acc = np.zeros(terms.shape[1:], np.float32)
    for t in terms:
        acc = (acc + t).astype(np.float32)
    return acc


def test_dense_kernels_sum_each_output_in_ascending_order():
    """Forward, weight and input gradients equal float32 sums in the order of their terms
    bit for bit (zeros in the inputs and gradients included: skipping them is exact)."""
    from u2dmarkov.learn.networks import MLPStack

    rng = np.random.default_rng(11)
    sizes = (7, 40, 33, 5)
    nets = MLPStack(sizes, [np.random.default_rng(k) for k in range(3)])
    x = rng.standard_normal((3, 9, 7)).astype(np.float32)
    x[rng.random(x.shape) < 0.3] = 0.0
    q = nets.forward(x)
    g_out = rng.standard_normal(q.shape).astype(np.float32)
    g_out[rng.random(g_out.shape) < 0.5] = 0.0
    grad = nets.backward(g_out)
    for a in range(3):
        h = np.hstack([x[a], np.ones((9, 1), np.float32)])
        hs = [h]
        for i, w in enumerate(nets.layers):
            z = _sequential(h.T[:, :, None] * w[a][:, None, :])        # (in + 1, B, out)
            h = np.maximum(z, 0) if i < len(nets.layers) - 1 else z
            if i < len(nets.layers) - 1:
                h = np.hstack([h, np.ones((9, 1), np.float32)])
            hs.append(h)
        assert np.array_equal(q[a], h)
        d = g_out[a]
        for i in range(len(nets.layers) - 1, -1, -1):
            gw = _sequential(hs[i][:, :, None] * d[:, None, :])          # over the batch
            assert np.array_equal(nets.grad_layers[i][a], gw), (a, i)
            if i > 0:
                w = nets.weights[i][a]                                   # (in, out)
                prev = _sequential(d.T[:, :, None] * w.T[:, None, :])    # over the outputs
                d = np.where(hs[i][:, :-1] > 0, prev, np.float32(0))
    assert grad is nets.grad


def test_portable_exp_and_log_are_within_one_ulp():
    mpmath = pytest.importorskip("mpmath")
    from u2dmarkov.util.portable import exp, log

    rng = np.random.default_rng(5)
    xs = np.concatenate([rng.uniform(-745.0, 709.0, 400), rng.uniform(-1.0, 1.0, 400),
                         rng.uniform(-1e-8, 1e-8, 50), [0.0, -0.0, 1e-300, -1e-300]])
    mpmath.mp.prec = 120
    ref = np.array([float(mpmath.exp(mpmath.mpf(v))) for v in xs.tolist()])
    ulp = np.spacing(np.abs(ref))
    assert np.all(np.abs(exp(xs) - ref) <= ulp)
    ys = np.exp(rng.uniform(-745.0, 709.0, 800))
    ref = np.array([float(mpmath.log(mpmath.mpf(v))) for v in ys.tolist()])
    assert np.all(np.abs(log(ys) - ref) <= np.spacing(np.abs(ref)))
    assert exp(np.array([-np.inf, np.inf, 710.0, -746.0])).tolist() == [0.0, np.inf, np.inf, 0.0]
    assert np.isnan(exp(np.nan)) and np.isnan(log(-1.0)) and log(0.0) == -np.inf
    assert log(1.0) == 0.0 and exp(0.0) == 1.0 and log(np.inf) == np.inf


def test_int_power_is_binary_powering():
    from u2dmarkov.util.portable import int_power

    n = np.arange(200)
    powers = int_power(0.9998, n)
    for k in (0, 1, 2, 3, 7, 64, 199):
        out, b, e = 1.0, 0.9998, k
        while e:
            out = out * b if e & 1 else out
            b, e = b * b, e >> 1
        assert powers[k] == out == int_power(0.9998, k)
    np.testing.assert_allclose(powers, 0.9998 ** n.astype(float), rtol=1e-14)
    assert int_power(0.5, np.array(3)) == 0.125 and int_power(2.0, 0) == 1.0
    for bad in (-1, np.array([1, -2]), 1.5, np.array([0.5])):
        with pytest.raises(ValueError, match="n must be"):
            int_power(0.9, bad)


# --------------------------------------------------------------------------- the probe
def _env():
    from u2dmarkov import Params
    from u2dmarkov.game.env import LatticeEnv

    env = LatticeEnv.random(Params(n_uavs=3, cell_radius=100.0), seed=5, max_cycles=8)
    env.precompute()
    return env


def _tables(env):
    return [a for t in env._tables for a in (t.pu, t.pc, t.score, t.ssp)]   # noqa: SLF001


def _training_runs(env) -> dict:
    from u2dmarkov.learn.training import learner_config, train

    out = {}
    for algo, hidden in _RUNS.items():
        cfg = learner_config(algo, _BUDGET) if hidden is None else \
            learner_config(algo, _BUDGET, hidden=hidden)
        res = train(cfg, env, _BUDGET, seed=7, eval_every=32)
        out[algo] = {"utilities": [repr(float(u)) for u in res.evaluation.utilities],
                     "weights": _digest(*res.learner.policy_arrays().values()),
                     "history": _digest(res.discounted, res.mean_loss, res.eval_utilities)}
    return out


def _sweep(folder) -> dict:
    import pandas as pd

    from u2dmarkov.runs.execute import run_sweep

    run_sweep(_SWEEP, folder)
    df = pd.read_csv(Path(folder) / "runs.csv").sort_values("key")
    rows = df.drop(columns=[c for c in _TIME_COLUMNS if c in df]).to_csv(index=False)
    curves = {p.name: p.read_text(encoding="utf-8")
              for p in sorted(Path(folder).rglob("*")) if p.is_file()
              and p.name not in ("runs.csv", "spec.json") and p.suffix in (".csv", ".json")}
    return {"rows": rows, "curves": _digest(*[np.frombuffer(v.encode(), np.uint8)
                                              for v in curves.values()]),
            "n_curves": len(curves)}


def _kernels() -> dict:
    """The learners' arithmetic on fixed inputs: the dense kernels (through a stacked
    network's forward and backward), Adam, the portable functions."""
    from u2dmarkov.learn.networks import MLPStack
    from u2dmarkov.learn.optim import Adam
    from u2dmarkov.util.portable import exp, int_power, log

    rng = np.random.default_rng(3)
    nets = MLPStack((30, 500, 250, 120, 27), [np.random.default_rng(k) for k in range(2)])
    x = rng.random((2, 50, 30)).astype(np.float32)
    q = nets.forward(x)
    grad = nets.backward(rng.standard_normal(q.shape).astype(np.float32)).copy()
    opt = Adam(nets.params, lr=1e-3)
    for _ in range(3):
        opt.step(grad)
    z = rng.uniform(-700.0, 700.0, 5000)
    return {"forward": _digest(q), "backward": _digest(grad), "adam": _digest(nets.params),
            "portable": _digest(exp(z), log(np.abs(z)), int_power(0.9998, np.arange(5000)))}


def probe(parts, folder) -> dict:
    """What a subprocess reports: the parts asked for, and what it ran on."""
    import numba
    import threadpoolctl

    out = {"blas": sorted({str(p.get("architecture")) for p in threadpoolctl.threadpool_info()
                           if p.get("user_api") == "blas"}),
           "numba_cpu": numba.config.CPU_NAME or "host",
           "libm": _digest(np.array([math.exp(v) for v in _LIBM_PROBE.tolist()]))}
    env = _env() if {"runs", "tables"} & set(parts) else None
    if "tables" in parts:
        out["tables"] = _digest(*_tables(env))
        np.savez(Path(folder) / "tables.npz", *_tables(env))
    if "runs" in parts:
        out["runs"] = _training_runs(env)
    if "sweep" in parts:
        out["sweep"] = _sweep(Path(folder) / "sweep")
    if "kernels" in parts:
        out["kernels"] = _kernels()
    return out


# --------------------------------------------------------------------------- emulations
def _numpy_targets():
    """The dispatched SIMD targets of NumPy this CPU runs (all of them disabled: NumPy as
    on a CPU with only its baseline)."""
    from numpy._core import _multiarray_umath as mu

    return [t for t in mu.__cpu_dispatch__ if mu.__cpu_features__.get(t)]


def _emulations(generic_cache):
    out = {f"OPENBLAS_CORETYPE={c}": {"OPENBLAS_CORETYPE": c}
           for c in ("Haswell", "Sandybridge", "Prescott")}
    out["NUMBA_CPU_NAME=generic"] = {"NUMBA_CPU_NAME": "generic",
                                     "NUMBA_CACHE_DIR": str(generic_cache)}
    targets = _numpy_targets()
    if targets:
        out["NPY_DISABLE_CPU_FEATURES"] = {"NPY_DISABLE_CPU_FEATURES": " ".join(targets)}
    return out


_EMULATION_NAMES = ["OPENBLAS_CORETYPE=Haswell", "OPENBLAS_CORETYPE=Sandybridge",
                    "OPENBLAS_CORETYPE=Prescott", "NUMBA_CPU_NAME=generic",
                    "NPY_DISABLE_CPU_FEATURES"]
_NO_FMA_LIBM = {"GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX2,-FMA,-AVX,-FMA4,-AVX512F"}


def _run_probe(extra_env, parts, folder) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in
           ("OPENBLAS_CORETYPE", "NUMBA_CPU_NAME", "NPY_DISABLE_CPU_FEATURES",
            "GLIBC_TUNABLES")}
    env.update(extra_env)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")])
    proc = subprocess.run([sys.executable, str(HERE), "probe", str(folder), *parts],
                          env=env, capture_output=True, text=True, timeout=600, check=False)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def here(tmp_path_factory):
    """This process's bits: the reference every emulation must give."""
    return probe(("runs", "sweep", "kernels"), tmp_path_factory.mktemp("here"))


@pytest.fixture(scope="module")
def emulated(tmp_path_factory):
    """Every emulation's probe, two subprocesses at a time (``{name: result}``; the numba
    emulation compiles every kernel it runs, once, into its own cache folder)."""
    import concurrent.futures as cf

    emulations = _emulations(tmp_path_factory.mktemp("numba_generic_cache"))
    with cf.ThreadPoolExecutor(max_workers=2) as pool:
        futures = {name: pool.submit(_run_probe, extra, ("runs", "sweep", "kernels"),
                                     tmp_path_factory.mktemp("emulated"))
                   for name, extra in emulations.items()}
        return {name: (emulations[name], f.result()) for name, f in futures.items()}


@pytest.mark.parametrize("name", _EMULATION_NAMES)
def test_another_machine_gives_the_same_bits(name, here, emulated):
    if name not in emulated:
        pytest.skip(f"{name}: nothing to emulate on this CPU")
    extra, other = emulated[name]
    core = extra.get("OPENBLAS_CORETYPE")
    if core and other["blas"] == here["blas"] and core not in here["blas"]:
        pytest.skip(f"{name} has no effect on this BLAS build (not DYNAMIC_ARCH)")
    if "NUMBA_CPU_NAME" in extra:
        assert other["numba_cpu"] == "generic"
    assert other["kernels"] == here["kernels"], name
    for algo in _RUNS:
        assert other["runs"][algo] == here["runs"][algo], (name, algo)
    assert other["sweep"]["n_curves"] == here["sweep"]["n_curves"] > 0
    assert other["sweep"]["rows"] == here["sweep"]["rows"], name
    assert other["sweep"]["curves"] == here["sweep"]["curves"], name


@pytest.fixture(scope="module")
def no_fma_libm(tmp_path_factory):
    """The probe under glibc's non-FMA libm (skipped where the tunable has no effect)."""
    folder = tmp_path_factory.mktemp("nofma")
    other = _run_probe(_NO_FMA_LIBM, ("kernels", "tables"), folder)
    if other["libm"] == probe((), folder)["libm"]:
        pytest.skip("GLIBC_TUNABLES does not change glibc's exp here")
    return {**other, "folder": folder}


def test_the_learners_arithmetic_ignores_the_c_library(no_fma_libm, here):
    assert no_fma_libm["kernels"] == here["kernels"]


def test_the_link_tables_under_another_libm_stay_within_the_tolerance(no_fma_libm):
    """The documented cross-machine tolerance of the model layer (D37): the link tables of
    a CPU without FMA (glibc's other exp/log) agree to LIBM_TABLE_RTOL."""
    with np.load(no_fma_libm["folder"] / "tables.npz") as z:
        other = [z[f"arr_{k}"] for k in range(len(z.files))]
    mine = _tables(_env())
    assert len(other) == len(mine)
    for a, b in zip(mine, other):
        np.testing.assert_allclose(b, a, rtol=LIBM_TABLE_RTOL, atol=0)


@pytest.mark.xfail(strict=True, reason="the model layer's link kernels call glibc's exp/log, "
                                       "whose non-FMA variant differs in the last bit (D37)")
def test_the_link_tables_ignore_the_c_library(no_fma_libm):
    assert no_fma_libm["tables"] == _digest(*_tables(_env()))


# --------------------------------------------------------------------------- entry point
def _main(argv):
    if argv[0] == "probe":
        print(json.dumps(probe(argv[2:], argv[1])))
    return 0


if __name__ == "__main__":
    sys.exit(_main(sys.argv[1:]))
