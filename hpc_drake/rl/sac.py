"""Soft Actor-Critic (Haarnoja et al. 2018) for continuous actions in [-1, 1].

One agent class in the spirit of a CleanRL file, but importable:
  - actor: GaussianActor (pre-tanh mean, log_std); actions a = tanh(u), u ~ N(mean, std);
  - twin Q critics with Polyak-averaged targets (critics.TwinQ);
  - entropy temperature alpha tuned toward a target entropy (default -act_dim).

The update is written once for "a policy with an entropy": `_act_with_entropy(obs)`
returns a differentiable action and an entropy estimate per sample (here -log pi(a|s)).
MetaSAC (meta_sac.py) only swaps that method (weights on the simplex, categorical
entropy), so the critic target, actor loss and temperature loss are the same code:
    y            = r + discount * (1 - done) * (min_k Q'_k(s', a') + alpha * H(s'))
    actor loss   = -(min_k Q_k(s, a(s)) + alpha * H(s))
    alpha loss   = log_alpha * (H(s) - target_entropy)
Observations may be normalised: mean/std measured on the warm-up data are frozen into the
actor's AND the critics' normalizer buffers at once (set_observation_statistics), so the
replay buffer keeps raw observations and stays valid, and a checkpoint carries the statistics.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field

import numpy as np
import torch
import torch.nn.functional as F

from hpc_drake.rl.critics import TwinQ
from hpc_drake.rl.networks import GaussianActor

LOG_2PI = math.log(2.0 * math.pi)
LOG_2 = math.log(2.0)


def tanh_log_det_jacobian(u: torch.Tensor) -> torch.Tensor:
    """log |d tanh(u) / du| = log(1 - tanh(u)^2), stable for any u (summed by the caller)."""
    return 2.0 * (LOG_2 - u - F.softplus(-2.0 * u))


def squashed_gaussian_sample(mean: torch.Tensor, log_std: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Reparameterised a = tanh(mean + std * eps) and log pi(a), summed over the last dim."""
    eps = torch.randn_like(mean)
    u = mean + log_std.exp() * eps
    log_prob = (-0.5 * eps.square() - log_std - 0.5 * LOG_2PI - tanh_log_det_jacobian(u)).sum(-1)
    return torch.tanh(u), log_prob


def squashed_gaussian_log_prob(mean: torch.Tensor, log_std: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
    """log density of a = tanh(u) when u ~ N(mean, exp(log_std)^2), summed over the last dim."""
    z = (u - mean) * torch.exp(-log_std)
    return (-0.5 * z.square() - log_std - 0.5 * LOG_2PI - tanh_log_det_jacobian(u)).sum(-1)


def adam_step(optimizer: torch.optim.Adam, grads) -> None:
    """optimizer.step() with these gradients (one per parameter of its single group), for an
    Adam made with fused=True: the same fused kernel its step() runs (bit-identical), without the
    per-call Python work around it (hooks, grouping the tensors by device and dtype: about 0.2 ms
    a call on this machine, two calls per update). The state stays the optimizer's own, so its
    state_dict and checkpoints are unchanged; the first step is the optimizer's (it creates the state)."""
    (group,) = optimizer.param_groups
    params = group["params"]
    if not group["fused"] or group["amsgrad"] or group["maximize"] or group["weight_decay"] \
            or group.get("decoupled_weight_decay"):
        raise ValueError("adam_step runs a fused plain Adam only (no amsgrad, maximize or weight decay)")
    states = [optimizer.state.get(p) for p in params]
    if not all(states):
        for p, g in zip(params, grads, strict=True):
            p.grad = g
        optimizer.step()
        for p in params:
            p.grad = None
        return
    steps = [state["step"] for state in states]
    torch._foreach_add_(steps, 1)
    beta1, beta2 = group["betas"]
    torch._fused_adam_(
        params, list(grads), [state["exp_avg"] for state in states], [state["exp_avg_sq"] for state in states],
        [], steps, lr=group["lr"], beta1=beta1, beta2=beta2, weight_decay=0.0, eps=group["eps"],
        amsgrad=False, maximize=False,
    )


@dataclass
class SACConfig:
    """Hyperparameters of SAC (the [algo] table of a training config)."""

    hidden_sizes: list[int] = field(default_factory=lambda: [256, 256])  # actor
    critic_hidden_sizes: list[int] | None = None  # None: same as hidden_sizes
    batch_size: int = 256
    buffer_size: int = 1_000_000
    actor_lr: float = 3e-4
    critic_lr: float = 3e-4
    alpha_lr: float = 3e-4
    gamma: float = 0.99
    tau: float = 0.005  # Polyak rate of the target critics
    init_alpha: float = 1.0
    learn_alpha: bool = True  # False: alpha stays init_alpha
    target_entropy: float | None = None  # None: -act_dim
    updates_per_step: float = 1.0  # gradient steps per env step (UTD); fractions accumulate
    warmup_steps: int = 1000  # uniform random actions, no updates, before learning starts
    warmup_hold_steps: int = 1  # each warm-up action is held this many steps (temporally extended exploration)
    n_step: int = 1
    normalize_obs: bool = False  # freeze warm-up obs mean/std into the networks

    def __post_init__(self):
        _check_common(self)


def _check_common(cfg) -> None:
    def need(ok: bool, name: str, what: str):
        if not ok:
            raise ValueError(f"{name} must be {what}, got {getattr(cfg, name)!r}")

    need(len(cfg.hidden_sizes) > 0 and all(h > 0 for h in cfg.hidden_sizes), "hidden_sizes", "positive widths")
    if cfg.critic_hidden_sizes is not None:
        need(all(h > 0 for h in cfg.critic_hidden_sizes) and cfg.critic_hidden_sizes, "critic_hidden_sizes", "positive widths")
    need(cfg.batch_size > 0, "batch_size", "> 0")
    need(cfg.buffer_size > 0, "buffer_size", "> 0")
    for name in ("actor_lr", "critic_lr", "alpha_lr", "init_alpha"):
        need(getattr(cfg, name) > 0, name, "> 0")
    need(0.0 <= cfg.gamma <= 1.0, "gamma", "in [0, 1]")
    need(0.0 < cfg.tau <= 1.0, "tau", "in (0, 1]")
    need(cfg.updates_per_step >= 0, "updates_per_step", ">= 0")
    need(cfg.warmup_steps >= 0, "warmup_steps", ">= 0")
    need(isinstance(cfg.warmup_hold_steps, int) and cfg.warmup_hold_steps >= 1, "warmup_hold_steps", "an integer >= 1")
    need(cfg.n_step >= 1, "n_step", ">= 1")


class SAC:
    """SAC agent: act(obs, deterministic), update(batch) -> losses, state_dict()."""

    kind = "primitive"  # what hpc_drake.checkpoints calls the exported actor

    def __init__(self, obs_dim: int, act_dim: int, config: SACConfig | None = None):
        self.config = cfg = config or SACConfig()
        self.obs_dim, self.act_dim = obs_dim, act_dim
        self.actor = self._make_actor()
        self.critic = TwinQ(obs_dim, act_dim, cfg.critic_hidden_sizes or cfg.hidden_sizes)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self.log_alpha = torch.tensor(math.log(cfg.init_alpha), requires_grad=True)
        self.target_entropy = self._default_target_entropy() if cfg.target_entropy is None else cfg.target_entropy
        # the actor's trainable parameters only: a frozen part (ComposeNet's skill trunks) is
        # neither optimised nor differentiated
        self._actor_params = [p for p in self.actor.parameters() if p.requires_grad]
        self.actor_opt = torch.optim.Adam(self._actor_params, lr=cfg.actor_lr, fused=True)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=cfg.critic_lr, fused=True)
        self.alpha_opt = torch.optim.Adam([self.log_alpha], lr=cfg.alpha_lr)
        self._critic_params = list(self.critic.parameters())
        self._target_params = list(self.critic_target.parameters())
        self.updates = 0

    # -- the parts MetaSAC replaces ---------------------------------------------------
    def _make_actor(self):
        return GaussianActor(self.obs_dim, self.act_dim, self.config.hidden_sizes)

    def _default_target_entropy(self) -> float:
        return -float(self.act_dim)

    @property
    def max_entropy(self) -> float:
        """An upper bound of the policy's expected entropy: actions squashed into [-1, 1]^d
        have at most the uniform distribution's, d log 2 (the Q bound in the trainer)."""
        return self.act_dim * LOG_2

    def _act_with_entropy(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """A differentiable action per row and its entropy estimate -log pi(a|s)."""
        mean, log_std = self.actor(obs)
        action, log_prob = squashed_gaussian_sample(mean, log_std)
        return action, -log_prob

    @torch.no_grad()
    def act(self, obs, deterministic: bool = False) -> np.ndarray:
        """Action(s) in [-1, 1]^act_dim for one observation (or a batch)."""
        obs_t = torch.as_tensor(np.asarray(obs, np.float32))
        mean, log_std = self.actor(obs_t)
        u = mean if deterministic else mean + log_std.exp() * torch.randn_like(mean)
        return torch.tanh(u).numpy()

    def random_action(self, rng: np.random.Generator) -> np.ndarray:
        """A warm-up action: uniform on [-1, 1]^act_dim."""
        return rng.uniform(-1.0, 1.0, self.act_dim).astype(np.float32)

    # -- learning ----------------------------------------------------------------------
    @property
    def alpha(self) -> float:
        return float(self.log_alpha.detach().exp())

    def update(self, batch: dict) -> dict[str, float]:
        """One gradient step on critics, actor and temperature, then the target update."""
        obs, action, reward, next_obs, done, discount = (
            torch.as_tensor(batch[k]) for k in ("obs", "action", "reward", "next_obs", "done", "discount")
        )
        alpha = self.log_alpha.detach().exp()

        with torch.no_grad():
            next_action, next_entropy = self._act_with_entropy(next_obs)
            next_q = self.critic_target(next_obs, next_action).min(0).values
            target = reward + discount * (1.0 - done) * (next_q + alpha * next_entropy)
        q = self.critic(obs, action)  # (2, B)
        critic_loss = 0.5 * (q - target).square().mean(1).sum()
        # autograd.grad hands the gradients straight to Adam: no .grad to accumulate into or zero
        adam_step(self.critic_opt, torch.autograd.grad(critic_loss, self._critic_params))

        new_action, entropy = self._act_with_entropy(obs)
        q_new = self.critic(obs, new_action).min(0).values
        actor_loss = -(q_new + alpha * entropy).mean()
        # gradients for the actor only: none wasted on the critics' weights
        adam_step(self.actor_opt, torch.autograd.grad(actor_loss, self._actor_params))

        entropy = entropy.detach()
        if self.config.learn_alpha:
            alpha_loss = (self.log_alpha * (entropy - self.target_entropy)).mean()
            self.alpha_opt.zero_grad(set_to_none=True)
            alpha_loss.backward()
            self.alpha_opt.step()

        with torch.no_grad():
            torch._foreach_lerp_(self._target_params, self._critic_params, self.config.tau)
        self.updates += 1
        # the logged scalars in one conversion (each .item() is a call of its own)
        q = q.detach()
        losses = {"critic_loss": critic_loss.detach(), "actor_loss": actor_loss.detach()}
        if self.config.learn_alpha:
            losses["alpha_loss"] = alpha_loss.detach()
        losses.update(alpha=alpha, entropy=entropy.mean(), q=q.mean(), q_max=q.min(0).values.max())
        return dict(zip(losses, torch.stack(list(losses.values())).tolist()))

    def set_observation_statistics(self, mean, std) -> None:
        """Freeze obs mean/std into the actor and both critics (same numbers everywhere)."""
        for net in (self.actor, self.critic, self.critic_target):
            net.normalizer.set_statistics(mean, std)

    def policy_module(self) -> torch.nn.Module:
        """The network to export (carries its normaliser)."""
        return self.actor

    # -- checkpoints -------------------------------------------------------------------
    def state_dict(self) -> dict:
        """A deep copy (optimizer state dicts alias their live tensors otherwise)."""
        return copy.deepcopy({
            "actor": self.actor.state_dict(),
            "critic": self.critic.state_dict(),
            "critic_target": self.critic_target.state_dict(),
            "log_alpha": self.log_alpha.detach().clone(),
            "actor_opt": self.actor_opt.state_dict(),
            "critic_opt": self.critic_opt.state_dict(),
            "alpha_opt": self.alpha_opt.state_dict(),
            "updates": self.updates,
        })

    def load_state_dict(self, state: dict) -> None:
        self.actor.load_state_dict(state["actor"])
        self.critic.load_state_dict(state["critic"])
        self.critic_target.load_state_dict(state["critic_target"])
        with torch.no_grad():
            self.log_alpha.copy_(state["log_alpha"])
        self.actor_opt.load_state_dict(state["actor_opt"])
        self.critic_opt.load_state_dict(state["critic_opt"])
        self.alpha_opt.load_state_dict(state["alpha_opt"])
        self.updates = int(state["updates"])
