"""Checks the humanoid's, the half-cheetah's and the walker's env tests share
(tests/test_humanoid.py, tests/test_cheetah.py, tests/test_walker.py): their envs are
hpc_drake.humanoid.env_base.LocomotionEnv's, with a jog of two primitives in meta mode."""

from __future__ import annotations

import warnings

import numpy as np
from gymnasium.utils.env_checker import check_env

from hpc_drake.composition import compose


def check_env_unbounded(env) -> None:
    """Gymnasium's env checker (its render check too, for an env made with a render_mode),
    without its warning about the unbounded observation space (unbounded as Humanoid-v5's and
    HalfCheetah-v5's)."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*infinity.*")
        check_env(env)


def check_ablation_rule(env, placeholders, rule: str) -> None:
    """One meta step at weights (0.7, 0.3) of a deterministic jog env under `rule`: its
    composed Gaussian is composition.compose's over the placeholder primitives."""
    obs, _ = env.reset(seed=2)
    w = np.array([0.7, 0.3])
    info = env.step(w)[4]
    gaussians = [p(obs) for p in placeholders]
    n = env.task_spec.action_dim
    mean, std = compose([g[0] for g in gaussians], [g[1] for g in gaussians], w, [list(range(n))] * 2, n, rule=rule)
    np.testing.assert_allclose(info["action_mean"], mean, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(info["action_std"], std, rtol=1e-10)


def check_samples_reproducibly(env, steps: int) -> None:
    """A sampling jog env's action is tanh(mean + std x the squash's draw for this step), from
    the step's first plant step on, and the same seed gives the same episode."""
    from hpc_drake.systems.blocks import _noise

    runs = []
    for _ in range(2):
        env.reset(seed=7)
        actions = []
        for k in range(steps):
            info = env.step(np.array([0.4, 0.6]))[4]
            noise = _noise(env._noise_seed, k, env.task_spec.action_dim)
            np.testing.assert_allclose(info["action"], np.tanh(info["action_mean"] + info["action_std"] * noise),
                                       rtol=1e-10, atol=1e-12)
            actions.append(info["action"])
        runs.append(actions)
    np.testing.assert_array_equal(np.array(runs[0]), np.array(runs[1]))


def train_meta_sac_smoke(out_dir, env_id: str, env_kwargs: dict, total_steps: int, name: str):
    """A `total_steps` smoke run of the trainer's meta-SAC on `env_id` (meta mode in
    env_kwargs) into out_dir/run; returns the exported meta-policy (module, metadata)."""
    from hpc_drake.checkpoints import load_policy
    from hpc_drake.rl.config import config_from_dict
    from hpc_drake.rl.trainer import Trainer

    config = config_from_dict({
        "env": {"id": env_id, "kwargs": env_kwargs},
        "algo": {"name": "meta_sac", "hidden_sizes": [16, 16], "batch_size": 16, "warmup_steps": 50},
        "train": {"total_steps": total_steps, "eval_every": 0, "eval_episodes": 1, "checkpoint_every": 0,
                  "out_dir": str(out_dir / "run"), "progress": False, "tensorboard": False},
    }, name=name)
    summary = Trainer(config).train()
    assert summary["env_steps"] == total_steps and summary["updates"] > 0
    return load_policy(out_dir / "run" / "last", kind="meta_policy")


def check_configs_fit(expected: dict[str, tuple[str, str]]) -> None:
    """Each training/configs/NAME.toml of `expected` (NAME -> (env id after hpc_drake/, algo))
    loads, names that env and algo, and fits its env (kwargs and algo checked)."""
    from pathlib import Path

    from hpc_drake.rl.config import check_algo_fits_env, check_env_kwargs, load_config

    root = Path(__file__).resolve().parents[1] / "training" / "configs"
    for name, (env_id, algo) in expected.items():
        config = load_config(root / f"{name}.toml")
        assert config.env.id == f"hpc_drake/{env_id}" and config.algo_name == algo
        check_env_kwargs(config.env.id, config.env.kwargs, name)
        check_algo_fits_env(config)


def _orange_pixels(image: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(rows, columns) of the orange of the files' bodies (humanoid.xml's 0.7 0.5 0.3 and the
    walker's and the half-cheetah's torsos): not the sky, the green floor or its grey marks."""
    r, g, b = (image[..., i].astype(int) for i in range(3))
    return np.nonzero((r > g + 20) & (g > b + 20))


def move_planar_root(env, dx: float) -> None:
    """The walker's or the half-cheetah's rootx (MuJoCo's qpos[0]) moved forward by dx."""
    model = env._model
    qpos, qvel = model.mujoco_state(env._plant_context)
    model.set_mujoco_state(env._plant_context, qpos + np.eye(len(qpos))[0] * dx, qvel)


def check_render_follows_the_model(env_id: str, move_forward=move_planar_root) -> None:
    """render_mode='rgb_array': a 480 x 480 image of the scene whose body sits at the image's
    centre column, and stays there, pixel for pixel, when the model is moved 5.3 m forward
    (`move_forward(env, dx)`: the camera follows it) while the floor's marks under it move;
    an env that renders steps exactly as one that does not, and one made without render_mode
    renders None."""
    import gymnasium as gym

    env = gym.make(env_id, render_mode="rgb_array").unwrapped
    check_env_unbounded(env)
    plain = gym.make(env_id).unwrapped
    assert plain.render() is None
    env.reset(seed=3)
    image = env.render()
    assert image.shape == (480, 480, 3) and image.dtype == np.uint8
    assert len(np.unique(image.reshape(-1, 3), axis=0)) > 100  # sky, floor, marks, shaded bodies
    rows, cols = _orange_pixels(image)
    assert len(rows) > 300, f"{env_id}: the body is not in the image"
    assert abs(np.median(cols) - 240) < 30, np.median(cols)
    move_forward(env, 5.3)
    moved = env.render()
    moved_rows, moved_cols = _orange_pixels(moved)
    assert abs(len(moved_rows) - len(rows)) <= 0.01 * len(rows)
    assert abs(np.median(moved_cols) - np.median(cols)) <= 1
    assert np.count_nonzero(np.any(moved[400:] != image[400:], axis=-1)) > 500  # the marks moved by 0.3 m

    env.reset(seed=3)
    plain.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(10):
        action = rng.uniform(-1.0, 1.0, env.action_space.shape)
        np.testing.assert_array_equal(env.step(action)[0], plain.step(action)[0])
    env.close()
    plain.close()
