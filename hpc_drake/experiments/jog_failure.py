"""The paper's failure case measured: can a meta-policy compose walking and running into a jog?

    python -m hpc_drake.experiments.jog_failure --meta RUN/best [RUN/best ...] [--flat RUN/best [RUN/best ...]]
        [--env hpc_drake/CheetahJog-v0] [--episodes 5] [--seed 100000] [--weights W,W,...]
        [--out training/experiments/humanoid]

Every episode is deterministic (the composed Gaussian's mean; a flat policy's tanh(mean)) and
resets with a held-out seed SEED + k (training resets with seeds >= 2**30, the periodic
evaluations with 0 .. eval_episodes). Measured on the jog env (its target between the walk's
and the run's):
1. speed against fixed weights: weights (1 - w, w) over (walk, run) held for whole episodes,
   w in --weights (DEFAULT_WEIGHTS: tenths, and finer near 1, where the speed changes: eq. (2)
   weighs each primitive by w / std^2, and the walking primitive's smaller std keeps its gait
   up to large w); the forward speed each gives (the speeds a composition of the two can hold)
   and how many episodes end in a fall (the healthy termination of a model that can fall; the
   half-cheetah cannot). w = 0 is the walking primitive alone and w = 1 the running one (the
   meta env replays the flat primitive exactly there, a test in tests/test_cheetah.py).
2. each trained jog meta-policy (--meta, one per training seed): its speed and return over
   the episodes, and its first episode's speed and weights per step.
3. each flat SAC jog (--flat, one per training seed), trained on the same env without
   primitives: the jog that the composition is read against (what a jog needs).
   Over the training seeds of each kind: the mean speed and return with their 95% t-intervals.
4. the actuated joints' velocities over every step of the walk (w = 0), the run (w = 1), the
   best meta-policy and the best flat jog (highest mean return of each kind), and the overlap
   of each distribution with that flat jog's (the overlap coefficient: the sum over bins of
   the smaller of two normalised histograms; 1 = the same distribution, 0 = disjoint).
5. the gaits: the first held-out episode of the walk, the run, the best meta-policy and the
   best flat jog rendered, a frame every GAIT_FRAME_EVERY s (hpc_drake.frames).
Writes OUT/jog_failure.json (every number above, the commands' inputs, the platform),
OUT/speed_vs_weight.png, OUT/jog_episode.png, OUT/joint_velocities.png, OUT/gaits.png and
OUT/summary.md.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from hpc_drake.experiments.plot import mean_and_ci, mean_cell
from hpc_drake.rl.evaluate import (check_episodes_and_seed, check_writable, checkpoint_policy,
                                   load_checkpoint_and_env, platform_record, speed_summary, write_json)
from hpc_drake.rl.envutil import make_env
from hpc_drake.rl.publish import pyplot, save_figure

DEFAULT_ENV = "hpc_drake/CheetahJog-v0"
DEFAULT_SEED = 100_000  # held out: publish's evaluation seeds
HISTOGRAM_BINS = 60
DEFAULT_WEIGHTS = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 0.975, 0.99, 1.0)
SMOOTHING_S = 1.0  # the speed trace's moving average (a stride is a fraction of a second)
FLAT_LINE_STYLES = ("-", "--", ":", "-.")  # the flat jogs' speed traces, all black, one style a seed


def joint_velocity_columns(env) -> tuple[list[int], list[str]]:
    """(observation columns, names) of the actuated joints' velocities: the half-cheetah and the
    walker name their observation (`observation_names`), the humanoid slices it
    (`observation_slices`)."""
    base = env.unwrapped
    actuated = list(base.task_spec.action_names)
    names = getattr(base, "observation_names", None)
    if names is not None:
        return [names.index(f"{joint}_velocity") for joint in actuated], actuated
    block = base.observation_slices["joint_velocities"]
    return list(range(block.start, block.stop)), actuated


def run_episodes(env, policy, episodes: int, seed: int, columns) -> dict:
    """Deterministic episodes: per-episode returns and lengths, every step's forward velocity,
    weights and each primitive's std (meta mode: read from the controller's primitive systems,
    on the observation the step's weights were chosen on) and the actuated joints' velocities
    (the observation the step ended in)."""
    base = env.unwrapped
    primitive_ports = []
    if getattr(base, "controller", None) is not None:
        for name in base.primitive_names:
            system = base.controller.GetSubsystemByName(f"{name}_primitive")
            primitive_ports.append((system.GetOutputPort("action_std"), system))
    returns, lengths, fell, velocities, weights, stds, joints = [], [], [], [], [], [], []
    for k in range(episodes):
        obs, _ = env.reset(seed=seed + k)
        total, done, v, w = 0.0, False, [], []
        while not done:
            obs, reward, terminated, truncated, info = env.step(policy(obs))
            total += float(reward)
            done = terminated or truncated
            v.append(float(info["x_velocity"]))
            if "weights" in info:
                w.append(np.asarray(info["weights"], float))
                stds.append([port.Eval(system.GetMyContextFromRoot(base.context)).copy()
                             for port, system in primitive_ports])
            joints.append(np.asarray(obs, float)[columns])
        returns.append(total)
        lengths.append(len(v))
        fell.append(bool(terminated))  # the healthy termination; the time limit truncates
        velocities.append(v)
        weights.append(np.array(w))
    return {"returns": returns, "lengths": lengths, "fell": fell, "velocities": velocities, "weights": weights,
            "primitive_stds": np.array(stds), "joint_velocities": np.array(joints)}


def precision_shares(weights: np.ndarray, stds: np.ndarray) -> np.ndarray:
    """(steps, primitives, dims): each primitive's share w_i / s_i^2 / sum_j w_j / s_j^2 of eq.
    (2)'s precision on each action dim (how much of the composed mean is its mean), from the
    weights (steps, primitives) and the primitives' stds (steps, primitives, dims)."""
    precision = np.asarray(weights, float)[:, :, None] / np.square(np.asarray(stds, float))
    return precision / precision.sum(axis=1, keepdims=True)


def parse_weights(text: str) -> tuple[float, ...]:
    """--weights: comma-separated numbers in [0, 1], 0 and 1 among them (the primitives alone,
    whose gaits the joint-velocity comparison uses); sorted, duplicates dropped."""
    try:
        weights = sorted({float(w) for w in text.split(",")})
    except ValueError:
        raise ValueError(f"--weights must be comma-separated numbers, got {text!r}") from None
    if not all(0.0 <= w <= 1.0 for w in weights) or weights[0] != 0.0 or weights[-1] != 1.0:
        raise ValueError(f"--weights must lie in [0, 1] and include 0 and 1, got {text!r}")
    return tuple(weights)


def fixed_weight_policy(w_run: float, size: int):
    weights = np.zeros(size, np.float32)
    weights[0], weights[-1] = 1.0 - w_run, w_run
    return lambda obs: weights


def summarise(run: dict) -> dict:
    """The JSON record of run_episodes' result (the per-step arrays left out)."""
    record = {"mean_return": float(np.mean(run["returns"])), "std_return": float(np.std(run["returns"])),
              "returns": [float(r) for r in run["returns"]], "mean_length": float(np.mean(run["lengths"])),
              "falls": int(sum(run["fell"])), "speed": speed_summary(run["velocities"])}
    if any(len(w) for w in run["weights"]):
        all_weights = np.concatenate([w for w in run["weights"] if len(w)])
        record["mean_weights"] = [float(x) for x in all_weights.mean(axis=0)]
        record["weights_std"] = [float(x) for x in all_weights.std(axis=0)]
        stds = run["primitive_stds"]
        record["mean_primitive_std"] = [float(x) for x in stds.mean(axis=(0, 2))]  # per primitive
        # each primitive's share of the composed mean, averaged over steps and dims
        record["mean_precision_share"] = [float(x) for x in precision_shares(all_weights, stds).mean(axis=(0, 2))]
    return record


def over_seeds(records: dict) -> dict:
    """The training seeds' records (name -> summarise's record) summed up: each seed's mean speed
    and return, their mean over the seeds and its 95% t-interval's half-width (0 for one seed),
    and the falls over every episode."""
    speeds = [r["speed"]["mean"] for r in records.values()]
    returns = [r["mean_return"] for r in records.values()]
    speed, speed_ci = mean_and_ci(speeds)
    ret, ret_ci = mean_and_ci(returns)
    return {"seeds": list(records), "speeds": speeds, "returns": returns, "speed_mean": float(speed),
            "speed_ci95": float(speed_ci), "return_mean": float(ret), "return_ci95": float(ret_ci),
            "falls": int(sum(r["falls"] for r in records.values()))}


def best_of(records: dict) -> str | None:
    """The name of the record with the highest mean return (None when there is none)."""
    return max(records, key=lambda name: records[name]["mean_return"]) if records else None


def overlap_coefficient(a: np.ndarray, b: np.ndarray, edges: np.ndarray) -> float:
    """sum_bins min(p_a, p_b) of the two samples' normalised histograms over `edges`."""
    pa = np.histogram(a, edges)[0] / max(len(a), 1)
    pb = np.histogram(b, edges)[0] / max(len(b), 1)
    return float(np.minimum(pa, pb).sum())


def joint_edges(samples: dict[str, np.ndarray], joint: int) -> np.ndarray:
    values = np.concatenate([s[:, joint] for s in samples.values()])
    low, high = np.percentile(values, [0.5, 99.5])
    return np.linspace(low, high, HISTOGRAM_BINS + 1)


def moving_average(x: np.ndarray, n: int) -> np.ndarray:
    if n <= 1 or len(x) < n:
        return np.asarray(x, float)
    return np.convolve(x, np.ones(n) / n, mode="valid")


# ---- figures ---------------------------------------------------------------------------------------
def plot_speed_vs_weight(result: dict, path: Path) -> None:
    targets = result["targets"]

    plt = pyplot()
    fig, (ax, share_ax, fall_ax) = plt.subplots(3, 1, sharex=True, figsize=(7, 7.6), height_ratios=(2.2, 1, 0.8))
    sweep = result["speed_vs_weight"]
    w = np.array([row["w_run"] for row in sweep])
    mean = np.array([row["speed"]["mean"] for row in sweep])
    spread = np.array([row["speed"]["episode_std"] for row in sweep])
    within = np.array([row["speed"]["within_episode_std"] for row in sweep])
    ax.fill_between(w, mean - within, mean + within, alpha=0.15, color="C0", label="± std within an episode")
    ax.errorbar(w, mean, yerr=spread, color="C0", marker="o", capsize=3,
                label="fixed weights: mean speed (± std of episode means)")
    for i, (name, meta) in enumerate(result["meta"].items()):
        ax.plot(meta["mean_weights"][-1], meta["speed"]["mean"], marker="*", markersize=13, linestyle="none",
                color=f"C{i + 1}", label=f"meta-policy {name} (its mean run weight)")
    if result["flat"]:
        flat = result["over_seeds"]["flat"]
        seeds = len(flat["seeds"])
        ax.axhline(flat["speed_mean"], color="k", linewidth=1.2, linestyle="-.",
                   label=f"flat SAC jog's speed ({seeds} seed{'s' if seeds > 1 else ''}"
                         + (", ± 95% t-interval)" if seeds > 1 else ")"))
        if seeds > 1:
            ax.axhspan(flat["speed_mean"] - flat["speed_ci95"], flat["speed_mean"] + flat["speed_ci95"],
                       color="k", alpha=0.1, linewidth=0)
    for label, v, style in (("walk target", targets["walk"], ":"), ("jog target", targets["jog"], "--"),
                            ("run target", targets["run"], ":")):
        ax.axhline(v, color="grey", linestyle=style, linewidth=1)
        ax.text(1.01, v, label, transform=ax.get_yaxis_transform(), fontsize=8, va="center")
    ax.set_ylabel("forward speed (m/s)")
    ax.set_title("Speeds a composition of walking and running holds", fontsize=10, loc="left")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper left")
    share = np.array([row["mean_precision_share"][-1] for row in sweep])
    share_ax.plot(w, share, marker="o", color="C0")
    share_ax.plot([0, 1], [0, 1], color="grey", linewidth=0.8, linestyle=":")
    share_ax.set_ylim(-0.05, 1.05)
    share_ax.set_ylabel("running's share\nof the mean (eq. 2)")
    share_ax.grid(alpha=0.3)
    fell = np.array([row["falls"] for row in sweep]) / result["episodes"]
    fall_ax.plot(w, fell, marker="o", color="C3")
    fall_ax.set_ylim(-0.05, 1.05)
    fall_ax.set_ylabel("episodes\nended by a fall")
    fall_ax.set_xlabel("weight on the running primitive (1 - weight on walking)")
    fall_ax.grid(alpha=0.3)
    save_figure(fig, path)


def plot_jog_episode(episodes: dict, targets: dict, period: float, path: Path) -> None:
    """Speed (moving average) against time of each meta-policy's first episode and the flat
    jog's, then each meta-policy's weight on the running primitive."""
    plt = pyplot()
    fig, (top, bottom) = plt.subplots(2, 1, sharex=True, figsize=(8, 6))
    n = max(1, int(round(SMOOTHING_S / period)))
    flat_count = 0  # the flat jogs' line styles in their own order
    for i, (name, run) in enumerate(episodes.items()):
        v = np.asarray(run["velocities"][0])
        t = (np.arange(len(v)) + 1) * period
        flat = name.startswith("flat SAC")
        color = "k" if flat else f"C{i}"
        top.plot(t, v, color=color, alpha=0.15, linewidth=0.6)
        smooth = moving_average(v, n)
        top.plot(t[len(t) - len(smooth):], smooth, color=color, linewidth=1.6, label=name,
                 linestyle=FLAT_LINE_STYLES[flat_count % len(FLAT_LINE_STYLES)] if flat else "-")
        flat_count += flat
        if len(run["weights"][0]):
            w = run["weights"][0][:, -1]
            if i == 0:  # the steps' own weights of one policy: they change within a stride
                bottom.stairs(w, np.arange(len(w) + 1) * period, color=color, alpha=0.25, linewidth=0.6,
                              baseline=None, label=f"{name}, each step")
            smooth_w = moving_average(w, n)
            bottom.plot(t[len(t) - len(smooth_w):], smooth_w, color=color, linewidth=1.6,
                        label=f"{name}, {SMOOTHING_S:g} s average")
    for v, style in ((targets["walk"], ":"), (targets["jog"], "--"), (targets["run"], ":")):
        top.axhline(v, color="grey", linestyle=style, linewidth=1)
    top.set_ylabel(f"forward speed (m/s; {SMOOTHING_S:g} s average)")
    top.set_title("The first held-out episode: speed (dashed: jog target; dotted: walk, run)", fontsize=10,
                  loc="left")
    top.legend(fontsize=8, loc="upper right")
    top.grid(alpha=0.3)
    bottom.set_ylim(-0.05, 1.05)
    bottom.set_ylabel("weight on running")
    bottom.set_title("Each meta-policy's weight on the running primitive", fontsize=10, loc="left")
    bottom.set_xlabel("time (s)")
    bottom.legend(fontsize=7, loc="lower right", ncol=2)
    bottom.grid(alpha=0.3)
    save_figure(fig, path)


def plot_joint_velocities(samples: dict[str, np.ndarray], names: list[str], overlaps: dict, path: Path) -> None:
    plt = pyplot()
    cols = 3
    rows = int(np.ceil(len(names) / cols))
    # constrained: tight_layout leaves the suptitle too little room over six rows (the humanoid's 17 joints)
    fig, axes = plt.subplots(rows, cols, figsize=(4 * cols, 3 * rows), squeeze=False, layout="constrained")
    styles = {"walk": "C0", "run": "C3"}
    for j, (ax, joint) in enumerate(zip(axes.flat, names)):
        edges = joint_edges(samples, j)
        for label, s in samples.items():
            color = styles.get(label, "k" if label == "flat SAC jog" else "C2")
            ax.hist(s[:, j], edges, density=True, histtype="step", linewidth=1.4, color=color,
                    label=f"{label}" + ("" if label == "flat SAC jog" else f" ({overlaps[label][joint]:.2f})"))
        ax.set_title(f"{joint} velocity (rad/s)", fontsize=9, loc="left")
        ax.legend(fontsize=6)
    for ax in list(axes.flat)[len(names):]:
        ax.axis("off")
    fig.suptitle("Actuated joints' velocities over every step (in brackets: overlap with the flat jog's)",
                 fontsize=10)
    save_figure(fig, path)


# ---- the measurement ---------------------------------------------------------------------------------
def measure(meta_dirs, flat_dirs, env_id: str, episodes: int, seed: int, weights=DEFAULT_WEIGHTS, env_kwargs=None,
            log=print) -> tuple:
    """Run every measurement of the module doc; (result JSON, per-step runs, joint-velocity
    samples). env_kwargs: more kwargs of the fixed-weights env (e.g. primitives)."""
    meta_names, flat_names = run_names(meta_dirs, "--meta"), run_names(flat_dirs, "--flat")  # before any episode
    env = make_env(env_id, {"mode": "meta", "deterministic": True, **(env_kwargs or {})})
    base = env.unwrapped
    columns, joint_names = joint_velocity_columns(env)
    targets = base.gait_targets
    result = {"env_id": env_id, "policy_period": base.policy_period, "episodes": episodes, "seed": seed, "targets": targets,
              "primitives": list(base.primitive_names), "joints": joint_names, "speed_vs_weight": [], "meta": {},
              "flat": {}}
    runs = {}
    try:
        for w_run in weights:
            run = run_episodes(env, fixed_weight_policy(float(w_run), len(base.primitive_names)), episodes, seed,
                               columns)
            result["speed_vs_weight"].append({"w_run": float(w_run), **summarise(run)})
            log(f"  w_run {w_run:.2f}: speed {result['speed_vs_weight'][-1]['speed']['mean']:.2f} m/s, "
                f"return {result['speed_vs_weight'][-1]['mean_return']:.0f}")
            if w_run in (0.0, 1.0):
                runs["walk" if w_run == 0.0 else "run"] = run
    finally:
        env.close()
    for name, directory in zip(meta_names, meta_dirs):
        runs[name] = _run_checkpoint(directory, episodes, seed)
        result["meta"][name] = {"checkpoint": str(directory), **summarise(runs[name])}
        log(f"  meta {name}: speed {result['meta'][name]['speed']['mean']:.2f} m/s, "
            f"return {result['meta'][name]['mean_return']:.0f}, weights {result['meta'][name]['mean_weights']}")
    for name, directory in zip(flat_names, flat_dirs):
        runs[f"flat SAC {name}"] = _run_checkpoint(directory, episodes, seed)
        result["flat"][name] = {"checkpoint": str(directory), **summarise(runs[f"flat SAC {name}"])}
        log(f"  flat {name}: speed {result['flat'][name]['speed']['mean']:.2f} m/s, "
            f"return {result['flat'][name]['mean_return']:.0f}")
    result["over_seeds"] = {kind: over_seeds(result[kind]) for kind in ("meta", "flat") if result[kind]}
    best, best_flat = best_of(result["meta"]), best_of(result["flat"])
    result["best_meta"], result["best_flat"] = best, best_flat
    samples = {"walk": runs["walk"]["joint_velocities"], "run": runs["run"]["joint_velocities"]}  # w = 0, 1
    if best is not None:
        samples[f"meta {best}"] = runs[best]["joint_velocities"]
    if best_flat is not None:
        samples["flat SAC jog"] = runs[f"flat SAC {best_flat}"]["joint_velocities"]
        result["joint_velocity_overlap_with_flat_jog"] = {
            label: {joint: overlap_coefficient(s[:, j], samples["flat SAC jog"][:, j], joint_edges(samples, j))
                    for j, joint in enumerate(joint_names)}
            for label, s in samples.items() if label != "flat SAC jog"}
    result["joint_velocity_std"] = {label: {joint: float(s[:, j].std()) for j, joint in enumerate(joint_names)}
                                    for label, s in samples.items()}
    result["platform"] = platform_record()
    return result, runs, samples


GAIT_FRAME_EVERY = 1.0  # s between gaits.png's frames


def render_gaits(env_id: str, checkpoints: dict, seed: int, path: Path, every: float = GAIT_FRAME_EVERY,
                 env_kwargs=None) -> None:
    """gaits.png: the first held-out episode of the walk (w = 0) and the run (w = 1) on the jog
    env, then of each checkpoint of `checkpoints` (label -> directory: the best meta-policy,
    the flat jog), a row of frames each (hpc_drake.frames)."""
    from hpc_drake.frames import MAX_COLUMNS, episode_label, record_frames, save_frame_rows

    rows = []
    env = make_env(env_id, {"mode": "meta", "deterministic": True, "render_mode": "rgb_array", **(env_kwargs or {})})
    try:
        size = len(env.unwrapped.primitive_names)
        for label, w_run in (("walk (w = 0)", 0.0), ("run (w = 1)", 1.0)):
            rows.append((label, record_frames(env, fixed_weight_policy(w_run, size), seed, every, MAX_COLUMNS)))
    finally:
        env.close()
    for label, directory in checkpoints.items():
        module, metadata, env = load_checkpoint_and_env(directory, "rgb_array")
        try:
            rows.append((label, record_frames(env, checkpoint_policy(module, metadata, env), seed, every, MAX_COLUMNS)))
        finally:
            env.close()
    save_frame_rows([(episode_label(label, recorded), recorded) for label, recorded in rows], path)


def _run_checkpoint(directory, episodes: int, seed: int) -> dict:
    module, metadata, env = load_checkpoint_and_env(directory)
    try:
        columns, _ = joint_velocity_columns(env)
        return run_episodes(env, checkpoint_policy(module, metadata, env), episodes, seed, columns)
    finally:
        env.close()


def _run_name(directory) -> str:
    """seed_k of runs/.../seed_k/best (the training seed), else the directory's name."""
    path = Path(directory)
    return path.parent.name if path.name in ("best", "last") else path.name


def run_names(directories, option: str) -> list[str]:
    """Each checkpoint's run name (its key in the result), ValueError if two of one kind share one
    (the second would replace the first)."""
    names = [_run_name(d) for d in directories]
    if len(set(names)) < len(names):
        raise ValueError(f"{option}: two checkpoints share a run name ({', '.join(names)}); "
                         "name each run's directory after its seed (RUN/seed_k/best)")
    return names


def _duration(record: dict, period: float) -> str:
    return f"{record['mean_length'] * period:.1f}"


def _falls(record: dict, episodes: int) -> str:
    return f"{record['falls']}/{episodes}"


def write_summary(result: dict, path: Path, command: str) -> None:
    t, period, n = result["targets"], result["policy_period"], result["episodes"]
    lines = [f"# Composing walking and running into a jog ({result['env_id']})", "",
             f"Targets: walk {t['walk']:g}, jog {t['jog']:g}, run {t['run']:g} m/s. {result['episodes']} "
             f"deterministic episodes each, held-out seeds {result['seed']}..{result['seed'] + result['episodes'] - 1}.",
             "", "Made by:", "", "    " + command, "",
             "## Fixed weights (1 - w, w) over (walk, run)", "",
             "| w (run) | speed (m/s) | episodes' std | within an episode | return | episode (s) | fell | "
             "running's share of the mean (eq. 2) |", "|---|---|---|---|---|---|---|---|"]
    for row in result["speed_vs_weight"]:
        s = row["speed"]
        lines.append(f"| {row['w_run']:.3g} | {s['mean']:.2f} | {s['episode_std']:.2f} | "
                     f"{s['within_episode_std']:.2f} | {row['mean_return']:.0f} | {_duration(row, period)} | "
                     f"{_falls(row, n)} | {row['mean_precision_share'][-1]:.2f} |")
    walk_std, run_std = result["speed_vs_weight"][0]["mean_primitive_std"]
    lines += ["", f"The primitives' std (pre-tanh, mean over the dims and the steps of the walk at w = 0): "
              f"walking {walk_std:.3f}, running {run_std:.3f}."]
    lines += ["", "## Trained jog policies", "",
              "| policy | speed (m/s) | episodes' std | within an episode | return (std) | episode (s) | fell | "
              "mean run weight | running's share of the mean |", "|---|---|---|---|---|---|---|---|---|"]
    for name, m in result["meta"].items():
        s = m["speed"]
        lines.append(f"| meta-SAC {name} | {s['mean']:.2f} | {s['episode_std']:.2f} | {s['within_episode_std']:.2f}"
                     f" | {m['mean_return']:.0f} ({m['std_return']:.0f}) | {_duration(m, period)} | {_falls(m, n)} | "
                     f"{m['mean_weights'][-1]:.2f} (std {m['weights_std'][-1]:.2f}) | {m['mean_precision_share'][-1]:.2f} |")
    for name, f in result["flat"].items():
        s = f["speed"]
        lines.append(f"| flat SAC {name} | {s['mean']:.2f} | {s['episode_std']:.2f} | {s['within_episode_std']:.2f} | "
                     f"{f['mean_return']:.0f} ({f['std_return']:.0f}) | {_duration(f, period)} | {_falls(f, n)} | - | - |")
    if result["over_seeds"]:
        lines += ["", "## Over the training seeds (mean +- the 95% t-interval of the seeds' means)", "",
                  "| policy | seeds | speed (m/s) | return | fell |", "|---|---|---|---|---|"]
        for kind, label in (("meta", "meta-SAC"), ("flat", "flat SAC")):
            if kind in result["over_seeds"]:
                o = result["over_seeds"][kind]
                seeds = len(o["seeds"])
                lines.append(f"| {label} | {', '.join(o['seeds'])} | {mean_cell(o['speed_mean'], o['speed_ci95'], seeds)}"
                             f" | {mean_cell(o['return_mean'], o['return_ci95'], seeds, digits=0)} | "
                             f"{o['falls']}/{seeds * n} |")
    if "joint_velocity_overlap_with_flat_jog" in result:
        joints = result["joints"]
        lines += ["", f"## Joint velocities: overlap with the flat jog's distribution (flat SAC {result['best_flat']}, "
                  "the highest return; 1 = the same)", "",
                  "| | " + " | ".join(joints) + " |", "|---" * (len(joints) + 1) + "|"]
        for label, row in result["joint_velocity_overlap_with_flat_jog"].items():
            lines.append(f"| {label} | " + " | ".join(f"{row[j]:.2f}" for j in joints) + " |")
    lines += ["", "## Joint velocities: standard deviation (rad/s)", "",
              "| | " + " | ".join(result["joints"]) + " |", "|---" * (len(result["joints"]) + 1) + "|"]
    for label, row in result["joint_velocity_std"].items():
        lines.append(f"| {label} | " + " | ".join(f"{row[j]:.1f}" for j in result["joints"]) + " |")
    path.write_text("\n".join(lines) + "\n")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m hpc_drake.experiments.jog_failure", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--meta", nargs="+", default=[], metavar="CHECKPOINT",
                        help="jog meta-policy checkpoints (one per training seed)")
    parser.add_argument("--flat", nargs="+", default=[], metavar="CHECKPOINT",
                        help="flat SAC jog checkpoints (one per training seed)")
    parser.add_argument("--env", default=DEFAULT_ENV, help=f"the jog env (default {DEFAULT_ENV})")
    parser.add_argument("--episodes", type=int, default=5)
    parser.add_argument("--seed", type=int, default=DEFAULT_SEED)
    parser.add_argument("--weights", default=",".join(f"{w:g}" for w in DEFAULT_WEIGHTS),
                        help="the fixed weights w on running, comma-separated, 0 and 1 among them "
                             "(default: %(default)s)")
    parser.add_argument("--out", default="training/experiments/humanoid")
    args = parser.parse_args(argv)
    try:  # every input checked before the first episode
        check_episodes_and_seed(args.episodes, args.seed)
        weights = parse_weights(args.weights)
        for directory in [*args.meta, *args.flat]:
            if not (Path(directory) / "policy.json").is_file():
                raise ValueError(f"{directory}: not a policy checkpoint (no policy.json)")
        run_names(args.meta, "--meta"), run_names(args.flat, "--flat")
        out = Path(args.out)
        check_writable(out / "jog_failure.json", "--out")
    except ValueError as error:
        print(f"jog_failure: error: {error}", file=sys.stderr)
        return 2
    command = "python -m hpc_drake.experiments.jog_failure " + " ".join(sys.argv[1:] if argv is None else argv)
    result, runs, samples = measure(args.meta, args.flat, args.env, args.episodes, args.seed, weights)
    result["command"] = command
    write_json(out / "jog_failure.json", result)
    period = result["policy_period"]
    plot_speed_vs_weight(result, out / "speed_vs_weight.png")
    plot_jog_episode({name: runs[name] for name in [*result["meta"], *(f"flat SAC {k}" for k in result["flat"])]},
                     result["targets"], period, out / "jog_episode.png")
    overlaps = result.get("joint_velocity_overlap_with_flat_jog", {})
    if overlaps:
        plot_joint_velocities(samples, result["joints"], overlaps, out / "joint_velocities.png")
    best, best_flat = result["best_meta"], result["best_flat"]
    gaits = {f"meta-policy {best}": result["meta"][best]["checkpoint"]} if best else {}
    if best_flat:
        gaits[f"flat SAC jog {best_flat}"] = result["flat"][best_flat]["checkpoint"]
    render_gaits(args.env, gaits, args.seed, out / "gaits.png")
    write_summary(result, out / "summary.md", command)
    print(f"wrote {out}/jog_failure.json, summary.md and the figures")
    return 0


if __name__ == "__main__":
    sys.exit(main())
