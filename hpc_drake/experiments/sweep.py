"""`hpc-drake sweep SWEEP.toml`: every (variant, seed) of a sweep file as one `train` run, on Ray Tune.

    hpc-drake sweep training/sweeps/fig5_top.toml [--out DIR] [--address ADDR] [--max-concurrent N]

Each trial is the `train` command's own code path (hpc_drake.rl.trainer.Trainer) with the
trial's config, in DIR/<variant>/seed_<k>/: the same files as `hpc-drake train --out` writes
(config, progress.csv, evaluations.json, best/, last/, train_state.pt), plus trial.json when
it has finished. DIR defaults to runs/sweeps/<sweep file stem>.

Started again with the same command, a sweep skips the trials that have a trial.json and
resumes the others from their own train_state.pt (the trainer's exact resume), so a killed
sweep loses at most `checkpoint_every` steps of each running trial.

Ray: by default an embedded local Ray with one CPU per trial (torch at one thread each), as
many at once as the machine has cores (or --max-concurrent). It listens on 127.0.0.1 only.
With --address the trials go to an existing Ray cluster instead (`ray start --head` on one
machine, `ray start --address HEAD:6379` on the others). The trials do not ship code or
files: every node needs the project installed (`pip install -e .` of the same commit, which
brings the shipped checkpoints), and DIR must be a path every node can write (a shared
file system), since each trial writes its run directory where the driver will read it.
"""

from __future__ import annotations

import json
import os
import socket
import sys
import threading
import time
from pathlib import Path

from hpc_drake.experiments.sweep_config import Sweep, Trial, load_sweep
from hpc_drake.rl.config import ConfigError, config_from_dict
from hpc_drake.rl.trainer import CHECKPOINT_NAME, config_differences

TRIAL_DONE = "trial.json"
LOOPBACK_SWITCH = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"
# Ray's raylet raises each worker's niceness by RAY_worker_niceness, 15 by default (a worker
# is background work beside a driver that serves requests); a sweep's trials are the work
# itself, and at +15 anything else on the machine (a test, an editor's indexer) takes nearly
# all of the CPU from them. 0: the workers keep the niceness they inherit from the driver, the
# priority `hpc-drake train` would have. (It is an increment: from a driver at nice 15, the
# driver's niceness as the value put the workers at 19.)
WORKER_NICENESS = "RAY_worker_niceness"


def default_out_dir(sweep: Sweep) -> Path:
    return Path("runs") / "sweeps" / sweep.name


def trial_status(run_dir: Path) -> str:
    """'done' (trial.json), 'partial' (a training checkpoint to resume) or 'new'."""
    if (run_dir / TRIAL_DONE).is_file():
        return "done"
    return "partial" if (run_dir / CHECKPOINT_NAME).is_file() else "new"


def check_resumable(sweep: Sweep, trial: Trial, out_dir: Path) -> None:
    """A partial trial's recorded config must be the one the sweep would run now."""
    run_dir = out_dir / trial.key
    recorded = run_dir / "config.json"
    if not recorded.is_file():
        return
    saved = json.loads(recorded.read_text())
    current = sweep.trial_config(trial, out_dir).to_dict()
    diffs = config_differences(saved, current)
    if diffs:
        table, key, before, now = diffs[0]
        raise ConfigError(
            f"{sweep.path}: trial {trial.key} in {out_dir} was started with [{table}] {key} = {before!r}, "
            f"the sweep now says {now!r}; use another --out or restore the sweep file"
        )


def run_trial(spec: dict) -> dict:
    """One trial, inside a Ray worker: the train command's code path, resumed when it can be."""
    start = time.perf_counter()
    from hpc_drake.rl.trainer import Trainer

    imported = time.perf_counter() - start
    if spec.get("cwd") and os.path.isdir(spec["cwd"]):
        os.chdir(spec["cwd"])  # relative paths in a config mean what they meant to the driver
    config = config_from_dict(spec["config"], source=spec["source"], name=spec["name"])
    run_dir = Path(config.train.out_dir)
    summary = Trainer(config, resume=trial_status(run_dir) == "partial").train()
    record = {
        "variant": spec["variant"], "seed": spec["seed"],
        "env_steps": summary["env_steps"], "episodes": summary["episodes"],
        "final_evaluation": summary["final_evaluation"],
        "wall_time_s_this_start": time.perf_counter() - start, "import_time_s": imported,
        "hostname": socket.gethostname(), "node_id": _node_id(),
    }
    tmp = run_dir / (TRIAL_DONE + ".tmp")
    tmp.write_text(json.dumps(record, indent=2) + "\n")
    os.replace(tmp, run_dir / TRIAL_DONE)
    return record


def _node_id() -> str | None:
    import ray

    return ray.get_runtime_context().get_node_id() if ray.is_initialized() else None


def _tune_trial(params: dict) -> None:
    from ray import tune

    record = run_trial(params["trial"])
    tune.report({"env_steps": record["env_steps"], "done": 1})


class ProgressPrinter:
    """Every `every` seconds, one line per running trial: steps, last evaluation, steps/s, ETA.

    Read from the trials' own files (progress.csv, evaluations.json), so it works for trials
    on any node of a shared file system, and prints plain lines (no terminal needed)."""

    def __init__(self, out_dir: Path, totals: dict[Trial, int], every: float, log):
        """totals: each trial's budget in its own env steps."""
        self.out_dir, self.totals, self.every, self.log = out_dir, totals, every, log
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self):
        if self.every > 0:
            self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join()

    def _run(self):
        while not self._stop.wait(self.every):
            for line in self.lines():
                self.log(line)

    def lines(self) -> list[str]:
        lines = []
        for trial, total in self.totals.items():
            run_dir = self.out_dir / trial.key
            if trial_status(run_dir) == "done" or not (run_dir / "progress.csv").is_file():
                continue
            lines.append(f"  {trial.key}: " + describe_progress(run_dir, total))
        return lines


def describe_progress(run_dir: Path, total_steps: int) -> str:
    steps, rate = 0, None
    rows = (run_dir / "progress.csv").read_text().strip().splitlines()
    if len(rows) > 1:
        header, last = rows[0].split(","), rows[-1].split(",")
        row = dict(zip(header, last))
        steps = int(float(row["env_steps"]))
        rate = float(row["steps_per_s"]) if row.get("steps_per_s") else None
    text = f"{steps}/{total_steps} steps"
    evaluations = run_dir / "evaluations.json"
    if evaluations.is_file():
        last_eval = json.loads(evaluations.read_text())["evaluations"][-1]
        if last_eval.get("success_rate") is not None:
            text += f", eval success {last_eval['success_rate']:.2f} at {last_eval['env_steps']}"
    if rate:
        text += f", {rate:.0f} steps/s, ETA {_duration((total_steps - steps) / rate)}"
    return text


def _duration(seconds: float) -> str:
    minutes = int(seconds // 60)
    return f"{minutes // 60}h{minutes % 60:02d}m" if minutes >= 60 else f"{minutes}m{int(seconds % 60):02d}s"


def keep_ray_on_loopback() -> None:
    """Make Ray nodes started from this process listen on 127.0.0.1 only.

    Without this switch a local Ray head on Linux takes the machine's interface address and
    its processes listen on all interfaces. Ray reads it at import
    (ray_constants.ENABLE_RAY_CLUSTER), the processes it starts from their environment."""
    os.environ[LOOPBACK_SWITCH] = "0"
    from ray._private import ray_constants

    ray_constants.ENABLE_RAY_CLUSTER = False  # in case ray was imported before the switch was set


def init_ray(address: str | None, num_cpus: int):
    """Connect to a cluster at `address`, or start an embedded local Ray on 127.0.0.1."""
    env_vars = {"OMP_NUM_THREADS": "1", "RAY_CHDIR_TO_TRIAL_DIR": "0"}
    if address:
        import ray

        return ray.init(address=address, runtime_env={"env_vars": env_vars},
                        log_to_driver=False, logging_level="ERROR")
    keep_ray_on_loopback()
    os.environ.setdefault(WORKER_NICENESS, "0")  # read by the raylet this process starts
    import ray

    return ray.init(address="local", num_cpus=num_cpus, include_dashboard=False,
                    runtime_env={"env_vars": env_vars}, log_to_driver=False, logging_level="ERROR")


def run_sweep(sweep: Sweep, out_dir=None, *, address: str | None = None, max_concurrent: int | None = None,
              progress_every: float = 60.0, log=print) -> dict:
    """Run the sweep's unfinished trials on Ray Tune; returns {trial key: trial.json record}."""
    out_dir = Path(out_dir or default_out_dir(sweep)).resolve()
    if max_concurrent is not None and max_concurrent < 1:
        raise ValueError(f"--max-concurrent must be >= 1, got {max_concurrent}")
    trials = sweep.trials()
    status = {t.key: trial_status(out_dir / t.key) for t in trials}
    for trial in trials:
        if status[trial.key] == "partial":
            check_resumable(sweep, trial, out_dir)
    pending = [t for t in trials if status[t.key] != "done"]
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "sweep.toml").write_bytes(sweep.path.read_bytes())
    log(f"sweep {sweep.name}: {len(trials)} trials ({len(sweep.variants)} variants x {len(sweep.seeds)} seeds, "
        f"{sweep.total_steps} policy steps of 50 ms each) in {out_dir}")
    for trial in trials:
        if status[trial.key] != "new":
            log(f"  {trial.key}: {'finished, skipped' if status[trial.key] == 'done' else 'resuming'}")
    if pending:
        concurrency = max_concurrent or os.cpu_count() or 1
        _run_on_tune(sweep, pending, out_dir, address, concurrency, progress_every, log)
    records = {}
    for trial in trials:
        path = out_dir / trial.key / TRIAL_DONE
        if path.is_file():
            records[trial.key] = json.loads(path.read_text())
    return records


def _run_on_tune(sweep, pending, out_dir, address, concurrency, progress_every, log):
    init_ray(address, concurrency)
    import ray
    from ray import tune

    specs, totals = [], {}
    for trial in pending:
        config = sweep.trial_config(trial, out_dir)
        totals[trial] = config.train.total_steps
        specs.append({"variant": trial.variant, "seed": trial.seed, "config": config.to_dict(),
                      "source": config.path, "name": config.name, "cwd": os.getcwd()})
    try:
        tuner = tune.Tuner(
            tune.with_resources(_tune_trial, {"cpu": 1}),
            param_space={"trial": tune.grid_search(specs)},
            tune_config=tune.TuneConfig(max_concurrent_trials=concurrency),
            run_config=tune.RunConfig(name="tune", storage_path=str(out_dir / ".tune"), verbose=0),
        )
        with ProgressPrinter(out_dir, totals, progress_every, log):
            results = tuner.fit()
    finally:
        ray.shutdown()
    failed = [(spec, result.error) for spec, result in zip(specs, results) if result.error]
    for trial in pending:
        if (out_dir / trial.key / TRIAL_DONE).is_file():
            record = json.loads((out_dir / trial.key / TRIAL_DONE).read_text())
            final = record.get("final_evaluation") or {}
            rate = final.get("success_rate")
            log(f"  {trial.key}: finished, {record['env_steps']} steps"
                + (f", final eval success {rate:.2f}" if rate is not None else ""))
    if failed:
        names = ", ".join(f"{s['variant']}/seed_{s['seed']}" for s, _ in failed)
        first = str(failed[0][1]).strip().splitlines()[-1]
        raise RuntimeError(f"{len(failed)} trial(s) failed ({names}); the first: {first}; "
                           "the same command resumes them")


def add_arguments(parser) -> None:
    parser.add_argument("sweep", help="sweep file (TOML), e.g. training/sweeps/fig5_top.toml")
    parser.add_argument("--out", metavar="DIR", help="where the trials go (default runs/sweeps/<sweep file stem>)")
    parser.add_argument("--address", metavar="ADDR", help="an existing Ray cluster (default: a local Ray)")
    parser.add_argument("--max-concurrent", type=int, metavar="N", help="trials at once (default: the CPU count)")
    parser.add_argument("--progress-every", type=float, default=60.0, metavar="S",
                        help="seconds between progress lines (0: none)")


def run(args) -> int:
    try:
        if args.max_concurrent is not None and args.max_concurrent < 1:
            raise ValueError(f"--max-concurrent must be >= 1, got {args.max_concurrent}")
        sweep = load_sweep(args.sweep)
        records = run_sweep(sweep, args.out, address=args.address, max_concurrent=args.max_concurrent,
                            progress_every=args.progress_every, log=lambda line: print(line, flush=True))
    except (ValueError, FileNotFoundError, RuntimeError) as e:  # ConfigError is a ValueError
        print(f"hpc-drake sweep: error: {e}", file=sys.stderr)
        return 2
    print(f"{len(records)}/{len(sweep.trials())} trials finished", flush=True)
    return 0 if len(records) == len(sweep.trials()) else 1
