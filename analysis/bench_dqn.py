"""Benchmark of the DQN update: u2dmarkov's fixed-order kernels against the same update on
BLAS and against PyTorch CPU, one agent and a team.

The step is the one of Algorithm 1 at the paper's sizes: mini-batch D = 50 drawn from a
full replay memory of M = 3000, network 30-500-250-120-27 (Z = 3), float32, the target
network's forward on s' with the next-state action mask and max (the masked double-forward
target), MSE loss on Q(s, a), backward, Adam.  Compared, at 1 and 2 threads:

* ``fixed 1``: one :class:`u2dmarkov.learn.dqn.DQNAgent` update, the library as it is: the
  layers' products in a fixed summation order (:mod:`u2dmarkov.learn.dense`, numba,
  single-threaded; the same bits on every machine, docs/decisions.md D37);
* ``fixed 10``: one :meth:`u2dmarkov.learn.dqn.MultiAgentDQN.update` of a 10-agent team (the
  agents' networks stacked, one batched pass), reported per agent-update;
* ``blas 1`` / ``blas 10``: the same agent and team with the products as NumPy BLAS calls
  (``np.matmul``, the library before D37; the bits then depend on the BLAS kernel and
  its thread count), everything else unchanged;
* ``torch 1 (fused)`` / ``torch 1 (default)``: the same step in PyTorch with
  ``Adam(fused=True)``, its fastest CPU Adam, and with the default (for-each) Adam;
* ``torch 10 (fused)``: ten such PyTorch agents updated one after the other, per
  agent-update.

Threads are pinned alike for both libraries: ``threadpoolctl`` limits every BLAS/OpenMP
pool loaded in the process (NumPy's OpenBLAS, PyTorch's MKL and OpenMP) and
``torch.set_num_threads`` sets PyTorch's intra-op pool.  Variants are timed in alternating
blocks so that load changes on a shared machine hit all alike; the medians of per-step wall
times are printed with the CPU time per step (``time.process_time``, all threads of the
process).  The GEMM floor is the update's FLOP count divided by the peak single-precision
GEMM rate measured with the same pinning; beside it the time of the update's own products
alone at their real shapes, on BLAS and with the fixed-order kernels (dense random inputs,
so without the zero terms the kernels skip in training).

Targets: the team's cost per agent-update ``<= 1.2 x`` the single agent's (issue 10); the
fixed-order update measured against BLAS and PyTorch (issue 17: the price of the same bits
everywhere).

A last part shows that the step time stays flat when ReLU units die: after 100 steps 60 %
of the units of the first two hidden layers are killed (bias -1e3), so their gradients are
exactly 0 and Adam's moments decay geometrically.  Without the subnormal flush
(``--no-flush-run``, ``flush_threshold=0``) the moments turn subnormal and the step slows
down; with the default flush it does not.

Needs ``pip install -e '.[bench]'`` (threadpoolctl; torch==2.13.0 for the comparison: without
torch only the NumPy side runs).

Run: ``python3 -m analysis.bench_dqn [--threads 1 2] [--steps N] [--drift-steps N]``.
"""
from __future__ import annotations

import argparse
import os
import time

import numpy as np

try:
    from threadpoolctl import threadpool_info, threadpool_limits
except ImportError as exc:                   # pragma: no cover - declared in the bench extra
    raise SystemExit("bench_dqn needs threadpoolctl to pin BLAS threads on both sides: "
                     "pip install -e '.[bench]'") from exc

from u2dmarkov.learn.dense import forward_layer, input_grad_layer, weight_grad_layer
from u2dmarkov.learn.dqn import DQNAgent, DQNConfig, MultiAgentDQN

OBS_DIM, N_ACTIONS, MEMORY, BATCH, TEAM = 30, 27, 3000, 50, 10
SIZES = (OBS_DIM, 500, 250, 120, N_ACTIONS)
DISCOUNT, LR, LR_DECAY, TAU = 0.9, 1e-3, 0.9998, 30


def update_flops(sizes=SIZES, batch=BATCH):
    """FLOPs of one update's GEMMs: forward of the online and of the target network,
    weight gradients of every layer, input gradients of every layer but the first."""
    macs = sum(a * b for a, b in zip(sizes[:-1], sizes[1:]))
    first = sizes[0] * sizes[1]
    return 2 * batch * (3 * macs + (macs - first))


# ---------------------------------------------------------------------------------------
# threads
# ---------------------------------------------------------------------------------------
def describe_pools():
    """The thread pools threadpoolctl sees (BLAS and OpenMP), one line each."""
    return [f"{p.get('user_api')}: {p.get('internal_api')} {p.get('version')} "
            f"({p.get('architecture', p.get('prefix'))}), {p.get('num_threads')} threads"
            for p in threadpool_info()]


def pin(threads, torch):
    """Limit every pool to ``threads`` and PyTorch's intra-op pool alike; returns the
    threadpoolctl limiter (restore with ``.restore_original_limits()``)."""
    limiter = threadpool_limits(limits=threads)
    if torch is not None:
        torch.set_num_threads(threads)
    return limiter


# ---------------------------------------------------------------------------------------
# the NumPy side
# ---------------------------------------------------------------------------------------
def fill_memory(rng):
    """Random transitions: states in [0, 1], ~70 % of moves available, 5 % terminal."""
    obs = rng.random((MEMORY, OBS_DIM)).astype(np.float32)
    nxt = rng.random((MEMORY, OBS_DIM)).astype(np.float32)
    mask = rng.random((MEMORY, N_ACTIONS)) < 0.7
    mask[:, 13] = True                       # "stay" is always available
    act = rng.integers(0, N_ACTIONS, MEMORY)
    rew = rng.random(MEMORY).astype(np.float32)
    term = rng.random(MEMORY) < 0.05
    return obs, act, rew, nxt, mask, term


def _load_memory(memory, data):
    for name, arr in zip(("obs", "action", "reward", "next_obs", "next_mask", "terminal"), data):
        getattr(memory, name)[...] = arr
    memory.size, memory.position = MEMORY, 0


def numpy_agent(data, blas=False, **overrides):
    agent = DQNAgent(OBS_DIM, N_ACTIONS, DQNConfig(**overrides), discount=DISCOUNT)
    _load_memory(agent.memory, data)
    if blas:
        use_blas(agent._core)
    return agent


def numpy_team(data, n=TEAM, blas=False):
    team = MultiAgentDQN([f"uav_{k}" for k in range(n)], OBS_DIM, N_ACTIONS, DQNConfig(),
                         discount=DISCOUNT)
    for agent in team.agents.values():
        _load_memory(agent.memory, data)
    if blas:
        use_blas(team._core)
    return team


# ---------------------------------------------------------------------------------------
# the products on BLAS (the library before D37), for the comparison only
# ---------------------------------------------------------------------------------------
def _blas_forward(self, ws, rows=slice(None)):
    """``MLPStack._forward`` with one ``np.matmul`` per layer (a BLAS GEMM per network)."""
    self._last = ws
    inp = ws.inputs(rows)
    last = len(self.layers) - 1
    for i, layer in enumerate(self.layers):
        out = ws.outs[i][rows]
        np.matmul(inp, layer[rows], out=out)
        if i < last:
            np.maximum(out, 0.0, out=out)
        inp = ws.acts[i][rows]
    return out


def _blas_backward(self, delta, rows=slice(None)):
    """``MLPStack._backward`` with BLAS GEMMs for the weight and the input gradients."""
    ws = self._last
    for i in range(len(self.layers) - 1, -1, -1):
        inp = ws.inputs(rows) if i == 0 else ws.acts[i - 1][rows]
        np.matmul(inp.transpose(0, 2, 1), delta, out=self.grad_layers[i][rows])
        if i > 0:
            prev = ws.deltas[i - 1][rows]
            np.matmul(delta, self.weights[i][rows].transpose(0, 2, 1), out=prev)
            np.multiply(prev, ws.outs[i - 1][rows] > 0.0, out=prev)
            delta = prev
    return self.grad


def use_blas(core):
    """Make a :class:`~u2dmarkov.learn.qlearning.DQNCore`'s networks run their products on
    BLAS (instance methods replaced; nothing else changes)."""
    import types

    for net in (core.online, core.target):
        net._forward = types.MethodType(_blas_forward, net)
        net._backward = types.MethodType(_blas_backward, net)


# ---------------------------------------------------------------------------------------
# the PyTorch step (imported lazily; torch is never a dependency of the library)
# ---------------------------------------------------------------------------------------
def torch_step_factory(torch, data, fused, seed=0):
    """One DQN update in PyTorch, the same computation as ``DQNAgent.update``."""
    nn = torch.nn
    torch.manual_seed(seed)

    def mlp():
        layers = []
        for i, (a, b) in enumerate(zip(SIZES[:-1], SIZES[1:])):
            layers.append(nn.Linear(a, b))
            if i < len(SIZES) - 2:
                layers.append(nn.ReLU())
        return nn.Sequential(*layers)
    q_net, target = mlp(), mlp()
    target.load_state_dict(q_net.state_dict())
    opt = torch.optim.Adam(q_net.parameters(), lr=LR, fused=fused)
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
            y = r + DISCOUNT * nt * q2
        q = q_net(s).gather(1, a[:, None]).squeeze(1)
        loss = torch.nn.functional.mse_loss(q, y)
        opt.zero_grad()
        loss.backward()
        for g in opt.param_groups:
            g["lr"] = LR * LR_DECAY ** state["updates"]
        opt.step()
        state["updates"] += 1
        if state["updates"] % TAU == 0:
            target.load_state_dict(q_net.state_dict())
        return loss

    return step


# ---------------------------------------------------------------------------------------
# timing
# ---------------------------------------------------------------------------------------
def _time_block(fn, n, per):
    """Per-call wall times / ``per`` and the CPU time per call / ``per`` of ``n`` calls."""
    out = np.empty(n)
    c0 = time.process_time()
    for i in range(n):
        t0 = time.perf_counter()
        fn()
        out[i] = (time.perf_counter() - t0) / per
    return out, (time.process_time() - c0) / (n * per)


def time_variants(variants, steps, block=50):
    """``{name: (median wall [ms], median CPU [ms])}`` per agent-update, timed in
    alternating blocks; ``variants`` maps names to ``(fn, updates per call)``."""
    for fn, _ in variants.values():               # warm-up (JIT, caches, allocations)
        for _ in range(20):
            fn()
    walls = {k: [] for k in variants}
    cpus = {k: [] for k in variants}
    for _ in range(max(1, steps // block)):
        for name, (fn, per) in variants.items():
            n = max(1, block // per)
            w, c = _time_block(fn, n, per)
            walls[name].append(w)
            cpus[name].append(c)
    return {k: (1e3 * float(np.median(np.concatenate(walls[k]))),
                1e3 * float(np.median(cpus[k]))) for k in variants}


def _update_shapes():
    """``(m, k, n)`` of every product of one update: per layer the two forwards and the
    weight gradient, and from the second layer on the input gradient."""
    shapes = []
    for i, (fan_in, fan_out) in enumerate(zip(SIZES[:-1], SIZES[1:])):
        shapes += [(BATCH, fan_in, fan_out)] * 2 + [(fan_in, BATCH, fan_out)]
        if i > 0:
            shapes.append((BATCH, fan_out, fan_in))
    return shapes


def kernel_rates(repeats=300):
    """Median time [ms] of the update's products at their real shapes with the fixed-order
    kernels of :mod:`u2dmarkov.learn.dense` on dense random inputs (no zero terms)."""
    rng = np.random.default_rng(0)
    calls = []
    for i, (fan_in, fan_out) in enumerate(zip(SIZES[:-1], SIZES[1:])):
        p = rng.random((1, (fan_in + 1) * fan_out), dtype=np.float32)
        x = rng.random((1, BATCH, fan_in + 1), dtype=np.float32)
        y = np.empty((1, BATCH, fan_out), np.float32)
        d = rng.random((1, BATCH, fan_out), dtype=np.float32)
        g = np.empty_like(p)
        acc = np.empty(max(SIZES) + 1, np.float32)
        idx = np.empty(max(SIZES) + 1, np.int64)
        calls += [(forward_layer, (x, p, 0, fan_in, fan_out, y, True, acc, idx))] * 2
        calls.append((weight_grad_layer, (x, d, 0, fan_in, fan_out, g, idx)))
        if i > 0:
            wt = rng.random((1, fan_in * fan_out), dtype=np.float32)
            prev = np.empty((1, BATCH, fan_in), np.float32)
            calls.append((input_grad_layer, (d, wt, fan_in, fan_out, x, prev, acc, idx)))

    def all_products():
        for fn, args in calls:
            fn(*args)
    for _ in range(10):
        all_products()
    t = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        all_products()
        t.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(t))


def gemm_rates(repeats=30):
    """Median time [ms] of the update's GEMMs at their real shapes (NumPy) and the peak
    single-precision GEMM rate [GFLOP/s] (1024^3)."""
    rng = np.random.default_rng(0)
    n = 1024
    a, b = (rng.random((n, n), dtype=np.float32) for _ in range(2))
    c = np.empty_like(a)
    for _ in range(3):
        np.matmul(a, b, out=c)
    t = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        np.matmul(a, b, out=c)
        t.append(time.perf_counter() - t0)
    peak = 2 * n ** 3 / float(np.median(t)) / 1e9
    mats = [(rng.random((m, k), dtype=np.float32), rng.random((k, q), dtype=np.float32),
             np.empty((m, q), np.float32)) for m, k, q in _update_shapes()]

    def all_gemms():
        for x, y, z in mats:
            np.matmul(x, y, out=z)
    for _ in range(10):
        all_gemms()
    t = []
    for _ in range(repeats * 10):
        t0 = time.perf_counter()
        all_gemms()
        t.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(t)), peak


def compare(threads, steps, torch):
    """One pinned comparison; prints the table and returns ``{name: (wall, cpu)}``."""
    limiter = pin(threads, torch)
    try:
        data = fill_memory(np.random.default_rng(0))
        variants = {"fixed 1": (numpy_agent(data).update, 1),
                    "blas 1": (numpy_agent(data, blas=True).update, 1),
                    f"fixed {TEAM}": (numpy_team(data).update, TEAM),
                    f"blas {TEAM}": (numpy_team(data, blas=True).update, TEAM)}
        if torch is not None:
            variants["torch 1 (fused)"] = (torch_step_factory(torch, data, True), 1)
            variants["torch 1 (default)"] = (torch_step_factory(torch, data, False), 1)
            steps_t = [torch_step_factory(torch, data, True, seed=k) for k in range(TEAM)]

            def torch_team():
                for s in steps_t:
                    s()
            variants[f"torch {TEAM} (fused)"] = (torch_team, TEAM)
        res = time_variants(variants, steps)
        gemm_ms, peak = gemm_rates()
        kernel_ms = kernel_rates()
        flops = update_flops()
        floor = flops / (peak * 1e9) * 1e3
        print(f"\n== {threads} thread(s): " + "; ".join(describe_pools())
              + (f"; torch intra-op {torch.get_num_threads()}" if torch is not None else ""))
        print(f"{'variant':<22}{'median wall [ms]':>18}{'CPU [ms]':>11}   (per agent-update)")
        for name, (wall, cpu) in res.items():
            print(f"{name:<22}{wall:>18.3f}{cpu:>11.3f}")
        print(f"GEMM floor: {flops / 1e6:.1f} MFLOP / {peak:.0f} GFLOP/s peak = "
              f"{floor:.3f} ms; the update's products alone at batch {BATCH}: BLAS "
              f"{gemm_ms:.3f} ms ({flops / gemm_ms / 1e6:.0f} GFLOP/s), fixed-order kernels "
              f"{kernel_ms:.3f} ms ({flops / kernel_ms / 1e6:.0f} GFLOP/s, dense inputs)")
        one, blas_one = res["fixed 1"][0], res["blas 1"][0]
        tm, blas_tm = res[f"fixed {TEAM}"][0], res[f"blas {TEAM}"][0]
        print(f"ratio fixed / BLAS (per update) = {one / blas_one:.3f} (one agent), "
              f"{tm / blas_tm:.3f} (team); CPU {res['fixed 1'][1] / res['blas 1'][1]:.3f}, "
              f"{res[f'fixed {TEAM}'][1] / res[f'blas {TEAM}'][1]:.3f}")
        print(f"ratio team/single (fixed, per update) = {tm / one:.3f}  (target <= 1.2)")
        if torch is not None:
            fused, default = res["torch 1 (fused)"][0], res["torch 1 (default)"][0]
            print(f"ratio fixed / PyTorch fused   = {one / fused:.3f}; BLAS / PyTorch fused "
                  f"= {blas_one / fused:.3f}")
            print(f"ratio fixed / PyTorch default = {one / default:.3f}")
            print(f"ratio fixed team / PyTorch team (fused, in turn) = "
                  f"{tm / res[f'torch {TEAM} (fused)'][0]:.3f}")
        print(f"update / GEMM floor = {one / floor:.2f}; update / its products = "
              f"{one / kernel_ms:.2f} (fixed), {blas_one / gemm_ms:.2f} (BLAS)")
        return res
    finally:
        limiter.restore_original_limits()


def step_time_drift(steps, thresholds, threads=1):
    """Median step time [ms] early and late when units die after 100 steps, one agent per
    flush threshold and a BLAS agent (flush on) as a control, the agents stepped in
    alternation (so load changes hit all alike; the fixed-order kernels skip the dead
    units' zero terms, so their early steps are fast and any later revival shows)."""
    limiter = pin(threads, None)
    try:
        data = fill_memory(np.random.default_rng(0))
        agents = [(f"flush {'on ' if t else 'off'}", numpy_agent(data, flush_threshold=t))
                  for t in thresholds]
        agents.append(("blas, flush on", numpy_agent(data, blas=True)))
        times = np.empty((len(agents), steps))
        for i in range(steps):
            for j, (_, agent) in enumerate(agents):
                if i == 100:                             # kill 60 % of two hidden layers
                    kill = np.random.default_rng(1)
                    for b in agent.online.biases[:2]:
                        b[kill.random(b.size) < 0.6] = -1e3
                    agent.target.copy_from(agent.online)
                t0 = time.perf_counter()
                agent.update()
                times[j, i] = time.perf_counter() - t0
    finally:
        limiter.restore_original_limits()
    out = []
    for (label, agent), row in zip(agents, times):
        early = 1e3 * float(np.median(row[200:700]))
        late = 1e3 * float(np.median(row[-500:]))
        m = agent.optimizer.m
        sub = int(np.count_nonzero((m != 0) & (np.abs(m) < np.finfo(np.float32).tiny)))
        print(f"{label} ({steps} steps): early median {early:.3f} ms (steps 200-700), late "
              f"{late:.3f} ms (last 500), late/early {late / early:.2f}, subnormals in m: "
              f"{sub}")
        out.append((early, late))
    return out


def main(argv=None):
    """Run the benchmark; see the module docstring."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2],
                        help="BLAS / torch intra-op threads for both sides (default 1 2)")
    parser.add_argument("--steps", type=int, default=1500,
                        help="timed agent-updates per variant and thread count")
    parser.add_argument("--drift-steps", type=int, default=5000,
                        help="steps of the dead-unit run (0 skips it)")
    parser.add_argument("--no-flush-run", action="store_true",
                        help="also run the dead-unit test with the flush disabled")
    args = parser.parse_args(argv)
    try:
        import torch
    except ImportError:
        torch = None
        print("PyTorch not installed: NumPy only (pip install torch==2.13.0)")
    print(f"numpy {np.__version__}"
          + (f", torch {torch.__version__}" if torch is not None else "")
          + f"; {os.cpu_count()} CPUs; load average {os.getloadavg()[0]:.2f}")
    for threads in args.threads:
        compare(threads, args.steps, torch)
    if args.drift_steps:
        print()
        step_time_drift(args.drift_steps, (1e-30, 0.0) if args.no_flush_run else (1e-30,))


if __name__ == "__main__":
    main()
