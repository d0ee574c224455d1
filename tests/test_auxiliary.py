"""The trainable auxiliary primitive (hpc_drake/rl/composed_sac.py): eq. (2) with it, what the
updates train and what they leave alone, its checkpoint, its controller Diagram, resume, config
errors, and the picking_yawed variant it is for."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch

from hpc_drake.checkpoints import (AUXILIARY_FORMAT_VERSION, FORMAT_VERSION, CheckpointError, load_policy,
                                   save_policy)
from hpc_drake.hierarchy import tree_from_sources
from hpc_drake.rl.composed_sac import ComposedActor, ComposedSAC, ComposedSACConfig
from hpc_drake.rl.networks import GaussianActor
from hpc_drake.robot import scene
from hpc_drake.systems import build_compound_controller
from hpc_drake.systems.blocks import latch_inputs
from hpc_drake.tasks import make_task
from hpc_drake.tasks.base import R_DOWN
from hpc_drake.tasks.features import Snapshot, box_yaw_in_hand
from hpc_drake.tasks.spec import get_task

TASK = "picking_yawed"
SPEC = get_task(TASK)


def _random_primitive(task: str, seed: int, hidden=(16,)) -> GaussianActor:
    torch.manual_seed(seed)
    spec = get_task(task)
    module = GaussianActor(spec.observation_dim, spec.action_dim, hidden)
    with torch.no_grad():
        module.body[-1].bias[spec.action_dim:] = -1.0  # stds about 0.37, as trained ones
    return module


@pytest.fixture
def primitive_dirs(tmp_path):
    """Small random reaching and grasping checkpoints (fast to load and to run)."""
    dirs = {}
    for i, child in enumerate(SPEC.children):
        module = _random_primitive(child, seed=10 + i)
        spec = get_task(child)
        dirs[child] = str(save_policy(tmp_path / child, module, kind="primitive", task=child,
                                      feature_names=spec.features, action_names=spec.action_names,
                                      hidden_sizes=[16], training_steps=0, seed=0))
    return dirs


def _observations(n: int, seed: int = 0) -> np.ndarray:
    """Plausible picking_yawed observations: the hand above the box, orientations valid."""
    rng = np.random.default_rng(seed)
    obs = np.zeros((n, SPEC.observation_dim), np.float32)
    sl = SPEC.feature_slices
    for k in range(n):
        obs[k, sl["ee_position"]] = [0.55 + 0.1 * rng.random(), 0.1 * rng.normal(), 0.2 + 0.1 * rng.random()]
        obs[k, sl["ee_orientation"]] = [1, 0, 0, 0, -1, 0]
        obs[k, sl["object_position"]] = [0.65, 0.05 * rng.normal(), scene.BOX_REST_Z]
        d = rng.uniform(-math.pi / 4, math.pi / 4)
        obs[k, sl["object_yaw_in_hand"]] = [math.cos(4 * d), math.sin(4 * d)]
        obs[k, sl["reach_target_position"]] = obs[k, sl["object_position"]] + [0, 0, 0.2]
        obs[k, sl["reach_target_orientation"]] = [1, 0, 0, 0, -1, 0]
    return obs


def _agent(primitive_dirs, **config) -> ComposedSAC:
    torch.manual_seed(0)
    return ComposedSAC(TASK, ComposedSACConfig(hidden_sizes=[32, 32], batch_size=16, primitives=primitive_dirs,
                                               **config))


def _batch(n: int = 16, seed: int = 1) -> dict:
    rng = np.random.default_rng(seed)
    obs = _observations(n, seed)
    return {"obs": obs, "action": np.tanh(rng.normal(size=(n, 7))).astype(np.float32),
            "reward": rng.normal(size=n).astype(np.float32), "next_obs": _observations(n, seed + 1),
            "done": np.zeros(n, np.float32), "discount": np.full(n, 0.97, np.float32)}


def _strong_auxiliary(actor: ComposedActor, seed: int = 3) -> None:
    """Give the auxiliary a clear effect: a non-zero mean, a small std, a large weight."""
    torch.manual_seed(seed)
    with torch.no_grad():
        last = actor.auxiliary.body[-1]
        last.weight.normal_(0.0, 0.3)
        last.bias[:7] = torch.linspace(-0.8, 0.8, 7)
        last.bias[7:] = -1.5
        actor.weights.body[-1].bias[-1] = 1.5


# -- eq. (2) with the auxiliary ----------------------------------------------------------------
def test_the_composed_gaussian_with_an_auxiliary_is_equation_2_by_hand(primitive_dirs):
    agent = _agent(primitive_dirs)
    actor = agent.actor
    _strong_auxiliary(actor)
    obs = torch.as_tensor(_observations(5))
    mean, log_std = actor(obs)
    with torch.no_grad():
        w = actor.weights(obs).double().numpy()
        (m_r, m_g), (s_r, s_g) = [[x.double().numpy() for x in xs] for xs in actor.fixed_gaussians(obs)]
        m_a, ls_a = (x.double().numpy() for x in actor.auxiliary(obs))
    s_a = np.exp(ls_a)
    expected_mean, expected_std = np.zeros((5, 7)), np.zeros((5, 7))
    for j in range(7):
        # who covers dim j: reaching dims 0-5, grasping and the auxiliary all 7
        terms = [(w[:, 1], m_g[:, j], s_g[:, j]), (w[:, 2], m_a[:, j], s_a[:, j])]
        if j < 6:
            terms.append((w[:, 0], m_r[:, j], s_r[:, j]))
        covered = sum(t[0] for t in terms)
        precision = sum(wi / si**2 for wi, _, si in terms)
        expected_mean[:, j] = covered * sum(wi * mi / si**2 for wi, mi, si in terms) / precision
        expected_std[:, j] = np.sqrt(covered / precision)
    np.testing.assert_allclose(mean.detach().double().numpy(), expected_mean, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(log_std.detach().exp().double().numpy(), expected_std, rtol=1e-5)
    assert w[:, 2].min() > 0.3  # the auxiliary carries weight here: the check is not vacuous


def test_an_untrained_auxiliary_starts_close_to_the_fixed_primitives_composition():
    """With the shipped primitives: weight 0.05 of the softmax, std 1, mean 0 (module doc)."""
    torch.manual_seed(0)
    actor = ComposedSAC(TASK, ComposedSACConfig(hidden_sizes=[32, 32])).actor
    obs = torch.as_tensor(_observations(20))
    with torch.no_grad():
        w = actor.weights(obs)
        assert abs(float(w[:, 2].mean()) - 0.05) < 0.02
        with_aux, _ = actor(obs)
        fixed_w = torch.cat([w[:, :2], torch.zeros_like(w[:, 2:])], -1)
        without, _ = actor.compose_with(obs, fixed_w)
    change = (with_aux - without).abs().max() / without.abs().max()
    assert 0 < change < 0.05


# -- what the updates train ----------------------------------------------------------------------
def test_updates_train_the_auxiliary_and_the_weights_through_the_composition_not_the_primitives(primitive_dirs):
    agent = _agent(primitive_dirs)
    actor = agent.actor
    fixed = {k: v.clone() for k, v in actor.primitives.state_dict().items()}
    aux = [p.clone() for p in actor.auxiliary.parameters()]
    weights = [p.clone() for p in actor.weights.parameters()]
    optimised = {id(p) for group in agent.actor_opt.param_groups for p in group["params"]}
    assert not any(id(p) in optimised for p in actor.primitives.parameters())
    assert all(not p.requires_grad for p in actor.primitives.parameters())
    # the actor loss's gradient reaches the auxiliary's mean head through compose()
    obs = torch.as_tensor(_observations(16))
    action, entropy = agent._act_with_entropy(obs)
    loss = -(agent.critic(obs, action).min(0).values + entropy).mean()
    grad = torch.autograd.grad(loss, actor.auxiliary.body[-1].weight)[0]
    assert grad[:7].abs().sum() > 0
    for seed in range(3):
        agent.update(_batch(seed=seed))
    for k, v in actor.primitives.state_dict().items():
        assert torch.equal(v, fixed[k]), k
    assert any(not torch.equal(a, b) for a, b in zip(aux, actor.auxiliary.parameters()))
    assert any(not torch.equal(a, b) for a, b in zip(weights, actor.weights.parameters()))


@pytest.mark.parametrize("floor", [None, 0.0])
def test_a_saturated_weight_actor_keeps_finite_gradients_through_the_floor(primitive_dirs, monkeypatch, floor):
    """A softmax saturated as on placing_bin (the gripper's only owner at a weight below
    float32's smallest normal, ~1e-40): with TRAINING_WEIGHT_FLOOR the updates stay finite and
    the composed mean is the raw weights' to 1e-6; without it (floor 0) the std's gradient
    there, 1 / sqrt(1e-40), overflows and the weights' gradient is NaN."""
    import hpc_drake.rl.composed_sac as composed_sac

    if floor is not None:
        monkeypatch.setattr(composed_sac, "TRAINING_WEIGHT_FLOOR", floor)
    agent = _agent(primitive_dirs, auxiliary_actions=["dyaw"])
    actor = agent.actor
    with torch.no_grad():
        last = actor.weights.body[-1]
        last.weight.zero_()
        last.bias.copy_(torch.tensor([-71.0, -96.0, 0.0]))  # reaching ~1e-31, grasping ~2e-42, the auxiliary ~1
    obs = torch.as_tensor(_observations(16))
    raw = actor.weights(obs)
    assert (raw[:, 1] > 0).all() and (raw[:, 1] < torch.finfo(torch.float32).tiny).all()
    action, entropy = agent._act_with_entropy(obs)
    loss = -(agent.critic(obs, action).min(0).values + entropy).mean()
    grads = torch.autograd.grad(loss, list(actor.weights.parameters()))
    finite = all(torch.isfinite(g).all() for g in grads)
    if floor == 0.0:
        assert not finite
        return
    assert finite
    mean, _ = actor(obs)
    np.testing.assert_allclose(mean.detach().numpy(), actor.compose_with(obs, raw)[0].detach().numpy(), atol=1e-6)
    for seed in range(3):
        agent.update(_batch(seed=seed))
    assert all(torch.isfinite(p).all() for p in actor.parameters())


def test_without_the_auxiliary_the_learner_weighs_the_fixed_primitives_only(primitive_dirs):
    agent = _agent(primitive_dirs, auxiliary=False)
    assert agent.actor.auxiliary is None and agent.actor.weight_names == SPEC.children
    assert agent.act(_observations(1)[0]).shape == (7,)


# -- checkpoint, tree, controller ------------------------------------------------------------------
def _exported(agent, directory):
    return agent.export(directory, task=TASK, feature_names=list(SPEC.features), training_steps=12, seed=0,
                        evaluation={"success_rate": 0.5}, extra={"env_id": "hpc_drake/PickingYawed-v0"})


def test_checkpoint_round_trip_gives_the_same_weights_and_auxiliary(primitive_dirs, tmp_path):
    agent = _agent(primitive_dirs)
    _strong_auxiliary(agent.actor)
    directory = _exported(agent, tmp_path / "policy")
    meta = json.loads((directory / "policy.json").read_text())
    assert meta["format_version"] == AUXILIARY_FORMAT_VERSION and meta["action_names"][-1] == "auxiliary"
    assert meta["auxiliary"]["action_names"] == list(SPEC.action_names)
    tree = tree_from_sources(TASK, primitive_dirs, meta_policy=str(directory))
    assert tree.auxiliary is not None and tree.num_weights == 3
    assert "picking_yawed/auxiliary" in tree.describe() and tree.as_dict()["picking_yawed/auxiliary"]["kind"] == "auxiliary"
    obs = _observations(4)
    with torch.no_grad():
        for o in obs:
            t = torch.as_tensor(o)
            np.testing.assert_allclose(tree.weights(o), agent.actor.weights(t).numpy(), atol=1e-6)
            mean, log_std = agent.actor.auxiliary(t)
            got_mean, got_std = tree.auxiliary.policy(o.astype(float))
            np.testing.assert_allclose(got_mean, mean.numpy(), atol=1e-5)
            np.testing.assert_allclose(got_std, log_std.exp().numpy(), rtol=1e-5)
    # the weight actor alone loads as before (a meta_policy), and old checkpoints still load
    module, _ = load_policy(directory, kind="meta_policy", task=TASK)
    assert module.num_primitives == 3
    _, shipped = load_policy("training/checkpoints/picking", kind="meta_policy")
    assert shipped["format_version"] == FORMAT_VERSION and "auxiliary" not in shipped


def test_a_checkpoint_that_lies_about_its_auxiliary_is_refused(primitive_dirs, tmp_path):
    directory = _exported(_agent(primitive_dirs), tmp_path / "policy")
    meta = json.loads((directory / "policy.json").read_text())
    broken = dict(meta)
    del broken["auxiliary"]
    (directory / "policy.json").write_text(json.dumps(broken))
    with pytest.raises(CheckpointError, match="format_version 2 without"):
        load_policy(directory)
    (directory / "policy.json").write_text(json.dumps(meta))
    (directory / "policy.auxiliary.pt").unlink()
    with pytest.raises(CheckpointError, match="auxiliary"):
        tree_from_sources(TASK, primitive_dirs, meta_policy=str(directory))


def test_the_controller_with_the_auxiliary_builds_simulates_and_acts_as_the_learner(primitive_dirs, tmp_path):
    from pydrake.systems.analysis import Simulator

    agent = _agent(primitive_dirs)
    _strong_auxiliary(agent.actor)
    tree = tree_from_sources(TASK, primitive_dirs, meta_policy=str(_exported(agent, tmp_path / "policy")))
    controller = build_compound_controller(tree)
    names = {s.get_name() for s in controller.GetSystems()}
    assert {"picking_yawed_auxiliary", "picking_yawed_meta_policy", "picking_yawed_composer"} <= names
    assert controller.GetOutputPort("weights").size() == 3
    context = controller.CreateDefaultContext()
    port = controller.GetInputPort("observation")
    for o in _observations(3, seed=5):
        port.FixValue(context, o.astype(float))
        latch_inputs(controller, context)
        with torch.no_grad():
            mean, _ = agent.actor(torch.as_tensor(o))
        np.testing.assert_allclose(controller.GetOutputPort("action").Eval(context), torch.tanh(mean).numpy(),
                                   atol=1e-6)
    simulator = Simulator(controller, context)
    simulator.AdvanceTo(0.2)  # four policy steps: latch, compose, squash
    assert np.all(np.isfinite(controller.GetOutputPort("action").Eval(context)))


def test_the_meta_env_over_a_tree_with_an_auxiliary_takes_its_weights(primitive_dirs, tmp_path):
    import gymnasium as gym

    agent = _agent(primitive_dirs)
    tree = tree_from_sources(TASK, primitive_dirs, meta_policy=str(_exported(agent, tmp_path / "policy")))
    env = gym.make("hpc_drake/PickingYawed-v0", mode="meta", primitives=tree, deterministic=True,
                   max_episode_steps=3)
    try:
        assert env.action_space.shape == (3,) and env.unwrapped.weight_names == ("reaching", "grasping", "auxiliary")
        obs, _ = env.reset(seed=0)
        _, _, _, _, info = env.step(np.array([0.2, 0.3, 0.5], np.float32))
        np.testing.assert_allclose(info["weights"], [0.2, 0.3, 0.5], atol=1e-7)
    finally:
        env.close()


def test_hpc_drake_diagram_registers_the_auxiliary_controller(tmp_path):
    from hpc_drake import diagrams

    diagrams._load_plugins()
    diagram = diagrams.DIAGRAMS["picking_yawed_auxiliary_controller"]()
    assert "picking_yawed_auxiliary" in {s.get_name() for s in diagram.GetSystems()}
    assert "picking_yawed_auxiliary" in diagrams.stable_dot(diagram.GetGraphvizString())


# -- training: resume, config errors ----------------------------------------------------------------
TRAIN = """
[env]
id = "hpc_drake/PickingYawed-v0"
kwargs = {{ mode = "flat", max_episode_steps = 25 }}

[algo]
name = "hpc_aux"
hidden_sizes = [16, 16]
batch_size = 8
buffer_size = 1000
warmup_steps = 40
warmup_hold_steps = 20
dirichlet_concentration = 0.3
n_step = 2
normalize_obs = true
primitives = {primitives}
{extra}

[train]
total_steps = 50
seed = 3
eval_every = 0
eval_episodes = 1
checkpoint_every = 30
progress = false
tensorboard = false
"""


def _config(tmp_path, primitive_dirs, extra="", name="aux.toml"):
    table = "{ " + ", ".join(f'{k} = "{v}"' for k, v in primitive_dirs.items()) + " }"
    path = tmp_path / name
    path.write_text(TRAIN.format(primitives=table, extra=extra))
    return path


@pytest.mark.filterwarnings("error")  # incl. "replaying the episode ... did not reproduce"
def test_resume_mid_warmup_hold_gives_the_same_run(primitive_dirs, tmp_path):
    import shutil

    from test_train_cli import _assert_same_tensors, _csv_rows, _state, _train

    from hpc_drake.rl.trainer import CHECKPOINT_NAME

    path = _config(tmp_path, primitive_dirs)
    straight, resumed = tmp_path / "straight", tmp_path / "resumed"
    assert _train([path, "--out", straight]) == 0
    assert _train([path, "--out", resumed, "--steps", 30]) == 0  # step 30: 5 steps into a held block
    state = _state(resumed)
    assert state["agent"]["warmup_weights"] is not None and state["episode"]["obs"] is not None
    shutil.copy(resumed / CHECKPOINT_NAME, tmp_path / "at_30.pt")
    assert _train([path, "--out", resumed, "--resume"]) == 0
    a, b = _state(straight), _state(resumed)
    assert a["counters"] == b["counters"] and a["agent"]["updates"] == b["agent"]["updates"] > 0
    _assert_same_tensors(a["agent"], b["agent"], "agent")  # actor (weights, auxiliary), critics, optimisers
    _assert_same_tensors(a["buffer"], b["buffer"], "buffer")
    assert _csv_rows(straight) == _csv_rows(resumed)
    # the run exported the deployable checkpoint; the fixed primitives are as loaded
    meta = json.loads((straight / "last" / "policy.json").read_text())
    assert meta["action_names"] == ["reaching", "grasping", "auxiliary"] and meta["extra"]["algo"] == "hpc_aux"
    for child, directory in primitive_dirs.items():
        loaded, _ = load_policy(directory)
        i = SPEC.children.index(child)
        for k, v in loaded.state_dict().items():
            assert torch.equal(a["agent"]["actor"][f"primitives.{i}.{k}"], v), k
    # evaluate (as the sweep's held-out evaluation does) runs it in meta mode over its tree:
    # the trainer's last evaluation again, to the float32 / float64 difference
    from hpc_drake.rl.evaluate import evaluate_checkpoint

    trained = json.loads((straight / "evaluations.json").read_text())["evaluations"][-1]
    again = evaluate_checkpoint(straight / "last", trained["episodes"], trained["seed"])
    assert again["mean_length"] == trained["mean_length"]
    assert abs(again["mean_return"] - trained["mean_return"]) <= 1e-3 * max(1.0, abs(trained["mean_return"]))


@pytest.mark.parametrize("change, fragment", [
    ('kwargs = { mode = "flat", max_episode_steps = 25 }', None),  # the valid config: trains (checked below)
    ('kwargs = { mode = "meta" }', 'mode = "flat"'),
    ('id = "hpc_drake/Grasping-v0"', "level-1 skill"),
    ('id = "Pendulum-v1"', "is not one of"),
])
def test_bad_hpc_aux_configs_are_one_line_errors(primitive_dirs, tmp_path, change, fragment):
    from hpc_drake.rl.config import ConfigError, check_config, load_config

    path = _config(tmp_path, primitive_dirs)
    text = path.read_text()
    if change.startswith("kwargs"):
        text = text.replace('kwargs = { mode = "flat", max_episode_steps = 25 }', change)
    else:
        text = text.replace('id = "hpc_drake/PickingYawed-v0"', change)
    path.write_text(text)
    if fragment is None:
        check_config(load_config(path))
        return
    with pytest.raises(ConfigError, match="hpc_aux") as error:
        check_config(load_config(path))
    assert fragment in str(error.value) and "\n" not in str(error.value)


@pytest.mark.parametrize("extra, fragment", [
    ("auxiliary_init_weight = 1.5", "auxiliary_init_weight must be in (0, 1)"),
    ("auxiliary_init_std = 0.0", "auxiliary_init_std"),
    ('composition = "sum"', "composition must be one of"),
    ("auxiliary = 1", "'auxiliary' must be a boolean"),
])
def test_bad_hpc_aux_fields_name_the_field(primitive_dirs, tmp_path, extra, fragment):
    from hpc_drake.rl.config import ConfigError, load_config

    with pytest.raises(ConfigError) as error:
        load_config(_config(tmp_path, primitive_dirs, extra))
    assert fragment in str(error.value) and "\n" not in str(error.value)


def test_primitives_naming_a_stranger_or_a_missing_checkpoint_are_config_errors(primitive_dirs, tmp_path):
    from hpc_drake.rl.config import ConfigError, check_config, load_config

    stray = dict(primitive_dirs, releasing=primitive_dirs["grasping"])
    with pytest.raises(ConfigError, match="not children of 'picking_yawed'"):
        check_config(load_config(_config(tmp_path, stray)))
    missing = dict(primitive_dirs, grasping=str(tmp_path / "nowhere"))
    with pytest.raises(ConfigError, match="no checkpoint for 'grasping'"):
        check_config(load_config(_config(tmp_path, missing, name="missing.toml")))


# -- the variant ---------------------------------------------------------------------------------------
def _yawed_snap(box_yaw: float, hand_yaw: float, lift: float, touch: bool) -> Snapshot:
    c, s = math.cos(hand_yaw), math.sin(hand_yaw)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ R_DOWN
    box = np.array([0.65, 0.0, scene.BOX_REST_Z + lift])
    z = np.zeros(3)
    return Snapshot(touch=touch, ee_position=box + [0, 0, 0.1], ee_rotation=R, finger_angle=0.7,
                    object_position=box, object_velocity=z, destination=z, reach_target_position=z,
                    reach_target_rotation=R_DOWN,
                    object_quaternion=np.array([math.cos(box_yaw / 2), 0, 0, math.sin(box_yaw / 2)]))


def test_picking_yawed_succeeds_only_with_a_face_aligned_grasp():
    task = make_task(TASK)
    task.begin(_yawed_snap(0.6, 0.0, 0.0, False))
    assert abs(box_yaw_in_hand(_yawed_snap(0.6, 0.0, 0.0, False)) - 0.6) < 1e-12
    # a quarter turn looks the same: 0.6 + pi/2 - 0.6 is aligned
    assert abs(box_yaw_in_hand(_yawed_snap(0.6 + math.pi / 2, 0.6, 0.0, False))) < 1e-12
    misaligned = task.step(_yawed_snap(0.6, 0.0, 0.08, True))
    assert misaligned.terminated and not misaligned.success and misaligned.reward == 0.0
    assert misaligned.info["failure"] == "misaligned grasp"
    task.begin(_yawed_snap(0.6, 0.0, 0.0, False))
    aligned = task.step(_yawed_snap(0.6, 0.55, 0.08, True))
    assert aligned.terminated and aligned.success and aligned.reward > 100
    # the dense alignment term pays more for a better turned hand
    task.begin(_yawed_snap(0.6, 0.0, 0.0, False))
    far = task.step(_yawed_snap(0.6, 0.0, 0.0, False)).reward
    task.begin(_yawed_snap(0.6, 0.0, 0.0, False))
    near = task.step(_yawed_snap(0.6, 0.5, 0.0, False)).reward
    assert near > far


def test_picking_yawed_samples_picking_starts_and_a_yaw_within_45_degrees():
    picking, yawed = make_task("picking"), make_task(TASK)
    yaws = []
    for seed in range(50):
        a, b = picking.sample_start(np.random.default_rng(seed)), yawed.sample_start(np.random.default_rng(seed))
        np.testing.assert_array_equal(a.box_position, b.box_position)  # picking's draws come first
        np.testing.assert_array_equal(a.ee_rotation, b.ee_rotation)
        assert a.box_yaw == 0.0
        yaws.append(b.box_yaw)
    assert max(np.abs(yaws)) <= math.pi / 4 and min(yaws) < -0.5 and max(yaws) > 0.5


def test_picking_yawed_env_observes_the_yaw_in_hand_and_the_sievers_leave_it_out():
    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env

    env = gym.make("hpc_drake/PickingYawed-v0", mode="flat", max_episode_steps=5)
    try:
        check_env(env.unwrapped, skip_render_check=True)
        obs, _ = env.reset(seed=100000)
        base = env.unwrapped
        snap = base.snapshot()
        d = box_yaw_in_hand(snap)
        np.testing.assert_allclose(obs[base.feature_slices["object_yaw_in_hand"]], [math.cos(4 * d), math.sin(4 * d)],
                                   atol=1e-12)
    finally:
        env.close()
    assert all("object_yaw_in_hand" not in get_task(c).features for c in SPEC.children)


# -- an auxiliary over some of the action dims -----------------------------------------------------
def test_an_auxiliary_over_the_yaw_alone_composes_by_equation_2_and_leaves_the_other_dims_to_the_primitives(
        primitive_dirs):
    agent = _agent(primitive_dirs, auxiliary_actions=["dyaw"])
    actor = agent.actor
    assert actor.action_indices[-1] == (5,) and actor.auxiliary.act_dim == 1
    with torch.no_grad():
        actor.auxiliary.body[-1].bias[:] = torch.tensor([0.7, -2.0])  # mean 0.7, std e^-2
        actor.weights.body[-1].bias[-1] = 1.5
    obs = torch.as_tensor(_observations(5))
    mean, log_std = actor(obs)
    with torch.no_grad():
        w = actor.weights(obs).double().numpy()
        (m_r, m_g), (s_r, s_g) = [[x.double().numpy() for x in xs] for xs in actor.fixed_gaussians(obs)]
    for j in range(7):
        terms = [(w[:, 1], m_g[:, j], s_g[:, j])] + ([(w[:, 0], m_r[:, j], s_r[:, j])] if j < 6 else [])
        if j == 5:  # the yaw: the auxiliary's N(0.7, e^-4) too
            terms.append((w[:, 2], np.full(5, 0.7), np.full(5, math.exp(-2.0))))
        covered = sum(t[0] for t in terms)
        precision = sum(wi / si**2 for wi, _, si in terms)
        np.testing.assert_allclose(mean[:, j].detach().double().numpy(),
                                   covered * sum(wi * mi / si**2 for wi, mi, si in terms) / precision, rtol=1e-5,
                                   atol=1e-6)
        np.testing.assert_allclose(log_std[:, j].detach().exp().double().numpy(), np.sqrt(covered / precision),
                                   rtol=1e-5)
    assert w[:, 2].min() > 0.3


def test_a_yaw_auxiliary_round_trips_and_the_controller_acts_as_the_learner(primitive_dirs, tmp_path):
    agent = _agent(primitive_dirs, auxiliary_actions=["dyaw"])
    with torch.no_grad():
        agent.actor.auxiliary.body[-1].weight.normal_(0.0, 0.3)
        agent.actor.auxiliary.body[-1].bias[:] = torch.tensor([0.5, -1.5])
        agent.actor.weights.body[-1].bias[-1] = 1.5
    directory = _exported(agent, tmp_path / "policy")
    assert json.loads((directory / "policy.json").read_text())["auxiliary"]["action_names"] == ["dyaw"]
    tree = tree_from_sources(TASK, primitive_dirs, meta_policy=str(directory))
    assert tree.auxiliary.action_names == ("dyaw",) and tree.auxiliary.action_indices == [5]
    assert "| picking_yawed/auxiliary | 1 | auxiliary primitive over dyaw |" in tree.describe()
    assert tree.as_dict()["picking_yawed/auxiliary"]["actions"] == ["dyaw"]
    controller = build_compound_controller(tree)
    context = controller.CreateDefaultContext()
    for o in _observations(3, seed=7):
        controller.GetInputPort("observation").FixValue(context, o.astype(float))
        latch_inputs(controller, context)
        with torch.no_grad():
            mean, _ = agent.actor(torch.as_tensor(o))
        np.testing.assert_allclose(controller.GetOutputPort("action").Eval(context), torch.tanh(mean).numpy(),
                                   atol=1e-6)


def test_a_checkpoint_whose_auxiliary_names_a_stranger_action_is_refused(primitive_dirs, tmp_path):
    directory = _exported(_agent(primitive_dirs, auxiliary_actions=["dyaw"]), tmp_path / "policy")
    meta = json.loads((directory / "policy.json").read_text())
    meta["auxiliary"]["action_names"] = ["twist"]
    (directory / "policy.json").write_text(json.dumps(meta))
    with pytest.raises(CheckpointError, match=r"auxiliary.action_names.*'twist'"):
        tree_from_sources(TASK, primitive_dirs, meta_policy=str(directory))


@pytest.mark.parametrize("names, fragment", [
    ('["dyaw", "twist"]', "names ['twist'], not actions of 'picking_yawed'"),
    ("[]", "is empty"),
    ('["dyaw", "dx"]', "not in 'picking_yawed''s order"),
])
def test_bad_auxiliary_actions_are_one_line_config_errors(primitive_dirs, tmp_path, names, fragment):
    from hpc_drake.rl.config import ConfigError, check_config, load_config

    with pytest.raises(ConfigError) as error:
        check_config(load_config(_config(tmp_path, primitive_dirs, f"auxiliary_actions = {names}")))
    assert "auxiliary_actions" in str(error.value) and fragment in str(error.value), str(error.value)
    assert "\n" not in str(error.value)


def test_precision_shares_are_each_policys_part_of_equation_2_on_the_auxiliarys_dims(primitive_dirs, tmp_path):
    from hpc_drake.weights_plot import precision_shares

    agent = _agent(primitive_dirs, auxiliary_actions=["dyaw"])
    with torch.no_grad():
        agent.actor.auxiliary.body[-1].bias[:] = torch.tensor([0.5, -1.5])
        agent.actor.weights.body[-1].bias[-1] = 1.5
    tree = tree_from_sources(TASK, primitive_dirs, meta_policy=str(_exported(agent, tmp_path / "policy")))
    obs = _observations(4, seed=9).astype(float)
    weights = np.array([tree.weights(o) for o in obs])
    shares = precision_shares(tree, obs, weights)
    assert list(shares) == ["dyaw"] and shares["dyaw"].shape == (4, 3)
    with torch.no_grad():
        (_, _), (s_r, s_g) = agent.actor.fixed_gaussians(torch.as_tensor(obs, dtype=torch.float32))
    p = np.stack([weights[:, 0] / s_r[:, 5].double().numpy() ** 2, weights[:, 1] / s_g[:, 5].double().numpy() ** 2,
                  weights[:, 2] / math.exp(-1.5) ** 2], axis=1)
    np.testing.assert_allclose(shares["dyaw"], p / p.sum(axis=1, keepdims=True), rtol=1e-4)
    assert shares["dyaw"][:, 2].min() > 0.01  # the auxiliary's std e^-1.5 gives it a visible share
    with pytest.raises(ValueError, match="with an auxiliary"):
        precision_shares(tree_from_sources(TASK, primitive_dirs, meta_policy="input"), obs, weights[:, :2])


# -- an auxiliary that starts as a copy of a sibling (auxiliary_init_from) -----------------------
def test_an_auxiliary_started_from_reaching_computes_what_reaching_does_before_and_after_the_statistics(
        primitive_dirs):
    agent = _agent(primitive_dirs, auxiliary_hidden_sizes=[16], auxiliary_actions=["dx", "dy", "dz", "dyaw"],
                   auxiliary_init_from="reaching")
    actor = agent.actor
    reaching, sieve = actor.primitives[0], actor._sieves[0]
    dims = [get_task("reaching").action_names.index(a) for a in ("dx", "dy", "dz", "dyaw")]
    obs = torch.as_tensor(_observations(32))

    def gap():
        with torch.no_grad():
            mean, log_std = actor.auxiliary(obs)
            source_mean, source_log_std = reaching(obs.index_select(-1, sieve))
        return max(float((mean - source_mean[:, dims]).abs().max()),
                   float((log_std - source_log_std[:, dims]).abs().max()))

    assert gap() < 1e-5
    rng = np.random.default_rng(4)  # statistics far from the identity the copy was first made under
    agent.set_observation_statistics(rng.normal(size=SPEC.observation_dim), rng.uniform(0.2, 2.0, SPEC.observation_dim))
    assert gap() < 1e-5
    # the copy is the auxiliary's own: training it leaves reaching as loaded
    fixed = {k: v.clone() for k, v in actor.primitives.state_dict().items()}
    agent.update(_batch())
    assert all(torch.equal(v, fixed[k]) for k, v in actor.primitives.state_dict().items())
    assert gap() > 0


def test_an_auxiliary_started_from_a_primitive_of_other_sizes_is_refused(primitive_dirs):
    with pytest.raises(ValueError, match=r"auxiliary_init_from = 'reaching': the auxiliary's hidden sizes \[32, 32\] "
                                         r"differ from the reaching primitive's \[16\]"):
        _agent(primitive_dirs, auxiliary_actions=["dx"], auxiliary_init_from="reaching")


@pytest.mark.parametrize("extra, fragment", [
    ('auxiliary_init_from = "releasing"', "auxiliary_init_from names 'releasing', not a child of 'picking_yawed'"),
    ('auxiliary_init_from = "reaching"\nauxiliary_actions = ["dx", "gripper"]', "'reaching' has no actions ['gripper']"),
    ('auxiliary_init_from = "reaching"\nauxiliary = false', "auxiliary_init_from = 'reaching' needs auxiliary = true"),
])
def test_bad_auxiliary_init_from_is_a_one_line_config_error(primitive_dirs, tmp_path, extra, fragment):
    from hpc_drake.rl.config import ConfigError, check_config, load_config

    with pytest.raises(ConfigError) as error:
        check_config(load_config(_config(tmp_path, primitive_dirs, extra)))
    assert fragment in str(error.value) and "\n" not in str(error.value), str(error.value)


# -- scripted fixed primitives -------------------------------------------------------------------------
SCRIPTED_CHILDREN = {"reaching": "scripted", "grasping": "scripted"}


def test_scripted_fixed_primitives_give_the_scripted_gaussians_and_nothing_to_train():
    from hpc_drake.systems.scripted import scripted_primitive
    from hpc_drake.tasks.spec import feature_indices

    agent = _agent(SCRIPTED_CHILDREN)
    actor = agent.actor
    assert not list(actor.primitives.parameters())  # nothing of them trains or is saved
    obs = _observations(8)
    means, stds = actor.fixed_gaussians(torch.as_tensor(obs))
    for child, mean, std in zip(("reaching", "grasping"), means, stds):
        expected_mean, expected_std = scripted_primitive(child)(
            obs[:, feature_indices(SPEC.features, get_task(child).features)].astype(np.float64))
        np.testing.assert_allclose(mean.numpy(), expected_mean, rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(std.numpy(), expected_std, rtol=1e-6)
    before = [p.clone() for p in actor.auxiliary.parameters()]
    agent.update(_batch())
    assert any(not torch.equal(a, b) for a, b in zip(before, actor.auxiliary.parameters()))


def test_scripted_fixed_primitives_need_no_checkpoint_and_cannot_be_copied(tmp_path):
    from hpc_drake.rl.composed_sac import check_composed_task
    from hpc_drake.rl.config import check_config, load_config

    check_config(load_config(_config(tmp_path, SCRIPTED_CHILDREN)))  # no checkpoint files are looked for
    with pytest.raises(ValueError, match="'reaching' is scripted: there is no network to copy"):
        check_composed_task(TASK, ComposedSACConfig(primitives=SCRIPTED_CHILDREN, auxiliary_init_from="reaching"))
