"""`hpc-drake held-out SWEEP_DIR...`: each finished trial's last policy on the held-out episodes.

    hpc-drake held-out runs/sweeps/fig5_top [--episodes 100]

A learning curve's periodic evaluations are what training saw while it ran (episode seeds
0..eval_episodes-1). The number a panel reports is the last policy of every finished trial
(a fixed rule: no choice among checkpoints, so no selection episodes are needed) over the
held-out episodes (seeds HELD_OUT_SEED.., which no training or selection run ever uses),
written to <trial>/held_out.json with how the episodes ended (the env's outcomes: success,
time limit, ...) and their mean length; `hpc-drake plot` reports the success's mean and 95%
interval over seeds, and summary.json each seed's outcomes and length. A trial that already
has a held_out.json of the same episodes is skipped, so a killed run loses at most the trial
it was on.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from hpc_drake.rl.evaluate import evaluate_checkpoint, write_json
from hpc_drake.rl.select import HELD_OUT_SEED

HELD_OUT_FILE = "held_out.json"
TRIAL_DONE = "trial.json"  # sweep.TRIAL_DONE (not imported: that module pulls in Ray's helpers)
WHICH = "last"


def finished_trials(sweep_dir: Path) -> list[Path]:
    return sorted(p.parent for p in Path(sweep_dir).glob(f"*/seed_*/{TRIAL_DONE}"))


def evaluate_trial(run_dir: Path, episodes: int) -> dict:
    """The trial's held-out record (read back if it was made with these episodes already)."""
    path = run_dir / HELD_OUT_FILE
    if path.is_file():
        saved = json.loads(path.read_text())
        # (a record without outcomes predates them: made again, to the same success rate)
        if saved.get("episodes") == episodes and saved.get("seed") == HELD_OUT_SEED and "outcomes" in saved:
            return saved
    result = evaluate_checkpoint(run_dir / WHICH, episodes, HELD_OUT_SEED)
    record = {"which": WHICH, **{k: result[k] for k in ("episodes", "seed", "success_rate", "mean_return",
                                                        "mean_length", "outcomes", "platform")}}
    write_json(path, record)
    return record


def held_out(sweep_dirs, episodes: int = 100, log=print) -> dict:
    """{trial dir: record} over every finished trial of the sweeps."""
    sweep_dirs = [Path(d) for d in sweep_dirs]
    for d in sweep_dirs:
        if not d.is_dir():
            raise FileNotFoundError(f"sweep directory {str(d)!r} does not exist")
    if episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {episodes}")
    records = {}
    for sweep_dir in sweep_dirs:
        for run_dir in finished_trials(sweep_dir):
            record = evaluate_trial(run_dir, episodes)
            records[str(run_dir)] = record
            rate = record["success_rate"]  # None for an env without a success signal
            log(f"{run_dir}: success {'-' if rate is None else f'{rate:.3f}'}, return {record['mean_return']:.1f} "
                f"on {episodes} held-out episodes ({WHICH}/)")
    return records


def add_arguments(parser) -> None:
    parser.add_argument("sweep_dirs", nargs="+", metavar="SWEEP_DIR", help="sweep out dirs (hpc-drake sweep --out)")
    parser.add_argument("--episodes", type=int, default=100, help="held-out episodes per trial (default 100)")


def run(args) -> int:
    try:
        records = held_out(args.sweep_dirs, args.episodes, log=lambda line: print(line, flush=True))
    except (ValueError, FileNotFoundError) as e:
        print(f"hpc-drake held-out: error: {e}", file=sys.stderr)
        return 2
    print(f"{len(records)} finished trials evaluated")
    return 0
