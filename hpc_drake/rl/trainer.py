"""The training loop shared by SAC (primitives), meta-SAC (meta-policies), composed-policy SAC
(weights + an auxiliary primitive, composed_sac.py) and ComposeNet (a baseline).

Run directory (out_dir):
    config.toml, config.json   the config as given / as used (after overrides)
    progress.csv               one row per training episode (logger.COLUMNS)
    evaluations.json           every periodic evaluation, and the best one
    train_state.pt             the latest resumable training checkpoint
    train.lock                 held (flock) by the train process using the directory; its pid
    best/, last/               exported policies (hpc_drake.checkpoints)
    tb/                        TensorBoard events, when tensorboard is installed

Determinism and resume. Training episode e resets the env with a seed derived from
(train.seed, e), and evaluation episodes use seeds below 2**30 while training seeds are
>= 2**30, so the two never meet. Envs cannot be pickled in general, so a checkpoint holds
everything else (networks, optimisers, alpha, replay buffer, RNG states of python / numpy /
torch / the trainer / the buffer / the agent, counters, log position, evaluations) and,
for the episode under way, its seed and the actions taken so far: on resume the env is
reset with that seed and the actions are replayed, which puts a deterministic env back in
exactly the same state (checked against the saved observation). So a checkpoint can be
taken at any step, and a resumed run equals an uninterrupted one on one thread.
"""

from __future__ import annotations

import copy
import fcntl
import json
import math
import os
import pickle
import random
import shutil
import time
import warnings
import zipfile
from pathlib import Path

import numpy as np
import torch

from hpc_drake.baselines.composenet_sac import ComposeNetSAC
from hpc_drake.rl.config import ConfigError, ExperimentConfig, check_config, field_default
from hpc_drake.rl.env_worker import EnvWorker
from hpc_drake.rl.envutil import ActionMap, box_dim, describe_env, make_env, observation_feature_names, policy_fn
from hpc_drake.rl.evaluate import HELD_OUT_SEEDS, evaluate_policy, write_json
from hpc_drake.rl.logger import LOSS_COLUMNS, CSVLogger, Progress, TensorBoardLogger
from hpc_drake.rl.composed_sac import ComposedSAC
from hpc_drake.rl.meta_sac import MetaSAC
from hpc_drake.checkpoints import save_policy
from hpc_drake.rl.replay import ReplayBuffer
from hpc_drake.rl.sac import SAC

CHECKPOINT_NAME = "train_state.pt"
CHECKPOINT_FORMAT = 1
LOCK_NAME = "train.lock"
# train-config fields that may change between a run and its resumption
RESUMABLE_CHANGES = {"total_steps", "out_dir", "progress", "tensorboard", "eval_every", "checkpoint_every"}


def config_differences(saved: dict, current: dict) -> list[tuple[str, str, object, object]]:
    """(table, key, saved value, current value) for every field of [env], [algo] and [train]
    where a run's saved config and the one it would resume with differ, beyond
    RESUMABLE_CHANGES (what a resumed run may change without becoming another run). A field
    the saved config lacks (it was added to the code after the run was saved) counts as its
    default."""
    diffs = []
    algo_name = saved.get("algo", {}).get("name")
    for table in ("env", "algo", "train"):
        before, now = saved.get(table, {}), current[table]
        for key in sorted(set(before) | set(now)):
            if table == "train" and key in RESUMABLE_CHANGES:
                continue
            was = before[key] if key in before else field_default(table, algo_name, key)
            if was != now.get(key):
                diffs.append((table, key, was, now.get(key)))
    return diffs


def train_episode_seed(seed: int, episode: int) -> int:
    """Env reset seed of training episode `episode`: in [2**30, 2**31), never an eval seed."""
    state = np.random.SeedSequence([seed, episode]).generate_state(1)[0]
    return HELD_OUT_SEEDS + int(state) % HELD_OUT_SEEDS


def max_return_to_go(rewards, gamma: float) -> float:
    """The largest discounted return-to-go sum_k gamma^k r_{t+k} over the steps t of one episode."""
    best, ret = -math.inf, 0.0
    for reward in reversed(rewards):
        ret = reward + gamma * ret
        best = max(best, ret)
    return best


def q_upper_bound(max_return: float, alpha: float, max_entropy: float, gamma: float, n_step: int) -> float:
    """What no critic estimate should exceed, given the rewards seen so far.

    The soft Q of SAC with n-step targets is the discounted return plus the entropy bonus
    alpha H at every n-th state after the first (the target adds it at the bootstrap state only):
        Q <= G_max + alpha H_max (g^n + g^2n + ...) = G_max + alpha H_max g^n / (1 - g^n),
    with G_max the largest discounted return-to-go seen in any training episode. (A return
    better than any seen is possible, but not by much before the episodes show it: the
    progress.csv column makes an overestimate visible, it is not enforced.)"""
    discount = gamma ** n_step
    bonus = alpha * max_entropy * (discount / (1.0 - discount) if discount < 1.0 else math.inf)
    return max_return + max(bonus, 0.0)


def make_agent(config: ExperimentConfig, obs_dim: int, act_dim: int, feature_names=None) -> SAC:
    """The config's agent; `feature_names` (the env's, in observation order) feed a composenet's trunks."""
    if config.algo_name == "meta_sac":
        return MetaSAC(obs_dim, act_dim, config.algo, seed=_seeds(config.train.seed, 3))
    if config.algo_name == "hpc_aux":
        from hpc_drake.envs import ENV_IDS

        agent = ComposedSAC(ENV_IDS[config.env.id], config.algo)
        if (agent.obs_dim, agent.act_dim) != (obs_dim, act_dim):
            raise ConfigError(f"{config.path}: [algo] hpc_aux: {config.env.id} has observation {obs_dim} and action "
                              f"{act_dim}, its task {agent.obs_dim} and {agent.act_dim}")
        return agent
    if config.algo_name == "composenet":
        if config.env.kwargs.get("mode", "flat") != "flat":
            raise ConfigError(f"{config.path}: [env] kwargs mode must be \"flat\" for composenet (it acts on the "
                              f"task's own action, not on weights), got {config.env.kwargs['mode']!r}")
        try:
            return ComposeNetSAC(obs_dim, act_dim, config.algo, feature_names or [])
        except ValueError as e:  # a trunk the observation cannot feed, a broken checkpoint
            raise ConfigError(f"{config.path}: [algo] composenet on {config.env.id}: {e}") from None
    return SAC(obs_dim, act_dim, config.algo)


class RunInUseError(RuntimeError):
    """The run directory is held by another train process."""


class RunLock:
    """An exclusive lock on a run directory (flock on OUT/train.lock) for as long as one train
    process uses it: two processes in one directory would interleave progress.csv rows and
    race on the checkpoints. The kernel drops the lock when its process ends, however it ends."""

    def __init__(self, out_dir: Path):
        out_dir.mkdir(parents=True, exist_ok=True)
        self.path = out_dir / LOCK_NAME
        self._file = open(self.path, "a+")
        try:
            fcntl.flock(self._file, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self._file.seek(0)
            holder = self._file.read().strip() or "unknown"
            self._file.close()
            raise RunInUseError(f"{out_dir} is in use by another train process (pid {holder}); wait for it "
                                f"to end or stop it, or use another --out") from None
        self._file.seek(0)
        self._file.truncate()
        self._file.write(f"{os.getpid()}\n")
        self._file.flush()

    def release(self) -> None:
        if not self._file.closed:
            fcntl.flock(self._file, fcntl.LOCK_UN)
            self._file.close()


def _remove_if_empty(directory: Path) -> None:
    try:
        directory.rmdir()
    except OSError:  # not empty: something else was written there
        pass


def read_training_checkpoint(path: Path) -> dict:
    """The saved training state, or CheckpointError naming the file (empty, cut short by a
    crash, not ours, or of another format)."""
    from hpc_drake.checkpoints import CheckpointError

    try:
        # our own file, holding numpy arrays and RNG tuples: a full (trusted) unpickle
        # mmap: the buffer's tensors are read from the file as they are copied into the buffer,
        # not first into memory of their own (checkpoints written before them hold numpy arrays,
        # which load as before)
        state = torch.load(path, map_location="cpu", weights_only=False, mmap=True)
        if isinstance(state, dict) and "agent" in state:
            # the agent's tensors in memory: the optimizers keep the loaded ones as their state,
            # which would otherwise hold the file mapped (and on disk once replaced) for the run's life
            state["agent"] = copy.deepcopy(state["agent"])
    except (EOFError, RuntimeError, pickle.UnpicklingError, zipfile.BadZipFile, OSError, ValueError,
            AttributeError, ModuleNotFoundError) as error:
        detail = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        raise CheckpointError(f"{path}: not a readable training checkpoint ({detail}); start anew with "
                              "--overwrite, or restore the file") from None
    if not isinstance(state, dict) or state.get("format") != CHECKPOINT_FORMAT:
        found = state.get("format") if isinstance(state, dict) else type(state).__name__
        raise CheckpointError(f"{path}: unknown training checkpoint format {found!r}; this package reads "
                              f"format {CHECKPOINT_FORMAT}")
    missing = [k for k in ("config", "agent", "buffer", "rng", "counters", "episode", "log", "evaluations",
                           "best_score") if k not in state]
    if missing:
        raise CheckpointError(f"{path}: training checkpoint without {missing}; start anew with --overwrite")
    return state


def _seeds(seed: int, stream: int) -> list[int]:
    """Independent numpy streams from one seed (default_rng([seed, stream]))."""
    return [seed, stream]


class Trainer:
    def __init__(self, config: ExperimentConfig, *, resume: bool = False, overwrite: bool = False):
        self.config = config
        train = config.train
        self.out_dir = Path(train.out_dir or Path("runs") / config.name)
        self.checkpoint_path = self.out_dir / CHECKPOINT_NAME
        check_config(config)
        self._check_run_dir(resume, overwrite)
        self.env = self.eval_env = None
        created = not self.out_dir.exists()
        self._lock = RunLock(self.out_dir)
        try:
            self._check_run_dir(resume, overwrite)  # again: another process may have ended meanwhile
            saved = read_training_checkpoint(self.checkpoint_path) if resume else None
            if saved is not None:
                self._check_same_config(saved["config"])
            self._setup(saved)
        except BaseException:
            self.close()
            if created:  # a run that could not start leaves no directory behind to be taken for one
                self._lock.path.unlink(missing_ok=True)
                _remove_if_empty(self.out_dir)
            raise

    def _check_run_dir(self, resume: bool, overwrite: bool) -> None:
        if resume and not self.checkpoint_path.is_file():
            raise FileNotFoundError(f"cannot resume: no training checkpoint {str(self.checkpoint_path)!r}")
        if not resume and self.checkpoint_path.exists() and not overwrite:
            raise FileExistsError(
                f"{self.out_dir} already holds a training run ({CHECKPOINT_NAME}); resume it, "
                "or pass overwrite (--overwrite) or another out dir (--out)"
            )

    def _setup(self, saved: dict | None) -> None:
        """Envs, agent, buffer, logs; from the saved training state when resuming."""
        config = self.config
        train, algo = config.train, config.algo
        resume = saved is not None
        torch.set_num_threads(train.torch_threads)
        random.seed(train.seed)
        np.random.seed(train.seed % 2**32)
        torch.manual_seed(train.seed)

        self.env = make_env(config.env.id, config.env.kwargs)
        self.eval_env = make_env(config.env.id, config.eval_env_kwargs) if train.eval_episodes else None
        obs_dim = box_dim(self.env.observation_space, "observation", config.env.id)
        act_dim = box_dim(self.env.action_space, "action", config.env.id)
        self.agent = make_agent(config, obs_dim, act_dim, observation_feature_names(self.env, obs_dim))
        self.action_map = ActionMap(self.env.action_space, self.agent.kind)
        self.description = describe_env(self.env, config.env.id, self.agent.kind)
        if train.overlap:  # the env steps in a process of its own (rl/env_worker.py)
            self.env.close()
            self.env = None  # so that close() does not close it again if the worker fails to start
            self.env = EnvWorker(config.env.id, config.env.kwargs)
        self.buffer = ReplayBuffer(obs_dim, act_dim, algo.buffer_size, n_step=algo.n_step, gamma=algo.gamma,
                                   seed=_seeds(train.seed, 1))
        self.rng = np.random.default_rng(_seeds(train.seed, 2))  # warm-up actions

        # counters and the episode under way
        self.env_steps = self.episodes = 0
        self.update_credit = 0.0
        self.obs = None
        self.episode_seed, self.episode_actions = None, []
        self.episode_return, self.episode_length = 0.0, 0
        self.loss_sums, self.loss_maxima, self.loss_count = {}, {}, 0
        self.episode_rewards: list[float] = []
        self.max_return = -math.inf  # the largest discounted return-to-go of any training episode
        self.evaluations: list[dict] = []
        self.best_score = None
        self.sim_errors = 0
        csv_rows = None
        if resume:
            csv_rows = self._load_checkpoint(saved)
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self._write_config()
        self.csv = CSVLogger(self.out_dir / "progress.csv", resume_rows=csv_rows)
        self.tb = TensorBoardLogger(self.out_dir / "tb", enabled=train.tensorboard,
                                    purge_step=self.env_steps if resume else None)

    # -- the loop ----------------------------------------------------------------------
    def train(self) -> dict:
        """Train up to train.total_steps env steps; returns a summary."""
        cfg = self.config.train
        self.progress = Progress(cfg.total_steps, self.env_steps, enabled=cfg.progress)
        self._start_wall = time.perf_counter()
        self._row_clock = (self._start_wall, self.env_steps)
        try:
            while self.env_steps < cfg.total_steps:
                self._step()
                self.progress.step()
                if cfg.eval_every and self.env_steps % cfg.eval_every == 0:
                    self._evaluate_and_export()
                if cfg.checkpoint_every and self.env_steps % cfg.checkpoint_every == 0:
                    self.save_checkpoint()
            last_eval = self.evaluations[-1]["env_steps"] if self.evaluations else None
            if last_eval != self.env_steps:
                self._evaluate_and_export()
            self.save_checkpoint()
        finally:
            self.progress.close()
            self.csv.close()
            self.tb.close()
            self.close()
        return {
            "env_steps": self.env_steps,
            "episodes": self.episodes,
            "updates": self.agent.updates,
            "out_dir": str(self.out_dir),
            "final_evaluation": self.evaluations[-1] if self.evaluations else None,
            "best_score": self.best_score,
        }

    def close(self) -> None:
        """Close the envs and let go of the run directory (train() does this when it ends)."""
        for env in (self.env, self.eval_env):
            if env is not None:
                env.close()
        self._lock.release()

    def _step(self) -> None:
        algo = self.config.algo
        if self.obs is None:
            self._start_episode()
        if self.env_steps < algo.warmup_steps:
            # a fresh random action every warmup_hold_steps steps of the episode, else the last
            # one again (derived from the episode's actions, so a resumed run does the same);
            # an agent with its own warm-up (composed_sac: held weights, sampled actions) acts
            if hasattr(self.agent, "warmup_action"):
                action = self.agent.warmup_action(self.obs, self.rng, self.episode_length)
            elif self.episode_length % algo.warmup_hold_steps == 0:
                action = self.agent.random_action(self.rng)
            else:
                action = self.episode_actions[-1]
        else:
            action = self.agent.act(self.obs, deterministic=False)
        if self.config.train.overlap:
            # the updates of this step run while the env steps (rl/env_worker.py): they sample
            # the buffer before this step's transition is in it
            self.env.step_async(self.action_map(action))
            self._update(self.env_steps + 1)
            next_obs, reward, terminated, truncated, info = self.env.step_wait()
        else:
            next_obs, reward, terminated, truncated, info = self.env.step(self.action_map(action))
        self.episode_actions.append(action)
        self.episode_rewards.append(float(reward))
        self.env_steps += 1
        self.episode_length += 1
        self.episode_return += float(reward)

        if np.all(np.isfinite(next_obs)) and math.isfinite(reward):
            self.buffer.add(self.obs, action, reward, next_obs, terminated, truncated)
            ended = terminated or truncated
        else:  # a broken step (e.g. a simulation error): drop it and end the episode here
            self.buffer.truncate_episode(self.obs)
            ended = True
        if info.get("sim_error"):  # a truncation like any other: the episode just ends
            self.sim_errors += 1
            if not ended:  # in case the env did not flag it as a truncation itself
                self.buffer.truncate_episode(next_obs)
                ended = True

        if not self.config.train.overlap:
            self._update(self.env_steps)
        if ended:
            self._end_episode(info)
        else:
            self.obs = next_obs

    def _update(self, env_steps: int) -> None:
        """The gradient updates due once `env_steps` steps are taken (the statistics frozen
        first, when the warm-up ends there)."""
        algo = self.config.algo
        if algo.normalize_obs and env_steps == algo.warmup_steps:
            self.agent.set_observation_statistics(*self.buffer.observation_statistics())
        if env_steps >= algo.warmup_steps:
            self.update_credit += algo.updates_per_step
            while self.update_credit >= 1.0:
                self.update_credit -= 1.0
                losses = self.agent.update(self.buffer.sample(algo.batch_size))
                q_max = losses.pop("q_max")  # the row keeps the largest, not the mean
                self.loss_maxima["q_max"] = max(self.loss_maxima.get("q_max", -math.inf), q_max)
                for key, value in losses.items():
                    self.loss_sums[key] = self.loss_sums.get(key, 0.0) + value
                self.loss_count += 1

    def _start_episode(self) -> None:
        self.episode_seed = train_episode_seed(self.config.train.seed, self.episodes)
        self.obs, _ = self.env.reset(seed=self.episode_seed)
        self.episode_actions, self.episode_rewards, self.episode_return, self.episode_length = [], [], 0.0, 0

    def _end_episode(self, info: dict) -> None:
        self.episodes += 1
        rewards = [r for r in self.episode_rewards if math.isfinite(r)]
        self.max_return = max(self.max_return, max_return_to_go(rewards, self.config.algo.gamma))
        success = bool(info["is_success"]) if "is_success" in info else None
        now = time.perf_counter()
        clock, steps = self._row_clock
        row = {
            "env_steps": self.env_steps,
            "episodes": self.episodes,
            "episode_return": self.episode_return,
            "episode_length": self.episode_length,
            "success": None if success is None else int(success),
            "steps_per_s": (self.env_steps - steps) / max(now - clock, 1e-9),
        }
        if self.loss_count:
            row.update({k: v / self.loss_count for k, v in self.loss_sums.items() if k in LOSS_COLUMNS})
            row["q_max"] = self.loss_maxima.get("q_max")
            algo = self.config.algo
            row["q_bound"] = q_upper_bound(self.max_return, row["alpha"], self.agent.max_entropy,
                                           algo.gamma, algo.n_step)
        row["wall_time_s"] = now - self._start_wall
        self.csv.write(row)
        self.tb.scalars({k: v for k, v in row.items() if k not in ("env_steps", "episodes")}, self.env_steps)
        self.progress.episode(self.episode_return, success)
        self.loss_sums, self.loss_maxima, self.loss_count = {}, {}, 0
        self._row_clock = (now, self.env_steps)
        self.obs = None

    # -- evaluation and export -----------------------------------------------------------
    def _evaluate_and_export(self) -> None:
        cfg = self.config.train
        if self.eval_env is None:
            return
        result = evaluate_policy(
            self.eval_env,
            policy_fn(self.agent.policy_module(), self.agent.kind, self.action_map),
            cfg.eval_episodes,
            cfg.eval_seed,
        )
        result = {"env_steps": self.env_steps, **result}
        self.evaluations.append(result)
        self.tb.scalars({k: v for k, v in result.items() if k in ("success_rate", "mean_return", "mean_length")
                         and v is not None}, self.env_steps, prefix="eval")
        score = [result["success_rate"] if result["success_rate"] is not None else -math.inf, result["mean_return"]]
        summary = {k: v for k, v in result.items() if k != "returns"}
        self._export(self.out_dir / "last", summary)
        if self.best_score is None or score > self.best_score:
            self.best_score = score
            self._export(self.out_dir / "best", summary)
        write_json(self.out_dir / "evaluations.json", {
            "config": self.config.name,
            "evaluations": [{k: v for k, v in e.items() if k != "returns"} for e in self.evaluations],
            "best": next(e for e in reversed(self.evaluations) if self._score(e) == self.best_score),
        })

    @staticmethod
    def _score(e: dict) -> list:
        return [e["success_rate"] if e["success_rate"] is not None else -math.inf, e["mean_return"]]

    def _export(self, directory: Path, evaluation: dict) -> None:
        # an agent whose deployable policy is not its actor module (composed_sac) writes its own
        save = getattr(self.agent, "export", None) or (lambda d, **kw: save_policy(d, self.agent.policy_module(),
                                                                                   **kw))
        save(
            directory,
            kind=self.agent.kind,
            task=self.description["task"],
            feature_names=self.description["feature_names"],
            action_names=self.description["action_names"],
            hidden_sizes=list(self.agent.policy_module().hidden),
            training_steps=self.env_steps,
            seed=self.config.train.seed,
            evaluation=evaluation,
            extra={
                "env_id": self.config.env.id,
                "env_kwargs": self.config.eval_env_kwargs,
                "train_env_kwargs": self.config.env.kwargs,
                "algo": self.config.algo_name,
                "config": self.config.to_dict(),
            },
        )

    # -- checkpoints ---------------------------------------------------------------------
    def save_checkpoint(self) -> Path:
        """Everything needed to continue, written atomically (temp file + os.replace)."""
        state = {
            "format": CHECKPOINT_FORMAT,
            "config": self.config.to_dict(),
            "agent": self.agent.state_dict(),
            "buffer": self.buffer.state_dict(copy=False),  # written straight from the buffer's arrays
            "rng": {
                "python": random.getstate(),
                "numpy": np.random.get_state(),
                "torch": torch.get_rng_state(),
                "trainer": self.rng.bit_generator.state,
            },
            "counters": {
                "env_steps": self.env_steps,
                "episodes": self.episodes,
                "update_credit": self.update_credit,
                "sim_errors": self.sim_errors,
                "max_return": self.max_return,
            },
            "episode": {
                "seed": self.episode_seed if self.obs is not None else None,
                "actions": list(self.episode_actions) if self.obs is not None else [],
                "obs": None if self.obs is None else np.asarray(self.obs).copy(),
                "return": self.episode_return,
                "length": self.episode_length,
            },
            "log": {"csv_rows": self.csv.rows, "loss_sums": dict(self.loss_sums),
                    "loss_maxima": dict(self.loss_maxima), "loss_count": self.loss_count},
            "evaluations": self.evaluations,
            "best_score": self.best_score,
        }
        self.out_dir.mkdir(parents=True, exist_ok=True)
        tmp = self.checkpoint_path.with_name(self.checkpoint_path.name + ".tmp")
        torch.save(state, tmp)
        os.replace(tmp, self.checkpoint_path)
        return self.checkpoint_path

    def _load_checkpoint(self, state: dict) -> int:
        self.agent.load_state_dict(state["agent"])
        self.buffer.load_state_dict(state["buffer"])
        c = state["counters"]
        self.env_steps, self.episodes = c["env_steps"], c["episodes"]
        self.update_credit, self.sim_errors = c["update_credit"], c["sim_errors"]
        self.max_return = c.get("max_return", -math.inf)  # absent from checkpoints before the Q bound
        log = state["log"]
        self.loss_sums, self.loss_count = dict(log["loss_sums"]), log["loss_count"]
        self.loss_maxima = dict(log.get("loss_maxima", {}))
        self.evaluations, self.best_score = state["evaluations"], state["best_score"]
        ep = state["episode"]
        if ep["obs"] is not None:
            self._replay_episode(ep)
        # restore RNGs last: building the agent and replaying the env may have used them
        rng = state["rng"]
        random.setstate(rng["python"])
        np.random.set_state(rng["numpy"])
        torch.set_rng_state(rng["torch"])
        self.rng.bit_generator.state = rng["trainer"]
        return log["csv_rows"]

    def _replay_episode(self, ep: dict) -> None:
        """Put the env back mid-episode: reset with the episode's seed, replay its actions."""
        self.episode_seed = ep["seed"]
        obs, _ = self.env.reset(seed=ep["seed"])
        self.episode_rewards = []
        for action in ep["actions"]:
            obs, reward, *_ = self.env.step(self.action_map(action))
            self.episode_rewards.append(float(reward))
        if not np.array_equal(np.asarray(obs), ep["obs"]):
            warnings.warn(
                f"{self.config.env.id}: replaying the episode under way did not reproduce its observation "
                "(the env is not deterministic given seed and actions); resuming from the replayed state",
                stacklevel=2,
            )
        self.obs = obs
        self.episode_actions = list(ep["actions"])
        self.episode_return, self.episode_length = ep["return"], ep["length"]

    def _check_same_config(self, saved: dict) -> None:
        current = self.config.to_dict()
        if not isinstance(saved, dict) or not all(isinstance(saved.get(t), dict) for t in ("env", "algo", "train")):
            from hpc_drake.checkpoints import CheckpointError

            raise CheckpointError(f"{self.checkpoint_path}: its saved config is not a config; start anew with "
                                  "--overwrite")
        diffs = [f"[{table}] {key}: checkpoint {before!r}, config {now!r}"
                 for table, key, before, now in config_differences(saved, current)]
        if diffs:
            raise ConfigError(f"{self.config.path}: does not match the checkpoint {self.checkpoint_path}: " + "; ".join(diffs))

    def _write_config(self) -> None:
        if self.config.path and Path(self.config.path).is_file():
            target = self.out_dir / "config.toml"
            if Path(self.config.path).resolve() != target.resolve():
                shutil.copyfile(self.config.path, target)
        with open(self.out_dir / "config.json", "w") as f:
            json.dump({"name": self.config.name, **self.config.to_dict()}, f, indent=2, default=str)
            f.write("\n")

