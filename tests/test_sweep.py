"""`hpc-drake sweep` and `plot`: trials are train runs, restarts skip and resume, Ray stays on loopback."""

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from hpc_drake.experiments import plot as sweep_plot
from hpc_drake.experiments.sweep import TRIAL_DONE, run_sweep
from hpc_drake.experiments.sweep_config import load_sweep
from hpc_drake.rl.config import ConfigError

BASE = """
[env]
id = "Pendulum-v1"

[algo]
name = "sac"
hidden_sizes = [16, 16]
batch_size = 16
warmup_steps = 50

[train]
eval_every = 100
eval_episodes = 1
checkpoint_every = 50
tensorboard = false
"""

SWEEP = """
[sweep]
base = "base.toml"
seeds = [0, 1]
total_steps = {steps}

[variants.small]

[variants.gamma95]
algo.gamma = 0.95
"""

# wall-clock columns differ between any two runs; everything else must not
WALL_COLUMNS = {"steps_per_s", "wall_time_s"}


def _write(tmp_path, steps=200, sweep=SWEEP):
    (tmp_path / "base.toml").write_text(BASE)
    path = tmp_path / "s.toml"
    path.write_text(sweep.format(steps=steps))
    return path


def _rows(run_dir):
    with open(run_dir / "progress.csv") as f:
        return [{k: v for k, v in row.items() if k not in WALL_COLUMNS} for row in csv.DictReader(f)]


def _evals(run_dir):
    return json.loads((run_dir / "evaluations.json").read_text())["evaluations"]


def _listening_beyond_loopback() -> list:
    import ipaddress

    import psutil

    def loopback(ip: str) -> bool:
        address = ipaddress.ip_address(ip)
        return address.is_loopback or bool(getattr(address, "ipv4_mapped", None) and address.ipv4_mapped.is_loopback)

    found = []
    for conn in psutil.net_connections(kind="inet"):
        if conn.status == psutil.CONN_LISTEN and not loopback(conn.laddr.ip):
            try:
                name = psutil.Process(conn.pid).name() if conn.pid else "?"
            except psutil.Error:
                name = "?"
            found.append((name, conn.laddr))
    return found


# -- the sweep file --------------------------------------------------------------------------------
def test_sweep_file_gives_each_trial_its_config(tmp_path):
    sweep = load_sweep(_write(tmp_path))
    assert [t.key for t in sweep.trials()] == ["small/seed_0", "small/seed_1", "gamma95/seed_0", "gamma95/seed_1"]
    trial = sweep.trials()[3]
    config = sweep.trial_config(trial, tmp_path / "out")
    assert config.algo.gamma == 0.95 and config.train.seed == 1 and config.train.total_steps == 200
    assert config.train.out_dir == str(tmp_path / "out" / "gamma95" / "seed_1")
    assert config.algo.hidden_sizes == [16, 16]  # the rest comes from the base config
    assert sweep.trial_config(sweep.trials()[0], tmp_path).algo.gamma == 0.99


def test_held_actions_get_the_same_time_on_the_robot(tmp_path):
    """A variant holding each action k policy steps runs total_steps / k env steps, evaluated
    every eval_every / k: the same 50 ms budget as the others."""
    (tmp_path / "base.toml").write_text(BASE.replace('id = "Pendulum-v1"', 'id = "hpc_drake/Picking-v0"'))
    (tmp_path / "s.toml").write_text(
        "[sweep]\nbase = 'base.toml'\nseeds = [0]\ntotal_steps = 30000\neval_every = 5000\n"
        "[variants.every]\n[variants.held]\nenv.kwargs = { mode = 'meta', decision_interval = 30 }\n")
    sweep = load_sweep(tmp_path / "s.toml")
    every, held = (sweep.trial_config(t, tmp_path).train for t in sweep.trials())
    assert (every.total_steps, every.eval_every) == (30000, 5000)
    assert (held.total_steps, held.eval_every) == (1000, 167)  # 5000 / 30 = 166.7, rounded
    assert held.checkpoint_every == 50  # the base config's own, in env steps


def test_sweep_eval_every_and_a_variants_own_clash(tmp_path):
    (tmp_path / "base.toml").write_text(BASE)
    (tmp_path / "s.toml").write_text("[sweep]\nbase = 'base.toml'\nseeds = [0]\ntotal_steps = 10\n"
                                     "eval_every = 5\n[variants.a]\ntrain.eval_every = 3\n")
    with pytest.raises(ConfigError, match=r"\[variants.a\] may not set \[train\] eval_every"):
        load_sweep(tmp_path / "s.toml")


@pytest.mark.parametrize("text, message", [
    ("[sweep]\nbase = 'base.toml'\nseeds = [0]\ntotal_steps = 10\nbudget = 3\n[variants.a]\n", "unknown field(s) ['budget'] in [sweep]"),
    ("[sweep]\nbase = 'base.toml'\ntotal_steps = 10\n[variants.a]\n", "missing the required field 'seeds'"),
    ("[sweep]\nbase = 'base.toml'\nseeds = [0, 0]\ntotal_steps = 10\n[variants.a]\n", "lists a seed twice"),
    ("[sweep]\nbase = 'base.toml'\nseeds = [0]\ntotal_steps = 0\n[variants.a]\n", "'total_steps' must be an integer >= 1"),
    ("[sweep]\nbase = 'base.toml'\nseeds = [0]\ntotal_steps = 10\n", "no variants"),
    ("[sweep]\nbase = 'base.toml'\nseeds = [0]\ntotal_steps = 10\neval_every = 0\n[variants.a]\n",
     "'eval_every' must be an integer >= 1"),
    ("[sweep]\nbase = 'base.toml'\nseeds = [0]\ntotal_steps = 10\n[variants.a]\nalgo.gama = 0.9\n",
     "unknown field(s) ['gama'] in [algo]"),
    ("[sweep]\nbase = 'base.toml'\nseeds = [0]\ntotal_steps = 10\n[variants.a]\ntrain.seed = 3\n",
     "[train] ['seed'] are set by the sweep"),
    ("[sweep]\nbase = 'missing.toml'\nseeds = [0]\ntotal_steps = 10\n[variants.a]\n", "does not exist"),
    ("[sweep]\nbase = 'base.toml'\nseeds = [0]\ntotal_steps = 10\n[variants.a]\nlr = 3\n", "unknown field(s) ['lr']"),
    ("[sweep]\nbase = 'base.toml'\nseeds = [0]\ntotal_steps = 10\n[variants.'a b']\n", "a variant name is a directory name"),
    # the checks `train` makes across fields, made here before Ray starts
    ("[sweep]\nbase = 'base.toml'\nseeds = [0]\ntotal_steps = 10\n[variants.a]\nenv.kwargs.gravity = 9.8\n",
     "[env] kwargs: got an unexpected keyword argument 'gravity'"),
    ("[sweep]\nbase = 'base.toml'\nseeds = [0]\ntotal_steps = 10\n[variants.a]\n"
     "env.id = 'hpc_drake/Picking-v0'\nalgo.name = 'meta_sac'\n", "[algo] name = \"meta_sac\" trains weights"),
    ("[sweep]\nbase = 'base.toml'\nseeds = [0]\ntotal_steps = 10\n[variants.a]\nalgo.warmup_steps = 0\n"
     "algo.normalize_obs = true\n", "normalize_obs needs warmup_steps > 0"),
    ("[sweep]\nbase = 'base.toml'\nseeds = [0]\ntotal_steps = 10\n[variants.a]\nenv.id = 'hpc_drake/Nope-v0'\n",
     "[env] id: 'hpc_drake/Nope-v0' is not a registered env"),
])
def test_bad_sweep_files_name_the_field(tmp_path, text, message):
    (tmp_path / "base.toml").write_text(BASE)
    (tmp_path / "bad.toml").write_text(text)
    with pytest.raises(ConfigError) as err:
        load_sweep(tmp_path / "bad.toml")
    assert message in str(err.value) and "\n" not in str(err.value)


def test_sweep_cli_error_is_one_line(tmp_path):
    (tmp_path / "base.toml").write_text(BASE)
    bad = tmp_path / "bad.toml"
    bad.write_text("[sweep]\nbase = 'base.toml'\nseeds = [0]\ntotal_steps = 10\n[variants.a]\nalgo.gama = 1\n")
    out = subprocess.run([sys.executable, "-m", "hpc_drake.cli", "sweep", str(bad)], capture_output=True, text=True)
    assert out.returncode == 2
    assert out.stderr.strip().count("\n") == 0 and "'gama'" in out.stderr


# -- running it ------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def straight_sweep(tmp_path_factory):
    """2 variants x 2 seeds x 200 steps, uninterrupted, on the embedded local Ray."""
    tmp = tmp_path_factory.mktemp("straight")
    sweep = load_sweep(_write(tmp))
    lines = []
    records = run_sweep(sweep, tmp / "out", max_concurrent=2, progress_every=0, log=lines.append)
    return tmp / "out", records, lines


def test_sweep_runs_every_trial_as_a_train_run(straight_sweep):
    out, records, lines = straight_sweep
    assert sorted(records) == ["gamma95/seed_0", "gamma95/seed_1", "small/seed_0", "small/seed_1"]
    for key, record in records.items():
        run_dir = out / key
        assert record["env_steps"] == 200
        for name in ("config.json", "progress.csv", "evaluations.json", "train_state.pt", "best", "last"):
            assert (run_dir / name).exists(), (key, name)
        config = json.loads((run_dir / "config.json").read_text())
        assert config["train"]["seed"] == int(key[-1])
        assert config["algo"]["gamma"] == (0.95 if key.startswith("gamma95") else 0.99)
        assert [e["env_steps"] for e in _evals(run_dir)] == [100, 200]
    assert any("4 trials" in line for line in lines)


def test_trials_equal_a_plain_train_run(straight_sweep, tmp_path):
    """A trial is the train command's code path: the same seed and config give the same curve."""
    from hpc_drake.rl.config import config_from_dict
    from hpc_drake.rl.trainer import Trainer

    out, _, _ = straight_sweep
    saved = json.loads((out / "small" / "seed_1" / "config.json").read_text())
    saved.pop("name")
    config = config_from_dict(saved)
    config.train.out_dir = str(tmp_path / "plain")
    Trainer(config).train()
    assert _rows(tmp_path / "plain") == _rows(out / "small" / "seed_1")


def test_ray_stays_on_loopback_at_the_drivers_priority(tmp_path):
    from hpc_drake.experiments.sweep import init_ray
    import ray

    before = set(_listening_beyond_loopback())
    init_ray(None, 1)
    try:
        assert ray.get(ray.remote(lambda: 1).remote()) == 1
        assert set(_listening_beyond_loopback()) - before == set()
        # and its workers run at the driver's priority, not Ray's default nice 15
        assert ray.get(ray.remote(lambda: os.nice(0)).remote()) == os.nice(0)
    finally:
        ray.shutdown()


def test_ray_workers_keep_a_niced_drivers_priority():
    """Ray adds its worker niceness to what the worker inherits: a driver at nice n must get
    workers at n, not n + 15 or 2n (the driver's niceness passed as Ray's value)."""
    script = ("import os, ray; os.nice(3); from hpc_drake.experiments.sweep import init_ray; init_ray(None, 1); "
              "print(os.nice(0), ray.get(ray.remote(lambda: os.nice(0)).remote())); ray.shutdown()")
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=180)
    driver, worker = map(int, out.stdout.split()[-2:])
    assert worker == driver, out.stderr[-500:]


def test_killed_sweep_skips_finished_trials_and_resumes_the_others(straight_sweep, tmp_path):
    sweep_path = _write(tmp_path, sweep=SWEEP.replace("seeds = [0, 1]", "seeds = [0, 1]"))
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "hpc_drake.cli", "sweep", str(sweep_path), "--out", str(out),
           "--max-concurrent", "1", "--progress-every", "0"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True)
    first = out / "small" / "seed_0" / TRIAL_DONE
    second = out / "small" / "seed_1" / "train_state.pt"
    deadline = time.time() + 240
    while not (first.exists() and second.exists()) and time.time() < deadline and proc.poll() is None:
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGKILL)  # the sweep, its Ray and its trials, mid-trial
    proc.wait()
    assert first.exists() and second.exists(), "the sweep did not get far enough to be interrupted"
    assert not (out / "gamma95" / "seed_1" / TRIAL_DONE).exists()
    done_before = first.stat().st_mtime_ns

    again = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert again.returncode == 0, again.stdout + again.stderr
    assert "small/seed_0: finished, skipped" in again.stdout
    assert first.stat().st_mtime_ns == done_before  # not rerun
    straight, _, _ = straight_sweep
    for key in ("small/seed_0", "small/seed_1", "gamma95/seed_0", "gamma95/seed_1"):
        assert _rows(out / key) == _rows(straight / key), key
        assert _evals(out / key) == _evals(straight / key), key


def test_trials_are_placed_on_every_node_of_a_cluster(tmp_path):
    from hpc_drake.experiments.sweep import keep_ray_on_loopback
    from ray.cluster_utils import Cluster

    keep_ray_on_loopback()
    before = set(_listening_beyond_loopback())
    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1})
    try:
        cluster.add_node(num_cpus=1)
        assert set(_listening_beyond_loopback()) - before == set()
        sweep = load_sweep(_write(tmp_path, steps=100, sweep=SWEEP.replace("[variants.gamma95]\nalgo.gamma = 0.95\n", "")))
        records = run_sweep(sweep, tmp_path / "out", address=cluster.address, max_concurrent=2,
                            progress_every=0, log=lambda line: None)
    finally:
        cluster.shutdown()
    assert len(records) == 2
    assert len({r["node_id"] for r in records.values()}) == 2


# -- plots and summaries ---------------------------------------------------------------------------
def test_mean_and_ci_by_hand():
    mean, ci = sweep_plot.mean_and_ci([[0.0, 1.0], [1.0, 1.0], [0.5, 1.0]])
    assert mean.tolist() == [0.5, 1.0]
    assert ci[0] == pytest.approx(4.303 * 0.5 / 3 ** 0.5) and ci[1] == 0.0
    assert sweep_plot.first_reach([10, 20, 30], [0.5, 0.85, 0.7]) == 20
    assert sweep_plot.first_reach([10, 20], [0.5, 0.7]) is None


def test_plot_has_one_curve_per_variant_per_panel(straight_sweep, tmp_path, monkeypatch):
    import matplotlib.pyplot as plt

    out, _, _ = straight_sweep
    figures = []
    real_close = plt.close
    monkeypatch.setattr(plt, "close", lambda fig=None: figures.append(fig))
    summary = sweep_plot.plot_sweep(out, tmp_path / "res", copy_trials=True)
    monkeypatch.setattr(plt, "close", real_close)
    (fig,) = figures
    (ax,) = fig.axes  # one task (Pendulum): one panel
    assert ax.get_title() == "Pendulum"
    assert sorted(line.get_label() for line in ax.get_lines()) == ["gamma95 (2 seeds)", "small (2 seeds)"]
    assert (tmp_path / "res" / "plot.png").stat().st_size > 0
    assert summary["Pendulum/small"]["steps"] == 200 and summary["Pendulum/small"]["seeds"] == [0, 1]
    assert "| Pendulum | small | 2 (2 finished) | 200 / 200 |" in (tmp_path / "res" / "summary.md").read_text()
    copied = tmp_path / "res" / out.name / "small" / "seed_0"
    names = {p.name for p in copied.iterdir()}
    assert names == {n for n in sweep_plot.TRIAL_FILES if (out / "small" / "seed_0" / n).is_file()}
    assert {"config.json", "progress.csv", "evaluations.json", "trial.json"} <= names
    real_close(fig)


def _fake_trial(sweep_dir, variant, kwargs, total_steps, steps, rates=(0.5, 0.9)):
    run = sweep_dir / variant / "seed_0"
    run.mkdir(parents=True)
    (run / "config.json").write_text(json.dumps({"env": {"id": "hpc_drake/Picking-v0", "kwargs": kwargs},
                                                 "train": {"total_steps": total_steps}}))
    (run / "evaluations.json").write_text(json.dumps({"evaluations": [
        {"env_steps": n, "success_rate": rate} for n, rate in zip(steps, rates)]}))


def test_plot_counts_held_actions_in_policy_steps(tmp_path):
    """Env steps of a decision_interval=30 trial are drawn and summarised 30 times as long."""
    _fake_trial(tmp_path, "every", {}, 10000, [5000, 10000])
    _fake_trial(tmp_path, "held", {"decision_interval": 30}, 333, [167, 333])
    variants = sweep_plot.read_sweep(tmp_path)
    assert variants["Picking/held"]["seeds"][0]["steps"].tolist() == [5010, 9990]
    summary = sweep_plot.summarize(variants)
    assert summary["Picking/held"]["steps_to_threshold_of_mean"] == 9990
    assert summary["Picking/every"]["steps"] == 10000 and summary["Picking/held"]["budget"] == 9990


def _progress(run, episodes):
    """progress.csv with a row per (end step, success) training episode."""
    rows = ["env_steps,episodes,episode_return,success"] + [
        f"{end},{i + 1},0.0,{'' if ok is None else ok}" for i, (end, ok) in enumerate(episodes)]
    (run / "progress.csv").write_text("\n".join(rows) + "\n")


def test_training_curve_bins_episodes_by_hand(tmp_path):
    """Training episodes' success per 1/bins of the budget; an empty bin repeats the seed's last;
    steps to 0.8 count only bins after the warm-up."""
    for seed, episodes in ((0, [(400, 1), (900, 0), (1500, 1), (3000, 1)]), (1, [(1000, 0), (2600, 1), (3000, 1)])):
        run = tmp_path / "hpc" / f"seed_{seed}"
        run.mkdir(parents=True)
        (run / "config.json").write_text(json.dumps({"env": {"id": "hpc_drake/Picking-v0", "kwargs": {}},
                                                     "algo": {"warmup_steps": 1000}, "train": {"total_steps": 3000}}))
        (run / "evaluations.json").write_text(json.dumps({"evaluations": [{"env_steps": 3000, "success_rate": 1.0}]}))
        _progress(run, episodes)
    variant = sweep_plot.read_sweep(tmp_path)["Picking/hpc"]
    steps, success = sweep_plot.training_curve(variant, bins=3)
    assert steps.tolist() == [1000, 2000, 3000]
    assert success.tolist() == [[0.5, 1.0, 1.0], [0.0, 0.0, 1.0]]
    entry = sweep_plot.summarize({"Picking/hpc": variant})["Picking/hpc"]
    assert entry["training_final_success_mean"] == 1.0
    kept_steps, kept = sweep_plot.after_warmup(variant, steps, success.mean(0))
    assert kept_steps.tolist() == [2000, 3000] and sweep_plot.first_reach(kept_steps, kept) == 3000


def test_training_curve_is_empty_without_a_success_signal(tmp_path):
    run = tmp_path / "small" / "seed_0"
    run.mkdir(parents=True)
    (run / "config.json").write_text(json.dumps({"env": {"id": "Pendulum-v1", "kwargs": {}}, "train": {"total_steps": 200}}))
    (run / "evaluations.json").write_text(json.dumps({"evaluations": [{"env_steps": 200, "success_rate": None}]}))
    _progress(run, [(200, None)])
    variant = sweep_plot.read_sweep(tmp_path)["Pendulum/small"]
    steps, _ = sweep_plot.training_curve(variant)
    assert steps.size == 0 and "training_final_success_mean" not in sweep_plot.summarize({"x": variant})["x"]


def test_plot_merges_sweeps_and_refuses_unequal_budgets(tmp_path):
    _fake_trial(tmp_path / "a", "hpc", {}, 10000, [5000, 10000])
    _fake_trial(tmp_path / "b", "mcp", {}, 10000, [5000, 10000], rates=(0.1, 0.2))
    summary = sweep_plot.plot_sweep([tmp_path / "a", tmp_path / "b"], tmp_path / "out", copy_trials=True)
    assert summary["Picking/hpc"]["final_success_mean"] == 0.9 and summary["Picking/mcp"]["final_success_mean"] == 0.2
    assert (tmp_path / "out" / "b" / "mcp" / "seed_0" / "evaluations.json").is_file()
    _fake_trial(tmp_path / "c", "long", {}, 20000, [10000, 20000])
    with pytest.raises(ValueError, match="panel Picking compares unequal budgets"):
        sweep_plot.read_sweeps([tmp_path / "a", tmp_path / "c"])
    _fake_trial(tmp_path / "d", "hpc", {}, 10000, [5000, 10000])
    with pytest.raises(ValueError, match="Picking/hpc is in both"):
        sweep_plot.read_sweeps([tmp_path / "a", tmp_path / "d"])
    # one variant taken from another sweep: the name clash and the unequal budget are left out
    kept = sweep_plot.plot_sweep([tmp_path / "b", tmp_path / "d", tmp_path / "c"], tmp_path / "kept",
                                 copy_trials=True, keep=["mcp", "hpc"])
    assert sorted(kept) == ["Picking/hpc", "Picking/mcp"]
    assert not (tmp_path / "kept" / "c").exists() and (tmp_path / "kept" / "d" / "hpc" / "seed_0").is_dir()
    with pytest.raises(ValueError, match=r"variants \['binary'\] are in none of the sweeps"):
        sweep_plot.read_sweeps([tmp_path / "a"], keep=["hpc", "binary"])


@pytest.mark.parametrize("path", sorted(Path(__file__).parents[1].glob("training/sweeps/*.toml")), ids=lambda p: p.stem)
def test_shipped_sweep_files_check(path):
    """Every shipped sweep file and each of its trials' configs passes the checks."""
    sweep = load_sweep(path)
    assert len(sweep.seeds) >= 3  # a result a reader is asked to believe has at least three seeds


def test_held_out_numbers_reach_the_summary(tmp_path):
    """held_out.json per trial (hpc-drake held-out) -> mean and t-interval over seeds in the table."""
    for seed, rate in ((0, 0.9), (1, 0.7)):
        run = tmp_path / "hpc" / f"seed_{seed}"
        run.mkdir(parents=True)
        (run / "config.json").write_text(json.dumps({"env": {"id": "hpc_drake/Picking-v0", "kwargs": {}},
                                                     "train": {"total_steps": 100}}))
        (run / "evaluations.json").write_text(json.dumps({"evaluations": [{"env_steps": 100, "success_rate": 1.0}]}))
        (run / "held_out.json").write_text(json.dumps({
            "episodes": 100, "seed": 100000, "success_rate": rate, "mean_length": 50.0 + seed,
            "outcomes": {"success": round(100 * rate), "time limit": 100 - round(100 * rate)}}))
    entry = sweep_plot.summarize(sweep_plot.read_sweep(tmp_path))["Picking/hpc"]
    assert entry["held_out_success_mean"] == pytest.approx(0.8)
    assert entry["held_out_outcomes_per_seed"] == {0: {"success": 90, "time limit": 10},
                                                   1: {"success": 70, "time limit": 30}}
    assert entry["held_out_length_per_seed"] == {0: 50.0, 1: 51.0}
    assert entry["held_out_success_ci95"] == pytest.approx(12.706 * 0.1414214 / 2 ** 0.5, rel=1e-5)
    assert "| 0.80 +- 1.27 | 0.90, 0.70 |" in sweep_plot.markdown({"Picking/hpc": entry}, "t")
    # one seed has no interval: the table says so instead of "+- 0.00"
    (tmp_path / "hpc" / "seed_1" / "held_out.json").unlink()
    import shutil
    shutil.rmtree(tmp_path / "hpc" / "seed_1")
    entry = sweep_plot.summarize(sweep_plot.read_sweep(tmp_path))["Picking/hpc"]
    table = sweep_plot.markdown({"Picking/hpc": entry}, "t")
    assert "| 0.90 (one seed, no interval) | 0.90 |" in table and "+- 0.00" not in table


def test_held_out_cli_errors_are_one_line(tmp_path):
    out = subprocess.run([sys.executable, "-m", "hpc_drake.cli", "held-out", str(tmp_path / "nope")],
                         capture_output=True, text=True)
    assert out.returncode == 2 and "does not exist" in out.stderr and out.stderr.strip().count("\n") == 0


def test_held_out_evaluates_each_finished_trial_once(straight_sweep, monkeypatch):
    from hpc_drake.experiments import held_out

    out, _, _ = straight_sweep
    records = held_out.held_out([out], episodes=2, log=lambda line: None)
    assert len(records) == 4 and all(r["episodes"] == 2 and r["seed"] == held_out.HELD_OUT_SEED for r in records.values())
    assert all((Path(run) / held_out.HELD_OUT_FILE).is_file() for run in records)
    # knife-edge episodes follow the float rounding of the CPU and libraries: the record says which
    assert all(r["platform"]["torch"] == torch.__version__ and r["platform"]["cpu"] for r in records.values())
    assert all(sum(r["outcomes"].values()) == 2 for r in records.values())  # how each episode ended
    monkeypatch.setattr(held_out, "evaluate_checkpoint", lambda *a: pytest.fail("evaluated again"))
    assert held_out.held_out([out], episodes=2, log=lambda line: None) == records


def test_a_held_out_record_without_outcomes_is_made_again(straight_sweep):
    from hpc_drake.experiments import held_out

    out, _, _ = straight_sweep
    records = held_out.held_out([out], episodes=2, log=lambda line: None)
    run = Path(next(iter(records)))
    old = {k: v for k, v in records[str(run)].items() if k != "outcomes"}
    (run / held_out.HELD_OUT_FILE).write_text(json.dumps(old))  # as written before outcomes were kept
    again = held_out.held_out([out], episodes=2, log=lambda line: None)
    assert again[str(run)] == records[str(run)]


def _fake_locomotion_trial(sweep_dir, variant, seed, returns, steps=(20000, 40000)):
    run = sweep_dir / variant / f"seed_{seed}"
    run.mkdir(parents=True)
    (run / "config.json").write_text(json.dumps({"env": {"id": "hpc_drake/HumanoidJog-v0", "kwargs": {"mode": "meta"}},
                                                 "train": {"total_steps": steps[-1]}}))
    (run / "evaluations.json").write_text(json.dumps({"evaluations": [
        {"env_steps": n, "success_rate": None, "mean_return": r} for n, r in zip(steps, returns)]}))


def test_a_sweep_without_success_is_summarised_and_drawn_by_its_return(tmp_path):
    """The locomotion envs report no success: their panel and table are the mean return, the
    mean over seeds +- the 95% t-interval (by hand: returns 900, 1100 at the end -> 1000 +-
    12.706 x 141.42 / sqrt(2) = 1270.6)."""
    for seed, final in ((0, 900.0), (1, 1100.0)):
        _fake_locomotion_trial(tmp_path, "hpc", seed, (400.0, final))
    variants = sweep_plot.read_sweep(tmp_path)
    assert sweep_plot.metric_of(variants["HumanoidJog/hpc"]) == "return"
    entry = sweep_plot.summarize(variants)["HumanoidJog/hpc"]
    assert entry["metric"] == "return" and entry["steps"] == 40000
    assert entry["final_return_mean"] == pytest.approx(1000.0)
    assert entry["final_return_ci95"] == pytest.approx(12.706 * 141.4214 / 2 ** 0.5, rel=1e-5)
    assert entry["final_return_per_seed"] == [900.0, 1100.0] and "final_success_mean" not in entry
    table = sweep_plot.markdown({"HumanoidJog/hpc": entry}, "t")
    assert "| HumanoidJog | hpc | 2 (0 finished) | 40000 / 40000 | 1000 +- 1271 | 900, 1100 | - |" in table
    summary = sweep_plot.plot_sweep(tmp_path, tmp_path / "out")
    assert summary["HumanoidJog/hpc"]["final_return_mean"] == pytest.approx(1000.0)
    assert (tmp_path / "out" / "plot.png").stat().st_size > 10_000
