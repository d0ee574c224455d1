"""`hpc-drake train` / `evaluate`: resume == straight run, exports, clear config errors."""

import argparse
import csv
import gc
import json
import math
import shutil
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch

from hpc_drake.rl import evaluate, train
from hpc_drake.rl.config import ConfigError, load_config
from hpc_drake.rl.trainer import (CHECKPOINT_NAME, Trainer, config_differences, read_training_checkpoint,
                                  train_episode_seed)

SMALL = """
[env]
id = "Pendulum-v1"

[algo]
name = "sac"
hidden_sizes = [16, 16]
batch_size = 16
warmup_steps = 50
n_step = 2
normalize_obs = true

[train]
total_steps = 250
seed = 7
eval_every = 125
eval_episodes = 1
checkpoint_every = 100
progress = false
tensorboard = false
"""


def _parse(module, argv):
    parser = argparse.ArgumentParser()
    module.add_arguments(parser)
    return parser.parse_args([str(a) for a in argv])


def _train(argv) -> int:
    return train.run(_parse(train, argv))


def _state(run_dir):
    return read_training_checkpoint(run_dir / CHECKPOINT_NAME)  # as --resume reads it


def _csv_rows(run_dir):
    with open(run_dir / "progress.csv") as f:
        return [{k: v for k, v in row.items() if k not in ("steps_per_s", "wall_time_s")} for row in csv.DictReader(f)]


def _assert_same_tensors(a, b, where=""):
    if isinstance(a, torch.Tensor):
        assert torch.equal(a, b), where
    elif isinstance(a, np.ndarray):
        np.testing.assert_array_equal(a, b, err_msg=where)
    elif isinstance(a, dict):
        assert a.keys() == b.keys(), where
        for k in a:
            _assert_same_tensors(a[k], b[k], f"{where}/{k}")
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            _assert_same_tensors(x, y, f"{where}[{i}]")
    else:
        assert a == b, where


@pytest.fixture
def config_path(tmp_path):
    path = tmp_path / "small.toml"
    path.write_text(SMALL)
    return path


def _overlap_config(tmp_path, overlap: bool):
    path = tmp_path / f"overlap_{overlap}.toml"
    path.write_text(SMALL.replace("tensorboard = false", f"tensorboard = false\noverlap = {str(overlap).lower()}"))
    return path


@pytest.mark.filterwarnings("error")
def test_an_overlapped_run_equals_its_inline_twin_resumes_exactly_and_lags_the_sequential_one(tmp_path,
                                                                                            monkeypatch):
    """[train] overlap: the env in a worker process (rl/env_worker.py). The same run as the env
    stepped in-process on the same schedule (InlineEnv), bit for bit; resumed mid-episode it
    equals itself straight; and it differs from the sequential run only by the schedule (the
    same warm-up data, then different updates)."""
    from hpc_drake.rl import env_worker, trainer as trainer_module
    from hpc_drake.rl.envutil import make_env

    overlapped = _overlap_config(tmp_path, True)
    assert _train([overlapped, "--out", tmp_path / "worker", "--steps", 300]) == 0
    with monkeypatch.context() as patch:  # the same schedule with the env in this process
        patch.setattr(trainer_module, "EnvWorker", lambda env_id, kwargs: env_worker.InlineEnv(make_env(env_id, kwargs)))
        assert _train([overlapped, "--out", tmp_path / "inline", "--steps", 300]) == 0
    a, b = _state(tmp_path / "worker"), _state(tmp_path / "inline")
    _assert_same_tensors(a["agent"], b["agent"], "agent")
    _assert_same_tensors(a["buffer"], b["buffer"], "buffer")
    assert _csv_rows(tmp_path / "worker") == _csv_rows(tmp_path / "inline")

    assert _train([overlapped, "--out", tmp_path / "resumed", "--steps", 250]) == 0  # stops mid-episode
    assert _train([overlapped, "--out", tmp_path / "resumed", "--resume", "--steps", 300]) == 0
    _assert_same_tensors(a["agent"], _state(tmp_path / "resumed")["agent"], "resumed agent")

    assert _train([_overlap_config(tmp_path, False), "--out", tmp_path / "sequential", "--steps", 300]) == 0
    c = _state(tmp_path / "sequential")
    for key in ("env_steps", "episodes"):  # the same steps and episodes, and as many updates
        assert a["counters"][key] == c["counters"][key], key
    assert a["agent"]["updates"] == c["agent"]["updates"] == 251
    warmup = 50
    np.testing.assert_array_equal(a["buffer"]["data"]["action"][:warmup], c["buffer"]["data"]["action"][:warmup])
    assert not torch.equal(a["agent"]["actor"]["body.0.weight"], c["agent"]["actor"]["body.0.weight"])


def test_an_env_worker_reports_a_failing_env_in_one_line():
    from hpc_drake.rl.env_worker import EnvWorker

    with pytest.raises(RuntimeError, match=r"the env worker of NoSuchEnv-v0: ValueError: cannot make env") as error:
        EnvWorker("NoSuchEnv-v0")
    assert "\n" not in str(error.value)
    worker = EnvWorker("Pendulum-v1")
    obs, _ = worker.reset(seed=3)
    env = gym.make("Pendulum-v1")
    np.testing.assert_array_equal(obs, env.reset(seed=3)[0])
    worker.step_async(np.zeros(1, np.float32))
    with pytest.raises(RuntimeError, match="call step_wait first"):
        worker.reset(seed=0)
    np.testing.assert_array_equal(worker.step_wait()[0], env.step(np.zeros(1, np.float32))[0])
    worker.close()


@pytest.mark.filterwarnings("error")  # incl. "replaying the episode ... did not reproduce"
def test_resume_gives_the_same_run_as_training_straight(config_path, tmp_path):
    straight, resumed = tmp_path / "straight", tmp_path / "resumed"
    assert _train([config_path, "--out", straight, "--steps", 500]) == 0

    # 250 steps (the run stops mid-episode: Pendulum episodes are 200 steps), keep that checkpoint
    assert _train([config_path, "--out", resumed]) == 0
    assert _state(resumed)["counters"]["env_steps"] == 250
    shutil.copy(resumed / CHECKPOINT_NAME, tmp_path / "at_250.pt")
    # go on to 450, then "crash" back to the 250 checkpoint: the CSV row at 400 must be cut
    assert _train([config_path, "--out", resumed, "--resume", "--steps", 450]) == 0
    shutil.copy(tmp_path / "at_250.pt", resumed / CHECKPOINT_NAME)
    assert _train([config_path, "--out", resumed, "--resume", "--steps", 500]) == 0

    a, b = _state(straight), _state(resumed)
    assert a["counters"] == b["counters"] and a["counters"]["env_steps"] == 500
    _assert_same_tensors(a["agent"], b["agent"], "agent")  # networks, optimisers, alpha
    _assert_same_tensors(a["buffer"], b["buffer"], "buffer")
    _assert_same_tensors(a["rng"]["torch"], b["rng"]["torch"], "torch rng")
    assert _csv_rows(straight) == _csv_rows(resumed)
    assert [r["env_steps"] for r in _csv_rows(straight)] == ["200", "400"]

    def evaluations(run):
        data = json.loads((run / "evaluations.json").read_text())["evaluations"]
        return [(e["env_steps"], e["mean_return"]) for e in data]

    assert evaluations(straight) == evaluations(resumed) and [s for s, _ in evaluations(straight)] == [125, 250, 375, 500]
    # observation statistics were frozen after warm-up into the actor and the critics alike
    actor_mean = a["agent"]["actor"]["normalizer.mean"]
    assert not torch.equal(actor_mean, torch.zeros(3))
    assert torch.equal(actor_mean, a["agent"]["critic"]["normalizer.mean"])


@pytest.mark.skipif(not Path("/proc/self/maps").exists(), reason="reads the process's mappings (Linux)")
def test_a_resumed_trainer_keeps_no_mapping_of_its_checkpoint(config_path, tmp_path):
    # the checkpoint is read memory-mapped (its replay buffer is copied from the file, not into
    # memory of its own first); nothing may keep the file mapped after the resume, or a replaced
    # checkpoint would stay on disk for the run's life
    run = tmp_path / "run"
    assert _train([config_path, "--out", run, "--steps", 150]) == 0
    config = load_config(config_path)
    config.train.out_dir, config.train.total_steps = run, 300
    trainer = Trainer(config, resume=True)
    try:
        assert trainer.env_steps == 150 and len(trainer.buffer) == 149  # n_step 2: the latest step waits
        gc.collect()
        assert str(run / CHECKPOINT_NAME) not in Path("/proc/self/maps").read_text()
    finally:
        trainer.close()


def test_exported_policy_evaluates_through_the_cli(config_path, tmp_path, capsys):
    run = tmp_path / "run"
    assert _train([config_path, "--out", run, "--steps", 150]) == 0
    meta = json.loads((run / "best" / "policy.json").read_text())
    assert meta["kind"] == "primitive" and meta["task"] == "Pendulum-v1"
    assert meta["extra"]["env_id"] == "Pendulum-v1" and meta["feature_names"] == ["obs_0", "obs_1", "obs_2"]
    out = tmp_path / "eval.json"
    assert evaluate.run(_parse(evaluate, [run / "best", "--episodes", 2, "--seed", 3, "--json", out])) == 0
    result = json.loads(out.read_text())
    assert result["episodes"] == 2 and result["mean_length"] == 200 and result["success_rate"] is None
    assert result["outcomes"] == {"time limit": 2}  # Pendulum only ends at its 200-step limit
    printed = capsys.readouterr().out
    assert "mean return" in printed and "outcomes:      time limit 2" in printed
    # results replay bit for bit only on the same CPU and libraries: the JSON says which
    assert result["platform"]["numpy"] == np.__version__ and result["platform"]["torch"] == torch.__version__
    assert result["platform"]["cpu"] and isinstance(result["platform"]["simd"], list)


@pytest.mark.parametrize("info, truncated, label", [
    ({"is_success": True}, False, "success"),
    ({"is_success": False, "failure": "misplaced"}, False, "misplaced"),
    ({"is_success": False}, True, "time limit"),
    ({"is_success": False}, False, "ended"),
    ({"is_success": False, "sim_error": "non-finite plant state"}, True, "sim error"),
    ({}, True, "time limit"),  # an env without is_success (Pendulum)
])
def test_an_episode_outcome_names_how_it_ended(info, truncated, label):
    assert evaluate.episode_outcome(info, truncated) == label


def test_evaluation_seeds_are_disjoint_from_training_seeds():
    seeds = [train_episode_seed(s, e) for s in range(3) for e in range(1000)]
    assert min(seeds) >= evaluate.HELD_OUT_SEEDS and max(seeds) < 2 * evaluate.HELD_OUT_SEEDS


class TwoPrimitivesMeta(gym.Env):
    """Meta-mode stand-in: weights over two fixed primitives, the env samples their mixture."""

    observation_space = gym.spaces.Box(-1, 1, (1,), np.float32)
    action_space = gym.spaces.Box(0, 1, (2,), np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.zeros(1, np.float32), {}

    def step(self, weights):
        assert weights.shape == (2,) and abs(weights.sum() - 1) < 1e-5
        self.t += 1
        action = np.tanh(weights[0] * 1.0 - weights[1] * 1.0 + 0.3 * self.np_random.normal())
        reward = -(action - np.tanh(1.0)) ** 2
        return np.zeros(1, np.float32), reward, False, self.t >= 10, {"is_success": bool(reward > -0.05)}


def test_meta_sac_trains_and_exports_a_meta_policy(tmp_path):
    gym.register("hpc_drake_test/TwoPrimitivesMeta-v0", entry_point=TwoPrimitivesMeta)
    path = tmp_path / "meta.toml"
    path.write_text(SMALL.replace('id = "Pendulum-v1"', 'id = "hpc_drake_test/TwoPrimitivesMeta-v0"')
                    .replace('name = "sac"', 'name = "meta_sac"\nexploration_mix = 0.1'))
    run = tmp_path / "run"
    assert _train([path, "--out", run, "--steps", 120]) == 0
    meta = json.loads((run / "last" / "policy.json").read_text())
    assert meta["kind"] == "meta_policy" and meta["extra"]["algo"] == "meta_sac"
    evaluation = json.loads((run / "evaluations.json").read_text())["evaluations"][-1]
    # the exported policy, loaded again, runs the trainer's own final evaluation episode for episode
    again = evaluate.evaluate_checkpoint(run / "last", evaluation["episodes"], evaluation["seed"])
    assert evaluation["mean_length"] == 10
    assert (again["success_rate"], again["mean_return"]) == (evaluation["success_rate"], evaluation["mean_return"])


# -- errors -------------------------------------------------------------------------------
def test_unknown_field_names_field_and_file(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(SMALL.replace("batch_size = 16", "batch_sise = 16"))
    with pytest.raises(ConfigError, match=r"bad\.toml.*batch_sise.*\[algo\]"):
        load_config(path)


def test_ill_typed_field_names_field_and_file(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(SMALL.replace("total_steps = 250", 'total_steps = "many"'))
    with pytest.raises(ConfigError, match=r"bad\.toml.*\[train\] field 'total_steps' must be an integer"):
        load_config(path)
    path.write_text(SMALL.replace("hidden_sizes = [16, 16]", "hidden_sizes = [16, 1.5]"))
    with pytest.raises(ConfigError, match=r"hidden_sizes.*list of an integer"):
        load_config(path)
    path.write_text(SMALL.replace('name = "sac"', 'name = "ppo"'))
    with pytest.raises(ConfigError, match=r"\[algo\] name must be one of"):
        load_config(path)
    path.write_text(SMALL.replace("warmup_steps = 50", "warmup_steps = -1"))
    with pytest.raises(ConfigError, match=r"warmup_steps must be >= 0"):
        load_config(path)


def test_the_shipped_pendulum_config_loads():
    config = load_config("training/configs/pendulum_sac.toml")
    assert config.algo_name == "sac" and config.train.total_steps == 20_000 and config.algo.actor_lr == 1e-3


def test_missing_checkpoints_are_clear_errors(config_path, tmp_path, capsys):
    config = load_config(config_path)
    config.train.out_dir = str(tmp_path / "empty")
    with pytest.raises(FileNotFoundError, match="no training checkpoint"):
        Trainer(config, resume=True)
    assert _train([config_path, "--out", tmp_path / "nothing", "--resume"]) == 2
    assert "cannot resume: no training checkpoint" in capsys.readouterr().err
    assert evaluate.run(_parse(evaluate, [tmp_path / "no_policy"])) == 2
    assert "no_policy" in capsys.readouterr().err


def test_resume_refuses_a_different_config(config_path, tmp_path):
    run = tmp_path / "run"
    assert _train([config_path, "--out", run, "--steps", 60]) == 0
    config_path.write_text(SMALL.replace("batch_size = 16", "batch_size = 32"))
    with pytest.raises(ConfigError, match="batch_size"):
        train.train_from_args(_parse(train, [config_path, "--out", run, "--resume"]))
    with pytest.raises(FileExistsError):  # and a fresh run does not clobber an existing one
        train.train_from_args(_parse(train, [config_path, "--out", run]))


def test_a_field_added_after_a_run_was_saved_counts_as_its_default(config_path):
    """A checkpoint written before [train] overlap existed resumes under a config that leaves it
    at its default (False), and not under one that turns it on."""
    current = load_config(config_path).to_dict()
    saved = {table: dict(values) for table, values in current.items()}
    del saved["train"]["overlap"], saved["env"]["eval_kwargs"]
    assert config_differences(saved, current) == []
    current["train"]["overlap"], current["env"]["eval_kwargs"] = True, {"deterministic": True}
    assert config_differences(saved, current) == [("env", "eval_kwargs", {}, {"deterministic": True}),
                                                  ("train", "overlap", False, True)]


@pytest.mark.filterwarnings("error")
def test_held_warmup_actions_come_in_blocks_and_resume_mid_block(tmp_path):
    """warmup_hold_steps = 7: warm-up actions change every 7 steps of an episode; a run stopped
    in the middle of a block resumes to the same buffer as a straight run."""
    config = tmp_path / "held.toml"
    config.write_text(SMALL.replace("warmup_steps = 50", "warmup_steps = 300\nwarmup_hold_steps = 7"))
    straight, resumed = tmp_path / "straight", tmp_path / "resumed"
    assert _train([config, "--out", straight, "--steps", 300]) == 0
    assert _train([config, "--out", resumed]) == 0  # stops at 250: 50 steps into episode 2
    assert _train([config, "--out", resumed, "--resume", "--steps", 300]) == 0
    a, b = _state(straight), _state(resumed)
    _assert_same_tensors(a["buffer"], b["buffer"], "buffer")
    actions = a["buffer"]["data"]["action"][:200].numpy()  # the first episode (200 steps)
    blocks = [actions[i:i + 7] for i in range(0, 200, 7)]
    assert all(np.all(block == block[0]) for block in blocks)
    assert not np.array_equal(blocks[0][0], blocks[1][0])


def test_publish_ships_a_run_and_reevaluate_rewrites_only_the_evaluation(config_path, tmp_path, capsys):
    from hpc_drake.rl import publish

    run, root = tmp_path / "run", tmp_path / "shipped"
    assert _train([config_path, "--out", run, "--steps", 250]) == 0
    assert publish.main([str(run), "pendulum", "--episodes", "2", "--root", str(root)]) == 0
    for path in ("checkpoints/pendulum/policy.pt", "curves/pendulum.csv", "curves/pendulum.png", "eval/pendulum.json"):
        assert (root / path).stat().st_size > 0, path
    shipped = json.loads((root / "eval/pendulum.json").read_text())
    assert shipped["run"] == str(run) and shipped["episodes"] == 2
    kept = json.loads((root / "curves/pendulum_evaluations.json").read_text())
    assert kept == json.loads((run / "evaluations.json").read_text())  # the periodic evaluations ship too
    with open(root / "curves/pendulum.csv") as f:
        rows = list(csv.DictReader(f))
    updated = [r for r in rows if r["critic_loss"]]
    assert updated and all(math.isfinite(float(r["q_max"])) and math.isfinite(float(r["q_bound"])) for r in updated)
    assert publish.main(["pendulum", "--reevaluate", "--episodes", "3", "--root", str(root)]) == 0
    again = json.loads((root / "eval/pendulum.json").read_text())
    assert again["reevaluated"] and again["run"] == str(run) and again["episodes"] == 3
    metadata = json.loads((root / "checkpoints/pendulum/policy.json").read_text())
    assert metadata["evaluation"]["episodes"] == 3
    with pytest.raises(FileNotFoundError, match="no shipped policy"):
        publish.main(["reaching", "--reevaluate", "--root", str(root)])
    with pytest.raises(SystemExit):
        publish.main(["pendulum"])  # neither a run nor --reevaluate
    capsys.readouterr()



@pytest.mark.parametrize("success, panels", [("", 2), ("1", 3)])
def test_the_curve_has_a_success_panel_only_where_the_task_reports_success(success, panels, tmp_path, monkeypatch):
    """Pendulum and the locomotion tasks report no success: return and Q only."""
    from hpc_drake.rl import publish

    header = "env_steps,episodes,episode_return,episode_length,success,q,q_max,q_bound\n"
    csv_path = tmp_path / "progress.csv"
    csv_path.write_text(header + "".join(f"{k * 100},{k},{-k},100,{success},1.0,2.0,3.0\n" for k in range(1, 5)))
    drawn = []
    monkeypatch.setattr(publish, "save_figure", lambda fig, path: drawn.append(len(fig.axes)))
    publish.plot_curve(csv_path, tmp_path / "curve.png", "t")
    assert drawn == [panels]

# -- a real hpc_drake env ---------------------------------------------------------------------
def test_meta_sac_trains_on_picking_and_its_policy_is_the_picking_meta_policy(tmp_path):
    """A few hundred meta-SAC steps on the real env (meta mode, scripted primitives): the
    export loads as picking's meta-policy (what the controller takes), and evaluating it again
    reproduces the trainer's final evaluation."""
    from hpc_drake.checkpoints import load_policy
    from hpc_drake.tasks.spec import get_task

    path = tmp_path / "picking.toml"
    path.write_text(SMALL.replace('id = "Pendulum-v1"', 'id = "hpc_drake/Picking-v0"\n'
                                  'kwargs = { mode = "meta", primitives = "scripted", max_episode_steps = 40 }')
                    .replace('name = "sac"', 'name = "meta_sac"').replace("total_steps = 250", "total_steps = 200")
                    .replace("warmup_steps = 50", "warmup_steps = 100").replace("eval_every = 125", "eval_every = 0"))
    run = tmp_path / "run"
    assert _train([path, "--out", run]) == 0
    spec = get_task("picking")
    module, meta = load_policy(run / "last", kind="meta_policy", task="picking", feature_names=spec.features,
                               action_names=spec.children)
    assert meta["training_steps"] == 200 and meta["extra"]["env_id"] == "hpc_drake/Picking-v0"
    evaluation = json.loads((run / "evaluations.json").read_text())["evaluations"][-1]
    assert evaluation["env_steps"] == 200 and evaluation["sim_errors"] == 0
    again = evaluate.evaluate_checkpoint(run / "last", evaluation["episodes"], evaluation["seed"])
    assert (again["mean_return"], again["mean_length"]) == (evaluation["mean_return"], evaluation["mean_length"])
    rows = _csv_rows(run)
    assert rows and int(rows[-1]["env_steps"]) <= 200 and all(int(r["episode_length"]) <= 40 for r in rows)


# -- one-line errors, before the work --------------------------------------------------------
def _one_line_error(capsys, *fragments):
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err and len(err.splitlines()) == 1, err
    for fragment in fragments:
        assert fragment in err, (fragment, err)
    return err


HOLD_LOCK = """
import sys, time
from pathlib import Path
from hpc_drake.rl.trainer import RunLock
lock = RunLock(Path(sys.argv[1]))
print("held", flush=True)
time.sleep(120)
"""


def test_a_second_train_process_in_a_run_directory_stops_naming_it_and_the_holder(config_path, tmp_path, capsys):
    import subprocess
    import sys

    run = tmp_path / "run"
    holder = subprocess.Popen([sys.executable, "-c", HOLD_LOCK, str(run)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        assert _train([config_path, "--out", run]) == 2
        _one_line_error(capsys, str(run), f"pid {holder.pid}")
        assert _train([config_path, "--out", run, "--resume"]) == 2  # no checkpoint: that error comes first
        capsys.readouterr()
        assert not (run / "progress.csv").exists()
    finally:
        holder.kill()
        holder.wait()
    assert _train([config_path, "--out", run, "--steps", 60]) == 0  # free again once the holder ended
    assert _train([config_path, "--out", run, "--resume", "--steps", 80]) == 0  # the first run let go


@pytest.mark.parametrize("damage", ["empty", "truncated", "garbage", "not a dict"])
def test_resume_from_a_broken_training_checkpoint_is_one_line_naming_it(config_path, tmp_path, capsys, damage):
    run = tmp_path / "run"
    assert _train([config_path, "--out", run, "--steps", 60]) == 0
    path = run / CHECKPOINT_NAME
    content = path.read_bytes()
    if damage == "not a dict":
        torch.save([1, 2, 3], path)
    else:
        path.write_bytes({"empty": b"", "truncated": content[: len(content) // 2], "garbage": b"\x00garbage" * 50}[damage])
    capsys.readouterr()
    assert _train([config_path, "--out", run, "--resume"]) == 2
    _one_line_error(capsys, str(path))


def test_an_unknown_env_kwarg_is_one_line_before_any_env_is_made(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text(SMALL.replace('id = "Pendulum-v1"', 'id = "hpc_drake/Picking-v0"\nkwargs = { mdoe = "meta" }'))
    assert _train([path, "--out", tmp_path / "run"]) == 2
    _one_line_error(capsys, "bad.toml", "[env] kwargs", "'mdoe'")
    path.write_text(SMALL.replace('[env]\nid = "Pendulum-v1"', '[env]\nid = "Pendulum-v1"\neval_kwargs = { gravity = 9 }'))
    assert _train([path, "--out", tmp_path / "run2"]) == 2
    _one_line_error(capsys, "[env] eval_kwargs", "'gravity'")


def test_an_unknown_env_id_is_one_line_before_the_run_directory_is_made(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text(SMALL.replace('id = "Pendulum-v1"', 'id = "hpc_drake/Nope-v0"'))
    assert _train([path, "--out", tmp_path / "runs" / "run"]) == 2
    _one_line_error(capsys, "bad.toml", "[env] id", "'hpc_drake/Nope-v0' is not a registered env")
    assert not (tmp_path / "runs").exists()


def test_a_run_whose_env_cannot_be_made_leaves_no_run_directory(tmp_path, capsys):
    """The env is made after the run directory is locked: a run that cannot start must not
    leave a directory that looks like one (a sweep or a --resume would take it for a run)."""
    path = tmp_path / "bad.toml"
    path.write_text(SMALL.replace('id = "Pendulum-v1"', 'id = "hpc_drake/Releasing-v0"\nkwargs = { mode = "bogus" }'))
    assert _train([path, "--out", tmp_path / "runs" / "run"]) == 2
    _one_line_error(capsys, "bogus")
    assert not (tmp_path / "runs" / "run").exists()
    held = tmp_path / "held"  # a directory that was there before keeps what it holds
    held.mkdir()
    (held / "notes.txt").write_text("mine")
    assert _train([path, "--out", held]) == 2
    capsys.readouterr()
    assert sorted(p.name for p in held.iterdir()) == ["notes.txt", "train.lock"]


def test_meta_sac_on_a_flat_env_is_refused(tmp_path, capsys):
    """Its weights would drive the arm: a silent wrong result, now a config error."""
    path = tmp_path / "flat_meta.toml"
    path.write_text(SMALL.replace('id = "Pendulum-v1"', 'id = "hpc_drake/Picking-v0"\nkwargs = { mode = "flat" }')
                    .replace('name = "sac"', 'name = "meta_sac"'))
    assert _train([path, "--out", tmp_path / "run"]) == 2
    _one_line_error(capsys, "flat_meta.toml", "meta_sac", "mode = \"meta\"")
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("argv, fragment", [
    (["--seed", "-1"], "seed must be a whole number >= 0"),
    (["--episodes", "0"], "episodes must be a whole number >= 1"),
])
def test_evaluate_bad_arguments_are_one_line(tmp_path, capsys, argv, fragment):
    assert evaluate.run(_parse(evaluate, ["training/checkpoints/releasing", *argv])) == 2
    _one_line_error(capsys, fragment)


def test_evaluate_checks_the_json_path_before_the_episodes(tmp_path, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    for target, fragment in ((tmp_path, "is a directory"), (blocker / "eval.json", "cannot be written")):
        assert evaluate.run(_parse(evaluate, ["training/checkpoints/releasing", "--json", target])) == 2
        _one_line_error(capsys, str(target), fragment)
    assert list(tmp_path.iterdir()) == [blocker]  # no .tmp left behind


def test_evaluate_prints_the_result_when_the_json_cannot_be_written_at_the_end(config_path, tmp_path, capsys,
                                                                               monkeypatch):
    run = tmp_path / "run"
    assert _train([config_path, "--out", run, "--steps", 60]) == 0
    capsys.readouterr()

    def fail(path, data):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(evaluate, "write_json", fail)
    assert evaluate.run(_parse(evaluate, [run / "last", "--episodes", 2, "--json", tmp_path / "e.json"])) == 2
    captured = capsys.readouterr()
    printed = json.loads(captured.out[captured.out.index("{"):])
    assert printed["episodes"] == 2 and len(printed["returns"]) == 2  # the finished work, kept
    assert "No space left on device" in captured.err.strip().splitlines()[-1]


def test_write_json_leaves_no_temporary_when_it_fails(tmp_path):
    target = tmp_path / "out.json"
    target.mkdir()
    (target / "inside").write_text("")  # os.replace onto a non-empty directory fails
    with pytest.raises(OSError):
        evaluate.write_json(target, {"a": 1})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.json"]


def _shipped_copy(tmp_path, task, **changes):
    import shutil as _shutil

    directory = tmp_path / task
    _shutil.copytree(f"training/checkpoints/{task}", directory)
    meta = json.loads((directory / "policy.json").read_text())
    for key, value in changes.items():
        if key.startswith("extra."):
            meta["extra"][key[6:]] = value
        else:
            meta[key] = value
    (directory / "policy.json").write_text(json.dumps(meta))
    return directory


def test_evaluate_refuses_a_checkpoint_whose_env_is_another_tasks(tmp_path, capsys):
    directory = _shipped_copy(tmp_path, "grasping", **{"extra.env_id": "hpc_drake/Releasing-v0"})
    assert evaluate.run(_parse(evaluate, [directory])) == 2
    _one_line_error(capsys, "policy.json", "field 'task' is 'grasping'", "hpc_drake/Releasing-v0", "'releasing'")


def test_evaluate_refuses_feature_names_that_are_not_the_envs(tmp_path, capsys):
    """Same sizes, another order: the policy would read the box's position as the hand's."""
    features = ["touch", "object_position", "ee_orientation", "finger_angle", "ee_position"]
    directory = _shipped_copy(tmp_path, "grasping", feature_names=features)
    assert evaluate.run(_parse(evaluate, [directory])) == 2
    _one_line_error(capsys, "field 'feature_names'", "object_position")


def test_evaluate_prints_a_line_per_episode(tmp_path, capsys):
    assert evaluate.run(_parse(evaluate, ["training/checkpoints/releasing", "--episodes", 2, "--seed", 100000])) == 0
    err = capsys.readouterr().err.splitlines()
    assert [line.split(":")[0] for line in err] == ["  episode 1/2", "  episode 2/2"]


def test_progress_writes_plain_lines_where_there_is_no_terminal():
    import io

    from hpc_drake.rl.logger import Progress

    stream = io.StringIO()
    progress = Progress(100, enabled=True, line_every=0.0, stream=stream)
    for _ in range(3):
        progress.step()
    progress.episode(12.5, True)
    progress.close()
    lines = stream.getvalue().splitlines()
    assert lines[0].startswith("steps 1/100 (1%)") and lines[-1].startswith("steps 3/100 (3%)")
    assert "return 12.5, success 1.00" in lines[-1]
    quiet = io.StringIO()
    Progress(100, enabled=False, stream=quiet).close()
    assert quiet.getvalue() == ""
