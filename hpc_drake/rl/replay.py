"""A preallocated numpy replay buffer with n-step returns.

n-step returns are folded in when transitions are added: the last n steps of the current
episode wait in a small queue, and each stored transition already holds
    reward   = r_t + g r_{t+1} + ... + g^(k-1) r_{t+k-1}
    next_obs = s_{t+k},  discount = g^k,  done = 1 only if the episode TERMINATED at t+k
with k = n, or fewer at the end of an episode. The critic target is then simply
    y = reward + discount * (1 - done) * V(next_obs)
so a truncated episode (time limit) bootstraps and a terminated one does not, for any n.
"""

from __future__ import annotations

from collections import deque

import numpy as np
import torch

FIELDS = ("obs", "action", "reward", "next_obs", "done", "discount")


class ReplayBuffer:
    def __init__(
        self,
        obs_dim: int,
        act_dim: int,
        capacity: int,
        *,
        n_step: int = 1,
        gamma: float = 0.99,
        seed: int = 0,
    ):
        if capacity < 1:
            raise ValueError(f"replay capacity must be >= 1, got {capacity}")
        if n_step < 1:
            raise ValueError(f"n_step must be >= 1, got {n_step}")
        if not 0.0 <= gamma <= 1.0:
            raise ValueError(f"gamma must be in [0, 1], got {gamma}")
        self.obs_dim, self.act_dim, self.capacity = obs_dim, act_dim, capacity
        self.n_step, self.gamma = n_step, gamma
        self.obs = np.zeros((capacity, obs_dim), np.float32)
        self.action = np.zeros((capacity, act_dim), np.float32)
        self.reward = np.zeros(capacity, np.float32)
        self.next_obs = np.zeros((capacity, obs_dim), np.float32)
        self.done = np.zeros(capacity, np.float32)
        self.discount = np.zeros(capacity, np.float32)
        self.ptr = 0  # next slot to write
        self.size = 0
        self.rng = np.random.default_rng(seed)
        self._pending: deque = deque()  # (obs, action, reward) of the episode's last steps

    def __len__(self) -> int:
        return self.size

    def add(self, obs, action, reward, next_obs, terminated: bool, truncated: bool) -> None:
        """One environment step. terminated: no bootstrap; truncated: bootstrap from next_obs."""
        self._pending.append((np.asarray(obs, np.float32), np.asarray(action, np.float32), float(reward)))
        if terminated or truncated:
            self._flush(next_obs, terminated)
        elif len(self._pending) == self.n_step:
            self._write_oldest(next_obs, done=False)
            self._pending.popleft()

    def truncate_episode(self, final_obs) -> None:
        """End the current episode at final_obs without a new step (bootstraps from it)."""
        self._flush(final_obs, terminated=False)

    def _flush(self, next_obs, terminated: bool) -> None:
        while self._pending:
            self._write_oldest(next_obs, done=terminated)
            self._pending.popleft()

    def _write_oldest(self, next_obs, done: bool) -> None:
        ret, g = 0.0, 1.0
        for _, _, r in self._pending:
            ret += g * r
            g *= self.gamma
        obs, action, _ = self._pending[0]
        i = self.ptr
        self.obs[i], self.action[i], self.reward[i] = obs, action, ret
        self.next_obs[i] = next_obs
        self.done[i], self.discount[i] = float(done), g
        self.ptr = (self.ptr + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def sample(self, batch_size: int) -> dict[str, torch.Tensor]:
        """A uniform batch (with replacement) as float32 torch tensors."""
        if self.size == 0:
            raise ValueError("cannot sample from an empty replay buffer")
        idx = self.rng.integers(0, self.size, size=batch_size)
        return {name: torch.from_numpy(getattr(self, name)[idx]) for name in FIELDS}

    def observation_statistics(self) -> tuple[np.ndarray, np.ndarray]:
        """Mean and std of the stored observations (for freezing a normaliser)."""
        if self.size == 0:
            raise ValueError("no observations stored yet")
        obs = self.obs[: self.size].astype(np.float64)
        return obs.mean(0), obs.std(0)

    # -- checkpoints -------------------------------------------------------------------
    def state_dict(self, copy: bool = True) -> dict:
        """The stored transitions and the sampling state. copy=False hands torch tensors that view
        the buffer's own arrays, for torch.save to write straight from them (the trainer's
        checkpoints): pickled numpy arrays are copied on the way out several times over (a humanoid
        run's 7e5 transitions, a 2.8 GB file, took 12-16 GB while saving; two runs saving at once
        ran this 24 GB machine out of memory)."""
        n = self.size
        if copy:
            data = {name: getattr(self, name)[:n].copy() for name in FIELDS}
        else:
            data = {name: torch.from_numpy(getattr(self, name)[:n]) for name in FIELDS}
        return {
            "capacity": self.capacity,
            "obs_dim": self.obs_dim,
            "act_dim": self.act_dim,
            "n_step": self.n_step,
            "gamma": self.gamma,
            "ptr": self.ptr,
            "size": n,
            "data": data,
            "rng": self.rng.bit_generator.state,
            "pending": list(self._pending),
        }

    def load_state_dict(self, state: dict) -> None:
        for key in ("capacity", "obs_dim", "act_dim", "n_step", "gamma"):
            if state[key] != getattr(self, key):
                raise ValueError(
                    f"replay buffer state has {key}={state[key]!r}, this buffer has {getattr(self, key)!r}"
                )
        self.ptr, self.size = int(state["ptr"]), int(state["size"])
        for name in FIELDS:
            values = state["data"][name]  # numpy arrays, or tensors (state_dict(copy=False))
            getattr(self, name)[: self.size] = values.numpy() if isinstance(values, torch.Tensor) else values
        self.rng.bit_generator.state = state["rng"]
        self._pending = deque(state["pending"])
