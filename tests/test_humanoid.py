"""The humanoid of Gymnasium's humanoid.xml in Drake, and its walk / run / jog envs.

Checks against the file itself (mass from its geoms, its bodies, motors, joint anchors,
MuJoCo's collision rule), that it stays on the ground, and, where `mujoco` is installed,
against MuJoCo's own model and Humanoid-v5 env (skipped otherwise: the project does not
depend on mujoco).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

import hpc_drake  # noqa: F401  (registers the envs)
from locomotion_checks import (check_ablation_rule, check_configs_fit, check_env_unbounded,
                               check_render_follows_the_model, check_samples_reproducibly, train_meta_sac_smoke)
from hpc_drake.checkpoints import CheckpointError
from hpc_drake.composition import compose
from hpc_drake.humanoid import tasks
from hpc_drake.humanoid.mjcf import humanoid_xml_path
from hpc_drake.humanoid.model import add_humanoid, initial_positions, joint_anchors_in_world, lowest_point
from hpc_drake.humanoid.observation import (INCLUDE_FLAGS, OBSERVATION_DIM, STATE_DIM, drake_to_mujoco,
                                            mujoco_to_drake, observation_slices)
from hpc_drake.humanoid.primitives import PlaceholderGaussian
from hpc_drake.humanoid.registration import HUMANOID_ENV_IDS

JOG = "hpc_drake/HumanoidJog-v0"
WALK = "hpc_drake/HumanoidWalk-v0"


@pytest.fixture(scope="module")
def humanoid():
    builder = DiagramBuilder()
    model = add_humanoid(builder)
    diagram = builder.Build()
    return model, diagram


# ---- the model against the file ----------------------------------------------------------------
def test_the_model_is_gymnasiums_own_file():
    path = humanoid_xml_path()
    assert path.is_file() and path.parts[-4:] == ("envs", "mujoco", "assets", "humanoid.xml")
    assert "gymnasium" in path.parts


def test_mass_bodies_and_actuators_match_the_file(humanoid):
    model, diagram = humanoid
    plant, mjcf = model.plant, model.mjcf
    context = plant.CreateDefaultContext()
    # the file's mass: density 1000 x the volume of every geom (inertiafromgeom)
    assert mjcf.total_mass == pytest.approx(42.116, abs=1e-3)
    assert plant.CalcTotalMass(context) == pytest.approx(mjcf.total_mass, rel=1e-12)
    massive = [plant.get_body(i).name() for i in plant.GetBodyIndices(model.model) if plant.get_body(i).default_mass() > 0]
    assert sorted(massive) == sorted(mjcf.bodies) and len(massive) == 13
    assert model.actuator_names == [m.name for m in mjcf.motors] and plant.num_actuators() == 17
    gears = np.array([m.gear for m in mjcf.motors])
    np.testing.assert_allclose(model.torque_gains, 0.4 * gears)
    armature = {j.name: j.armature for j in mjcf.joints}
    for motor, index in zip(mjcf.motors, plant.GetJointActuatorIndices(model.model)):
        actuator = plant.get_joint_actuator(index)
        assert actuator.joint().name() == motor.joint
        assert actuator.effort_limit() == pytest.approx(0.4 * motor.gear)
        assert actuator.default_reflected_inertia() == pytest.approx(armature[motor.joint])
    assert (plant.num_positions(), plant.num_velocities()) == (24, 23)
    springs = {j.name: j.stiffness for j in mjcf.joints if j.stiffness > 0}
    assert plant.num_force_elements() == 1 + len(springs) == 15  # gravity + the joint springs


def test_joint_anchors_and_axes_are_the_files(humanoid):
    """Drake's MJCF parser puts all but the last joint of a multi-joint body in the parent's
    frame; add_humanoid rebuilds them where MuJoCo has them."""
    model, _ = humanoid
    plant = model.plant
    context = plant.CreateDefaultContext()
    for name, (anchor, axis) in joint_anchors_in_world(model.mjcf).items():
        joint = plant.GetJointByName(name, model.model)
        for frame in (joint.frame_on_parent(), joint.frame_on_child()):
            X = frame.CalcPoseInWorld(context)
            np.testing.assert_allclose(X.translation(), anchor, atol=1e-12, err_msg=name)
            np.testing.assert_allclose(X.rotation().matrix() @ joint.revolute_axis(), axis, atol=1e-12, err_msg=name)


def test_collisions_follow_mujocos_rule_and_nothing_overlaps_at_the_start(humanoid):
    """MuJoCo collides geoms of different bodies that are not parent and child."""
    model, diagram = humanoid
    mjcf = model.mjcf
    geoms = [g for g in mjcf.geoms]
    expected = 0
    for a in range(len(geoms)):
        for b in range(a + 1, len(geoms)):
            ba, bb = geoms[a].body, geoms[b].body
            related = mjcf.body_parent.get(ba) == bb != "world" or mjcf.body_parent.get(bb) == ba != "world"
            expected += ba != bb and not related
    context = diagram.CreateDefaultContext()
    model.plant.SetPositions(model.plant.GetMyMutableContextFromRoot(context), initial_positions(model))
    query = model.scene_graph.get_query_output_port().Eval(model.scene_graph.GetMyContextFromRoot(context))
    assert len(query.inspector().GetCollisionCandidates()) == expected == 128
    assert query.ComputePointPairPenetration() == []


def test_it_stays_on_the_ground_with_zero_torque(humanoid):
    """From the reset pose the zero-torque humanoid lands on its feet and folds onto the floor,
    never through it."""
    model, diagram = humanoid
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    plant_context = model.plant.GetMyMutableContextFromRoot(context)
    model.plant.SetPositions(plant_context, initial_positions(model))
    model.actuation.get_input_port().FixValue(model.actuation.GetMyContextFromRoot(context), np.zeros(17))
    simulator.Initialize()
    lowest, torso = [], []
    for k in range(1, 101):  # 1.5 s in 15 ms steps
        simulator.AdvanceTo(k * tasks.POLICY_PERIOD)
        lowest.append(lowest_point(model, context))
        torso.append(model.plant.GetPositions(plant_context)[6])
    assert min(lowest) > -0.015  # the deepest penetration of any geometry into the floor
    assert 1.27 < torso[19] < 1.30  # 0.3 s: standing on its feet (MuJoCo: 1.278)
    assert 0.06 < torso[-1] < 0.1  # resting on the floor (the torso capsule's radius is 0.07)


def test_standing_height_matches_mujocos_env(mujoco):
    """Torso height at reset and 0.3 s later with zero action (on its feet), against Humanoid-v5."""
    mj_env = gym.make("Humanoid-v5").unwrapped
    env = gym.make(WALK).unwrapped
    for seed in (0, 1):
        obs, _ = env.reset(seed=seed)
        mj_obs, _ = mj_env.reset(seed=seed)
        assert obs[0] == pytest.approx(mj_obs[0], abs=1e-12)  # same noise draws, same init height
        for _ in range(20):
            obs, *_ = env.step(np.zeros(17))
            mj_obs, *_ = mj_env.step(np.zeros(17))
        assert obs[0] == pytest.approx(mj_obs[0], abs=0.01)


def test_counts_and_mass_match_mujocos_model(humanoid, mujoco):
    model, _ = humanoid
    m = gym.make("Humanoid-v5").unwrapped.model
    assert m.body_mass.sum() == pytest.approx(model.mjcf.total_mass, rel=1e-12)
    assert (m.nbody - 1, m.nu, m.nq, m.nv) == (len(model.mjcf.bodies), 17, 24, 23)
    np.testing.assert_allclose(m.actuator_gear[:, 0], [mm.gear for mm in model.mjcf.motors])


# ---- the envs --------------------------------------------------------------------------------------
@pytest.mark.parametrize("env_id", list(HUMANOID_ENV_IDS))
def test_check_env_flat(env_id, envs):
    check_env_unbounded(envs(env_id))


def test_check_env_meta_jog(envs):
    check_env_unbounded(envs(JOG, mode="meta", primitives="placeholder"))


def test_spaces_targets_and_observation_layout(envs):
    for env_id, task in HUMANOID_ENV_IDS.items():
        env = envs(env_id)
        assert env.observation_space.shape == (OBSERVATION_DIM,) == (348,)  # Humanoid-v5's default
        assert env.action_space.shape == (17,) and env.action_space.high.max() == 1.0
        assert env.task_spec.target_velocity == tasks.TARGET_VELOCITIES[task]
    assert tasks.WALK_TARGET_VELOCITY < tasks.JOG_TARGET_VELOCITY < tasks.RUN_TARGET_VELOCITY
    env = envs(WALK)
    obs, _ = env.reset(seed=4)
    state = env.humanoid.plant.GetPositionsAndVelocities(env._plant_context)
    qpos, qvel = drake_to_mujoco(state)
    np.testing.assert_allclose(obs[:STATE_DIM], np.concatenate([qpos[2:], qvel]))
    q, v = mujoco_to_drake(qpos, qvel)
    np.testing.assert_allclose(np.concatenate([q, v]), state, atol=1e-12)
    assert obs[0] == pytest.approx(1.4, abs=0.011)  # the file's height, Humanoid-v5's noise


OFF = {flag: False for flag in INCLUDE_FLAGS}


def test_observation_flags_switch_humanoid_v5s_blocks(envs):
    sizes = {"cinert": 130, "cvel": 78, "qfrc_actuator": 17, "cfrc_ext": 78}
    assert envs(WALK, **OFF).observation_space.shape == (STATE_DIM,) == (45,)
    for block, size in sizes.items():
        env = envs(WALK, **{**OFF, f"include_{block}_in_observation": True})
        assert env.observation_space.shape == (45 + size,)
        assert env.observation_slices[block] == slice(45, 45 + size)
        obs, _ = env.reset(seed=2)
        assert obs.shape == (45 + size,)
    env = envs(WALK)
    assert [name for name in env.observation_slices][-4:] == list(sizes)  # Humanoid-v5's order
    assert env.observation_slices["cfrc_ext"].stop == 348


def test_cinert_and_cvel_are_mujocos_at_the_same_state(envs, mujoco):
    """Humanoid-v5's cinert and cvel after mj_forward at a random state, against this env's at
    that state: the same bodies, inertias, centre of mass and velocities."""
    mj_env = gym.make("Humanoid-v5").unwrapped
    env = envs(WALK)
    env.reset(seed=0)
    mj_env.reset(seed=0)
    rng = np.random.default_rng(3)
    qpos = mj_env.init_qpos + rng.uniform(-0.3, 0.3, 24)
    qpos[3:7] /= np.linalg.norm(qpos[3:7])
    qvel = rng.normal(0.0, 1.0, 23)
    mj_env.set_state(qpos, qvel)  # runs mj_forward
    q, v = mujoco_to_drake(qpos, qvel)
    env.humanoid.plant.SetPositions(env._plant_context, q)
    env.humanoid.plant.SetVelocities(env._plant_context, v)
    obs, s = env._observation(), env.observation_slices
    np.testing.assert_allclose(obs[s["cinert"]], mj_env.data.cinert[1:].ravel(), atol=1e-10)
    np.testing.assert_allclose(obs[s["cvel"]], mj_env.data.cvel[1:].ravel(), atol=1e-10)


def test_actuator_torques_in_joint_order_and_zero_forces_at_reset(envs, mujoco):
    env = envs(WALK)
    obs, _ = env.reset(seed=1)
    s = env.observation_slices
    assert not obs[s["qfrc_actuator"]].any() and not obs[s["cfrc_ext"]].any()  # MuJoCo's after a reset
    action = np.linspace(-1.0, 1.0, 17)
    obs, *_ = env.step(action)
    mj_env = gym.make("Humanoid-v5").unwrapped
    mj_env.reset(seed=1)
    mj_env.data.ctrl[:] = 0.4 * action
    mujoco.mj_forward(mj_env.model, mj_env.data)
    # gear x 0.4 x action per motor, in the file's joint order (abdomen_z before abdomen_y;
    # the motors list abdomen_y first)
    np.testing.assert_allclose(obs[s["qfrc_actuator"]], mj_env.data.qfrc_actuator[6:], atol=1e-12)
    torques = obs[s["qfrc_actuator"]]
    assert (torques[0], torques[1]) == pytest.approx((100 * 0.4 * action[1], 100 * 0.4 * action[0]))  # gear 100


def test_contact_wrenches_hold_the_resting_body_up(envs):
    """Fallen and at rest on the floor (6 s of zero torque), the contact wrenches on the 13
    bodies balance gravity: their forces sum to (0, 0, m g) and their torques about the centre
    of mass to zero; cinert's m d sum to zero (d is taken from the centre of mass)."""
    env = envs(WALK)
    env.reset(seed=0)
    for _ in range(400):
        obs, *_ = env.step(np.zeros(17))
    s = env.observation_slices
    wrenches = obs[s["cfrc_ext"]].reshape(13, 6)
    weight = env.humanoid.mjcf.total_mass * 9.81
    np.testing.assert_allclose(wrenches[:, 3:].sum(axis=0), [0.0, 0.0, weight], atol=1e-3 * weight)
    np.testing.assert_allclose(wrenches[:, :3].sum(axis=0), 0.0, atol=0.01)
    assert np.count_nonzero(np.abs(wrenches).sum(axis=1)) >= 2  # resting on more than one body
    cinert = obs[s["cinert"]].reshape(13, 10)
    assert cinert[:, 9].sum() == pytest.approx(env.humanoid.mjcf.total_mass)
    np.testing.assert_allclose(cinert[:, 6:9].sum(axis=0), 0.0, atol=1e-12)


def test_reward_terms_by_hand():
    target = 2.0
    below = tasks.step_reward(1.5, target, np.zeros(17), 1.3)
    assert below.forward == pytest.approx(1.25 * 1.5)  # Humanoid-v5's forward reward below the target
    above = tasks.step_reward(2.5, target, np.zeros(17), 1.3)
    assert above.forward == pytest.approx(below.forward)  # symmetric about the target
    best = tasks.step_reward(target, target, np.ones(17), 1.3)
    assert best.reward == pytest.approx(1.25 * target + 5.0 - 0.1 * 17 * 0.4**2)
    fallen = tasks.step_reward(target, target, np.zeros(17), 0.9)
    assert fallen.terminated and fallen.healthy == 0.0


def test_flat_step_torques_reward_and_termination(envs):
    env = envs(WALK)
    env.reset(seed=0)
    action = np.zeros(17)
    action[5] = 1.0  # right_hip_y: gear 300 x ctrlrange 0.4
    env.step(action)
    torque = env.humanoid.actuation.get_output_port().Eval(env.humanoid.actuation.GetMyContextFromRoot(env.context))
    assert torque[5] == pytest.approx(120.0) and np.count_nonzero(torque) == 1
    env.reset(seed=0)
    x_previous = env.humanoid.plant.CalcCenterOfMassPositionInWorld(env._plant_context, [env.humanoid.model])[0]
    for k in range(200):
        obs, reward, terminated, truncated, info = env.step(np.zeros(17))
        assert reward == pytest.approx(info["reward_forward"] + info["reward_survive"] + info["reward_ctrl"])
        assert info["x_velocity"] == pytest.approx((info["x_position"] - x_previous) / tasks.POLICY_PERIOD)
        x_previous = info["x_position"]
        if terminated:
            break
    # with zero torque it folds: unhealthy (torso below 1 m) after about 0.6 s, as in Humanoid-v5
    assert terminated and not truncated and obs[0] <= 1.0 and 30 <= k <= 50
    assert info["reward_survive"] == 0.0


def test_meta_mode_composes_the_primitives_with_equation_2(envs):
    env = envs(JOG, mode="meta", primitives="placeholder", deterministic=True)
    walk, run = PlaceholderGaussian(1), PlaceholderGaussian(2)
    obs, _ = env.reset(seed=1)
    for weights in ([0.3, 0.9], [1.0, 0.0], [0.5, 0.5], [0.0, 0.0]):
        w = np.asarray(weights)
        next_obs, _, _, _, info = env.step(w)
        np.testing.assert_allclose(info["weights"], w / w.sum() if w.sum() else [0.5, 0.5])  # zeros: uniform
        (m1, s1), (m2, s2) = walk(obs), run(obs)
        mean, std = compose([m1, m2], [s1, s2], info["weights"], [list(range(17))] * 2, 17, rule="hpc")
        np.testing.assert_allclose(info["action_mean"], mean, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(info["action_std"], std, rtol=1e-10)
        np.testing.assert_allclose(info["action"], np.tanh(mean), rtol=1e-10, atol=1e-12)
        if weights == [1.0, 0.0]:  # all weight on walking: walking's own Gaussian
            np.testing.assert_allclose(info["action_mean"], m1, rtol=1e-10, atol=1e-12)
            np.testing.assert_allclose(info["action_std"], s1, rtol=1e-10)
        obs = next_obs


@pytest.mark.parametrize("rule", ["mcp", "binary"])
def test_meta_mode_takes_the_ablation_rules(rule, envs):
    check_ablation_rule(envs(JOG, mode="meta", primitives="placeholder", deterministic=True, composition=rule),
                        [PlaceholderGaussian(1), PlaceholderGaussian(2)], rule)


def test_meta_mode_samples_once_per_step_reproducibly(envs):
    """The sampled action is tanh(mean + std x the squash's draw for this step), from the
    step's first plant step on, and the same seed gives the same episode."""
    check_samples_reproducibly(envs(JOG, mode="meta", primitives="placeholder"), 5)


def test_errors_name_the_problem():
    with pytest.raises(ValueError, match="compound task"):
        gym.make(WALK, mode="meta", primitives="placeholder")
    with pytest.raises(ValueError, match="mode must be one of"):
        gym.make(WALK, mode="hierarchical")
    with pytest.raises(ValueError, match="divide"):
        gym.make(WALK, time_step=0.004)
    with pytest.raises(CheckpointError, match="placeholder"):
        gym.make(JOG, mode="meta")  # no trained primitives shipped yet
    with pytest.raises(ValueError, match="include_cvel_in_observation must be True or False"):
        gym.make(WALK, include_cvel_in_observation="no")
    with pytest.raises(ValueError, match=r"unknown observation blocks \['qacc'\]"):
        observation_slices(("cinert", "qacc"))


@pytest.mark.parametrize("bad", [0, -5, 2.0, True])
def test_bad_episode_length_gives_a_one_line_error(bad):
    from hpc_drake.humanoid.env import HumanoidEnv  # gym.make takes max_episode_steps for its own wrapper
    with pytest.raises(ValueError, match="max_episode_steps must be a positive integer") as error:
        HumanoidEnv(tasks.WALK, max_episode_steps=bad)
    assert "\n" not in str(error.value)


def test_the_tracking_camera_looks_at_its_point_from_the_left():
    """Eye 3 m to the left (-y) at 1.6 m, looking at (x, y, 0.8): the camera's +z (its view
    axis) is (0, 3, -0.8) normalised, its +x (image right) world +x, its +y (image down) below."""
    from hpc_drake.humanoid.camera import TrackingCamera

    pose = TrackingCamera(distance=3.0, eye_height=1.6, target_height=0.8).pose((2.0, 1.0))
    np.testing.assert_allclose(pose.translation(), [2.0, -2.0, 1.6])
    R = pose.rotation().matrix()
    np.testing.assert_allclose(R[:, 2], np.array([0.0, 3.0, -0.8]) / np.hypot(3.0, 0.8), atol=1e-12)
    np.testing.assert_allclose(R[:, 0], [1.0, 0.0, 0.0], atol=1e-12)
    assert R[2, 1] < 0  # image down is world down


def test_render_follows_the_humanoid():
    def move_forward(env, dx):
        plant, torso = env.humanoid.plant, env.humanoid.torso  # the floating base
        pose = plant.GetFreeBodyPose(env._plant_context, torso)
        plant.SetFreeBodyPose(env._plant_context, torso, RigidTransform(pose.rotation(), pose.translation() + [dx, 0, 0]))

    check_render_follows_the_model(WALK, move_forward)


def test_shipped_configs_fit_their_envs():
    expected = {"humanoid_walk": ("HumanoidWalk-v0", "sac"), "humanoid_run": ("HumanoidRun-v0", "sac"),
                "humanoid_jog": ("HumanoidJog-v0", "meta_sac"), "humanoid_jog_flat": ("HumanoidJog-v0", "sac")}
    check_configs_fit(expected)


def test_meta_sac_trains_over_the_placeholder_primitives(tmp_path):
    """A 200-step smoke run of the trainer's meta-SAC on the jog env in meta mode."""
    kwargs = {"mode": "meta", "primitives": "placeholder"}
    module, meta = train_meta_sac_smoke(tmp_path, JOG, kwargs, 200, "humanoid_jog_smoke")
    assert meta["task"] == "humanoid_jog" and meta["action_names"] == ["humanoid_walk", "humanoid_run"]
    assert module.obs_dim == OBSERVATION_DIM


def test_the_jog_env_diagram_shows_the_observation_wiring():
    """`hpc-drake diagram humanoid_jog_env`: the plant's body poses, velocities, contact results
    and net actuation feed the observation; the jog controller drives the torque gain."""
    from hpc_drake import diagrams

    diagrams._load_plugins()
    assert diagrams.MAX_DEPTHS["humanoid_jog_env"] == 1 and "humanoid_jog_controller" in diagrams.DIAGRAMS
    diagram = diagrams.DIAGRAMS["humanoid_jog_env"]()
    observation = diagram.GetSubsystemByName("humanoid_observation")
    inputs = [observation.get_input_port(i).get_name() for i in range(observation.num_input_ports())]
    assert inputs == ["plant_state", "body_poses", "body_spatial_velocities", "contact_results", "net_actuation"]
    dot = diagrams.stable_dot(diagram.GetGraphvizString(max_depth=1))
    assert "humanoid_jog_controller" in dot and "action_to_torque" in dot

