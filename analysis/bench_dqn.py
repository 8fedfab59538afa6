"""Benchmark of one DQN update step: u2dmarkov.dqn (NumPy) against PyTorch CPU.

The step is the one of Algorithm 1 at the paper's sizes: mini-batch D = 50 drawn from a
full replay memory of M = 3000, network 30-500-250-120-27 (Z = 3), target-network forward
on s' with the next-state action mask and max, MSE loss on Q(s, a), backward, Adam.
Both sides run with the same BLAS/intra-op thread count (``--threads``, default 1: on a
shared machine a second BLAS thread mostly waits for a busy core), and are timed in
alternating blocks so that load changes hit both alike.  Prints medians and the ratio.

A second part shows that the step time stays flat when ReLU units die: after 100 steps
60 % of the units of the first two hidden layers are killed (bias -1e3), so their
gradients are exactly 0 and Adam's first moment decays geometrically.  Without the
subnormal flush (``flush_threshold=0``) the moments turn subnormal and the step slows down;
with the default flush it does not.

PyTorch is optional (``pip install torch``); without it only the NumPy side runs.

Run: ``python3 analysis/bench_dqn.py [--threads N] [--steps N] [--drift-steps N]``.
"""
from __future__ import annotations

import argparse
import os
import time

import numpy as np

from u2dmarkov.dqn import DQNAgent, DQNConfig

OBS_DIM, N_ACTIONS, MEMORY, BATCH = 30, 27, 3000, 50


# ---------------------------------------------------------------------------------------
# environment: BLAS and threads
# ---------------------------------------------------------------------------------------
def _blas_report(threads):
    """Limit BLAS threads to ``threads`` (threadpoolctl if available) and describe BLAS."""
    try:
        from threadpoolctl import threadpool_info, threadpool_limits
    except ImportError:
        threadpool_limits = threadpool_info = None
    if threadpool_limits is not None:
        limiter = threadpool_limits(limits=threads)
        pools = [f"{p.get('internal_api')} {p.get('version')} ({p.get('architecture')}), "
                 f"{p.get('num_threads')} threads" for p in threadpool_info()
                 if p.get("user_api") == "blas"]
        return limiter, "; ".join(pools) or "no BLAS pool found by threadpoolctl"
    try:
        cfg = np.show_config(mode="dicts")["Build Dependencies"]["blas"]
        desc = f"{cfg.get('name')} {cfg.get('version')}"
    except Exception:          # noqa: BLE001 - purely informational
        desc = "unknown BLAS"
    env = {k: os.environ[k] for k in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS",
                                      "MKL_NUM_THREADS") if k in os.environ}
    return None, (f"{desc}; threadpoolctl missing, cannot limit threads at run time "
                  f"(environment: {env or 'no *_NUM_THREADS set'}, {os.cpu_count()} CPUs)")


def _fill_memory(rng):
    """Random transitions: states in [0, 1], ~70 % of moves available, 5 % terminal."""
    obs = rng.random((MEMORY, OBS_DIM)).astype(np.float32)
    nxt = rng.random((MEMORY, OBS_DIM)).astype(np.float32)
    mask = rng.random((MEMORY, N_ACTIONS)) < 0.7
    mask[:, 13] = True                       # "stay" is always available
    act = rng.integers(0, N_ACTIONS, MEMORY)
    rew = rng.random(MEMORY).astype(np.float32)
    term = rng.random(MEMORY) < 0.05
    return obs, act, rew, nxt, mask, term


def _numpy_agent(data, **overrides):
    agent = DQNAgent(OBS_DIM, N_ACTIONS, DQNConfig(**overrides))
    mem = agent.memory
    for name, arr in zip(("obs", "action", "reward", "next_obs", "next_mask", "terminal"), data):
        getattr(mem, name)[...] = arr
    mem.size, mem.position = MEMORY, 0
    return agent


# ---------------------------------------------------------------------------------------
# the PyTorch step (imported lazily; torch is never a dependency of the library)
# ---------------------------------------------------------------------------------------
def _torch_step_factory(torch, data, threads, seed=0):
    nn = torch.nn
    torch.set_num_threads(threads)
    torch.manual_seed(seed)
    sizes = (OBS_DIM, 500, 250, 120, N_ACTIONS)
    layers = []
    for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:])):
        layers.append(nn.Linear(a, b))
        if i < len(sizes) - 2:
            layers.append(nn.ReLU())
    q_net = nn.Sequential(*layers)
    target = nn.Sequential(*[type(m)(m.in_features, m.out_features) if isinstance(m, nn.Linear)
                             else nn.ReLU() for m in layers])
    target.load_state_dict(q_net.state_dict())
    opt = torch.optim.Adam(q_net.parameters(), lr=1e-3)
    obs, act, rew, nxt, mask, term = (torch.from_numpy(np.ascontiguousarray(a)) for a in data)
    act = act.long()
    not_term = (~term).float()
    gen = torch.Generator().manual_seed(seed)
    state = {"updates": 0}

    def step():
        idx = torch.randint(0, MEMORY, (BATCH,), generator=gen)
        s, a, r, s2 = obs[idx], act[idx], rew[idx], nxt[idx]
        m2, nt = mask[idx], not_term[idx]
        with torch.no_grad():
            q2 = target(s2).masked_fill_(~m2, float("-inf")).max(dim=1).values
            y = r + 0.9 * nt * q2
        q = q_net(s).gather(1, a[:, None]).squeeze(1)
        loss = torch.nn.functional.mse_loss(q, y)
        opt.zero_grad()
        loss.backward()
        for g in opt.param_groups:
            g["lr"] = 1e-3 * 0.9998 ** state["updates"]
        opt.step()
        state["updates"] += 1
        if state["updates"] % 30 == 0:
            target.load_state_dict(q_net.state_dict())
        return loss

    return step


def _time_block(fn, n):
    out = np.empty(n)
    for i in range(n):
        t0 = time.perf_counter()
        fn()
        out[i] = time.perf_counter() - t0
    return out


def compare_with_torch(threads, steps, rng):
    """Median step time [ms] of NumPy and (if available) PyTorch, timed in alternation."""
    data = _fill_memory(rng)
    agent = _numpy_agent(data)
    try:
        import torch
    except ImportError:
        torch = None
        print("PyTorch not installed: skipping the comparison (pip install torch)")
    torch_step = None if torch is None else _torch_step_factory(torch, data, threads)
    for _ in range(50):                                   # warm-up
        agent.update()
        if torch_step is not None:
            torch_step()
    block = 100
    t_np, t_torch = [], []
    for _ in range(max(1, steps // block)):
        t_np.append(_time_block(agent.update, block))
        if torch_step is not None:
            t_torch.append(_time_block(torch_step, block))
    med_np = 1e3 * float(np.median(np.concatenate(t_np)))
    print(f"NumPy   DQN step: median {med_np:.3f} ms over {block * len(t_np)} steps")
    if torch_step is None:
        return med_np, None
    med_t = 1e3 * float(np.median(np.concatenate(t_torch)))
    print(f"PyTorch DQN step: median {med_t:.3f} ms over {block * len(t_torch)} steps "
          f"(torch {torch.__version__}, {torch.get_num_threads()} intra-op threads)")
    print(f"ratio NumPy / PyTorch = {med_np / med_t:.3f}  (goal <= 0.8)")
    return med_np, med_t


def step_time_drift(steps, rng, flush_threshold):
    """Median step time [ms] early and late when units die after 100 steps."""
    agent = _numpy_agent(_fill_memory(rng), flush_threshold=flush_threshold)
    times = np.empty(steps)
    kill = np.random.default_rng(1)
    for i in range(steps):
        if i == 100:                                     # kill 60 % of two hidden layers
            for b in agent.online.biases[:2]:
                b[kill.random(b.size) < 0.6] = -1e3
            agent.target.copy_from(agent.online)
        t0 = time.perf_counter()
        agent.update()
        times[i] = time.perf_counter() - t0
    early = 1e3 * float(np.median(times[200:700]))
    late = 1e3 * float(np.median(times[-500:]))
    m = agent.optimizer.m
    sub = int(np.count_nonzero((m != 0) & (np.abs(m) < np.finfo(np.float32).tiny)))
    label = "flush on " if flush_threshold else "flush off"
    print(f"{label} ({steps} steps): early median {early:.3f} ms (steps 200-700), late "
          f"{late:.3f} ms (last 500), late/early {late / early:.2f}, subnormals in m: {sub}")
    return early, late


def main(argv=None):
    """Run the benchmark; see the module docstring."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=1,
                        help="BLAS / torch intra-op threads for both sides (default 1)")
    parser.add_argument("--steps", type=int, default=2000, help="timed steps per side")
    parser.add_argument("--drift-steps", type=int, default=5000,
                        help="steps of the dead-unit run (0 skips it)")
    parser.add_argument("--no-flush-run", action="store_true",
                        help="also run the dead-unit test with the flush disabled")
    args = parser.parse_args(argv)
    limiter, blas = _blas_report(args.threads)
    print(f"numpy {np.__version__}; BLAS: {blas}")
    print(f"OPENBLAS_CORETYPE={os.environ.get('OPENBLAS_CORETYPE', '(unset)')}; "
          f"threads requested for both sides: {args.threads}")
    rng = np.random.default_rng(0)
    compare_with_torch(args.threads, args.steps, rng)
    if args.drift_steps:
        step_time_drift(args.drift_steps, rng, 1e-30)
        if args.no_flush_run:
            step_time_drift(args.drift_steps, rng, 0.0)
    if limiter is not None:
        limiter.restore_original_limits()


if __name__ == "__main__":
    main()
