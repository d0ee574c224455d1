"""The half-cheetah of Gymnasium's half_cheetah.xml in Drake, and its walk / run / jog envs
(the lighter model of issue 15).

Checks against the file itself (mass after settotalmass, bodies, motors, joints, MuJoCo's
collision bitmasks), and, where `mujoco` is installed, against MuJoCo's own HalfCheetah-v5
(skipped otherwise: the project does not depend on mujoco).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder

import hpc_drake  # noqa: F401  (registers the envs)
from locomotion_checks import (check_ablation_rule, check_configs_fit, check_env_unbounded,
                               check_render_follows_the_model, check_samples_reproducibly, train_meta_sac_smoke)
from hpc_drake.cheetah import tasks
from hpc_drake.cheetah.env import OBSERVATION_DIM, PLACEHOLDER_SEEDS, CheetahEnv
from hpc_drake.cheetah.model import JOINT_NAMES, XML_NAME, add_half_cheetah
from hpc_drake.cheetah.registration import CHEETAH_ENV_IDS
from hpc_drake.checkpoints import CheckpointError
from hpc_drake.composition import compose
from hpc_drake.humanoid.model import joint_anchors_in_world
from hpc_drake.humanoid.primitives import PlaceholderGaussian

WALK, RUN, JOG = "hpc_drake/CheetahWalk-v0", "hpc_drake/CheetahRun-v0", "hpc_drake/CheetahJog-v0"
ALL_DIMS = [list(range(6))] * 2


@pytest.fixture(scope="module")
def cheetah():
    builder = DiagramBuilder()
    model = add_half_cheetah(builder)
    return model, builder.Build()


def _placeholders():
    return PlaceholderGaussian(PLACEHOLDER_SEEDS[tasks.WALK], OBSERVATION_DIM, 6), \
        PlaceholderGaussian(PLACEHOLDER_SEEDS[tasks.RUN], OBSERVATION_DIM, 6)


# ---- the model against the file ----------------------------------------------------------------
def test_mass_bodies_joints_and_actuators_match_the_file(cheetah):
    model, _ = cheetah
    plant, mjcf = model.plant, model.mjcf
    assert mjcf.path.name == XML_NAME and "gymnasium" in mjcf.path.parts
    # settotalmass="14": MuJoCo rescales the geoms' density-1000 masses (21.18 kg) to 14 kg
    assert mjcf.total_mass == pytest.approx(14.0, rel=1e-12)
    assert mjcf.mass_scale == pytest.approx(14.0 / 21.1837, rel=1e-4)
    assert plant.CalcTotalMass(plant.CreateDefaultContext()) == pytest.approx(14.0, rel=1e-12)
    for body in mjcf.bodies:  # every body by the same factor, as MuJoCo's rescale
        mass = sum(g.mass for g in mjcf.geoms if g.body == body)
        assert plant.GetBodyByName(body, model.model).default_mass() == pytest.approx(mass, rel=1e-9)
    massive = [plant.get_body(i).name() for i in plant.GetBodyIndices(model.model) if plant.get_body(i).default_mass() > 0]
    assert sorted(massive) == sorted(mjcf.bodies) and len(massive) == 7
    assert (plant.num_positions(), plant.num_velocities(), plant.num_actuators()) == (9, 9, 6)
    assert model.actuator_names == [m.name for m in mjcf.motors] == list(JOINT_NAMES[3:])
    gears = [120, 90, 60, 120, 60, 30]
    np.testing.assert_allclose(model.torque_gains, gears)  # ctrlrange [-1, 1]: torque = gear x action
    for index, gear in zip(plant.GetJointActuatorIndices(model.model), gears):
        actuator = plant.get_joint_actuator(index)
        assert actuator.effort_limit() == pytest.approx(gear)
        assert actuator.default_reflected_inertia() == pytest.approx(0.1)  # the file's armature
    assert plant.num_force_elements() == 1 + 6  # gravity + the six leg springs (stiffness 60-240)
    damping = {"bthigh": 6, "bshin": 4.5, "bfoot": 3, "fthigh": 4.5, "fshin": 3, "ffoot": 1.5}
    for name, d in damping.items():
        assert plant.GetJointByName(name, model.model).default_damping() == pytest.approx(d)


def test_joints_are_where_the_file_puts_them(cheetah):
    """The torso's three root joints come as a chain; rooty (its last) must sit at the torso."""
    model, _ = cheetah
    plant = model.plant
    context = plant.CreateDefaultContext()
    anchors = joint_anchors_in_world(model.mjcf)
    np.testing.assert_allclose(anchors["rooty"][0], [0, 0, 0.7])
    for name, (anchor, axis) in anchors.items():
        joint = plant.GetJointByName(name, model.model)
        for frame in (joint.frame_on_parent(), joint.frame_on_child()):
            X = frame.CalcPoseInWorld(context)
            np.testing.assert_allclose(X.translation(), anchor, atol=1e-12, err_msg=name)
            np.testing.assert_allclose(X.rotation().matrix() @ joint.revolute_axis(), axis, atol=1e-12, err_msg=name)
    # the slides move the torso along world x and z, as MuJoCo's rootx and rootz
    q = plant.GetDefaultPositions()
    q[model.position_indices[:2]] = [0.3, -0.2]
    plant.SetPositions(context, q)
    np.testing.assert_allclose(plant.GetBodyByName("torso", model.model).EvalPoseInWorld(context).translation(),
                               [0.3, 0, 0.5], atol=1e-12)


def test_only_the_floor_collides_as_in_mujoco(cheetah):
    """Body geoms have contype 1, conaffinity 0: in MuJoCo they touch the floor, never each other."""
    model, diagram = cheetah
    mjcf = model.mjcf
    pairs = [(a, b) for i, a in enumerate(mjcf.geoms) for b in mjcf.geoms[i + 1:] if mjcf.geoms_collide(a, b)]
    assert len(pairs) == 8 and all("world" in (a.body, b.body) for a, b in pairs)
    query = model.scene_graph.get_query_output_port().Eval(
        model.scene_graph.GetMyContextFromRoot(diagram.CreateDefaultContext()))
    assert len(query.inspector().GetCollisionCandidates()) == 8


def test_counts_and_mass_match_mujocos_model(cheetah, mujoco):
    model, _ = cheetah
    m = gym.make("HalfCheetah-v5").unwrapped.model
    assert m.body_mass.sum() == pytest.approx(model.mjcf.total_mass, rel=1e-9)
    np.testing.assert_allclose(m.body_mass[1:], [model.plant.GetBodyByName(b, model.model).default_mass()
                                                 for b in model.mjcf.bodies], rtol=1e-9)
    assert (m.nbody - 1, m.nu, m.nq, m.nv) == (7, 6, 9, 9)
    np.testing.assert_allclose(m.actuator_gear[:, 0], model.torque_gains)


@pytest.mark.parametrize("action", [np.zeros(6), np.array([0.5, -0.5, 0.3, -0.5, 0.5, -0.3])])
def test_a_held_action_lands_and_rests_as_in_mujoco(action, envs, mujoco):
    """The same reset (seed: HalfCheetah-v5's noise draws), 3 s of a held action: the torso
    falls from the file's 0.7 m onto its feet and rests. MuJoCo's soft contact and joint limits
    let it sink up to 3 cm lower (docs/humanoid.md: 4.3 cm at most while landing); neither moves
    forward by more than a few cm."""
    mj_env = gym.make("HalfCheetah-v5").unwrapped
    env = envs(RUN)
    for seed in (0, 1):
        obs, _ = env.reset(seed=seed)
        mj_obs, _ = mj_env.reset(seed=seed)
        np.testing.assert_allclose(obs, mj_obs, atol=1e-12)  # the same initial state
        z, mj_z, v, mj_v = [], [], [], []
        for _ in range(60):
            obs, _, _, _, info = env.step(action)
            mj_obs, _, _, _, mj_info = mj_env.step(action)
            z.append(obs[0]), mj_z.append(mj_obs[0]), v.append(info["x_velocity"]), mj_v.append(mj_info["x_velocity"])
        assert np.max(np.abs(np.array(z) - mj_z)) < 0.05
        assert 0.0 < z[-1] - mj_z[-1] < 0.04  # at rest Drake's torso sits 0-4 cm above MuJoCo's
        assert abs(np.mean(v) - np.mean(mj_v)) < 0.05
        assert abs(info["x_position"] - mj_info["x_position"]) < 0.1


# ---- the envs --------------------------------------------------------------------------------------
@pytest.mark.parametrize("env_id", list(CHEETAH_ENV_IDS))
def test_check_env_flat(env_id, envs):
    check_env_unbounded(envs(env_id))


def test_check_env_meta_jog(envs):
    check_env_unbounded(envs(JOG, mode="meta", primitives="placeholder"))


def test_spaces_targets_and_observation(envs):
    for env_id, task in CHEETAH_ENV_IDS.items():
        env = envs(env_id)
        assert env.observation_space.shape == (OBSERVATION_DIM,) == (17,)
        assert env.action_space.shape == (6,) and env.action_space.high.max() == 1.0
        assert env.task_spec.target_velocity == tasks.TARGET_VELOCITIES[task]
    assert tasks.WALK_TARGET_VELOCITY < tasks.JOG_TARGET_VELOCITY < tasks.RUN_TARGET_VELOCITY
    env = envs(WALK)
    obs, _ = env.reset(seed=3)
    qpos, qvel = env.cheetah.mujoco_state(env._plant_context)
    np.testing.assert_allclose(obs, np.concatenate([qpos[1:], qvel]))  # HalfCheetah-v5's layout
    # HalfCheetah-v5's reset: qpos ~ U(-0.1, 0.1), then qvel ~ 0.1 N(0, 1), from np_random in that order
    rng = np.random.default_rng(3)
    np.testing.assert_allclose(qpos, rng.uniform(-0.1, 0.1, 9))
    np.testing.assert_allclose(qvel, 0.1 * rng.standard_normal(9))


def test_reward_terms_by_hand():
    below = tasks.step_reward(3.0, 4.0, np.zeros(6))
    assert below.forward == pytest.approx(3.0) and below.reward == pytest.approx(3.0)  # HalfCheetah-v5's v
    above = tasks.step_reward(5.0, 4.0, np.zeros(6))
    assert above.forward == pytest.approx(3.0)  # symmetric about the target
    full = tasks.step_reward(1.0, 1.0, np.ones(6))
    assert full.ctrl_cost == pytest.approx(0.6) and full.reward == pytest.approx(1.0 - 0.6)
    backwards = tasks.step_reward(-1.0, 2.5, np.array([0.5, 0, 0, 0, 0, 0]))
    assert backwards.reward == pytest.approx(2.5 - 3.5 - 0.1 * 0.25)


def test_flat_step_torques_reward_and_no_termination():
    env = CheetahEnv(tasks.RUN, max_episode_steps=30)  # gym.make would take max_episode_steps itself
    env.reset(seed=0)
    action = np.zeros(6)
    action[1] = -0.5  # bshin: gear 90
    env.step(action)
    torque = env.cheetah.actuation.get_output_port().Eval(env.cheetah.actuation.GetMyContextFromRoot(env.context))
    np.testing.assert_allclose(torque, [0, -45, 0, 0, 0, 0])
    obs, info = env.reset(seed=0)
    x_previous = info["x_position"]
    rng = np.random.default_rng(0)
    for k in range(30):
        a = rng.uniform(-1, 1, 6)
        obs, reward, terminated, truncated, info = env.step(a)
        assert info["x_velocity"] == pytest.approx((info["x_position"] - x_previous) / tasks.POLICY_PERIOD)
        x_previous = info["x_position"]
        expected = 4.0 - abs(info["x_velocity"] - 4.0) - 0.1 * float(np.asarray(a, np.float32).astype(float) @ a)
        assert reward == pytest.approx(expected, rel=1e-6, abs=1e-6)
        assert reward == pytest.approx(info["reward_forward"] + info["reward_ctrl"])
        assert not terminated and truncated == (k == 29)  # never terminates; truncated at the limit



def test_an_evaluation_reports_the_forward_speed_of_the_steps():
    """evaluate_policy's speed: the steps' mean velocity is the displacement over the episodes'
    time; the spreads by hand."""
    from hpc_drake.rl.evaluate import evaluate_policy, speed_summary

    env = CheetahEnv(tasks.RUN, max_episode_steps=8)
    rng = np.random.default_rng(1)
    policy = lambda obs: rng.uniform(-1, 1, 6)  # noqa: E731
    displacement = 0.0
    for seed in (5, 6):
        _, info = env.reset(seed=seed)
        x0 = info["x_position"]
        for _ in range(8):
            _, _, _, _, info = env.step(policy(None))
        displacement += info["x_position"] - x0
    rng = np.random.default_rng(1)
    speed = evaluate_policy(env, policy, 2, 5)["speed"]
    assert speed["mean"] == pytest.approx(displacement / (16 * tasks.POLICY_PERIOD))
    assert len(speed["episode_means"]) == 2
    summary = speed_summary([[1.0, 3.0], [2.0, 2.0, 2.0, 2.0]])
    assert summary["mean"] == pytest.approx(2.0) and summary["episode_std"] == pytest.approx(0.0)
    assert summary["within_episode_std"] == pytest.approx(np.sqrt(2 / 6))  # (1 + 1 + 0 x 4) / 6 steps

def test_meta_mode_composes_the_primitives_with_equation_2(envs):
    env = envs(JOG, mode="meta", primitives="placeholder", deterministic=True)
    walk, run = _placeholders()
    obs, _ = env.reset(seed=1)
    for weights in ([0.3, 0.9], [1.0, 0.0], [0.0, 1.0], [0.0, 0.0]):
        w = np.asarray(weights)
        next_obs, reward, _, _, info = env.step(w)
        np.testing.assert_allclose(info["weights"], w / w.sum() if w.sum() else [0.5, 0.5])  # zeros: uniform
        (m1, s1), (m2, s2) = walk(obs), run(obs)
        mean, std = compose([m1, m2], [s1, s2], info["weights"], ALL_DIMS, 6, rule="hpc")
        np.testing.assert_allclose(info["action_mean"], mean, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(info["action_std"], std, rtol=1e-10)
        np.testing.assert_allclose(info["action"], np.tanh(mean), rtol=1e-10, atol=1e-12)
        if weights == [1.0, 0.0]:  # all weight on walking: the walk primitive's own action
            np.testing.assert_allclose(info["action"], np.tanh(m1), rtol=1e-10, atol=1e-12)
            np.testing.assert_allclose(info["action_std"], s1, rtol=1e-10)
        if weights == [0.0, 1.0]:
            np.testing.assert_allclose(info["action"], np.tanh(m2), rtol=1e-10, atol=1e-12)
        # the reward is the jog's, on the action applied
        expected = tasks.step_reward(info["x_velocity"], tasks.JOG_TARGET_VELOCITY, info["action"]).reward
        assert reward == pytest.approx(expected)
        obs = next_obs


def test_meta_with_walk_weight_one_replays_the_flat_walk(envs):
    """Weights [1, 0] in meta mode drive the plant exactly as the walk primitive's tanh(mean)
    fed to the flat env."""
    meta = envs(JOG, mode="meta", primitives="placeholder", deterministic=True)
    flat = envs(WALK)
    walk, _ = _placeholders()
    obs_meta, _ = meta.reset(seed=5)
    obs_flat, _ = flat.reset(seed=5)
    for _ in range(10):
        obs_meta, _, _, _, info_meta = meta.step(np.array([1.0, 0.0]))
        obs_flat, _, _, _, info_flat = flat.step(np.tanh(walk(obs_flat)[0]))
        np.testing.assert_allclose(obs_meta, obs_flat, rtol=1e-9, atol=1e-9)
    assert info_meta["x_position"] == pytest.approx(info_flat["x_position"], abs=1e-9)


@pytest.mark.parametrize("rule", ["mcp", "binary"])
def test_meta_mode_takes_the_ablation_rules(rule, envs):
    check_ablation_rule(envs(JOG, mode="meta", primitives="placeholder", deterministic=True, composition=rule),
                        _placeholders(), rule)


def test_meta_mode_samples_reproducibly(envs):
    check_samples_reproducibly(envs(JOG, mode="meta", primitives="placeholder"), 4)


@pytest.mark.parametrize("env_id, kwargs, match", [
    (WALK, {"mode": "meta", "primitives": "placeholder"}, "compound task"),
    (WALK, {"mode": "hierarchical"}, "mode must be one of"),
    (WALK, {"time_step": 0.003}, "divide"),
    (WALK, {"target_velocity": -1.0}, "positive speed"),
    (WALK, {"primitives": "placeholder"}, "for mode='meta'"),
    (JOG, {"mode": "meta", "primitives": "placeholder", "composition": "sum"}, "composition must be one of"),
    (RUN, {"contact_approximation": "tamsi"}, "contact_approximation must be one of"),
    (RUN, {"render_mode": "rgb"}, "render_mode must be one of"),
    (JOG, {"mode": "meta", "primitives": {"cheetah_trot": "placeholder"}}, "unknown children"),
])
def test_bad_kwargs_give_one_line_errors(env_id, kwargs, match):
    with pytest.raises(ValueError, match=match) as error:
        gym.make(env_id, **kwargs)
    assert "\n" not in str(error.value)


def test_render_follows_the_half_cheetah():
    check_render_follows_the_model(WALK)  # moved by its rootx


def test_bad_episode_length_gives_a_one_line_error():
    with pytest.raises(ValueError, match="positive integer") as error:
        CheetahEnv(tasks.WALK, max_episode_steps=0)  # (gym.make checks its own max_episode_steps)
    assert "\n" not in str(error.value)


def test_meta_by_default_composes_the_shipped_primitives(envs):
    """primitives=None: training/checkpoints/cheetah_walk/, cheetah_run/; all weight on one of
    them applies that checkpoint's own tanh(mean)."""
    import torch

    from hpc_drake.checkpoints import default_checkpoint_dir, load_policy

    env = envs(JOG, mode="meta", deterministic=True)
    obs, _ = env.reset(seed=3)
    for name, weights in ((tasks.WALK, [1.0, 0.0]), (tasks.RUN, [0.0, 1.0])):
        module, _ = load_policy(default_checkpoint_dir(name), kind="primitive")
        with torch.no_grad():
            mean = module(torch.as_tensor(obs, dtype=torch.float32))[0].double().numpy()
        obs_next, _, _, _, info = env.step(np.array(weights))
        np.testing.assert_allclose(info["action"], np.tanh(mean), atol=1e-5)
        obs = obs_next


def test_meta_with_a_missing_checkpoint_names_it(tmp_path):
    missing = tmp_path / "none"
    with pytest.raises(CheckpointError, match=f"checkpoint directory {missing} does not exist"):
        gym.make(JOG, mode="meta", primitives={tasks.WALK: str(missing)})


def test_the_configs_load_and_fit_their_envs():
    expected = {"cheetah_walk": ("CheetahWalk-v0", "sac"), "cheetah_run": ("CheetahRun-v0", "sac"),
                "cheetah_jog": ("CheetahJog-v0", "meta_sac"), "cheetah_jog_flat": ("CheetahJog-v0", "sac")}
    check_configs_fit(expected)


def test_meta_sac_trains_over_the_placeholder_primitives(tmp_path):
    """A 150-step smoke run of the trainer's meta-SAC on the jog env in meta mode."""
    kwargs = {"mode": "meta", "primitives": "placeholder", "max_episode_steps": 50}
    module, meta = train_meta_sac_smoke(tmp_path, JOG, kwargs, 150, "cheetah_jog_smoke")
    assert meta["task"] == "cheetah_jog" and meta["action_names"] == ["cheetah_walk", "cheetah_run"]
    assert module.obs_dim == OBSERVATION_DIM
