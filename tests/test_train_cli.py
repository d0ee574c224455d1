"""`hpc-drake train` / `evaluate`: resume == straight run, exports, clear config errors."""

import argparse
import csv
import json
import math
import shutil

import gymnasium as gym
import numpy as np
import pytest
import torch

from hpc_drake.rl import evaluate, train
from hpc_drake.rl.config import ConfigError, load_config
from hpc_drake.rl.trainer import CHECKPOINT_NAME, Trainer, train_episode_seed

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
    return torch.load(run_dir / CHECKPOINT_NAME, weights_only=False)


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
    assert "mean return" in capsys.readouterr().out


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
    assert evaluation["mean_length"] == 10 and 0 <= evaluation["success_rate"] <= 1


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
    actions = a["buffer"]["data"]["action"][:200]  # the first episode (200 steps)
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
