"""Env steps per second of a whole training run, the env and the learner in turn against
overlapped ([train] overlap = true: the env in a worker process, rl/env_worker.py).

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/overlap_speed.py [--steps 3000] [--warmup 1000]

Each case trains a fresh run of the shipped config (the picking meta-policy over the shipped
primitives, training/configs/picking.toml; the reaching primitive, reaching.toml) for --steps
env steps, --warmup of them before the first update, no evaluation and no checkpoint, once
sequential and once overlapped, and prints wall-clock env steps/s over the steps after the
warm-up (the learner's share only exists there) and the ratio. Wall clock, not CPU time: the
overlap's gain is the second core. Needs two idle cores to mean anything.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import tomllib  # noqa: E402

from hpc_drake.rl.config import config_from_dict  # noqa: E402
from hpc_drake.rl.logger import Progress  # noqa: E402
from hpc_drake.rl.trainer import Trainer  # noqa: E402

CONFIGS = Path(__file__).resolve().parents[1] / "training" / "configs"
CASES = ("picking", "reaching")


def run(name: str, overlap: bool, steps: int, warmup: int, out: Path) -> float:
    with open(CONFIGS / f"{name}.toml", "rb") as f:
        data = tomllib.load(f)
    data["algo"]["warmup_steps"] = warmup
    data["train"].update(total_steps=steps, eval_every=0, eval_episodes=0, checkpoint_every=0, progress=False,
                         tensorboard=False, overlap=overlap, out_dir=str(out / f"{name}_{overlap}"))
    config = config_from_dict(data, name=name)
    trainer = Trainer(config)
    # Trainer.train's loop without its evaluation and checkpoints, timed after the warm-up
    train = config.train
    trainer.progress = Progress(train.total_steps, 0, enabled=False)
    trainer._start_wall = time.perf_counter()
    trainer._row_clock = (trainer._start_wall, 0)
    try:
        while trainer.env_steps < warmup:
            trainer._step()
        start = time.perf_counter()
        while trainer.env_steps < train.total_steps:
            trainer._step()
        elapsed = time.perf_counter() - start
    finally:
        trainer.csv.close()
        trainer.tb.close()
        trainer.close()
    return (train.total_steps - warmup) / elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--warmup", type=int, default=1000)
    args = parser.parse_args()
    if not 0 < args.warmup < args.steps:
        raise SystemExit(f"--warmup must be in (0, --steps), got {args.warmup}")
    print(f"env steps/s after a {args.warmup}-step warm-up, {args.steps - args.warmup} steps, wall clock")
    print("config      sequential  overlapped  ratio")
    with tempfile.TemporaryDirectory() as tmp:
        for name in CASES:
            sequential = run(name, False, args.steps, args.warmup, Path(tmp))
            overlapped = run(name, True, args.steps, args.warmup, Path(tmp))
            print(f"{name:10s}  {sequential:10.1f}  {overlapped:10.1f}  {overlapped / sequential:5.2f}x")


if __name__ == "__main__":
    main()
