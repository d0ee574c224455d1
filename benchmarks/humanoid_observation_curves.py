"""Training curves of SAC humanoid runs side by side: the observation diagnostic's table and plot.

    .venv/bin/python benchmarks/humanoid_observation_curves.py \
        training/experiments/humanoid/observation/{drake_45,mujoco_45,mujoco_348,drake_348} \
        [--bin 10000] [--png training/experiments/humanoid/observation/plot.png]

Reads each run's progress.csv (one row per training episode) and prints, per bin of env steps,
the mean return and length of the training episodes that ended in it (a markdown table, one
column per run, the run's folder name as its label); with --png, plots both against env steps.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import numpy as np


def binned(progress_csv: Path, width: int) -> dict[int, tuple[float, float]]:
    """bin start -> (mean return, mean length) of the episodes that ended in the bin."""
    with open(progress_csv, newline="") as f:
        rows = [(int(r["env_steps"]), float(r["episode_return"]), float(r["episode_length"]))
                for r in csv.DictReader(f)]
    bins: dict[int, list] = {}
    for steps, ret, length in rows:
        bins.setdefault(steps // width * width, []).append((ret, length))
    return {b: tuple(np.mean(v, axis=0)) for b, v in sorted(bins.items())}


def table(curves: dict[str, dict], width: int) -> str:
    starts = sorted({b for c in curves.values() for b in c})
    lines = ["| env steps | " + " | ".join(f"{name} (return, steps)" for name in curves) + " |",
             "|---|" + "---|" * len(curves)]
    for b in starts:
        cells = [f"{c[b][0]:.0f}, {c[b][1]:.0f}" if b in c else "" for c in curves.values()]
        lines.append(f"| {b // 1000}k-{(b + width) // 1000}k | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def plot(curves: dict[str, dict], png: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for name, c in curves.items():
        steps = np.array(list(c)) / 1e3
        values = np.array(list(c.values()))
        axes[0].plot(steps, values[:, 0], label=name)
        axes[1].plot(steps, values[:, 1], label=name)
    axes[0].set_ylabel("training episode return")
    axes[1].set_ylabel("training episode length (15 ms steps)")
    for ax in axes:
        ax.set_xlabel("env steps (thousands)")
        ax.grid(alpha=0.3)
    axes[0].legend()
    fig.suptitle("SAC on the humanoid: the observation (45 = qpos, qvel; 348 = Humanoid-v5's default)")
    fig.tight_layout()
    fig.savefig(png, dpi=100)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="+", type=Path, help="run folders with a progress.csv")
    parser.add_argument("--bin", type=int, default=10000, help="env steps per bin")
    parser.add_argument("--png", type=Path)
    args = parser.parse_args()
    missing = [str(r) for r in args.runs if not (r / "progress.csv").is_file()]
    if missing:
        raise SystemExit(f"no progress.csv in {', '.join(missing)}")
    curves = {run.name: binned(run / "progress.csv", args.bin) for run in args.runs}
    print(table(curves, args.bin))
    if args.png:
        plot(curves, args.png)


if __name__ == "__main__":
    main()
