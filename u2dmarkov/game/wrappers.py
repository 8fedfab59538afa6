"""Adapters for outside learners: Stable-Baselines3 and sb3-contrib through SuperSuit, and an
SB3 model as the project's :class:`~u2dmarkov.game.policies.Policy`.

SuperSuit turns a PettingZoo parallel env into a vector env with one sub-env per agent
(``pettingzoo_env_to_vec_env_v1``: a parameter-shared policy; ``concat_vec_envs_v1``:
copies side by side).  Its SB3 base (``base_class="stable_baselines3"``, SuperSuit 3.11)
has three gaps, each reproduced in ``tests/test_outside_learners.py``:

* **Truncation.**  Its ``step_wait`` returns ``dones = terminations | truncations`` and
  passes the infos through, but it never sets ``"TimeLimit.truncated"``: the key by which
  SB3 tells a time limit from a terminal state (SB3's own ``DummyVecEnv`` sets it to
  ``truncated and not terminated``).  PPO and MaskablePPO bootstrap a finished episode
  (``reward += gamma V(terminal_observation)``) only where that key is True, and the
  off-policy buffers store it as the "timeout" that keeps the TD target bootstrapped.  So
  the env's time limit (it never terminates) reaches SB3 as a terminal state: the value
  of the last state of every episode is trained towards its reward alone, and every
  advantage of the episode's last cycles is cut there.
* **Masks.**  MaskablePPO reads them with ``env.has_attr("action_masks")`` and
  ``env.env_method("action_masks")``; SuperSuit's wrapper forwards both to its gymnasium
  vector env, which has neither (``AttributeError``).
* **Seeds.**  ``PPO(..., seed=s)`` calls ``env.seed(s)``, forwarded the same way
  (``AttributeError``).

:func:`sb3_vec_env` takes SuperSuit's vector env with the gymnasium base (which keeps
terminations and truncations apart, and puts each agent's last observation in
``infos[i]["terminal_observation"]``) and wraps it in an SB3 ``VecEnv`` that sets
``"TimeLimit.truncated"``, answers ``action_masks()`` from the masks of the latest infos
(also across SuperSuit's subprocesses, ``num_cpus > 1``), and passes seeds on at the next
reset.  :class:`SB3Policy` plays a trained SB3 model in the project's own greedy evaluation
(:func:`u2dmarkov.game.policies.evaluate`).

SuperSuit, Stable-Baselines3 and PyTorch are the ``rl`` extra (``pip install
"u2dmarkov[rl]"``); this module imports them only when called.  docs/pettingzoo.md shows the
routes.
"""
from __future__ import annotations

import functools

import numpy as np
from pettingzoo import ParallelEnv

from .policies import Policy, masked_argmax_rows

__all__ = ["sb3_vec_env", "SB3Policy"]


def sb3_vec_env(env, num_vec_envs=1, *, num_cpus=0):
    """SuperSuit's vector env of ``env`` as a Stable-Baselines3 ``VecEnv`` that keeps
    truncation and serves action masks (module docstring).

    Parameters
    ----------
    env : pettingzoo.ParallelEnv
        E.g. a :class:`~u2dmarkov.game.env.LatticeEnv` (every agent the same spaces; its
        infos carry ``"action_mask"``).
    num_vec_envs : int
        Copies of ``env`` side by side (``concat_vec_envs_v1``); the ``VecEnv`` has
        ``num_vec_envs * N`` sub-envs, one per agent of each copy.
    num_cpus : int
        SuperSuit's worker processes (0: none).

    Returns
    -------
    stable_baselines3.common.vec_env.VecEnv
        With ``action_masks()`` (bool ``(num_envs, 27)``, what MaskablePPO asks
        ``env_method("action_masks")`` for) and ``infos[i]["TimeLimit.truncated"]`` at each
        truncation.
    """
    import supersuit as ss

    if not isinstance(env, ParallelEnv):
        raise TypeError(f"env must be a pettingzoo.ParallelEnv (e.g. a LatticeEnv), got "
                        f"{type(env).__name__}")
    if isinstance(num_vec_envs, bool) or not isinstance(num_vec_envs, int) or num_vec_envs < 1:
        raise ValueError(f"num_vec_envs must be an integer >= 1, got {num_vec_envs!r}")
    venv = ss.concat_vec_envs_v1(ss.pettingzoo_env_to_vec_env_v1(env), num_vec_envs,
                                 num_cpus=num_cpus, base_class="gymnasium")
    return _sb3_vec_env_class()(venv)


@functools.cache
def _sb3_vec_env_class():
    """The ``VecEnv`` subclass of :func:`sb3_vec_env`, defined on first use (SB3 is an
    optional dependency)."""
    from stable_baselines3.common.vec_env import VecEnv

    class SuperSuitSB3VecEnv(VecEnv):
        """SuperSuit's gymnasium vector env as an SB3 ``VecEnv`` (:func:`sb3_vec_env`)."""

        def __init__(self, venv):
            self.venv = venv
            self._masks = None
            super().__init__(venv.num_envs, venv.observation_space, venv.action_space)

        def _keep_masks(self, infos):
            self._masks = np.stack([np.asarray(info["action_mask"], dtype=bool)
                                    for info in infos])

        def reset(self):
            seed = self._seeds[0]
            obs, infos = self.venv.reset(seed=seed, options=self._options[0] or None)
            if len(infos) and not isinstance(infos[0], dict):
                # SuperSuit 3.11's worker processes (num_cpus > 1) return the reset's infos
                # as they travel, per process [(index, info), ...]: unpack them
                from supersuit.vector.multiproc_vec import decompress_info

                infos = decompress_info(self.num_envs, self.venv.idx_starts, infos)
            self.reset_infos = list(infos)
            self._keep_masks(self.reset_infos)
            self._reset_seeds()
            self._reset_options()
            return obs

        def step_async(self, actions):
            self.venv.step_async(actions)

        def step_wait(self):
            obs, rewards, terminations, truncations, infos = self.venv.step_wait()
            infos = list(infos)
            for info, term, trunc in zip(infos, terminations, truncations):
                info["TimeLimit.truncated"] = bool(trunc and not term)
            self._keep_masks(infos)       # after an automatic reset: the new episode's
            return obs, np.asarray(rewards), np.asarray(terminations | truncations,
                                                        dtype=bool), infos

        def action_masks(self):
            """Bool ``(num_envs, 27)``: the available moves of every sub-env's agent."""
            return self._masks.copy()

        def close(self):
            self.venv.close()

        def has_attr(self, attr_name):
            return attr_name in ("action_masks", "render_mode")

        def get_attr(self, attr_name, indices=None):
            if attr_name == "render_mode":
                return [self.venv.render_mode for _ in self._get_indices(indices)]
            raise AttributeError(f"{type(self).__name__} gives only render_mode and "
                                 f"action_masks, not {attr_name!r}")

        def set_attr(self, attr_name, value, indices=None):
            raise AttributeError(f"{type(self).__name__} sets no attribute of its sub-envs")

        def env_method(self, method_name, *method_args, indices=None, **method_kwargs):
            if method_name != "action_masks":
                raise AttributeError(f"{type(self).__name__} calls only action_masks on its "
                                     f"sub-envs, not {method_name!r}")
            return [self._masks[i].copy() for i in self._get_indices(indices)]

        def env_is_wrapped(self, wrapper_class, indices=None):
            return [False for _ in self._get_indices(indices)]

    return SuperSuitSB3VecEnv


class SB3Policy(Policy):
    """A Stable-Baselines3 model (PPO, MaskablePPO, ... with a discrete action distribution)
    as a :class:`~u2dmarkov.game.policies.Policy`: each agent's greedy action, the largest
    logit of the model's action distribution at its observation among its available moves
    (``infos[agent]["action_mask"]``; :func:`~u2dmarkov.game.policies.masked_argmax_rows`,
    ties to the lowest index), as the project's learners act greedily.

    ``masked=False`` takes the largest logit over all 27 moves (the model's own
    deterministic action), for an env with ``invalid_action="hover"``.  The model holds its
    own parameters (``model.save``), so :meth:`state_arrays` is empty.
    """

    def __init__(self, model, *, masked=True):
        if not hasattr(model, "policy") or not hasattr(model.policy, "get_distribution"):
            raise TypeError(f"model must be a Stable-Baselines3 model (with .policy."
                            f"get_distribution), got {type(model).__name__}")
        self.model = model
        self.masked = bool(masked)

    def logits(self, observations) -> np.ndarray:
        """The model's action logits ``(B, 27)`` at the observations ``(B, D)``."""
        import torch

        x, _ = self.model.policy.obs_to_tensor(np.asarray(observations, dtype=np.float32))
        with torch.no_grad():
            dist = self.model.policy.get_distribution(x)
        return dist.distribution.logits.cpu().numpy().astype(float)

    def act(self, obs, infos) -> dict:
        names = list(obs)
        q = self.logits(np.stack([obs[a] for a in names]))
        if self.masked:
            mask = np.stack([np.asarray(infos[a]["action_mask"], dtype=bool) for a in names])
        else:
            mask = np.ones(q.shape, dtype=bool)
        best = masked_argmax_rows(q, mask)
        return {a: int(b) for a, b in zip(names, best)}

    def state_arrays(self) -> dict:
        return {}
