"""One table of the simulation and policy-inference speed goals, measured in one run.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/perf_table.py [--steps 300] [--repeats 3]
        [--only-envs Picking]

Rows, each against its goal (issue 18):
  station      plant + OSC + gripper + ActionToTarget, per 50 ms step, over the plant alone
               (sim_speed.py's two workloads)                              goal <= 2.0x
  tracking     osc_tracking.py's step responses and gravity hold against the figures the OSC
               gave before its law was rewritten for speed (commit 47f89ef) goal within 0.1 mm, 0.1 deg
  level 3      one policy step of the pick_and_place controller (composition_speed.py): scripted,
               the shipped MLPs as the systems run them (numpy), and through torch
                                                                           goal <= 0.6 ms
  inference    numpy (hpc_drake.rl.inference) against torch on every shipped policy, random
               observations around its normaliser: max |numpy - torch| / (1 + max |torch|)
                                                                           goal <= 1e-6
  meta envs    each compound task's env in meta mode with the shipped policies below it (what
               training runs), sampled and mean composition: steps/s and the cost over the
               bare station replaying the same trajectory (env_speed.py)  goal >= 350 steps/s, <= 1.25x
               (the scripted policies beside them, for reference)
  learner      one SAC gradient step, [256, 256], batch 256, one thread, against stable-baselines3's
               at the same sizes (learner_speed.py: flat SAC at obs 20 / act 7, picking's
               meta-SAC at its env's sizes)                                 goal <= 0.5x SB3
  overlap      whole-run env steps/s (wall clock) of picking's meta-SAC and reaching's SAC with the
               env in a worker process ([train] overlap) against in turn (overlap_speed.py)
                                                                           measured (two idle cores)
Absolute goals (ms, steps/s) were set on another machine's free core, where the plant alone
took 1.07 ms per 50 ms step. This machine's figures are printed as measured and scaled to that
core by the plant alone's time here over 1.07 ms (the plant's code is the same; Python code
gained less than the plant from that core: the issue's scripted level-3 step, 0.55 ms there,
took ~2.9x as long here where the plant took ~4.4x, so scaled Python figures are optimistic by
up to ~1.5x). Ratios (x plant, x replay, x scripted) need no scaling. All times are this
process's CPU time, the best of the repeats.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np  # noqa: E402
import torch  # noqa: E402

torch.set_num_threads(1)

import composition_speed  # noqa: E402
import env_speed  # noqa: E402
import learner_speed  # noqa: E402
import osc_tracking  # noqa: E402
import overlap_speed  # noqa: E402
import sim_speed  # noqa: E402

REFERENCE_PLANT_MS = 1.07  # the plant alone per 50 ms step, where the goals were set
# osc_tracking.figures() before the OSC's law was rewritten for speed (commit 47f89ef): name ->
# (mm, deg) at osc_tracking.TIMES (0.25, 0.5, 1.0, 1.5 s), and the 5 s gravity hold's drift
TRACKING_REFERENCE = {
    "10 cm x step": [(23.7938, 2.5205), (2.2488, 2.5944), (0.9309, 0.8364), (0.2794, 0.2512)],
    "0.3 rad roll step": [(6.3231, 9.9659), (4.7082, 5.0820), (1.1506, 1.4065), (0.2857, 0.4194)],
    "0.3 rad yaw step": [(0.1378, 10.3842), (0.1391, 5.5198), (0.0681, 1.5655), (0.0275, 0.4459)],
    "5 s gravity hold": [(0.0036, 0.0027)],
}
TASKS = ("reaching", "grasping", "releasing", "picking", "placing", "pick_and_place")


class Table:
    def __init__(self):
        self.rows = []

    def add(self, quantity: str, measured: str, goal: str = "", met: bool | None = None) -> None:
        self.rows.append((quantity, measured, goal, "" if met is None else ("yes" if met else "NO")))
        print(f"  {quantity}: {measured}" + (f"  [goal {goal}: {self.rows[-1][3]}]" if goal else ""), flush=True)

    def markdown(self) -> str:
        lines = ["| quantity | measured | goal | met |", "|---|---|---|---|"]
        lines += [f"| {q} | {m} | {g} | {ok} |" for q, m, g, ok in self.rows]
        return "\n".join(lines)


def simulation(table: Table, repeats: int, seconds: float) -> float:
    """Plant alone and station rows; returns the plant's best seconds per 50 ms step."""
    plant, station = [], []
    for _ in range(repeats):  # interleaved: both see the same machine load
        plant.append(sim_speed.plant_only(0.005, seconds))
        station.append(sim_speed.station_hold(0.005, 0.01, seconds))
    p, s = min(plant), min(station)
    table.add("plant alone, per 50 ms step", f"{1e3 * p:.2f} ms")
    table.add("station (plant + OSC + gripper + ActionToTarget)", f"{1e3 * s:.2f} ms = {s / p:.2f}x plant",
              "<= 2.0x plant", s / p <= 2.0)
    return p


def tracking(table: Table) -> None:
    figures = osc_tracking.figures()
    mm = max(abs(a - b[0]) for k in figures for a, b in zip((f[0] for f in figures[k]), TRACKING_REFERENCE[k]))
    deg = max(abs(a - b[1]) for k in figures for a, b in zip((f[1] for f in figures[k]), TRACKING_REFERENCE[k]))
    table.add("OSC tracking (osc_tracking.py figures) against before its rewrite",
              f"max difference {mm:.4f} mm, {deg:.4f} deg", "within 0.1 mm, 0.1 deg", mm <= 0.1 and deg <= 0.1)


def level3(table: Table, plant_seconds: float) -> None:
    steps = {which: composition_speed.policy_step_direct(which)[0] for which in ("scripted", "shipped", "shipped-torch")}
    scale = REFERENCE_PLANT_MS / (1e3 * plant_seconds)
    for which, label in (("scripted", "scripted"), ("shipped", "shipped MLPs, numpy (the systems)"),
                         ("shipped-torch", "shipped MLPs through torch (before)")):
        ms = 1e3 * steps[which]
        goal = which == "shipped"
        table.add(f"level-3 controller, one policy step: {label}",
                  f"{ms:.3f} ms = {steps[which] / steps['scripted']:.2f}x scripted (scaled: {ms * scale:.2f} ms)",
                  "<= 0.6 ms (scaled)" if goal else "", (ms * scale <= 0.6) if goal else None)


def inference(table: Table) -> None:
    from hpc_drake.checkpoints import default_checkpoint_dir, load_policy
    from hpc_drake.rl.inference import numpy_policy

    rng, worst, absolute, count = np.random.default_rng(0), 0.0, 0.0, 0
    for task in TASKS:
        if not (default_checkpoint_dir(task) / "policy.json").is_file():
            continue
        module, _ = load_policy(default_checkpoint_dir(task))
        policy, count = numpy_policy(module), count + 1
        mean, std = module.normalizer.mean.double().numpy(), module.normalizer.std.double().numpy()
        for obs in mean + std * rng.normal(size=(200, module.obs_dim)):
            with torch.inference_mode():
                out = module(torch.as_tensor(obs, dtype=torch.float32).unsqueeze(0))
            if isinstance(out, tuple):
                expected = np.concatenate([out[0][0].double().numpy(), out[1][0].double().exp().numpy()])
                got = np.concatenate(policy(obs))
            else:
                expected, got = out[0].double().numpy(), policy(obs)
            difference = float(np.abs(got - expected).max())
            absolute = max(absolute, difference)
            worst = max(worst, difference / (1.0 + float(np.abs(expected).max())))
    table.add(f"numpy inference against torch ({count} shipped policies x 200 observations)",
              f"{worst:.1e} of (1 + output size); {absolute:.1e} absolute", "<= 1e-6", worst <= 1e-6)


def meta_envs(table: Table, plant_seconds: float, steps: int, repeats: int, only: str) -> None:
    scale = plant_seconds * 1e3 / REFERENCE_PLANT_MS  # this machine's plant time / the reference's
    for case in env_speed.cases():
        if case.mode != "meta" or (only and only not in case.label):
            continue
        cost, replay, exact = env_speed.measure(case, steps, repeats)
        shipped = case.policies == "shipped"
        name = case.env_id.split("/")[1]
        label = f"{name} meta, {case.policies} policies, {'mean' if case.deterministic else 'sampled'}"
        table.add(f"{label}: steps/s (scaled), x replay",
                  f"{1 / cost:.0f} ({scale / cost:.0f}), {cost / replay:.2f}x{'' if exact else ' (replay NOT exact)'}",
                  ">= 350 steps/s (scaled), <= 1.25x" if shipped else "",
                  (scale / cost >= 350 and cost / replay <= 1.25) if shipped else None)


def learner(table: Table, rounds: int, steps: int) -> None:
    for case, med in learner_speed.measure(rounds, steps):
        before = f"before its rewrite {med['before']:.1f} ms"
        if "sb3" not in med:
            table.add(f"one gradient step, {case}", f"{med['ours']:.1f} ms ({before}; SB3 not installed)")
            continue
        ratio = med["ours"] / med["sb3"]
        table.add(f"one gradient step, {case}: ours, SB3",
                  f"{med['ours']:.1f} ms, {med['sb3']:.1f} ms = {ratio:.2f}x SB3 ({before} = "
                  f"{med['before'] / med['sb3']:.2f}x)", "<= 0.5x SB3", ratio <= 0.5)


def overlap(table: Table, steps: int, warmup: int) -> None:
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        for name in overlap_speed.CASES:
            sequential = overlap_speed.run(name, False, steps, warmup, Path(tmp))
            overlapped = overlap_speed.run(name, True, steps, warmup, Path(tmp))
            table.add(f"whole-run env steps/s, {name}: in turn, overlapped",
                      f"{sequential:.1f}, {overlapped:.1f} = {overlapped / sequential:.2f}x",
                      "measured (two idle cores)", None)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=300, help="env steps per timed run")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--seconds", type=float, default=2.0, help="simulated seconds per plant/station run")
    parser.add_argument("--only-envs", default="", help="only the meta env cases whose label contains this")
    parser.add_argument("--learner-rounds", type=int, default=5, help="alternating rounds of the gradient-step timing")
    parser.add_argument("--learner-steps", type=int, default=20, help="gradient steps per contender and round")
    parser.add_argument("--overlap-steps", type=int, default=3000, help="env steps per overlap run (0: skip)")
    args = parser.parse_args()
    start = time.time()
    load = os.getloadavg()[0]
    print(f"load average {load:.2f} on {os.cpu_count()} cores; OMP_NUM_THREADS={os.environ['OMP_NUM_THREADS']}")
    table = Table()
    plant = simulation(table, args.repeats, args.seconds)
    tracking(table)
    level3(table, plant)
    inference(table)
    meta_envs(table, plant, args.steps, args.repeats, args.only_envs)
    learner(table, args.learner_rounds, args.learner_steps)
    if args.overlap_steps:
        overlap(table, args.overlap_steps, args.overlap_steps // 3)
    print(f"\n{table.markdown()}\n\n({time.time() - start:.0f} s; load average {load:.2f} at the start, "
          f"{os.getloadavg()[0]:.2f} at the end)")


if __name__ == "__main__":
    main()
