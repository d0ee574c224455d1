"""`hpc-drake plot SWEEP_DIR`: success (or return) against env steps over seeds, variants overlaid, a panel per task.

    hpc-drake plot runs/sweeps/fig5_top [--out training/experiments/fig5_top] [--copy-trials]
    hpc-drake plot runs/sweeps/picking_seeds runs/sweeps/fig5_bottom --out ...   (merged)

Several sweep dirs merge into one figure, so a panel can reuse trials another sweep ran (each
task's HPC seeds serve every panel of that task); a panel must compare equal budgets.
Reads each trial's periodic deterministic evaluations (DIR/<variant>/seed_<k>/evaluations.json)
and writes to --out (default SWEEP_DIR):
    plot.png       success rate against 50 ms steps: the mean over seeds and its 95% confidence
                   band (Student's t over seeds), one curve per variant, one panel per task; below,
                   where the env reports success, the training episodes' success rate (sampled
                   actions, warm-up included) in TRAINING_BINS bins of the budget, from each
                   trial's progress.csv: the early learning the periodic evaluations step over
    summary.json   per "Task/variant": its task, seeds, final success (mean, CI), 50 ms steps to
    summary.md     first reach 0.8 (of the mean curve, and per seed), budget, wall time per trial
With --copy-trials, each trial's config.json, progress.csv, evaluations.json and trial.json
are copied to OUT/<sweep>/<variant>/seed_<k>/, with the sweep's sweep.toml beside them (what a
results folder keeps; no replay buffers).
Steps are 50 ms policy steps throughout: a trial whose env holds each action for
decision_interval = k policy steps has its env steps counted k times (as its sweep budgeted it).
A task whose env reports no success (the locomotion envs: a speed to track, no goal) is drawn
and summarised by its evaluations' mean return instead (`metric_of`), against its env steps
(15 ms for the humanoid, 8 ms for the walker, 50 ms for the half-cheetah).
"""

from __future__ import annotations

import csv
import json
import math
import shutil
import sys
from pathlib import Path

import numpy as np

from hpc_drake.experiments.held_out import HELD_OUT_FILE
from hpc_drake.experiments.sweep_config import policy_steps_per_env_step
from hpc_drake.rl.evaluate import write_json
from hpc_drake.rl.publish import save_figure

THRESHOLD = 0.8  # "steps to reach 0.8"
TRAINING_BINS = 30  # the training-episode curve: the budget in this many bins (1000 steps of 30k)
TRIAL_FILES = ("config.json", "progress.csv", "evaluations.json", "trial.json", HELD_OUT_FILE)
# Student's t, two-sided 95%, by degrees of freedom (1..30); beyond, the normal's 1.96
_T95 = [12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160, 2.145,
        2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048,
        2.045, 2.042]


def t95(dof: int) -> float:
    return _T95[dof - 1] if 1 <= dof <= len(_T95) else 1.96


def mean_and_ci(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean over axis 0 and the half-width of its 95% t-interval (0 for a single seed)."""
    values = np.asarray(values, dtype=float)
    n = values.shape[0]
    mean = values.mean(0)
    if n < 2:
        return mean, np.zeros_like(mean)
    return mean, t95(n - 1) * values.std(0, ddof=1) / math.sqrt(n)


def first_reach(steps: np.ndarray, success: np.ndarray, threshold: float = THRESHOLD) -> int | None:
    hit = np.nonzero(np.asarray(success) >= threshold)[0]
    return int(steps[hit[0]]) if hit.size else None


def read_sweep(sweep_dir) -> dict:
    """"Task/variant" -> {"task", "variant", "seeds": {seed: {"budget", "steps", "success", ...}}}."""
    sweep_dir = Path(sweep_dir)
    if not sweep_dir.is_dir():
        raise FileNotFoundError(f"sweep directory {str(sweep_dir)!r} does not exist")
    variants: dict[str, dict] = {}
    for evaluations in sorted(sweep_dir.glob("*/seed_*/evaluations.json")):
        run_dir = evaluations.parent
        variant, seed = run_dir.parent.name, int(run_dir.name.removeprefix("seed_"))
        evals = json.loads(evaluations.read_text())["evaluations"]
        config = json.loads((run_dir / "config.json").read_text())
        task = task_of(config["env"]["id"])
        entry = variants.setdefault(f"{task}/{variant}", {"task": task, "variant": variant, "seeds": {}})
        k = policy_steps_per_env_step(config)
        entry["seeds"][seed] = {
            "budget": config.get("train", {}).get("total_steps", 0) * k,  # 50 ms steps
            "steps": np.array([e["env_steps"] * k for e in evals]),
            "success": np.array([np.nan if e["success_rate"] is None else e["success_rate"] for e in evals]),
            "return": np.array([e.get("mean_return", np.nan) for e in evals], dtype=float),
            "wall_time_s": _wall_time(run_dir / "progress.csv"),
            "finished": (run_dir / "trial.json").is_file(),
            "training": _training_episodes(run_dir / "progress.csv", k),
            "warmup": int(config.get("algo", {}).get("warmup_steps", 0)) * k,  # 50 ms steps
            "held_out": _held_out_record(run_dir),
        }
    if not variants:
        raise FileNotFoundError(f"{sweep_dir}: no trial has a periodic evaluation yet "
                                "(<variant>/seed_<k>/evaluations.json)")
    return variants


def _held_out_record(run_dir: Path) -> dict | None:
    path = run_dir / HELD_OUT_FILE
    return json.loads(path.read_text()) if path.is_file() else None


def _training_episodes(progress_csv: Path, k: int) -> tuple[np.ndarray, np.ndarray]:
    """(end step in 50 ms steps, success 0/1) of every training episode progress.csv logged
    (a row per episode); empty where the env reports no success (e.g. Pendulum)."""
    ends, success = [], []
    if progress_csv.is_file():
        with progress_csv.open(newline="") as f:
            for row in csv.DictReader(f):
                if row.get("success") not in (None, ""):
                    ends.append(int(row["env_steps"]) * k)
                    success.append(float(row["success"]))
    return np.array(ends, dtype=int), np.array(success, dtype=float)


def training_curve(variant: dict, bins: int = TRAINING_BINS) -> tuple[np.ndarray, np.ndarray]:
    """(bin ends, training success per seed x bin): the mean success of the episodes that ended
    in each 1/bins of the budget, on the bins every seed has finished; a bin where a seed ended
    no episode (episodes longer than a bin) takes that seed's previous bin."""
    seeds = list(variant["seeds"].values())
    if not seeds or any(s["training"][0].size == 0 for s in seeds):
        return np.array([], dtype=int), np.zeros((len(seeds), 0))
    budget = max(s["budget"] for s in seeds)
    ends = np.linspace(0, budget, bins + 1)[1:]
    reached = min(int(s["training"][0][-1]) for s in seeds)
    ends = ends[ends <= reached]
    rows = []
    for s in seeds:
        episode_end, success = s["training"]
        which = np.searchsorted(ends, episode_end, side="left")  # episode ending at e -> first bin end >= e
        row, previous = [], np.nan
        for i in range(ends.size):
            hit = success[which == i]
            previous = hit.mean() if hit.size else previous
            row.append(previous)
        rows.append(row)
    return ends.round().astype(int), np.array(rows, dtype=float).reshape(len(seeds), ends.size)


def after_warmup(variant: dict, steps: np.ndarray, values: np.ndarray):
    """The bins that start after every seed's warm-up: warm-up episodes run random (or held
    random) actions, and their successes are not the learner's."""
    warmup = max(s["warmup"] for s in variant["seeds"].values())
    width = steps[0] if steps.size else 0
    keep = steps - width >= warmup
    return steps[keep], np.asarray(values)[keep]


def task_of(env_id: str) -> str:
    """hpc_drake/PickAndPlace-v0 -> PickAndPlace (the panel a variant goes in)."""
    return env_id.split("/")[-1].rsplit("-v", 1)[0]


def _wall_time(progress_csv: Path) -> float | None:
    if not progress_csv.is_file():
        return None
    rows = progress_csv.read_text().strip().splitlines()
    if len(rows) < 2:
        return None
    row = dict(zip(rows[0].split(","), rows[-1].split(",")))
    return float(row["wall_time_s"]) if row.get("wall_time_s") else None


def metric_of(variant: dict) -> str:
    """"success" where the env reports it (any evaluation of any seed), else "return"."""
    return "success" if any(np.isfinite(s["success"]).any() for s in variant["seeds"].values()) else "return"


def curves(variant: dict, metric: str | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(steps, the metric per seed x step: metric_of's unless given) on the evaluation steps
    every seed has reached."""
    metric = metric or metric_of(variant)
    seeds = variant["seeds"].values()
    common = sorted(set.intersection(*(set(s["steps"].tolist()) for s in seeds)))
    steps = np.array(common, dtype=int)
    values = np.array([[s[metric][list(s["steps"]).index(x)] for x in common] for s in seeds])
    return steps, values


def summarize(variants: dict) -> dict:
    summary = {}
    for name, variant in variants.items():
        steps, values = curves(variant)
        entry = {"task": variant["task"], "variant": variant["variant"], "seeds": sorted(variant["seeds"]),
                 "finished_seeds": sorted(k for k, s in variant["seeds"].items() if s["finished"]),
                 "metric": metric_of(variant)}
        if steps.size and entry["metric"] == "return":
            mean, ci = mean_and_ci(values)
            entry.update(steps=int(steps[-1]), budget=max(s["budget"] for s in variant["seeds"].values()),
                         final_return_mean=float(mean[-1]), final_return_ci95=float(ci[-1]),
                         final_return_per_seed=[float(v) for v in values[:, -1]])
        elif steps.size:
            mean, ci = mean_and_ci(values)
            entry.update(
                steps=int(steps[-1]),
                budget=max(s["budget"] for s in variant["seeds"].values()),
                final_success_mean=float(mean[-1]), final_success_ci95=float(ci[-1]),
                final_success_per_seed=[float(v) for v in values[:, -1]],
                steps_to_threshold_of_mean=first_reach(steps, mean),
                steps_to_threshold_per_seed=[first_reach(s["steps"], s["success"])
                                             for _, s in sorted(variant["seeds"].items())],
            )
        t_steps, t_success = training_curve(variant)
        if t_steps.size:  # (bins before a seed's first episode end are NaN: never "reached")
            mean, ci = mean_and_ci(t_success)
            entry.update(training_final_success_mean=float(mean[-1]), training_final_success_ci95=float(ci[-1]),
                         training_steps_to_threshold_of_mean=first_reach(*after_warmup(variant, t_steps, mean)),
                         training_bin_steps=int(t_steps[0]))
        records = {k: s["held_out"] for k, s in sorted(variant["seeds"].items()) if s["held_out"] is not None}
        held = {k: r["success_rate"] for k, r in records.items() if r["success_rate"] is not None}
        # (an env without a success signal has held-out returns only: no success row)
        if held:
            mean, ci = mean_and_ci(np.array(list(held.values()))[:, None])
            entry.update(held_out_seeds=list(held), held_out_success_mean=float(mean[0]),
                         held_out_success_ci95=float(ci[0]), held_out_success_per_seed=list(held.values()))
        if records and all("outcomes" in r for r in records.values()):
            entry.update(held_out_outcomes_per_seed={k: r["outcomes"] for k, r in records.items()},
                         held_out_length_per_seed={k: r["mean_length"] for k, r in records.items()})
        walls = [s["wall_time_s"] for s in variant["seeds"].values() if s["wall_time_s"] is not None]
        entry["wall_time_s_mean"] = float(np.mean(walls)) if walls else None
        summary[name] = entry
    return summary


def markdown(summary: dict, title: str) -> str:
    returns = {name: e for name, e in summary.items() if e.get("metric") == "return"}
    successes = {name: e for name, e in summary.items() if name not in returns}
    lines = [f"# {title}", ""]
    if successes:
        lines += [f"Final success: the last periodic deterministic evaluation during training; held out: each "
                  f"trial's last policy on the held-out episodes (`hpc-drake held-out`); both the mean over seeds "
                  f"+- the 95% t-interval. Steps to {THRESHOLD}: where the mean curve first reaches it, of the "
                  f"periodic evaluations and of the training episodes' success (sampled actions, in "
                  f"1/{TRAINING_BINS} of the budget, bins after the warm-up).", "",
                  "| task | variant | seeds | steps / budget (50 ms) | final success | per seed | held out | per seed "
                  "| steps to 0.8 | wall time / trial | steps to 0.8 (training episodes) |",
                  "|---|---|---|---|---|---|---|---|---|---|---|"]
    for name, e in sorted(successes.items(), key=lambda kv: (kv[1]["task"], kv[0])):
        if "steps" not in e:
            lines.append(f"| {e['task']} | {e['variant']} | {len(e['seeds'])} | - | - | - | - | - | - | - | - |")
            continue
        reach = e["steps_to_threshold_of_mean"]
        lines.append(
            f"| {e['task']} | {e['variant']} | {len(e['seeds'])} ({len(e['finished_seeds'])} finished) | {e['steps']} / {e['budget']} "
            f"| {mean_cell(e['final_success_mean'], e['final_success_ci95'], len(e['final_success_per_seed']))} "
            f"| {', '.join(f'{v:.2f}' for v in e['final_success_per_seed'])} "
            f"| {_held_out_cells(e)} "
            f"| {'not reached' if reach is None else reach} | {_wall_cell(e['wall_time_s_mean'])} "
            f"| {_training_reach_cell(e)} |")
    if returns:
        if successes:
            lines.append("")
        lines += ["Tasks without a success signal (the locomotion envs): the last periodic deterministic "
                  "evaluation's mean return, the mean over seeds +- the 95% t-interval.", "",
                  "| task | variant | seeds | env steps / budget | final return | per seed | wall time / trial |",
                  "|---|---|---|---|---|---|---|"]
        for name, e in sorted(returns.items(), key=lambda kv: (kv[1]["task"], kv[0])):
            if "steps" not in e:
                lines.append(f"| {e['task']} | {e['variant']} | {len(e['seeds'])} | - | - | - | - |")
                continue
            per_seed = e["final_return_per_seed"]
            final = mean_cell(e["final_return_mean"], e["final_return_ci95"], len(per_seed), digits=0)
            lines.append(f"| {e['task']} | {e['variant']} | {len(e['seeds'])} ({len(e['finished_seeds'])} finished) "
                         f"| {e['steps']} / {e['budget']} | {final} | {', '.join(f'{v:.0f}' for v in per_seed)} "
                         f"| {_wall_cell(e['wall_time_s_mean'])} |")
    return "\n".join(lines) + "\n"


def _training_reach_cell(e: dict) -> str:
    if "training_final_success_mean" not in e:
        return "-"
    reach = e["training_steps_to_threshold_of_mean"]
    return "not reached" if reach is None else str(reach)


def _held_out_cells(e: dict) -> str:
    if "held_out_success_mean" not in e:
        return "- | -"
    per_seed = ", ".join(f"{v:.2f}" for v in e["held_out_success_per_seed"])
    cell = mean_cell(e["held_out_success_mean"], e["held_out_success_ci95"], len(e["held_out_success_per_seed"]))
    return f"{cell} | {per_seed}"


def mean_cell(mean: float, ci95: float, seeds: int, digits: int = 2) -> str:
    """"mean +- half-width"; one seed has no interval (mean_and_ci's 0 is not a measured spread)."""
    return f"{mean:.{digits}f} +- {ci95:.{digits}f}" if seeds > 1 else f"{mean:.{digits}f} (one seed, no interval)"


def _wall_cell(wall: float | None) -> str:
    return "-" if wall is None else f"{wall / 60:.0f} min"


def _seeds_label(n: int) -> str:
    return "1 seed" if n == 1 else f"{n} seeds"


def plot(variants: dict, png_path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tasks = sorted({v["task"] for v in variants.values()})
    training = {name: training_curve(v) for name, v in variants.items()}
    rows = 2 if any(steps.size for steps, _ in training.values()) else 1
    fig, axes = plt.subplots(rows, len(tasks), figsize=(5 * len(tasks), 3.8 * rows), squeeze=False)
    for ax, task in zip(axes[0], tasks):
        metric = "success"  # a task's variants share its env, so its metric
        for name, variant in sorted(variants.items()):
            if variant["task"] != task:
                continue
            metric = metric_of(variant)
            steps, values = curves(variant, metric)
            if not steps.size:
                continue
            mean, ci = mean_and_ci(values)
            low, high = mean - ci, mean + ci
            if metric == "success":
                low, high = np.clip(low, 0, 1), np.clip(high, 0, 1)
            (line,) = ax.plot(steps, mean, label=f"{variant['variant']} ({_seeds_label(values.shape[0])})")
            ax.fill_between(steps, low, high, color=line.get_color(), alpha=0.2, lw=0)
        ax.set_title(task)
        if metric == "return":  # the locomotion envs: their own env steps, a return without bounds
            ax.set_xlabel("env steps")
            ax.set_ylabel("mean return (deterministic evaluation)")
            ax.ticklabel_format(axis="x", style="sci", scilimits=(0, 0))  # 1e5-1e6 steps: labels overlap otherwise
        else:
            ax.set_xlabel("policy steps (50 ms)")
            ax.set_ylabel("success rate (deterministic evaluation)")
            ax.set_ylim(-0.05, 1.05)
        ax.grid(alpha=0.3)
        ax.legend(loc="lower right", fontsize=8)
    for ax, task in zip(axes[1] if rows == 2 else [], tasks):
        for name, variant in sorted(variants.items()):
            steps, success = training[name]
            if variant["task"] != task or not steps.size:
                continue
            mean, ci = mean_and_ci(success)
            (line,) = ax.plot(steps, mean, label=f"{variant['variant']} ({_seeds_label(success.shape[0])})")
            ax.fill_between(steps, np.clip(mean - ci, 0, 1), np.clip(mean + ci, 0, 1),
                            color=line.get_color(), alpha=0.2, lw=0)
            warmup = max(s["warmup"] for s in variant["seeds"].values())
            ax.axvline(warmup, color=line.get_color(), ls=":", lw=1)  # warm-up ends
        ax.set_title(f"{task}: training episodes\n(dotted: warm-up ends)", fontsize=10)  # two lines: side by side panels overlap
        ax.set_xlabel("policy steps (50 ms)")
        ax.set_ylabel(f"success rate (sampled, 1/{TRAINING_BINS} of the budget)")
        ax.set_ylim(-0.05, 1.05)
        ax.grid(alpha=0.3)
        ax.legend(loc="lower right", fontsize=8)
    fig.suptitle(title)
    save_figure(fig, png_path)


def read_sweeps(sweep_dirs, keep=None) -> dict:
    """The variants of several sweeps, merged (a panel may take trials from sweeps run apart);
    with `keep`, only the variants of those names (e.g. one baseline from another figure's sweep).

    Every task panel must compare equal budgets, and a variant name must be unique in its panel."""
    variants, origin, found = {}, {}, set()
    for sweep_dir in sweep_dirs:
        for name, variant in read_sweep(sweep_dir).items():
            found.add(variant["variant"])
            if keep is not None and variant["variant"] not in keep:
                continue
            if name in variants:
                raise ValueError(f"{name} is in both {origin[name]} and {sweep_dir}; "
                                 "rename the variant in one of the sweep files")
            variants[name], origin[name] = variant, sweep_dir
    missing = sorted(set(keep or ()) - found)
    if missing:
        raise ValueError(f"variants {missing} are in none of the sweeps (they have {sorted(found)})")
    budgets: dict[str, dict[str, int]] = {}
    for name, variant in variants.items():
        for budget in {s["budget"] for s in variant["seeds"].values()}:
            budgets.setdefault(variant["task"], {})[f"{variant['variant']} ({origin[name]})"] = budget
    for task, by_variant in budgets.items():
        if len(set(by_variant.values())) > 1:
            raise ValueError(f"panel {task} compares unequal budgets (50 ms steps): {by_variant}")
    return variants


def plot_sweep(sweep_dirs, out_dir=None, copy_trials: bool = False, title: str | None = None,
               keep=None) -> dict:
    """Plot and summarise one or more sweep dirs into out_dir (default: the first sweep dir);
    `keep`: only the variants of those names (read_sweeps), whose trials alone are copied."""
    sweep_dirs = [Path(d) for d in ([sweep_dirs] if isinstance(sweep_dirs, (str, Path)) else sweep_dirs)]
    out_dir = Path(out_dir) if out_dir else sweep_dirs[0]
    variants = read_sweeps(sweep_dirs, keep)
    title = title or out_dir.resolve().name
    summary = summarize(variants)
    plot(variants, out_dir / "plot.png", title)
    write_json(out_dir / "summary.json", summary)
    (out_dir / "summary.md").write_text(markdown(summary, title))
    for sweep_dir in sweep_dirs:
        if not copy_trials or out_dir.resolve() == sweep_dir.resolve():
            continue
        for run_dir in sorted(sweep_dir.glob("*/seed_*")):
            if keep is not None and run_dir.parent.name not in keep:
                continue
            target = out_dir / sweep_dir.resolve().name / run_dir.parent.name / run_dir.name
            target.mkdir(parents=True, exist_ok=True)
            for name in TRIAL_FILES:
                if (run_dir / name).is_file():
                    shutil.copy2(run_dir / name, target / name)
        if (sweep_dir / "sweep.toml").is_file():  # the sweep file that made them
            shutil.copy2(sweep_dir / "sweep.toml", out_dir / sweep_dir.resolve().name / "sweep.toml")
    return summary


def add_arguments(parser) -> None:
    parser.add_argument("sweep_dirs", nargs="+", metavar="SWEEP_DIR",
                        help="sweep out dirs (hpc-drake sweep --out); several are merged into one figure")
    parser.add_argument("--out", metavar="DIR", help="where plot.png and the summaries go (default: the first SWEEP_DIR)")
    parser.add_argument("--title", help="the figure's title (default: the out dir's name)")
    parser.add_argument("--copy-trials", action="store_true",
                        help="also copy each trial's curve, evaluations and config to OUT")
    parser.add_argument("--variants", nargs="+", metavar="NAME",
                        help="only these variants (default: every variant of every SWEEP_DIR)")


def run(args) -> int:
    try:
        summary = plot_sweep(args.sweep_dirs, args.out, args.copy_trials, args.title, args.variants)
    except (ValueError, FileNotFoundError) as e:
        print(f"hpc-drake plot: error: {e}", file=sys.stderr)
        return 2
    out = Path(args.out or args.sweep_dirs[0])
    print(markdown(summary, args.title or out.resolve().name), end="")
    print(f"wrote {out / 'plot.png'}, {out / 'summary.json'}, {out / 'summary.md'}")
    return 0
