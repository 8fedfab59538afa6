"""Golden outputs of the library on fixed inputs: a guard for refactoring.

``python3 tests/data/golden/golden.py write`` computes them and writes, beside this file,
``core.npz`` (the numerical core), ``sweep_quick_runs.csv`` (the table of
``examples/sweep_quick.toml``), ``quick_report.json`` (the claims, verdicts and numbers of
``python3 -m analysis --quick``) and ``platform.json`` (what computed them).
``python3 tests/data/golden/golden.py check`` recomputes all three and compares bit for
bit; ``tests/test_golden.py`` does the core and the sweep.  Only public names and commands
are used, so the same script runs unchanged on any layout of the package.

What ``core.npz`` pins (every value deterministic, no timing):

* ``mode_probabilities`` / ``stp_u2d`` / ``stp_cellular`` / ``marcum_q1`` on seeded
  in-cell points, both forms of Proposition 1, both fading conventions and the height K model;
* ``absorption`` (recursion and matrix) and ``focal_absorption`` on seeded inputs;
* ``cycle`` on a seeded topology (one cycle and a batch of cycles), both methods, K = 1..3;
* ``simulate_protocol`` with a seeded generator (the Monte Carlo);
* ``LatticeEnv`` rewards and observations of a seeded walk of valid joint actions;
* ``plane_map`` (Fig. 9(a) at a coarse grid, with the paper's competition).

Regenerate only for a deliberate change of behaviour, and say so in the commit.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[2]
CORE = HERE / "core.npz"
SWEEP = HERE / "sweep_quick_runs.csv"
REPORT = HERE / "quick_report.json"
PLATFORM = HERE / "platform.json"
#: Columns of a runs table that measure time, not results (left out of the comparison).
TIME_COLUMNS = ("train_seconds", "seconds", "cpu_seconds")
#: Columns of a runs table that say where and by what code a row was computed.
PROVENANCE_COLUMNS = ("u2dmarkov", "commit", "dirty", "code_sha", "python", "cpu", "numpy",
                      "blas", "numba")


def _points(rng, n, p):
    r = p.cell_radius * np.sqrt(rng.uniform(0, 1, n))
    a = rng.uniform(0, 2 * np.pi, n)
    uav = np.stack([r * np.cos(a), r * np.sin(a), rng.uniform(p.h_min, p.h_max, n)], -1)
    r = p.cell_radius * np.sqrt(rng.uniform(0, 1, n))
    a = rng.uniform(0, 2 * np.pi, n)
    dev = np.stack([r * np.cos(a), r * np.sin(a), np.zeros(n)], -1)
    return uav, dev


def compute() -> dict:
    """Every golden array, by name."""
    import u2dmarkov as um

    out = {}
    rng = np.random.default_rng(20261219)
    base = um.Params()
    uav, dev = _points(rng, 64, base)
    variants = {"paper": base, "power": base.replace(fading="power"),
                "height": base.replace(rice_k_model="height"),
                "bs46": base.replace(p_bs_dbm=46.0, r_th=1.5)}
    for name, p in variants.items():
        for method in ("exact", "paper"):
            pu, pc = um.mode_probabilities(uav, dev, p, method=method)
            out[f"mode_{name}_{method}_pu"], out[f"mode_{name}_{method}_pc"] = pu, pc
        out[f"stp_u2d_{name}"] = um.stp_u2d(uav, dev, p)
        out[f"stp_cellular_{name}"] = um.stp_cellular(uav, dev, p)
    a, b = rng.uniform(0, 30, 50), rng.uniform(0, 40, 50)
    out["marcum_q1"], out["marcum_q1_cdf"] = um.marcum_q1(a, b), um.marcum_q1_cdf(a, b)

    for i, (t, n, k) in enumerate([(2, 3, 1), (2, 5, 2), (3, 6, 2), (4, 8, 3), (2, 10, 2)]):
        PU = rng.uniform(0, 0.7, (t, n))
        PC = rng.uniform(0, 0.3, (t, n)) * (1 - PU)
        for alg in ("recursion", "matrix") if n <= 8 else ("recursion",):
            r = um.absorption(PU, PC, k, algorithm=alg)
            for f in ("u2d", "cellular", "failed"):
                out[f"absorption_{i}_{alg}_{f}"] = r[f] if isinstance(r, dict) else getattr(r, f)
    fu, fc = rng.uniform(0, 0.8, (7, 2)), rng.uniform(0, 0.2, (7, 2))
    tu, tc = rng.uniform(0, 0.8, (2, 4)), rng.uniform(0, 0.2, (2, 4))
    out["focal_u2d"], out["focal_cellular"] = um.focal_absorption(fu, fc, tu, tc, 2, 2)

    top = um.random_topology(base, np.random.default_rng(0))
    moves = np.array([[25.0, 0, 0], [0, -25, 0], [25, 25, 0], [0, 0, 25], [-25, 0, -25],
                      [0, 0, 0], [25, -25, 25], [-25, -25, 0], [0, 25, 0], [-25, 25, 25]])
    end = top.starts + moves
    for method in ("exact", "paper"):
        res = um.cycle(top.starts, end, top.devices, top.targets, base, method=method)
        for f in ("ssp", "u2d", "cellular", "failed", "reward", "pu", "pc"):
            out[f"cycle_{method}_{f}"] = getattr(res, f)
    batch_end = top.starts[None] + rng.integers(-1, 2, (5, 10, 3)) * np.array([25, 25, 0.0])
    res = um.cycle(top.starts, batch_end, top.devices, top.targets, base)
    out["cycle_batch_reward"] = res.reward
    for k in (1, 3):
        res = um.cycle(top.starts, end, top.devices, top.targets, base.replace(n_subchannels=k))
        out[f"cycle_k{k}_reward"] = res.reward

    p3 = base.replace(n_uavs=3, cell_radius=150.0)
    top3 = um.random_topology(p3, np.random.default_rng(3))
    mc = um.simulate_protocol(top3.starts, top3.starts + [[25, 0, 0], [0, 25, 0], [0, 0, -25]],
                              top3.devices, top3.targets, p3, n_runs=4000,
                              rng=np.random.default_rng(11))
    for f in ("ssp", "u2d", "cellular", "failed", "reward", "reward_se"):
        out[f"mc_{f}"] = getattr(mc, f)

    for name, p, seed in (("n3", p3, 4), ("n10", base, 0)):
        env = um.LatticeEnv.random(p, seed=seed, max_cycles=12)
        walk = np.random.default_rng(seed + 100)
        obs, infos = env.reset(seed=0)
        rewards, observations = [], [obs[env.agents[0]]]
        while env.agents:
            acts = {a: int(walk.choice(np.flatnonzero(infos[a]["action_mask"])))
                    for a in env.agents}
            obs, rew, term, trunc, infos = env.step(acts)
            rewards.append([rew[a] for a in env.possible_agents])
            observations.append(obs[env.possible_agents[0]])
        out[f"env_{name}_rewards"] = np.array(rewards)
        out[f"env_{name}_obs"] = np.array(observations)

    for col, values in _plane_map(base).items():
        out[f"map_{col}"] = values
    return {k: np.asarray(v) for k, v in out.items()}


def _plane_map(p):
    """Fig. 9(a) at a 21-point grid: every column of the map's table, by name."""
    import importlib

    for mod in ("u2dmarkov.markov.maps", "u2dmarkov.maps"):
        try:
            maps = importlib.import_module(mod)
            break
        except ImportError:
            continue
    m = maps.plane_map(params=p, grid=21)
    df = m.df.sort_values(["x", "y"])
    return {c: df[c].to_numpy() for c in df.columns}


def platform_fingerprint() -> dict:
    """What decides the low bits of a result: CPU features, libm, NumPy/BLAS, numba."""
    import platform

    import numba
    import scipy.linalg  # noqa: F401  (loads scipy's BLAS too, so the list is complete)
    import threadpoolctl

    flags = set()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("flags"):
                flags = set(line.split(":", 1)[1].split())
                break
    except OSError:
        pass
    blas = [(i.get("internal_api"), i.get("version"), i.get("architecture"))
            for i in threadpoolctl.threadpool_info() if i.get("user_api") == "blas"]
    return {"machine": platform.machine(), "libc": list(platform.libc_ver()),
            "cpu_features": sorted(flags & {"avx", "avx2", "fma", "avx512f", "sse4_2"}),
            "numpy": np.__version__, "numba": numba.__version__,
            "blas": sorted(list(b) for b in set(blas))}


def sweep_table(out_dir):
    """The runs table of ``examples/sweep_quick.toml`` run into ``out_dir``, sorted by key,
    without the timing columns."""
    import subprocess

    import pandas as pd

    subprocess.run([sys.executable, "-m", "u2dmarkov", "sweep",
                    str(ROOT / "examples" / "sweep_quick.toml"), "--out", str(out_dir),
                    "--quiet"], check=True, capture_output=True)
    df = pd.read_csv(Path(out_dir) / "runs.csv")
    return df.drop(columns=[c for c in TIME_COLUMNS + PROVENANCE_COLUMNS if c in df]).sort_values("key") \
        .reset_index(drop=True)


def report_entries(path):
    """``(analysis, claim, verdict, numbers)`` of every entry of a ``report.json``."""
    import json

    entries = json.loads(Path(path).read_text(encoding="utf-8"))
    return [{"analysis": e["analysis"], "claim": e["claim"], "verdict": e["verdict"],
             "numbers": {k: v for k, v in e["numbers"].items() if k not in TIME_COLUMNS}}
            for e in entries]


def quick_report(out_dir):
    """The report entries of ``python3 -m analysis --quick`` run into ``out_dir``."""
    import subprocess

    subprocess.run([sys.executable, "-m", "analysis", "--quick", "--out", str(out_dir)],
                   check=True, capture_output=True, cwd=ROOT)
    return report_entries(Path(out_dir) / "report.json")


def differing(ref: dict, new: dict) -> list:
    """Names whose arrays are not bit for bit equal (or missing on one side)."""
    names = sorted(set(ref) | set(new))
    return [k for k in names if k not in ref or k not in new
            or not np.array_equal(ref[k], new[k], equal_nan=True)
            or np.asarray(ref[k]).dtype != np.asarray(new[k]).dtype]


def main(argv=None):
    import argparse
    import json
    import tempfile

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("mode", choices=("write", "check"))
    mode = ap.parse_args(argv).mode
    with tempfile.TemporaryDirectory() as tmp:
        core = compute()
        sweep = sweep_table(Path(tmp) / "sweep")
        report = quick_report(Path(tmp) / "quick")
    if mode == "write":
        np.savez_compressed(CORE, **core)
        SWEEP.write_text(sweep.to_csv(index=False), encoding="utf-8")
        REPORT.write_text(json.dumps(report, indent=1) + "\n", encoding="utf-8")
        PLATFORM.write_text(json.dumps(platform_fingerprint(), indent=1) + "\n",
                            encoding="utf-8")
        print(f"wrote {len(core)} core arrays, {len(sweep)} sweep rows, {len(report)} "
              f"report entries to {HERE}")
        return 0
    with np.load(CORE) as z:
        bad = differing({k: z[k] for k in z.files}, core)
    ref_sweep = SWEEP.read_text(encoding="utf-8")
    sweep_ok = ref_sweep == sweep.to_csv(index=False)
    ref_report = json.loads(REPORT.read_text(encoding="utf-8"))
    report_bad = [r["claim"] for r, n in zip(ref_report, report) if r != n]
    report_bad += ["(entry count)"] if len(ref_report) != len(report) else []
    print(f"core: {len(core) - len(bad)} of {len(core)} arrays bit for bit equal"
          + (f"; differ: {bad}" if bad else ""))
    print(f"sweep: runs.csv {'equal' if sweep_ok else 'DIFFERS'} ({len(sweep)} rows)")
    print(f"report: {len(report) - len(report_bad)} of {len(ref_report)} entries equal"
          + (f"; differ: {report_bad}" if report_bad else ""))
    same = json.loads(PLATFORM.read_text(encoding="utf-8")) == platform_fingerprint()
    print(f"platform: {'the one that wrote the golden files' if same else 'ANOTHER'}")
    return 0 if not bad and sweep_ok and not report_bad else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
