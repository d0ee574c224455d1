"""The Gymnasium envs over the Drake diagram: API, layout, resets, rewards, errors."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import hpc_drake  # noqa: F401  (registers the envs)
from hpc_drake.envs import ENV_IDS
from hpc_drake.robot import scene
from hpc_drake.tasks import grasping, placing, reaching, releasing
from hpc_drake.tasks.base import grasp_ee_position
from hpc_drake.tasks.features import rotation_from_6d

LEVEL1 = ["hpc_drake/Reaching-v0", "hpc_drake/Grasping-v0", "hpc_drake/Releasing-v0"]
COMPOUND = ["hpc_drake/Picking-v0", "hpc_drake/Placing-v0", "hpc_drake/PickAndPlace-v0"]


@pytest.mark.parametrize("env_id", list(ENV_IDS))
def test_check_env_flat(env_id):
    check_env(gym.make(env_id, mode="flat").unwrapped, skip_render_check=True)


@pytest.mark.parametrize("env_id", COMPOUND)
def test_check_env_meta_scripted(env_id):
    check_env(gym.make(env_id, mode="meta", primitives="scripted").unwrapped,
              skip_render_check=True)


@pytest.mark.parametrize("env_id", LEVEL1)
def test_meta_mode_on_a_level_one_task_raises(env_id):
    with pytest.raises(ValueError, match="level-1 skill"):
        gym.make(env_id, mode="meta", primitives="scripted")


def test_unknown_mode_or_composition_raises():
    with pytest.raises(ValueError, match="mode must be one of"):
        gym.make("hpc_drake/Reaching-v0", mode="hierarchical")
    with pytest.raises(ValueError, match="composition must be one of"):
        gym.make("hpc_drake/Picking-v0", mode="meta", primitives="scripted", composition="poe")


def test_observation_layout_matches_the_plant(envs):
    env = envs("hpc_drake/PickAndPlace-v0")
    obs, _ = env.reset(seed=3)
    obs, *_ = env.step(np.zeros(7))
    wc, pc = env.station.workcell, env._plant_context
    s = env.feature_slices
    ee_p, ee_R = wc.ee_pose(pc)
    np.testing.assert_allclose(obs[s["ee_position"]], ee_p, atol=1e-12)
    np.testing.assert_allclose(rotation_from_6d(obs[s["ee_orientation"]]), ee_R, atol=1e-9)
    np.testing.assert_allclose(obs[s["finger_angle"]], [np.mean(wc.finger_angles(pc))], atol=1e-12)
    np.testing.assert_allclose(obs[s["object_position"]], wc.box_pose(pc)[0], atol=1e-12)
    np.testing.assert_allclose(obs[s["destination"]], wc.destination(pc), atol=1e-12)
    assert obs[s["touch"]][0] == float(wc.touch(pc))
    assert list(s) == list(env.spec_task.features)
    assert s["reach_target_orientation"].stop == obs.shape[0] == 1 + 3 + 6 + 1 + 3 + 3 + 3 + 6
    snap = env.snapshot()  # what the task's rewards see: the same plant state
    np.testing.assert_allclose(snap.ee_position, ee_p, atol=1e-12)
    np.testing.assert_allclose(snap.object_position, wc.box_pose(pc)[0], atol=1e-12)
    np.testing.assert_allclose(snap.destination, wc.destination(pc), atol=1e-12)
    assert snap.touch == wc.touch(pc)


def test_reset_is_deterministic(envs):
    env = envs("hpc_drake/Grasping-v0")
    runs = []
    for _ in range(2):
        obs, _ = env.reset(seed=11)
        rng = np.random.default_rng(0)
        trajectory = [obs]
        for _ in range(5):
            trajectory.append(env.step(rng.uniform(-1, 1, 7))[0])
        runs.append(np.array(trajectory))
    np.testing.assert_array_equal(runs[0], runs[1])
    assert not np.array_equal(env.reset(seed=12)[0], runs[0][0])


@pytest.mark.parametrize("env_id", ["hpc_drake/Picking-v0", "hpc_drake/PickAndPlace-v0"])
def test_the_reach_bound_keeps_the_same_starts(envs, env_id, monkeypatch):
    # Picking samples most of its starts out of reach; the bound skips their IK solves and must
    # accept exactly the starts the solves accept (the env's random stream is the same).
    env = envs(env_id)
    with_bound = [env.reset(seed=seed)[0] for seed in range(8)]
    skipped = []
    may_reach = env._reach.may_reach
    monkeypatch.setattr(env._reach, "may_reach",
                        lambda p, R: skipped.append(not may_reach(p, R)) or True)
    without = [env.reset(seed=seed)[0] for seed in range(8)]
    np.testing.assert_array_equal(np.array(with_bound), np.array(without))
    if env_id == "hpc_drake/Picking-v0":
        assert sum(skipped) >= 8  # about half of picking's samples: the bound is doing work


def _starts(env, seeds=range(50)):
    for seed in seeds:
        obs, _ = env.reset(seed=seed)
        yield {name: obs[sl] for name, sl in env.feature_slices.items()}


def test_reset_ranges_reaching(envs):
    for f in _starts(envs("hpc_drake/Reaching-v0")):
        for p in (f["ee_position"], f["reach_target_position"]):
            assert np.all(p >= reaching.WORKSPACE_LOW - 1e-3) and np.all(p <= reaching.WORKSPACE_HIGH + 1e-3)
        assert np.linalg.norm(f["ee_position"] - f["reach_target_position"]) >= reaching.MIN_SEPARATION - 1e-3


def test_reset_ranges_grasping(envs):
    for f in _starts(envs("hpc_drake/Grasping-v0")):
        box = f["object_position"]
        assert scene.BOX_SPAWN_LOW[0] <= box[0] <= scene.BOX_SPAWN_HIGH[0]
        assert scene.BOX_SPAWN_LOW[1] <= box[1] <= scene.BOX_SPAWN_HIGH[1]
        assert abs(box[2] - scene.BOX_REST_Z) < 1e-3
        distance = np.linalg.norm(f["ee_position"] - grasp_ee_position(box))
        assert distance <= grasping.START_RADIUS_HIGH + 1e-3
        assert f["finger_angle"][0] < 0.05 and f["touch"][0] == 0.0


def test_reset_ranges_releasing_and_placing_start_held(envs):
    for f in _starts(envs("hpc_drake/Releasing-v0"), range(20)):
        assert f["touch"][0] == 1.0  # the box is held after settling
        assert np.linalg.norm(f["object_position"] - f["destination"]) <= 0.07
    box_low = np.array(scene.BOX_SPAWN_LOW)
    for f in _starts(envs("hpc_drake/Placing-v0"), range(20)):
        assert f["touch"][0] == 1.0
        d, box = f["destination"], f["object_position"]
        assert np.all(np.abs(d - scene.DESTINATION_CENTER) <= np.array(scene.DESTINATION_HALF_RANGE) + 1e-9)
        # on the way from the box region to the destination, at least a quarter of the way off
        # the destination, at a carrying height (settling moves the box a few mm)
        assert np.linalg.norm(box[:2] - d[:2]) >= (1 - placing.START_MAX_FRACTION) * np.linalg.norm(box_low - d[:2]) - 0.02
        assert box[0] <= scene.BOX_SPAWN_HIGH[0] + 0.02 and d[0] - 0.02 <= box[0]
        lift = box[2] - scene.BOX_REST_Z
        assert placing.START_HEIGHT_LOW - 0.01 <= lift <= placing.START_HEIGHT_HIGH + 0.01


def test_held_offsets_cover_each_tasks_own_range():
    """Releasing samples its wide in-hand offsets; placing the narrower range picks leave."""
    from hpc_drake.tasks import make_task

    for name, module in (("releasing", releasing), ("placing", placing)):
        task, rng = make_task(name), np.random.default_rng(0)
        offsets = np.array([task.sample_start(rng).held_offset for _ in range(300)])
        low, high = np.array(module.HELD_OFFSET_LOW), np.array(module.HELD_OFFSET_HIGH)
        assert np.all(offsets >= low) and np.all(offsets <= high)
        # uniform over the whole box: both ends of the pads' axis are reached
        assert offsets[:, 0].min() < low[0] + 0.003 and offsets[:, 0].max() > high[0] - 0.003
    assert placing.HELD_OFFSET_HIGH[0] < releasing.HELD_OFFSET_HIGH[0]


def test_sparse_reward_is_zero_until_success(envs):
    env = envs("hpc_drake/Placing-v0")
    env.reset(seed=0)
    for _ in range(10):
        obs, reward, terminated, truncated, info = env.step(np.zeros(7))
        assert reward == 0.0 and not info["is_success"]


def test_dropping_the_box_terminates_releasing(envs):
    env = envs("hpc_drake/Releasing-v0")
    env.reset(seed=0)
    # Carry the box away from the destination, then open the hand: it lands misplaced.
    for _ in range(8):
        *_, terminated, _, info = env.step(np.array([-1.0, -1.0, 0.5, 0, 0, 0, 0]))
    for _ in range(40):
        _, reward, terminated, truncated, info = env.step(np.array([0, 0, 0, 0, 0, 0, -1.0]))
        if terminated:
            break
    assert terminated and reward == releasing.Task.failure_penalty
    assert info["failure"] == "misplaced" and not info["is_success"]


@pytest.mark.parametrize("bad", [np.zeros(6), np.array([np.nan] * 7), np.full(7, np.inf)])
def test_bad_flat_actions_raise(envs, bad):
    env = envs("hpc_drake/Grasping-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action must"):
        env.step(bad)


def _steps(env, actions, seed=0):
    env.reset(seed=seed)
    return [env.step(a) for a in actions]


def test_all_zero_weights_are_the_uniform_weights(envs):
    """[0, 0] lies in Box(0, 1): a valid action, meaning no preference (Gymnasium's contract)."""
    env = envs("hpc_drake/Picking-v0", mode="meta", primitives="scripted", deterministic=True)
    zeros = _steps(env, [np.zeros(2, np.float32)] * 3)
    uniform = _steps(env, [np.full(2, 0.5, np.float32)] * 3)
    for (obs_z, reward_z, *_, info_z), (obs_u, reward_u, *_, info_u) in zip(zeros, uniform):
        np.testing.assert_array_equal(obs_z, obs_u)
        assert reward_z == reward_u
        np.testing.assert_array_equal(info_z["weights"], [0.5, 0.5])
        np.testing.assert_array_equal(info_z["action_mean"], info_u["action_mean"])


def test_a_tanh_saturated_agent_action_is_a_valid_meta_action(envs):
    """SAC on a meta env: tanh saturates at -1 in float32, which the affine map sends to 0."""
    from hpc_drake.rl.envutil import ActionMap

    env = envs("hpc_drake/Picking-v0", mode="meta", primitives="scripted")
    corner = np.tanh(np.full(2, -20.0, np.float32))
    action = ActionMap(env.action_space, "primitive")(corner)
    assert env.action_space.contains(action) and not action.any()
    env.reset(seed=1)
    obs, reward, terminated, truncated, info = env.step(action)
    assert np.all(np.isfinite(obs)) and "sim_error" not in info
    np.testing.assert_array_equal(info["weights"], [0.5, 0.5])


def test_out_of_range_actions_are_clipped(envs):
    env = envs("hpc_drake/Reaching-v0")
    env.reset(seed=5)
    a = env.step(np.full(6, 5.0))[0]
    env.reset(seed=5)
    b = env.step(np.ones(6))[0]
    np.testing.assert_array_equal(a, b)


def test_non_finite_state_truncates_with_sim_error(envs):
    env = envs("hpc_drake/Grasping-v0")
    env.reset(seed=0)
    q = env._plant_context.get_mutable_discrete_state_vector()
    values = q.CopyToVector()
    values[0] = np.nan
    q.SetFromVector(values)
    obs, reward, terminated, truncated, info = env.step(np.zeros(7))
    assert truncated and not terminated and "sim_error" in info
    assert np.all(np.isfinite(obs))


def test_meta_info_carries_weights_and_composed_gaussian(envs):
    env = envs("hpc_drake/PickAndPlace-v0", mode="meta", primitives="scripted")
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([0.6, 0.2]))
    np.testing.assert_allclose(info["weights"], [0.75, 0.25])
    assert info["action_mean"].shape == (7,) and np.all(info["action_std"] > 0)
    for child in ("picking", "placing"):
        np.testing.assert_allclose(info[f"{child}_weights"].sum(), 1.0)


def test_meta_info_is_what_the_action_latch_applied(envs, monkeypatch):
    """info's composed Gaussian is the one whose tanh(mean) the station latched at the step's
    tick (deterministic), not a second evaluation of the controller."""
    from hpc_drake.control import action_to_target

    applied = []
    update = action_to_target.ActionLatch._update

    def recorded(self, context, discrete_state):
        applied.append(np.array(self._action_port.Eval(context)))
        return update(self, context, discrete_state)

    monkeypatch.setattr(action_to_target.ActionLatch, "_update", recorded)
    env = envs("hpc_drake/PickAndPlace-v0", mode="meta", primitives="scripted", deterministic=True)
    env.reset(seed=2)
    for weights in ([0.9, 0.1], [0.5, 0.5], [0.1, 0.9], [0.0, 1.0]):
        applied.clear()
        info = env.step(np.array(weights, np.float32))[-1]
        assert len(applied) == 1
        np.testing.assert_allclose(applied[0], np.tanh(info["action_mean"]), rtol=0, atol=1e-12)


def _first_step_info(envs, composition, weights, **kwargs):
    env = envs("hpc_drake/Picking-v0", mode="meta", primitives="scripted", deterministic=True,
               composition=composition, **kwargs)
    env.reset(seed=7)
    return env.step(np.array(weights, np.float32))[-1]


def test_meta_mode_composes_by_the_chosen_rule(envs):
    """At the first tick every rule sees the same primitives' Gaussians: "binary" with one
    primitive dominant returns that primitive's, and "hpc" / "mcp" compose those two by
    compose() with the env's weights."""
    from hpc_drake.composition import compose

    grasping = _first_step_info(envs, "binary", [0.3, 0.7])
    reaching = _first_step_info(envs, "binary", [0.7, 0.3])
    # binary: the gripper dim reaching does not cover gets mean 0, std 1
    assert reaching["action_mean"][6] == 0.0 and reaching["action_std"][6] == 1.0
    means = [reaching["action_mean"][:6], grasping["action_mean"]]
    stds = [reaching["action_std"][:6], grasping["action_std"]]
    weights = np.array([0.7, 0.3], np.float32).astype(float)  # what the env receives
    for rule in ("hpc", "mcp"):
        info = _first_step_info(envs, rule, [0.7, 0.3])
        mean, std = compose(means, stds, weights, [range(6), range(7)], 7, rule)
        np.testing.assert_allclose(info["action_mean"], mean, rtol=1e-12)
        np.testing.assert_allclose(info["action_std"], std, rtol=1e-12)
        np.testing.assert_allclose(info["weights"], [0.7, 0.3], rtol=1e-6)
    hpc, mcp = (_first_step_info(envs, rule, [0.7, 0.3]) for rule in ("hpc", "mcp"))
    assert abs(hpc["action_mean"][6] - mcp["action_mean"][6]) > 1e-3  # the rules differ where coverage does


def test_meta_decision_interval_holds_the_weights_and_sums_the_reward():
    one = gym.make("hpc_drake/Placing-v0", mode="meta", primitives="scripted", deterministic=True).unwrapped
    three = gym.make("hpc_drake/Placing-v0", mode="meta", primitives="scripted", deterministic=True,
                     decision_interval=3).unwrapped
    weights = np.array([0.2, 0.8], np.float32)
    one.reset(seed=4)
    three.reset(seed=4)
    steps = [one.step(weights) for _ in range(3)]
    obs3, reward3, terminated3, truncated3, info3 = three.step(weights)
    np.testing.assert_allclose(obs3, steps[-1][0], atol=1e-12)
    assert reward3 == pytest.approx(sum(step[1] for step in steps))
    # info reports the first policy tick of the env step (what the controller applied then)
    np.testing.assert_array_equal(info3["action_mean"], steps[0][-1]["action_mean"])
    assert three._steps == 3 and (terminated3, truncated3) == steps[-1][2:4]


def test_render_rgb_array_shows_the_box_where_it_is():
    """The image shows the scene (not one flat colour), and the box's red is where the camera
    model projects the box's centre, for boxes at different places."""
    from hpc_drake.envs.camera import project

    env = gym.make("hpc_drake/Grasping-v0", render_mode="rgb_array").unwrapped
    centres = []
    for seed in (0, 5, 9):
        env.reset(seed=seed)
        image = env.render()
        assert image.shape == (240, 320, 3) and image.dtype == np.uint8
        assert len(np.unique(image.reshape(-1, 3), axis=0)) > 100  # table, arm, sky, box, shading
        r, g, b = (image[..., i].astype(int) for i in range(3))
        rows, cols = np.nonzero((r > 60) & (r > 1.5 * g) & (r > 1.5 * b))  # the red box (0.85, 0.2, 0.15)
        box = env.station.workcell.box_pose(env._plant_context)[0]
        column, row = project(box)
        assert len(rows) > 100, f"seed {seed}: the box is not in the image"
        assert abs(cols.mean() - column) < 3 and abs(rows.mean() - row) < 3, (seed, cols.mean(), rows.mean(), column, row)
        centres.append(column)
    assert max(centres) - min(centres) > 10  # the boxes were in different places


def test_a_rendering_env_steps_as_one_that_does_not(envs):
    """The camera is one more system reading the scene; the physics is the same to the bit."""
    rendering, plain = envs("hpc_drake/Grasping-v0", render_mode="rgb_array"), envs("hpc_drake/Grasping-v0")
    rendering.reset(seed=3)
    plain.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(5):
        action = rng.uniform(-1.0, 1.0, 7).astype(np.float32)
        rendering.render()
        np.testing.assert_array_equal(rendering.step(action)[0], plain.step(action)[0])


def _run_scripted(env, act, seeds):
    """Successes of `act(obs) -> action` over one episode per seed."""
    successes = 0
    for seed in seeds:
        obs, _ = env.reset(seed=seed)
        terminated = truncated = False
        while not (terminated or truncated):
            obs, _, terminated, truncated, info = env.step(act(obs))
        successes += info["is_success"]
    return successes


@pytest.mark.parametrize("task", ["reaching", "grasping", "releasing"])
def test_scripted_primitives_solve_their_own_tasks(envs, task):
    from hpc_drake.envs import TASK_ENV_IDS
    from hpc_drake.systems.scripted import scripted_primitive

    policy = scripted_primitive(task)
    successes = _run_scripted(envs(TASK_ENV_IDS[task]), lambda obs: np.tanh(policy(obs)[0]),
                              range(100, 110))
    assert successes >= 8, f"scripted {task}: {successes}/10"


@pytest.mark.parametrize("task", ["picking", "placing"])
def test_scripted_composition_solves_level_two_in_meta_mode(envs, task):
    """Hand-set weights (the scripted meta-policy's rule) over scripted primitives."""
    from hpc_drake.envs import TASK_ENV_IDS
    from hpc_drake.systems.scripted import scripted_meta_policy

    meta = scripted_meta_policy(task)
    env = envs(TASK_ENV_IDS[task], mode="meta", primitives="scripted", deterministic=True)
    successes = _run_scripted(env, lambda obs: np.asarray(meta(obs)), range(100, 110))
    assert successes >= 8, f"scripted {task} composition: {successes}/10"


def _listening_addresses(port: int) -> set[str]:
    """The local addresses (hex, as in /proc/net/tcp*) on which this process listens on `port`."""
    import os

    inodes = {os.readlink(f"/proc/self/fd/{fd}")[8:-1] for fd in os.listdir("/proc/self/fd")
              if os.path.exists(f"/proc/self/fd/{fd}") and os.readlink(f"/proc/self/fd/{fd}").startswith("socket:[")}
    addresses = set()
    for table in ("tcp", "tcp6"):
        for line in open(f"/proc/net/{table}").read().splitlines()[1:]:
            fields = line.split()
            address, state, inode = fields[1], fields[3], fields[9]
            if state == "0A" and inode in inodes and int(address.split(":")[1], 16) == port:  # 0A: LISTEN
                addresses.add(address.split(":")[0])
    return addresses


def test_meshcat_listens_on_loopback_only():
    env = gym.make("hpc_drake/Releasing-v0", meshcat=True).unwrapped
    assert _listening_addresses(env.meshcat.port()) == {"0100007F"}  # 127.0.0.1, nothing else
    env.close()


def test_meshcat_recording_writes_a_replay(tmp_path):
    env = gym.make("hpc_drake/Releasing-v0", meshcat=True).unwrapped
    env.start_recording()
    env.reset(seed=0)
    for _ in range(3):
        env.step(np.zeros(7))
    path = env.save_recording(tmp_path / "replay.html")
    assert path.stat().st_size > 10_000 and "<html" in path.read_text()[:2000].lower()
    with pytest.raises(ValueError, match="meshcat=True"):
        gym.make("hpc_drake/Releasing-v0").unwrapped.start_recording()


def test_async_vector_env():
    envs = gym.vector.AsyncVectorEnv([lambda: gym.make("hpc_drake/Reaching-v0")] * 2)
    try:
        obs, _ = envs.reset(seed=[0, 1])
        assert obs.shape == (2, 18) and not np.array_equal(obs[0], obs[1])
        obs, rewards, terminated, truncated, infos = envs.step(np.zeros((2, 6)))
        assert obs.shape == (2, 18) and rewards.shape == (2,)
    finally:
        envs.close()


ASYNC_META_SCRIPT = """
import gymnasium as gym, numpy as np, hpc_drake
envs = gym.vector.AsyncVectorEnv([lambda: gym.make("hpc_drake/Picking-v0", mode="meta")] * 2)
try:
    obs, _ = envs.reset(seed=[0, 1])
    obs, rewards, *_ , infos = envs.step(np.full((2, 2), 0.5, np.float32))
    assert obs.shape == (2, 23) and np.isfinite(obs).all(), obs.shape
    np.testing.assert_allclose(infos["weights"], 0.5)
finally:
    envs.close()
print("ok")
"""


def test_async_vector_env_in_meta_mode_with_the_shipped_policies_does_not_hang():
    """Default start method (fork on Linux) after the parent built an env with torch policies:
    the workers' torch used to wait forever for the parent's OpenMP threads."""
    import os
    import signal
    import subprocess
    import sys

    process = subprocess.Popen([sys.executable, "-c", ASYNC_META_SCRIPT], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        out, err = process.communicate(timeout=300)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)  # the workers too
        process.communicate()
        pytest.fail("AsyncVectorEnv over Picking-v0 (meta) hung")
    assert process.returncode == 0 and out.strip() == "ok", err[-2000:]


def test_decision_interval_holds_the_action_and_sums_the_reward():
    one = gym.make("hpc_drake/Grasping-v0").unwrapped
    three = gym.make("hpc_drake/Grasping-v0", decision_interval=3).unwrapped
    one.reset(seed=4)
    three.reset(seed=4)
    action = np.array([0.3, -0.2, -0.5, 0.0, 0.1, 0.0, 0.5])
    total = sum(one.step(action)[1] for _ in range(3))
    obs3, reward3, *_ = three.step(action)
    np.testing.assert_allclose(obs3, one._observation(), atol=1e-12)
    assert reward3 == pytest.approx(total)
    with pytest.raises(ValueError, match="decision_interval"):
        gym.make("hpc_drake/Grasping-v0", decision_interval=0)


def test_every_step_latches_its_action_once_at_its_start(monkeypatch):
    """Policy ticks at k x 50 ms exactly: adding 50 ms to the clock drifted in floating point,
    and 120 of 400 steps then had their tick at their end (the action a step late)."""
    from hpc_drake.control import action_to_target

    ticks = []
    update = action_to_target.ActionLatch._update

    def recorded(self, context, discrete_state):
        ticks.append(context.get_time())
        return update(self, context, discrete_state)

    monkeypatch.setattr(action_to_target.ActionLatch, "_update", recorded)
    env = gym.make("hpc_drake/Releasing-v0").unwrapped  # held starts settle for 2 ticks first
    env.reset(seed=0)
    for _ in range(300):
        start = env.context.get_time()
        ticks.clear()
        *_, terminated, truncated, _ = env.step(np.zeros(7))
        assert ticks == [start], (start, ticks)
        if terminated or truncated:
            env.reset()


def _resident_mb() -> float:
    import os

    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 1e6


def test_make_and_close_in_a_loop_does_not_grow_the_process():
    """Each make + close kept its 2-3 MB Diagram alive (pydrake does not free Diagrams with
    Python systems); closed envs' Diagrams are reused now."""
    def make_and_close(env_id, **kwargs):
        env = gym.make(env_id, **kwargs)
        env.reset(seed=0)
        env.step(env.action_space.sample())
        env.close()

    cases = [("hpc_drake/Reaching-v0", {}), ("hpc_drake/Picking-v0", {"mode": "meta", "primitives": "scripted"})]
    for env_id, kwargs in cases:  # warm-up: the first build of each, caches, allocator arenas
        make_and_close(env_id, **kwargs)
    start = _resident_mb()
    for _ in range(6):
        for env_id, kwargs in cases:
            make_and_close(env_id, **kwargs)
    assert _resident_mb() - start < 6.0  # was about 2.2 MB per flat env, 30 MB here


def test_two_open_envs_have_their_own_diagrams_and_a_closed_ones_is_reused():
    first = gym.make("hpc_drake/Placing-v0", mode="meta", primitives="scripted", reward_shaping=True)
    second = gym.make("hpc_drake/Placing-v0", mode="meta", primitives="scripted", reward_shaping=True)
    assert first.unwrapped.diagram is not second.unwrapped.diagram
    diagram = first.unwrapped.diagram
    first.close()
    first.close()  # closing twice is harmless
    third = gym.make("hpc_drake/Placing-v0", mode="meta", primitives="scripted", reward_shaping=True)
    assert third.unwrapped.diagram is diagram
    other = gym.make("hpc_drake/Placing-v0", mode="meta", primitives="scripted", reward_shaping=True,
                     composition="mcp")
    assert other.unwrapped.diagram is not diagram  # another build key
    for env in (second, third, other):
        env.close()


def test_a_reused_diagram_replays_a_fresh_envs_episode():
    """Sampled composition (the controller's noise seed), a held start (placing): the episode
    after reuse equals the one in the freshly built env."""
    def episode():
        env = gym.make("hpc_drake/Placing-v0", mode="meta", primitives="scripted", decision_interval=2,
                       controller_period=0.005)  # a build key no other test uses: the first build is fresh
        obs, _ = env.reset(seed=3)
        trajectory = [obs]
        for weights in np.linspace([1.0, 0.0], [0.0, 1.0], 8, dtype=np.float32):
            obs, reward, terminated, truncated, info = env.step(weights)
            trajectory += [obs, [reward], info["action_mean"]]
            if terminated or truncated:
                break
        diagram = env.unwrapped.diagram
        env.close()
        return np.concatenate(trajectory), diagram

    fresh, diagram = episode()
    reused, reused_diagram = episode()
    assert reused_diagram is diagram
    np.testing.assert_array_equal(reused, fresh)
