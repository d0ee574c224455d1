"""One episode's composition weights against time (the paper's Fig. 4), for any meta-mode env.

A meta-mode env (hpc_drake.envs.task_env) reports in `info` the normalised weights it applied
at each policy step ("weights", over `env.weight_names`: the task's children, then
"auxiliary" when its policy tree carries one) and, for every compound child, that child's own
weights ("<child>_weights", over the child's children). `weight_panels(env)` lists them, top
level first; `plot_weight_panels` draws one panel each, a step's weights held over its 50 ms.
Used by `hpc-drake demo` (weights.png) and `hpc-drake evaluate --weights-plot`.

A weight alone does not say how much a policy moves an action dim: eq. (2) weighs each
Gaussian by w_i / s_i^2 on each dim, so a primitive with a small weight and a small std can
still set the command. For a node with an auxiliary primitive, `precision_shares` gives each
weighed policy's share of that precision on the auxiliary's dims, which is when the auxiliary
is in use.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hpc_drake.control.action_to_target import POLICY_PERIOD


def weight_panels(env) -> list[tuple[str, str, tuple[str, ...]]]:
    """(info key, panel title, names of the weighed policies) of a meta-mode env, top first."""
    from hpc_drake.tasks.spec import get_task

    base = env.unwrapped
    names = getattr(base, "weight_names", None)
    if not names:
        raise ValueError(f"{type(base).__name__} has no composition weights (a meta-mode env reports them)")
    spec = base.spec_task
    panels = [("weights", spec.name, tuple(names))]
    panels += [(f"{child}_weights", child, tuple(get_task(child).children))
               for child in spec.children if get_task(child).children]
    return panels


def plot_weight_panels(weights: dict, panels, path, title: str, period: float = POLICY_PERIOD) -> None:
    """One panel per (key, panel title, names[, y label]) of `panels` (y label "weight" if not
    given); weights[key] is (steps, len(names))."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(panels), 1, sharex=True, figsize=(7, 1.2 + 1.8 * len(panels)), squeeze=False)
    for ax, (key, panel_title, names, *ylabel) in zip(axes[:, 0], panels):
        w = np.asarray(weights[key])
        if w.ndim != 2 or w.shape[1] != len(names):
            raise ValueError(f"weights[{key!r}] has shape {w.shape}, expected (steps, {len(names)})")
        t = np.arange(len(w) + 1) * period  # step k's weights hold over [k, k + 1) * period
        for i, name in enumerate(names):
            ax.stairs(w[:, i], t, label=name, linewidth=1.8, baseline=None)
        ax.set_ylim(-0.05, 1.05)
        ax.set_ylabel(ylabel[0] if ylabel else "weight")
        ax.set_title(panel_title, fontsize=10, loc="left")
        ax.legend(loc="center right", fontsize=8)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("time (s)")
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


@dataclass
class RecordedEpisode:
    """One episode of a meta-mode env, as `record_episode` ran it."""

    weights: dict  # info key of each panel -> (steps, len(names)): the weights applied each step
    info: dict  # the last step's info
    steps: int
    episode_return: float
    truncated: bool  # ended by the time limit
    observations: np.ndarray  # (steps, obs dim): the observation each step's action was chosen on


def record_episode(env, policy, seed: int, panels) -> RecordedEpisode:
    """Run one episode (reset with `seed`, action = policy(obs)), keeping the weights of each
    panel's info key per step."""
    obs, info = env.reset(seed=seed)
    weights = {key: [] for key, *_ in panels}
    observations = []
    steps, total, done, truncated = 0, 0.0, False, False
    while not done:
        observations.append(np.asarray(obs, float))
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        steps, total, done = steps + 1, total + float(reward), terminated or truncated
        for key in weights:
            weights[key].append(info[key])
    return RecordedEpisode({key: np.array(v) for key, v in weights.items()}, info, steps, total, bool(truncated),
                           np.array(observations))


def precision_shares(node, observations, weights) -> dict[str, np.ndarray]:
    """action name -> (steps, P + 1): each weighed policy's share of eq. (2)'s precision
    sum_i w_i / s_i^2 on each of the auxiliary's dims, for a TaskNode whose children are skills
    (GaussianLeaf) and which has an auxiliary; a policy not covering a dim has share 0.
    observations: the node's features per step; weights: the normalised weights per step."""
    from hpc_drake.tasks.spec import action_indices, feature_indices, get_task

    if node.auxiliary is None or any(get_task(c.task).is_compound for c in node.children):
        raise ValueError(f"precision shares need a node over skills with an auxiliary; {node.task!r} is not one")
    spec = get_task(node.task)
    sieves = [feature_indices(spec.features, get_task(c.task).features) for c in node.children]
    covers = [action_indices(c.task, node.task) for c in node.children] + [node.auxiliary.action_indices]
    dims = node.auxiliary.action_indices
    shares = np.zeros((len(observations), len(covers), len(dims)))
    for k, (obs, w) in enumerate(zip(np.asarray(observations, float), np.asarray(weights, float))):
        stds = [child.policy(obs[sieve])[1] for child, sieve in zip(node.children, sieves)]
        stds.append(node.auxiliary.policy(obs)[1])
        for i, (cover, std) in enumerate(zip(covers, stds)):
            for d, j in enumerate(dims):
                if j in cover:
                    shares[k, i, d] = w[i] / float(np.asarray(std)[cover.index(j)]) ** 2
        shares[k] /= np.maximum(shares[k].sum(axis=0, keepdims=True), np.finfo(float).tiny)
    return {spec.action_names[j]: shares[:, :, d] for d, j in enumerate(dims)}
