"""Where a policy lets go of the box, and where the box comes to rest: why a place fails.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/release_errors.py [CHECKPOINT]
        [--episodes 100] [--seed 300000] [--json PATH] [PROBE OPTIONS, below]

Runs an exported policy (default: the shipped pick-and-place meta-policy) deterministically, as
`hpc-drake evaluate` does, on the diagnostic seeds 300000.. (neither selection nor held-out
seeds), and reads the world after every policy step. The let-go is the last step at which the
hand lost touch of the box. Printed: the outcomes, then, for successful and failed episodes
apart, the medians of the box's xy distance to the destination when let go and at the end,
its height above its resting height and its horizontal speed when let go, and the hand's
speed then; then every failed episode. Places fail on releasing's tolerance (the box at rest
within tasks.releasing.SUCCESS_XY of the destination): whether a failure is a box let go in
the wrong place or one let go in the right place that slides or tips out of it tells which
part of the hierarchy to change.

--primitive NAME=DIR runs the checkpoint (a meta-policy) over the policy NAME from checkpoint
DIR instead of the shipped one, wherever NAME is in its tree: a level-1 primitive (the compounds
in between keep their shipped meta-policies), or a compound's meta-policy (placing=DIR: a
retrained placing under the shipped level 3). Does another releasing, or another placing, change
where the box is let go?

--hold-while-faster-than V asks whether letting go while the hand moves is the cause: the
composed gripper command is kept from opening (clamped at 0, the finger command holds) while
the box is in the hand, within HOLD_RADIUS of the destination (xy), above its resting height,
and the hand moved faster than V m/s over the last step. --hold-until-within D asks whether
letting go too far out is: the same hold while the box is farther than D m (xy) from the
destination. Both wrap the top ActionSquash's deterministic output in this process only (a
probe, not a controller the project ships).

--place-clearance M and --carry-flat M ask whether placing's reaching target lowers the box too
early: they replace tasks.placing.PLACE_CLEARANCE (the box's height over the destination at the
place pose) and CARRY_FLAT (the distance within which that pose stays low) in this process, for
the policies as trained (they never saw the changed target).
"""

from __future__ import annotations

import argparse
import json
import os
import sys

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from hpc_drake.rl.envutil import ActionMap, policy_fn  # noqa: E402
from hpc_drake.rl.evaluate import count_outcomes, episode_outcome, load_checkpoint_and_env, write_json  # noqa: E402
from hpc_drake.robot import scene  # noqa: E402
from hpc_drake.tasks import placing  # noqa: E402
from hpc_drake.tasks.releasing import SUCCESS_XY  # noqa: E402

DIAGNOSTIC_SEED = 300_000
PLACE_POSE_LIMIT = 0.1  # m: the largest --place-clearance / --carry-flat (a pose over the table's reach)
HOLD_RADIUS = 0.06  # m: --hold-while-faster-than acts near the destination only (not during the pick)
_HOLD = {"on": False}
FIELDS = ("xy_at_let_go", "xy_at_end", "height_at_let_go", "box_xy_speed_at_let_go", "hand_speed_at_let_go")


def install_gripper_hold() -> None:
    """While _HOLD["on"], the top ActionSquash's gripper command does not open (see the doc)."""
    from hpc_drake.systems import blocks

    calc = blocks.ActionSquash._calc_mean

    def held(self, context, output):
        calc(self, context, output)
        if _HOLD["on"] and output.GetAtIndex(self.action_dim - 1) < 0:
            output.SetAtIndex(self.action_dim - 1, 0.0)

    blocks.ActionSquash._calc_mean = held


def run_episode(env, policy, seed: int, hold_speed: float | None = None, hold_xy: float | None = None) -> dict:
    base = env.unwrapped
    period = base.station.policy_period
    obs, _ = env.reset(seed=seed)
    snap = base.snapshot()
    touching, let_go, steps, done, truncated, info = bool(snap.touch), None, 0, False, False, {}
    previous_ee, hand_speed = np.array(snap.ee_position), 0.0
    while not done:
        if hold_speed is not None or hold_xy is not None:
            xy = np.linalg.norm(snap.object_position[:2] - snap.destination[:2])
            _HOLD["on"] = bool(snap.touch and snap.object_position[2] > scene.BOX_REST_Z and xy < HOLD_RADIUS
                               and (hold_speed is None or hand_speed > hold_speed)
                               and (hold_xy is None or xy > hold_xy))
        obs, _, terminated, truncated, info = env.step(policy(obs))
        steps, done = steps + 1, terminated or truncated
        snap = base.snapshot()
        hand_speed = float(np.linalg.norm(snap.ee_position - previous_ee) / period)
        if touching and not snap.touch:
            let_go = {
                "step": steps,
                "xy_at_let_go": float(np.linalg.norm(snap.object_position[:2] - snap.destination[:2])),
                "height_at_let_go": float(snap.object_position[2] - scene.BOX_REST_Z),
                "box_xy_speed_at_let_go": float(np.linalg.norm(snap.object_velocity[:2])),
                "hand_speed_at_let_go": hand_speed,
            }
            if "weights" in info:  # a meta-mode env: the weights its top level applied that step
                let_go["weights_at_let_go"] = [round(float(w), 4) for w in info["weights"]]
        touching, previous_ee = bool(snap.touch), np.array(snap.ee_position)
    record = {"seed": seed, "steps": steps, "outcome": episode_outcome(info, bool(truncated)),
              "xy_at_end": float(np.linalg.norm(snap.object_position[:2] - snap.destination[:2])),
              "let_go_step": None}
    if let_go is not None:
        record["let_go_step"] = let_go.pop("step")
        record.update(let_go)
    return record


def replaced_tree(task: str, replacements: dict):
    """The policy tree of `task` with the top weights from outside (the env's action) and the
    policies named in `replacements` (name -> checkpoint directory) taken from there: a level-1
    primitive, or a compound's meta-policy (over its shipped children); the others shipped."""
    from hpc_drake.hierarchy import tree_from_sources
    from hpc_drake.tasks.spec import get_task

    def sources(name):
        found = {}
        for child in get_task(name).children:
            if child in replacements:  # a primitive's checkpoint, or a compound's meta-policy
                found[child] = replacements[child]
            elif get_task(child).is_compound:
                found[child] = sources(child) or None
        return found

    return tree_from_sources(task, sources(task) or None, meta_policy="input")


def descendants(task: str) -> set:
    """Every task below `task` in the hierarchy."""
    from hpc_drake.tasks.spec import get_task

    below = set()
    for child in get_task(task).children:
        below |= {child} | descendants(child)
    return below


def load(checkpoint, replacements: dict):
    """(policy, env) of an exported policy, the env over the replaced primitives if any."""
    if not replacements:
        module, metadata, env = load_checkpoint_and_env(checkpoint)
    else:
        from hpc_drake.checkpoints import load_policy
        from hpc_drake.rl.envutil import make_env

        module, metadata = load_policy(checkpoint)
        module.eval()
        if metadata["kind"] != "meta_policy":
            raise SystemExit(f"--primitive needs a meta-policy checkpoint; {checkpoint} is a {metadata['kind']}")
        below = descendants(metadata["task"])
        unknown = sorted(set(replacements) - below)
        if unknown:
            raise SystemExit(f"--primitive {unknown[0]}: not below {metadata['task']!r} (its tree has {sorted(below)})")
        extra = metadata["extra"]
        env = make_env(extra["env_id"], {**extra.get("env_kwargs", {}), "deterministic": True,
                                         "primitives": replaced_tree(metadata["task"], replacements)})
    return policy_fn(module, metadata["kind"], ActionMap(env.action_space, metadata["kind"])), env


def medians(records) -> dict:
    return {f: float(np.median([r[f] for r in records if f in r])) if any(f in r for r in records) else None
            for f in FIELDS}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoint", nargs="?", default="training/checkpoints/pick_and_place")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=DIAGNOSTIC_SEED)
    parser.add_argument("--json", help="write the episodes and medians here")
    parser.add_argument("--hold-while-faster-than", type=float, metavar="V", dest="hold_speed",
                        help="keep the gripper from opening near the destination while the hand moves faster (m/s)")
    parser.add_argument("--hold-until-within", type=float, metavar="D", dest="hold_xy",
                        help="keep the gripper from opening while the box is farther than D m (xy) from the destination")
    parser.add_argument("--place-clearance", type=float, metavar="M",
                        help="tasks.placing.PLACE_CLEARANCE for this run (m)")
    parser.add_argument("--carry-flat", type=float, metavar="M", help="tasks.placing.CARRY_FLAT for this run (m)")
    parser.add_argument("--primitive", action="append", default=[], metavar="NAME=DIR",
                        help="a level-1 primitive or a compound's meta-policy from checkpoint DIR instead of the shipped one (repeatable)")
    args = parser.parse_args(argv)
    replacements = dict(item.split("=", 1) for item in args.primitive if "=" in item)
    if len(replacements) != len(args.primitive):
        parser.error(f"--primitive takes NAME=DIR, got {args.primitive}")
    if args.episodes < 1:
        parser.error(f"--episodes must be >= 1, got {args.episodes}")
    if args.hold_speed is not None:
        if not args.hold_speed >= 0:
            parser.error(f"--hold-while-faster-than must be >= 0 m/s, got {args.hold_speed}")
    if args.hold_xy is not None and not 0 < args.hold_xy < HOLD_RADIUS:
        parser.error(f"--hold-until-within must be in (0, {HOLD_RADIUS}) m, got {args.hold_xy}")
    for name in ("place_clearance", "carry_flat"):
        value = getattr(args, name)
        if value is not None and not 0 <= value <= PLACE_POSE_LIMIT:
            parser.error(f"--{name.replace('_', '-')} must be in [0, {PLACE_POSE_LIMIT}] m, got {value}")
    if args.hold_speed is not None or args.hold_xy is not None:
        install_gripper_hold()
    if args.place_clearance is not None:
        placing.PLACE_CLEARANCE = args.place_clearance
    if args.carry_flat is not None:
        placing.CARRY_FLAT = args.carry_flat
    policy, env = load(args.checkpoint, replacements)
    names = getattr(env.unwrapped, "weight_names", None)
    try:
        records = [run_episode(env, policy, args.seed + k, args.hold_speed, args.hold_xy) for k in range(args.episodes)]
    finally:
        env.close()
    outcomes = count_outcomes(r["outcome"] for r in records)
    groups = {"success": [r for r in records if r["outcome"] == "success"],
              "failure": [r for r in records if r["outcome"] != "success"]}
    summary = {name: {"episodes": len(group), **medians(group)} for name, group in groups.items()}
    held = "" if args.hold_speed is None else f", the gripper held near the destination above {args.hold_speed} m/s"
    held += "" if args.hold_xy is None else f", the gripper held until within {args.hold_xy * 100:g} cm"
    held += "".join(f", {name} from {path}" for name, path in replacements.items())
    held += "" if args.place_clearance is None else f", PLACE_CLEARANCE {args.place_clearance}"
    held += "" if args.carry_flat is None else f", CARRY_FLAT {args.carry_flat}"
    print(f"{args.checkpoint}: {args.episodes} deterministic episodes, seeds {args.seed}..{args.seed + args.episodes - 1}{held}")
    print("outcomes: " + ", ".join(f"{k} {v}" for k, v in outcomes.items()))
    print(f"success tolerance: the box at rest within {SUCCESS_XY * 100:.1f} cm of the destination (xy)")
    print("medians    | episodes | xy let go (cm) | xy end (cm) | height let go (cm) | box xy speed (m/s) | hand speed (m/s)")
    for name, s in summary.items():
        if s["episodes"]:
            cells = [f"{s[f] * 100:.1f}" if s[f] is not None and f.startswith(("xy", "height")) else
                     (f"{s[f]:.3f}" if s[f] is not None else "-") for f in FIELDS]
            print(f"{name:10s} | {s['episodes']:8d} | " + " | ".join(cells))
    if names:
        for name, group in groups.items():
            weights = [r["weights_at_let_go"] for r in group if "weights_at_let_go" in r]
            if weights:
                print(f"{name} weights at the let-go (median, 10th-90th percentile): " + ", ".join(
                    f"{n} {np.median(w):.2f} ({np.percentile(w, 10):.2f}-{np.percentile(w, 90):.2f})"
                    for n, w in zip(names, np.array(weights).T)))
    for r in groups["failure"]:
        detail = ", ".join(f"{f} {r[f]:.3f}" for f in FIELDS if f in r)
        if "weights_at_let_go" in r:
            detail += f", weights {r['weights_at_let_go']}"
        print(f"  seed {r['seed']}: {r['outcome']} after {r['steps']} steps, let go at step {r['let_go_step']}: {detail}")
    if args.json:
        write_json(args.json, {"checkpoint": args.checkpoint, "episodes": args.episodes, "seed": args.seed,
                               "hold_while_faster_than": args.hold_speed, "hold_until_within": args.hold_xy,
                               "place_clearance": placing.PLACE_CLEARANCE, "carry_flat": placing.CARRY_FLAT,
                               "primitives": replacements,
                               "outcomes": outcomes, "medians": summary, "records": records,
                               "run": "benchmarks/release_errors.py " + " ".join(sys.argv[1:])})
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
