"""The walker of Gymnasium's walker2d_v5.xml in Drake, and its walk / run / jog envs (the second
lighter model of issue 15: it can fall, as the humanoid can and the half-cheetah cannot).

Checks against the file itself (mass, bodies, motors, joints, friction, MuJoCo's collision
bitmasks), and, where `mujoco` is installed, against MuJoCo's own Walker2d-v5 (skipped
otherwise: the project does not depend on mujoco).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder

import hpc_drake  # noqa: F401  (registers the envs)
from locomotion_checks import (check_ablation_rule, check_configs_fit, check_env_unbounded,
                               check_render_follows_the_model, check_samples_reproducibly, train_meta_sac_smoke)
from hpc_drake.humanoid.model import joint_anchors_in_world
from hpc_drake.humanoid.primitives import PlaceholderGaussian
from hpc_drake.walker import tasks
from hpc_drake.walker.env import OBSERVATION_DIM, PLACEHOLDER_SEEDS, WalkerEnv
from hpc_drake.walker.model import FLOOR_FRICTION_FOR_COMBINE, JOINT_NAMES, XML_NAME, add_walker2d, drake_friction
from hpc_drake.walker.registration import WALKER_ENV_IDS

WALK, RUN, JOG = "hpc_drake/WalkerWalk-v0", "hpc_drake/WalkerRun-v0", "hpc_drake/WalkerJog-v0"


@pytest.fixture(scope="module")
def walker():
    builder = DiagramBuilder()
    model = add_walker2d(builder)
    return model, builder.Build()


def _placeholders():
    return PlaceholderGaussian(PLACEHOLDER_SEEDS[tasks.WALK], OBSERVATION_DIM, 6), \
        PlaceholderGaussian(PLACEHOLDER_SEEDS[tasks.RUN], OBSERVATION_DIM, 6)


# ---- the model against the file ----------------------------------------------------------------
def test_mass_bodies_joints_and_actuators_match_the_file(walker):
    model, _ = walker
    plant, mjcf = model.plant, model.mjcf
    assert mjcf.path.name == XML_NAME and "gymnasium" in mjcf.path.parts
    # density 1000 x the capsules' volumes (MuJoCo's inertiafromgeom; Walker2d-v5: 23.68 kg)
    assert plant.CalcTotalMass(plant.CreateDefaultContext()) == pytest.approx(mjcf.total_mass, rel=1e-12)
    assert mjcf.total_mass == pytest.approx(23.677, abs=1e-3)
    for body in mjcf.bodies:
        mass = sum(g.mass for g in mjcf.geoms if g.body == body)
        assert plant.GetBodyByName(body, model.model).default_mass() == pytest.approx(mass, rel=1e-9)
    massive = [plant.get_body(i).name() for i in plant.GetBodyIndices(model.model) if plant.get_body(i).default_mass() > 0]
    assert sorted(massive) == sorted(mjcf.bodies) and len(massive) == 7
    assert (plant.num_positions(), plant.num_velocities(), plant.num_actuators()) == (9, 9, 6)
    assert model.actuator_names == list(JOINT_NAMES[3:])  # the file's motors are unnamed: by joint
    np.testing.assert_allclose(model.torque_gains, 100.0)  # gear 100, ctrlrange [-1, 1]
    for index in plant.GetJointActuatorIndices(model.model):
        actuator = plant.get_joint_actuator(index)
        assert actuator.effort_limit() == pytest.approx(100.0)
        assert actuator.default_reflected_inertia() == pytest.approx(0.01)  # the file's armature
    for name in JOINT_NAMES:
        damping = 0.0 if name.startswith("root") else 0.1  # the default's, the root's own 0
        assert plant.GetJointByName(name, model.model).default_damping() == pytest.approx(damping)
    limits = {"thigh_joint": (-150, 0), "leg_joint": (-150, 0), "foot_joint": (-45, 45)}
    for name, (low, high) in limits.items():
        for side in ("", "_left"):
            joint = plant.GetJointByName(name.replace("_joint", f"{side}_joint"), model.model)
            np.testing.assert_allclose([joint.position_lower_limits()[0], joint.position_upper_limits()[0]],
                                       np.radians([low, high]))


def test_positions_are_mujocos_qpos_and_the_joints_sit_where_the_file_puts_them(walker):
    model, _ = walker
    plant = model.plant
    context = plant.CreateDefaultContext()
    qpos, qvel = model.mujoco_state(context)
    np.testing.assert_allclose(qpos, [0, 1.25, 0, 0, 0, 0, 0, 0, 0])  # rootz's ref is its default
    np.testing.assert_allclose(qvel, 0.0)
    torso = plant.GetBodyByName("torso", model.model)
    np.testing.assert_allclose(torso.EvalPoseInWorld(context).translation(), [0, 0, 1.25], atol=1e-12)
    for name, (anchor, axis) in joint_anchors_in_world(model.mjcf).items():
        joint = plant.GetJointByName(name, model.model)
        for frame in (joint.frame_on_parent(), joint.frame_on_child()):
            X = frame.CalcPoseInWorld(context)
            np.testing.assert_allclose(X.translation(), anchor, atol=1e-12, err_msg=name)
            np.testing.assert_allclose(X.rotation().matrix() @ joint.revolute_axis(), axis, atol=1e-12, err_msg=name)
    # qpos in MuJoCo's meaning: rootx, rootz move the torso to (x, z); rooty pitches it
    model.set_mujoco_state(context, [0.3, 1.0, 0.2, 0, 0, 0, 0, 0, 0], np.zeros(9))
    X = torso.EvalPoseInWorld(context)
    np.testing.assert_allclose(X.translation(), [0.3, 0, 1.0], atol=1e-12)
    np.testing.assert_allclose(X.rotation().ToRollPitchYaw().vector(), [0, 0.2, 0], atol=1e-12)


def test_only_the_floor_collides_and_each_pair_has_the_files_friction(walker):
    """Body geoms have contype 1, conaffinity 0 (the floor only). MuJoCo's pair friction is the
    larger geom's: feet 1.9, the rest 0.9 (the floor's 0.7 is below both); Drake's combination
    2 a b / (a + b) of the set values must give exactly that."""
    model, diagram = walker
    query = model.scene_graph.get_query_output_port().Eval(
        model.scene_graph.GetMyContextFromRoot(diagram.CreateDefaultContext()))
    inspector = query.inspector()
    pairs = inspector.GetCollisionCandidates()
    assert len(pairs) == 7

    def friction(geometry):
        return inspector.GetProximityProperties(geometry).GetProperty("material", "coulomb_friction")

    for a, b in pairs:
        names = {inspector.GetName(a).split("::")[-1]: a, inspector.GetName(b).split("::")[-1]: b}
        assert "floor" in names
        (body_geom,) = set(names) - {"floor"}
        fa, fb = friction(names["floor"]), friction(names[body_geom])
        for get in ("static_friction", "dynamic_friction"):
            x, y = getattr(fa, get)(), getattr(fb, get)()
            assert 2 * x * y / (x + y) == pytest.approx(1.9 if "foot" in body_geom else 0.9, rel=1e-12), body_geom
    assert drake_friction(1.0, 1.0) == pytest.approx(1.0)
    with pytest.raises(ValueError, match="cannot be reached"):
        drake_friction(2 * FLOOR_FRICTION_FOR_COMBINE)


# ---- the envs --------------------------------------------------------------------------------------
@pytest.mark.parametrize("env_id", list(WALKER_ENV_IDS))
def test_check_env_flat(env_id, envs):
    check_env_unbounded(envs(env_id))


def test_check_env_meta_jog(envs):
    check_env_unbounded(envs(JOG, mode="meta", primitives="placeholder"))


def test_spaces_targets_observation_and_reset(envs):
    for env_id, task in WALKER_ENV_IDS.items():
        env = envs(env_id)
        assert env.observation_space.shape == (OBSERVATION_DIM,) == (17,)
        assert env.action_space.shape == (6,) and env.action_space.high.max() == 1.0
        assert env.task_spec.target_velocity == tasks.TARGET_VELOCITIES[task]
        assert env.policy_period == 0.008
    assert tasks.WALK_TARGET_VELOCITY < tasks.JOG_TARGET_VELOCITY < tasks.RUN_TARGET_VELOCITY
    env = envs(WALK)
    obs, _ = env.reset(seed=3)
    qpos, qvel = env.walker.mujoco_state(env._plant_context)
    np.testing.assert_allclose(obs, np.concatenate([qpos[1:], qvel]))  # Walker2d-v5's layout
    # Walker2d-v5's reset: qpos0 + U(-5e-3, 5e-3), then qvel U(-5e-3, 5e-3), from np_random in that
    # order; the joints whose range ends at 0 (thighs, legs) are clamped into it
    rng = np.random.default_rng(3)
    expected = np.array([0, 1.25, 0, 0, 0, 0, 0, 0, 0]) + rng.uniform(-5e-3, 5e-3, 9)
    for i in (3, 4, 6, 7):
        expected[i] = min(expected[i], 0.0)
    np.testing.assert_allclose(qpos, expected)
    np.testing.assert_allclose(qvel, rng.uniform(-5e-3, 5e-3, 9))


def test_the_observed_velocities_are_clipped_at_10(envs):
    env = envs(RUN)
    env.reset(seed=0)
    qpos, qvel = env.walker.mujoco_state(env._plant_context)
    qvel = np.array([15.0, -0.5, 12.0, -30.0, 0, 0, 0, 0, 9.5])
    env.walker.set_mujoco_state(env._plant_context, qpos, qvel)
    obs = env._observation()
    np.testing.assert_allclose(obs[8:], [10.0, -0.5, 10.0, -10.0, 0, 0, 0, 0, 9.5])
    np.testing.assert_allclose(obs[:8], qpos[1:])


def test_reward_terms_and_health_by_hand():
    below = tasks.step_reward(0.5, 1.0, np.zeros(6), 1.2, 0.0)
    assert below.forward == pytest.approx(0.5) and below.reward == pytest.approx(0.5 + 1.0)  # v + healthy
    above = tasks.step_reward(4.0, 3.0, np.ones(6), 1.2, 0.0)
    assert above.forward == pytest.approx(2.0) and above.ctrl_cost == pytest.approx(6e-3)
    assert above.reward == pytest.approx(2.0 + 1.0 - 6e-3)
    for z, angle, healthy in ((1.25, 0.0, True), (0.8, 0.0, False), (0.81, 0.99, True), (2.0, 0.0, False),
                              (1.2, -1.0, False), (1.2, 1.01, False)):
        terms = tasks.step_reward(0.0, 1.0, np.zeros(6), z, angle)
        assert terms.terminated == (not healthy) and terms.healthy == (1.0 if healthy else 0.0), (z, angle)


def test_flat_step_torques_reward_and_a_fall_that_terminates():
    env = WalkerEnv(tasks.RUN, max_episode_steps=400)  # gym.make would take max_episode_steps itself
    env.reset(seed=0)
    action = np.zeros(6)
    action[2] = -0.5  # foot_joint: gear 100
    env.step(action)
    torque = env.walker.actuation.get_output_port().Eval(env.walker.actuation.GetMyContextFromRoot(env.context))
    np.testing.assert_allclose(torque, [0, 0, -50, 0, 0, 0])
    obs, info = env.reset(seed=0)
    x_previous = info["x_position"]
    for k in range(400):  # no torque: the walker folds up and falls
        obs, reward, terminated, truncated, info = env.step(np.zeros(6))
        assert info["x_velocity"] == pytest.approx((info["x_position"] - x_previous) / tasks.POLICY_PERIOD)
        x_previous = info["x_position"]
        assert (info["z"], info["angle"]) == (obs[0], obs[1])
        healthy = 0.8 < obs[0] < 2.0 and -1.0 < obs[1] < 1.0
        assert reward == pytest.approx(3.0 - abs(info["x_velocity"] - 3.0) + (1.0 if healthy else 0.0))
        assert terminated == (not healthy) and not truncated
        if terminated:
            break
    assert terminated and 0.5 < (k + 1) * tasks.POLICY_PERIOD < 3.0, k  # fell within 0.5-3 s


def test_meta_mode_composes_and_all_walk_weight_replays_the_flat_walk(envs):
    meta = envs(JOG, mode="meta", primitives="placeholder", deterministic=True)
    flat = envs(WALK)
    walk, _ = _placeholders()
    obs_meta, _ = meta.reset(seed=5)
    obs_flat, _ = flat.reset(seed=5)
    for _ in range(10):
        obs_meta, reward, _, _, info_meta = meta.step(np.array([1.0, 0.0]))
        obs_flat, _, _, _, info_flat = flat.step(np.tanh(walk(obs_flat)[0]))
        np.testing.assert_allclose(obs_meta, obs_flat, rtol=1e-9, atol=1e-9)
        # the reward is the jog's, on the action applied
        expected = tasks.step_reward(info_meta["x_velocity"], tasks.JOG_TARGET_VELOCITY, info_meta["action"],
                                     obs_meta[0], obs_meta[1]).reward
        assert reward == pytest.approx(expected)
    check_ablation_rule(envs(JOG, mode="meta", primitives="placeholder", deterministic=True), _placeholders(), "hpc")


@pytest.mark.parametrize("rule", ["mcp", "binary"])
def test_meta_mode_takes_the_ablation_rules(rule, envs):
    check_ablation_rule(envs(JOG, mode="meta", primitives="placeholder", deterministic=True, composition=rule),
                        _placeholders(), rule)


def test_meta_mode_samples_reproducibly(envs):
    check_samples_reproducibly(envs(JOG, mode="meta", primitives="placeholder"), 4)


@pytest.mark.parametrize("env_id, kwargs, match", [
    (WALK, {"mode": "meta", "primitives": "placeholder"}, "compound task"),
    (WALK, {"time_step": 0.003}, "divide"),
    (WALK, {"target_velocity": 0.0}, "positive speed"),
    (RUN, {"render_mode": "rgb"}, "render_mode must be one of"),
    (JOG, {"mode": "meta", "primitives": {"walker_hop": "placeholder"}}, "unknown children"),
])
def test_bad_kwargs_give_one_line_errors(env_id, kwargs, match):
    with pytest.raises(ValueError, match=match) as error:
        gym.make(env_id, **kwargs)
    assert "\n" not in str(error.value)


def test_the_configs_load_and_fit_their_envs():
    expected = {"walker_walk": ("WalkerWalk-v0", "sac"), "walker_run": ("WalkerRun-v0", "sac"),
                "walker_jog": ("WalkerJog-v0", "meta_sac"), "walker_jog_flat": ("WalkerJog-v0", "sac")}
    check_configs_fit(expected)


def test_meta_sac_trains_over_the_placeholder_primitives(tmp_path):
    kwargs = {"mode": "meta", "primitives": "placeholder", "max_episode_steps": 50}
    module, meta = train_meta_sac_smoke(tmp_path, JOG, kwargs, 150, "walker_jog_smoke")
    assert meta["task"] == "walker_jog" and meta["action_names"] == ["walker_walk", "walker_run"]
    assert module.obs_dim == OBSERVATION_DIM


# ---- against MuJoCo's Walker2d-v5 ----------------------------------------------------------------
def test_counts_and_masses_match_mujocos_model(walker, mujoco):
    model, _ = walker
    m = gym.make("Walker2d-v5").unwrapped.model
    assert (m.nbody - 1, m.nu, m.nq, m.nv) == (7, 6, 9, 9)
    np.testing.assert_allclose(m.body_mass[1:], [model.plant.GetBodyByName(b, model.model).default_mass()
                                                 for b in model.mjcf.bodies], rtol=1e-9)
    np.testing.assert_allclose(m.actuator_gear[:, 0], model.torque_gains)


def test_a_held_zero_action_falls_as_in_mujoco(envs, mujoco):
    """From the same state (MuJoCo's set to Drake's clamped reset), zero torque: the torso
    height follows MuJoCo's to 1 cm over the first 0.5 s, while the walker buckles."""
    mj_env = gym.make("Walker2d-v5").unwrapped
    env = envs(RUN)
    for seed in (0, 1):
        obs, _ = env.reset(seed=seed)
        mj_env.reset(seed=seed)
        mj_env.set_state(*env.walker.mujoco_state(env._plant_context))
        z, mj_z = [], []
        for _ in range(62):
            z.append(env.step(np.zeros(6))[0][0])
            mj_z.append(mj_env.step(np.zeros(6))[0][0])
        assert np.max(np.abs(np.array(z) - mj_z)) < 0.01


def test_render_follows_the_walker():
    check_render_follows_the_model(WALK)  # moved by its rootx
