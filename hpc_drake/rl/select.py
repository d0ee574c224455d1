"""Choose a policy among training seeds on selection episodes, report every seed on held-out ones.

    python -m hpc_drake.rl.select TASK RUN_DIR [RUN_DIR ...] [--json PATH]
        [--selection-episodes 40] [--held-out-episodes 100]

For each run (one training seed), its best/ and last/ exports are evaluated over the
selection episodes (seeds SELECTION_SEED..); the better of the two is that seed's candidate.
The candidate with the highest selection success (then return) is the one to ship. Every
seed's candidate is then evaluated over the held-out episodes (seeds HELD_OUT_SEED..), so
the report gives the spread over training seeds, and no choice was made on the numbers it
reports. It also gives each run's largest Q estimates over the bound from the returns seen
(progress.csv's q and q_max over q_bound; see q_over_bound). Three seed ranges never meet: training episodes reset with seeds >= 2**30, the
periodic evaluations during training with 0..eval_episodes-1.
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

import numpy as np

from hpc_drake.rl.evaluate import evaluate_checkpoint, write_json

SELECTION_SEED = 200_000
HELD_OUT_SEED = 100_000  # publish.DEFAULT_SEED: what the shipped evaluations use


def q_over_bound(run_dir: Path) -> dict:
    """The largest ratio to q_bound over a run's progress.csv rows (rows without updates
    skipped) of the critics' mean estimate q and of their largest single estimate q_max. Above 1
    the critic estimated more than any return seen could give: for the mean, an overestimating
    critic; for the largest single estimate also the critic's fitting error on one sample."""
    with open(run_dir / "progress.csv", newline="") as f:
        rows = [r for r in csv.DictReader(f) if r.get("q_max") and r.get("q_bound") and float(r["q_bound"]) > 0]
    return {column: max((float(r[column]) / float(r["q_bound"]) for r in rows), default=None)
            for column in ("q", "q_max")}


def _score(result: dict) -> tuple[float, float]:
    return (result["success_rate"] if result["success_rate"] is not None else -np.inf, result["mean_return"])


def _summary(result: dict) -> dict:
    summary = {k: result[k] for k in ("episodes", "seed", "success_rate", "mean_return", "mean_length")}
    if "outcomes" in result:  # how the episodes ended (rl.evaluate.episode_outcome): a fall is "ended"
        summary["outcomes"] = result["outcomes"]
    if "speed" in result:  # a locomotion task: its forward speed (rl.evaluate.speed_summary)
        summary["speed"] = {k: result["speed"][k] for k in ("mean", "episode_std", "within_episode_std")}
    return summary


def _score_text(result: dict) -> str:
    """The success rate, or for a task without success its mean return (and speed)."""
    if result["success_rate"] is not None:
        return f"{result['success_rate']:.3f}"
    speed = f", {result['speed']['mean']:.3f} m/s" if "speed" in result else ""
    return f"return {result['mean_return']:.1f}{speed}"


def _spread(values) -> dict:
    values = np.array(values, dtype=float)
    return {"mean": float(values.mean()), "min": float(values.min()), "max": float(values.max()),
            "per_seed": values.tolist()}


def select(task: str, run_dirs, selection_episodes: int = 40, held_out_episodes: int = 100) -> dict:
    exports_of = {}
    for run_dir in map(Path, run_dirs):  # every run checked before the first evaluation starts
        exports = [run_dir / which for which in ("best", "last") if (run_dir / which / "policy.json").exists()]
        if not exports:
            raise FileNotFoundError(f"{run_dir}: no exported policy (best/ or last/) in this run")
        exports_of[run_dir] = exports
    runs = []
    for run_dir, exports in exports_of.items():
        scored = [(evaluate_checkpoint(e, selection_episodes, SELECTION_SEED), e) for e in exports]
        selection, chosen = max(scored, key=lambda pair: _score(pair[0]))
        runs.append({"run": str(run_dir), "which": chosen.name, "q_over_bound": q_over_bound(run_dir),
                     "selection": {e.name: _summary(r) for r, e in scored}, "chosen": str(chosen)})
        rates = ", ".join(f"{e.name} {_score_text(r)}" for r, e in scored)
        print(f"{run_dir}: {rates} on {selection_episodes} selection episodes -> {chosen.name}", flush=True)
    ship = max(range(len(runs)), key=lambda i: _score(runs[i]["selection"][runs[i]["which"]]))
    for run in runs:
        run["held_out"] = _summary(evaluate_checkpoint(run["chosen"], held_out_episodes, HELD_OUT_SEED))
        print(f"{run['chosen']}: {_score_text(run['held_out'])} on {held_out_episodes} held-out episodes",
              flush=True)
    report = {"task": task, "runs": runs, "shipped": runs[ship]["chosen"]}
    held_out = [r["held_out"] for r in runs]
    if all(r["success_rate"] is not None for r in held_out):
        report["held_out_success"] = _spread([r["success_rate"] for r in held_out])
    else:  # a task without success (locomotion): returns, and speeds where reported
        report["held_out_return"] = _spread([r["mean_return"] for r in held_out])
        if all("speed" in r for r in held_out):
            report["held_out_speed"] = _spread([r["speed"]["mean"] for r in held_out])
    return report


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("task")
    parser.add_argument("run_dirs", nargs="+", metavar="RUN_DIR")
    parser.add_argument("--selection-episodes", type=int, default=40)
    parser.add_argument("--held-out-episodes", type=int, default=100)
    parser.add_argument("--json", metavar="PATH", help="write the report as JSON")
    args = parser.parse_args(argv)
    for name in ("selection_episodes", "held_out_episodes"):
        if getattr(args, name) < 1:
            parser.error(f"--{name.replace('_', '-')} must be >= 1, got {getattr(args, name)}")
    missing = [d for d in args.run_dirs if not Path(d).is_dir()]
    if missing:
        parser.error(f"no such run directory: {missing[0]}")
    report = select(args.task, args.run_dirs, args.selection_episodes, args.held_out_episodes)
    if args.json:
        write_json(args.json, report)
    measure = "held_out_success" if "held_out_success" in report else "held_out_return"
    print(f"{args.task}: ship {report['shipped']}; {measure.replace('_', ' ')} over seeds "
          f"{report[measure]['per_seed']}")
    for run in report["runs"]:
        ratios = {k: None if v is None else round(v, 3) for k, v in run["q_over_bound"].items()}
        print(f"  {run['run']}: largest mean Q / bound {ratios['q']}, largest single Q / bound {ratios['q_max']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
