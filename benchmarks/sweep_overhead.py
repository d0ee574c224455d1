"""What `hpc-drake sweep` costs over running its trials by hand, and what 2 concurrent trials gain.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/sweep_overhead.py [--steps 3000] [--trials 4]

The trials are SAC on Pendulum-v1 (training/configs/pendulum_sac.toml, [256, 256]), seeds
0..TRIALS-1, STEPS env steps each. Prints:
  - by hand: each trial as `hpc-drake train` in its own process, one after another (wall time);
  - the sweep with --max-concurrent 1: its wall time and its overhead over the by-hand total
    (Ray start-up, Tune, worker start-up; the goal is under 5%);
  - the sweep with --max-concurrent 2: the speed-up over the serial sweep on this machine.
Run it on an otherwise idle machine: the numbers are wall times.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

ROOT = Path(__file__).resolve().parent.parent
BASE = ROOT / "training" / "configs" / "pendulum_sac.toml"


def by_hand(steps: int, seeds: list[int], out: Path) -> float:
    start = time.perf_counter()
    for seed in seeds:
        subprocess.run([sys.executable, "-m", "hpc_drake.cli", "train", str(BASE), "--steps", str(steps),
                        "--seed", str(seed), "--out", str(out / f"seed_{seed}"), "--no-progress"],
                       check=True, capture_output=True)
    return time.perf_counter() - start


def swept(steps: int, seeds: list[int], out: Path, concurrent: int) -> float:
    out.mkdir(parents=True, exist_ok=True)
    sweep = out / "bench.toml"
    sweep.write_text(f'[sweep]\nbase = "{BASE}"\nseeds = {seeds}\ntotal_steps = {steps}\n[variants.sac]\n')
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "hpc_drake.cli", "sweep", str(sweep), "--out", str(out / "trials"),
                    "--max-concurrent", str(concurrent), "--progress-every", "0"], check=True, capture_output=True)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--trials", type=int, default=4)
    args = parser.parse_args()
    seeds = list(range(args.trials))
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        hand = by_hand(args.steps, seeds, tmp / "hand")
        serial = swept(args.steps, seeds, tmp / "serial", 1)
        parallel = swept(args.steps, seeds, tmp / "parallel", 2)
    print(f"{args.trials} trials x {args.steps} env steps (SAC, Pendulum-v1)")
    print(f"  by hand, one after another:  {hand:7.1f} s")
    print(f"  sweep, 1 at a time:          {serial:7.1f} s  overhead {serial - hand:+.1f} s, "
          f"{100 * (serial - hand) / hand:+.1f}% of these short trials (goal < 5%)")
    print(f"  sweep, 2 at a time:          {parallel:7.1f} s  speed-up {serial / parallel:.2f}x over 1 at a time")


if __name__ == "__main__":
    main()
