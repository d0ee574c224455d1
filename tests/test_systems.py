"""hpc_drake.systems: the Drake blocks, the compound controller, the scripted policies."""

import numpy as np
import pytest
import torch

from pydrake.common.eigen_geometry import AngleAxis, Quaternion
from pydrake.math import RotationMatrix
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, VectorLogSink, ZeroOrderHold

from hpc_drake.robot.grasp import GRASP_POINT_IN_EE
from hpc_drake import checkpoints
from hpc_drake.checkpoints import CheckpointError, save_policy
from hpc_drake.composition import compose
from hpc_drake.rl.networks import GaussianActor, WeightActor
from hpc_drake.systems import (
    ActionSquash,
    CompoundSpec,
    GaussianComposer,
    MetaPolicySystem,
    PrimitiveSystem,
    ScriptedGrasping,
    ScriptedPickAndPlaceLevel1Meta,
    ScriptedPickAndPlaceMeta,
    ScriptedPickingMeta,
    ScriptedPlacingMeta,
    ScriptedReaching,
    ScriptedReleasing,
    StateSiever,
    build_compound_controller,
    controller_diagrams,
    latch_inputs,
)
from hpc_drake.systems import scripted
from hpc_drake.tasks.spec import action_indices, get_task

DOWN_6D = [1.0, 0.0, 0.0, 0.0, -1.0, 0.0]  # R = diag(1, -1, -1): the EE z axis points down


def observation(task, **features):
    """The task's observation with the given features (the rest: zeros, orientations down)."""
    spec = get_task(task)
    obs = np.zeros(spec.observation_dim)
    for name, sl in spec.feature_slices.items():
        if name in features:
            obs[sl] = features[name]
        elif name.endswith("orientation"):
            obs[sl] = DOWN_6D
    return obs


def sieve(obs, parent, child):
    slices = get_task(parent).feature_slices
    return np.concatenate([obs[slices[f]] for f in get_task(child).features])


def evaluate(system, **inputs):
    """Fix inputs on a fresh context; returns (context, system)."""
    context = system.CreateDefaultContext()
    for name, value in inputs.items():
        system.GetInputPort(name).FixValue(context, np.asarray(value, dtype=float))
    return context


SCENE = dict(
    touch=[0.0], ee_position=[0.45, 0.05, 0.35], ee_orientation=DOWN_6D, finger_angle=[0.1],
    object_position=[0.65, 0.0, 0.03], destination=[0.4, 0.3, 0.05],
    reach_target_position=[0.65, 0.0, 0.15], reach_target_orientation=DOWN_6D,
)


# --- blocks -------------------------------------------------------------------------------------
def test_state_siever_selects_features_in_the_child_order():
    siever = StateSiever(get_task("picking").features, ("object_position", "touch"))
    obs = observation("picking", **SCENE)
    context = evaluate(siever, observation=obs)
    np.testing.assert_array_equal(siever.GetOutputPort("sieved_observation").Eval(context), [0.65, 0.0, 0.03, 0.0])
    with pytest.raises(ValueError, match="not in the input features"):
        StateSiever(get_task("grasping").features, ("destination",))


def test_primitive_system_runs_a_gaussian_actor():
    torch.manual_seed(0)
    actor = GaussianActor(15, 7, (16,))
    system = PrimitiveSystem(actor, 15, 7, name="grasping_primitive")
    obs = np.linspace(-1, 1, 15)
    context = evaluate(system, observation=obs)
    mean, log_std = actor(torch.tensor(obs, dtype=torch.float32)[None])
    np.testing.assert_allclose(system.GetOutputPort("action_mean").Eval(context), mean[0].detach().numpy(), rtol=1e-6)
    np.testing.assert_allclose(system.GetOutputPort("action_std").Eval(context), log_std[0].exp().detach().numpy(),
                               rtol=1e-6)
    np.testing.assert_array_equal(system.GetOutputPort("gaussian").Eval(context), np.concatenate(
        [system.GetOutputPort("action_mean").Eval(context), system.GetOutputPort("action_std").Eval(context)]))
    assert system.get_name() == "grasping_primitive"
    with pytest.raises(ValueError, match="obs_dim is 15, expected 14"):
        PrimitiveSystem(actor, 14, 7)


def test_primitive_system_rejects_nan_and_bad_std():
    system = PrimitiveSystem(lambda obs: (np.full(2, np.nan), np.ones(2)), 3, 2, name="broken")
    with pytest.raises(ValueError, match="broken: policy returned a NaN"):
        system.GetOutputPort("action_mean").Eval(evaluate(system, observation=np.zeros(3)))
    system = PrimitiveSystem(lambda obs: (np.zeros(2), np.zeros(2)), 3, 2)
    with pytest.raises(ValueError, match="std that is not finite and > 0"):
        system.GetOutputPort("action_std").Eval(evaluate(system, observation=np.zeros(3)))


def test_meta_policy_system_gives_weights_on_the_simplex():
    torch.manual_seed(0)
    actor = WeightActor(19, 2, (8,))
    system = MetaPolicySystem(actor, 19, 2)
    weights = system.GetOutputPort("weights").Eval(evaluate(system, observation=np.ones(19)))
    np.testing.assert_allclose(weights, actor(torch.ones(1, 19))[0].detach().numpy(), rtol=1e-6)
    assert weights.sum() == pytest.approx(1.0)
    callable_system = MetaPolicySystem(lambda obs: np.array([1.0, 3.0]), 4, 2)
    np.testing.assert_allclose(
        callable_system.GetOutputPort("weights").Eval(evaluate(callable_system, observation=np.zeros(4))), [0.25, 0.75])


@pytest.mark.parametrize("rule", ["hpc", "mcp", "binary"])
def test_gaussian_composer_equals_compose(rule):
    rng = np.random.default_rng(0)
    indices = [action_indices("reaching", "picking"), action_indices("grasping", "picking")]
    composer = GaussianComposer(indices, 7, rule, primitive_names=("reaching", "grasping"))
    means, stds = [rng.normal(size=6), rng.normal(size=7)], [rng.uniform(0.1, 2, 6), rng.uniform(0.1, 2, 7)]
    weights = np.array([0.3, 0.7])
    context = evaluate(composer, reaching_mean=means[0], reaching_std=stds[0], grasping_mean=means[1],
                       grasping_std=stds[1], weights=weights)
    mean, std = compose(means, stds, weights, indices, 7, rule)
    np.testing.assert_array_equal(composer.GetOutputPort("action_mean").Eval(context), mean)
    np.testing.assert_array_equal(composer.GetOutputPort("action_std").Eval(context), std)
    np.testing.assert_array_equal(composer.GetOutputPort("gaussian").Eval(context), np.concatenate([mean, std]))
    # packed inputs ([mean, std] per primitive, as PrimitiveSystem's `gaussian`): the same numbers
    packed = GaussianComposer(indices, 7, rule, primitive_names=("reaching", "grasping"), packed_inputs=True)
    packed_context = evaluate(packed, reaching_gaussian=np.concatenate([means[0], stds[0]]),
                              grasping_gaussian=np.concatenate([means[1], stds[1]]), weights=weights)
    for port in ("action_mean", "action_std", "gaussian"):
        np.testing.assert_array_equal(packed.GetOutputPort(port).Eval(packed_context),
                                      composer.GetOutputPort(port).Eval(context))
    bad = evaluate(packed, reaching_gaussian=np.concatenate([means[0], -stds[0]]),
                   grasping_gaussian=np.concatenate([means[1], stds[1]]), weights=weights)
    with pytest.raises(ValueError, match="stds must be finite and > 0"):
        packed.GetOutputPort("action_mean").Eval(bad)
    unnamed = GaussianComposer(indices, 7, rule)
    assert [unnamed.get_input_port(i).get_name() for i in range(5)] == ["mean_0", "std_0", "mean_1", "std_1", "weights"]
    assert [GaussianComposer(indices, 7, rule, packed_inputs=True).get_input_port(i).get_name()
            for i in range(3)] == ["gaussian_0", "gaussian_1", "weights"]
    with pytest.raises(ValueError, match="covered by no primitive"):
        GaussianComposer([[0, 1]], 3)
    with pytest.raises(ValueError, match="unknown composition rule"):
        GaussianComposer(indices, 7, "sum")


def test_action_squash_deterministic_and_sampled_once_per_policy_step():
    mean, std = np.array([0.5, -2.0, 0.0]), np.array([0.3, 0.3, 1.0])
    squash = ActionSquash(3, deterministic=True)
    np.testing.assert_allclose(squash.GetOutputPort("action").Eval(evaluate(squash, action_mean=mean, action_std=std)),
                               np.tanh(mean))
    packed = ActionSquash(3, deterministic=True, packed_input=True)
    np.testing.assert_array_equal(packed.GetOutputPort("action").Eval(
        evaluate(packed, gaussian=np.concatenate([mean, std]))), np.tanh(mean))
    for deterministic in (True, False):  # [mean, std] in one port: the same action
        a, b = (ActionSquash(3, deterministic, seed=4, packed_input=p) for p in (False, True))
        np.testing.assert_array_equal(
            a.GetOutputPort("action").Eval(evaluate(a, action_mean=mean, action_std=std)),
            b.GetOutputPort("action").Eval(evaluate(b, gaussian=np.concatenate([mean, std]))))

    def run(seed, times):
        squash = ActionSquash(3, deterministic=False, seed=seed, period=0.05)
        builder = DiagramBuilder()
        builder.AddSystem(squash)
        m, s = builder.AddSystem(ConstantVectorSource(mean)), builder.AddSystem(ConstantVectorSource(std))
        builder.Connect(m.get_output_port(), squash.GetInputPort("action_mean"))
        builder.Connect(s.get_output_port(), squash.GetInputPort("action_std"))
        diagram = builder.Build()
        simulator = Simulator(diagram)
        simulator.Initialize()
        out = []
        for t in times:
            simulator.AdvanceTo(t)
            out.append(squash.GetOutputPort("action").Eval(squash.GetMyContextFromRoot(simulator.get_context())).copy())
        return np.array(out)

    a = run(3, [0.01, 0.02, 0.049, 0.06, 0.11])
    np.testing.assert_array_equal(a[0], a[1])  # same policy step: same sample
    np.testing.assert_array_equal(a[0], a[2])
    assert not np.allclose(a[2], a[3]) and not np.allclose(a[3], a[4])  # a new sample per step
    # each is tanh(mean + std * noise), the noise drawn from (seed, policy-step index)
    for row, step in zip(a, [0, 0, 0, 1, 2]):
        noise = np.random.default_rng([3, step]).standard_normal(3)
        np.testing.assert_array_equal(row, np.tanh(mean + std * noise))
    np.testing.assert_array_equal(a, run(3, [0.01, 0.02, 0.049, 0.06, 0.11]))  # reproducible
    assert not np.allclose(a, run(4, [0.01, 0.02, 0.049, 0.06, 0.11]))
    with pytest.raises(ValueError, match="seed"):
        ActionSquash(3, deterministic=False, seed=-1)


# --- compound controllers -----------------------------------------------------------------------
class CountingPrimitive:
    """A scripted primitive that counts its calls."""

    def __init__(self, primitive):
        self.primitive, self.calls = primitive, 0

    def __call__(self, obs):
        self.calls += 1
        return self.primitive(obs)


def _simulate(controller, obs, duration=1.0, pull_period=0.002, log_port="action"):
    """User diagram: constant observation -> controller; a 2 ms system pulls `action`, and a
    logger records `log_port` every 2 ms (like a plant and an OSC would)."""
    builder = DiagramBuilder()
    builder.AddSystem(controller)
    source = builder.AddSystem(ConstantVectorSource(obs))
    builder.Connect(source.get_output_port(), controller.GetInputPort("observation"))
    size = controller.GetOutputPort(log_port).size()
    hold = builder.AddSystem(ZeroOrderHold(pull_period, size))
    builder.Connect(controller.GetOutputPort(log_port), hold.get_input_port())
    logger = builder.AddSystem(VectorLogSink(size, pull_period))
    builder.Connect(controller.GetOutputPort(log_port), logger.get_input_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.Initialize()
    simulator.AdvanceTo(duration)
    context = controller.GetMyContextFromRoot(simulator.get_context())
    return context, logger.FindLog(simulator.get_context()).data()


def test_two_level_scripted_compound_in_a_user_diagram():
    obs = observation("picking", **SCENE)
    reaching = CountingPrimitive(ScriptedReaching())
    controller = build_compound_controller("picking", primitives={"reaching": reaching, "grasping": "scripted"},
                                           meta_policy="scripted")
    context, actions = _simulate(controller, obs)
    # evaluated once per policy step: 20 steps in [0, 1) s + one read before the first update
    assert reaching.calls <= 22
    # action_mean = compose of the children on their sieved observations
    means, stds = zip(ScriptedReaching()(sieve(obs, "picking", "reaching")),
                      ScriptedGrasping()(sieve(obs, "picking", "grasping")))
    weights = ScriptedPickingMeta()(obs)
    mean, std = compose(list(means), list(stds), weights, [list(range(6)), list(range(7))], 7)
    # every 2 ms read of the action (the observation held) is tanh of that composed mean
    assert actions.shape[1] >= 500
    np.testing.assert_allclose(actions, np.tile(np.tanh(mean)[:, None], actions.shape[1]), rtol=1e-12)
    np.testing.assert_allclose(controller.GetOutputPort("action_mean").Eval(context), mean, rtol=1e-12)
    np.testing.assert_allclose(controller.GetOutputPort("action_std").Eval(context), std, rtol=1e-12)
    np.testing.assert_allclose(controller.GetOutputPort("weights").Eval(context), weights, rtol=1e-12)
    np.testing.assert_allclose(controller.GetOutputPort("action").Eval(context), np.tanh(mean), rtol=1e-12)


def test_three_level_scripted_compound_weights_sum_to_one_at_each_level():
    controller = build_compound_controller("pick_and_place", primitives="scripted", deterministic=False, seed=1)
    names = [controller.get_output_port(i).get_name() for i in range(controller.num_output_ports())]
    assert names == ["action", "action_mean", "action_std", "weights", "picking_weights", "placing_weights"]
    obs = observation("pick_and_place", **SCENE)
    context, actions = _simulate(controller, obs)
    for port in ("weights", "picking_weights", "placing_weights"):
        weights = controller.GetOutputPort(port).Eval(context)
        assert weights.shape == (2,) and weights.sum() == pytest.approx(1.0) and (weights >= 0).all()
    # the level-3 mean = compose of picking's and placing's composed Gaussians
    picking = build_compound_controller("picking", primitives="scripted", policy_period=None)
    placing = build_compound_controller("placing", primitives="scripted", policy_period=None)
    children = []
    for child, system in (("picking", picking), ("placing", placing)):
        c = evaluate(system, observation=sieve(obs, "pick_and_place", child))
        children.append((system.GetOutputPort("action_mean").Eval(c), system.GetOutputPort("action_std").Eval(c)))
    mean, std = compose([children[0][0], children[1][0]], [children[0][1], children[1][1]],
                        ScriptedPickAndPlaceMeta()(obs), [list(range(7))] * 2, 7)
    np.testing.assert_allclose(controller.GetOutputPort("action_mean").Eval(context), mean, rtol=1e-12)
    # sampled: each read is tanh(mean + std * noise) of its policy step's noise (seed 1), and
    # every one of the 20 policy steps in [0, 1) s got its own
    samples = np.array([np.tanh(mean + std * np.random.default_rng([1, k]).standard_normal(7)) for k in range(20)])
    match = [int(np.argmin(np.abs(samples - a).max(axis=1))) for a in actions.T]
    np.testing.assert_allclose(actions.T, samples[match], rtol=1e-12, atol=1e-15)
    assert set(match) == set(range(20)) and match == sorted(match)
    assert {s.get_name() for s in controller.GetSystems()} >= {
        "pick_and_place_observation_latch", "picking_siever", "picking_controller", "placing_controller",
        "pick_and_place_meta_policy", "pick_and_place_composer", "pick_and_place_action_squash"}


def test_weights_input_mode_and_unlatched_controller():
    controller = build_compound_controller("placing", primitives="scripted", meta_policy="input")
    assert [controller.get_input_port(i).get_name() for i in range(2)] == ["observation", "weights"]
    obs = observation("placing", **SCENE)
    builder = DiagramBuilder()
    builder.AddSystem(controller)
    for name, value in (("observation", obs), ("weights", [0.2, 0.6])):  # normalised to (0.25, 0.75)
        source = builder.AddSystem(ConstantVectorSource(np.asarray(value)))
        builder.Connect(source.get_output_port(), controller.GetInputPort(name))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.Initialize()
    simulator.AdvanceTo(0.1)
    context = controller.GetMyContextFromRoot(simulator.get_context())
    np.testing.assert_allclose(controller.GetOutputPort("weights").Eval(context), [0.25, 0.75])
    means, stds = zip(ScriptedReaching()(sieve(obs, "placing", "reaching")),
                      ScriptedReleasing()(sieve(obs, "placing", "releasing")))
    mean, _ = compose(list(means), list(stds), [0.2, 0.6], [list(range(6)), list(range(7))], 7)
    np.testing.assert_allclose(controller.GetOutputPort("action_mean").Eval(context), mean, rtol=1e-12)
    # without a latch the outputs follow the inputs directly
    unlatched = build_compound_controller("placing", primitives="scripted", meta_policy="input", policy_period=None)
    c = evaluate(unlatched, observation=obs, weights=[0.2, 0.6])
    np.testing.assert_allclose(unlatched.GetOutputPort("action_mean").Eval(c), mean, rtol=1e-12)


def test_level_one_controller_is_its_primitive():
    controller = build_compound_controller("reaching", primitives="scripted", policy_period=None)
    obs = observation("reaching", **SCENE)
    c = evaluate(controller, observation=obs)
    mean, std = ScriptedReaching()(obs)
    np.testing.assert_allclose(controller.GetOutputPort("action_mean").Eval(c), mean)
    np.testing.assert_allclose(controller.GetOutputPort("weights").Eval(c), [1.0])
    with pytest.raises(ValueError, match="level-1 skill"):
        build_compound_controller("reaching", primitives="scripted", meta_policy="scripted")


def test_controller_from_checkpoints(tmp_path, monkeypatch):
    torch.manual_seed(0)
    policies = {}
    for task in ("reaching", "grasping"):
        spec = get_task(task)
        policies[task] = GaussianActor(spec.observation_dim, spec.action_dim, (16,))
        save_policy(tmp_path / task, policies[task], kind="primitive", task=task, feature_names=spec.features,
                    action_names=spec.action_names, hidden_sizes=(16,), training_steps=1, seed=0)
    spec = get_task("picking")
    meta = WeightActor(spec.observation_dim, 2, (8,))
    save_policy(tmp_path / "picking", meta, kind="meta_policy", task="picking", feature_names=spec.features,
                action_names=spec.children, hidden_sizes=(8,), training_steps=1, seed=0)
    obs = observation("picking", **SCENE)
    with torch.no_grad():
        parts = [policies[t](torch.tensor(sieve(obs, "picking", t), dtype=torch.float32)[None]) for t in policies]
        weights = meta(torch.tensor(obs, dtype=torch.float32)[None])[0].double().numpy()
    mean, std = compose([p[0][0].double().numpy() for p in parts], [p[1][0].exp().double().numpy() for p in parts],
                        weights, [list(range(6)), list(range(7))], 7)
    explicit = build_compound_controller("picking", primitives={t: tmp_path / t for t in policies},
                                         meta_policy=str(tmp_path / "picking"), policy_period=None)
    monkeypatch.setattr(checkpoints, "DEFAULT_CHECKPOINT_ROOT", tmp_path)
    shipped = build_compound_controller("picking", policy_period=None)  # None -> "shipped" = tmp_path
    for controller in (explicit, shipped):
        c = evaluate(controller, observation=obs)
        np.testing.assert_allclose(controller.GetOutputPort("action_mean").Eval(c), mean, rtol=1e-5)
        np.testing.assert_allclose(controller.GetOutputPort("action_std").Eval(c), std, rtol=1e-5)
    # a checkpoint of the wrong task is refused
    with pytest.raises(CheckpointError, match="field 'task' is 'grasping', expected 'reaching'"):
        build_compound_controller("picking", primitives={"reaching": tmp_path / "grasping"}, meta_policy="scripted")


def test_missing_shipped_checkpoints_name_the_path_and_suggest_scripted(tmp_path, monkeypatch):
    monkeypatch.setattr(checkpoints, "DEFAULT_CHECKPOINT_ROOT", tmp_path / "none")
    with pytest.raises(CheckpointError, match=r"none/pick_and_place/policy.json does not exist.*primitives='scripted'"):
        build_compound_controller("pick_and_place")
    with pytest.raises(CheckpointError, match=r"none/reaching/policy.json"):
        build_compound_controller("picking", meta_policy="scripted")


def test_mixed_sources_for_a_compound_child():
    # level 3 with picking fully scripted and placing given as a spec with a callable meta-policy
    controller = build_compound_controller(
        "pick_and_place",
        primitives={"picking": "scripted",
                    "placing": CompoundSpec(primitives="scripted", meta_policy=lambda obs: np.array([1.0, 0.0]))},
        meta_policy="scripted", policy_period=None)
    c = evaluate(controller, observation=observation("pick_and_place", **SCENE))
    np.testing.assert_allclose(controller.GetOutputPort("placing_weights").Eval(c), [1.0, 0.0])
    with pytest.raises(ValueError, match="unknown children"):
        build_compound_controller("picking", primitives={"releasing": "scripted"})
    with pytest.raises(ValueError, match="unknown task"):
        build_compound_controller("stacking", primitives="scripted")
    with pytest.raises(ValueError, match="unknown composition rule"):
        build_compound_controller("picking", primitives="scripted", composition="sum")


def test_controller_can_be_added_to_any_builder_twice():
    builder = DiagramBuilder()
    for i in range(2):
        c = builder.AddSystem(build_compound_controller("picking", primitives="scripted", name=f"arm_{i}"))
        source = builder.AddSystem(ConstantVectorSource(observation("picking", **SCENE)))
        builder.Connect(source.get_output_port(), c.GetInputPort("observation"))
    diagram = builder.Build()
    assert "arm_1" in diagram.GetGraphvizString(max_depth=2)


# --- scripted policies --------------------------------------------------------------------------
def test_rotation_helpers_match_drake():
    rng = np.random.default_rng(0)
    for _ in range(50):
        q = rng.normal(size=4)
        R = RotationMatrix(Quaternion(q / np.linalg.norm(q))).matrix()
        six = np.concatenate([R[:, 0], R[:, 1]])
        np.testing.assert_allclose(scripted.rotation_from_6d(six), R, atol=1e-12)
        aa = RotationMatrix(R).ToAngleAxis()
        np.testing.assert_allclose(scripted.rotation_vector(R), aa.axis() * aa.angle(), atol=1e-9)
    np.testing.assert_allclose(scripted.rotation_vector(np.eye(3)), np.zeros(3))
    # batched
    Rs = np.stack([np.eye(3), RotationMatrix.MakeZRotation(0.3).matrix()])
    np.testing.assert_allclose(scripted.rotation_vector(Rs), [[0, 0, 0], [0, 0, 0.3]], atol=1e-12)


def test_scripted_reaching_is_proportional_in_pose_space():
    target_R = RotationMatrix.MakeZRotation(0.2) @ RotationMatrix(np.diag([1.0, -1.0, -1.0]))
    six = np.concatenate([target_R.matrix()[:, 0], target_R.matrix()[:, 1]])
    obs = observation("reaching", ee_position=[0.4, 0.0, 0.3], reach_target_position=[0.5, -0.1, 0.3],
                      reach_target_orientation=six)
    mean, std = ScriptedReaching()(obs)
    np.testing.assert_allclose(mean[:3], scripted.POSITION_GAIN * np.array([0.1, -0.1, 0.0]))
    # the world-frame rotation from the current (down) orientation to the target: +0.2 about z
    np.testing.assert_allclose(mean[3:], scripted.ORIENTATION_GAIN * np.array([0.0, 0.0, 0.2]), atol=1e-12)
    np.testing.assert_allclose(std, scripted.SCRIPTED_STD)
    batch = np.stack([obs, obs])
    assert ScriptedReaching()(batch)[0].shape == (2, 6)


def test_scripted_grasping_phases():
    grasp = ScriptedGrasping()
    obj = np.array([0.65, 0.0, 0.03])
    point = scripted.grasp_ee_position(obj)

    def act(ee, touch=0.0, finger=0.0):
        obs = observation("grasping", ee_position=ee, object_position=obj, touch=[touch], finger_angle=[finger])
        return grasp.phase(obs), grasp(obs)[0]

    phase, mean = act(point + [0.1, 0.0, 0.0])  # beside the object: go above it, fingers open
    assert phase == 0 and mean[0] < 0 and mean[2] > 0 and mean[6] < 0
    phase, mean = act(point + [0.005, 0.0, 0.08])  # above it: descend, fingers open
    assert phase == 1 and mean[2] < 0 and mean[6] < 0
    phase, mean = act(point + [0.0, 0.0, 0.005])  # at the grasp point: close
    assert phase == 2 and mean[6] > 0
    phase, mean = act(point, touch=1.0, finger=scripted.FINGER_CLOSED_ANGLE + 0.1)  # holding: lift
    assert phase == 3 and mean[2] > 0 and mean[6] > 0 and mean[0] == 0
    # tilted hand: the orientation action turns the tool axis back toward down
    tilted = RotationMatrix.MakeXRotation(0.3) @ RotationMatrix(np.diag([1.0, -1.0, -1.0]))
    obs = observation("grasping", ee_position=point + [0.1, 0, 0], object_position=obj,
                      ee_orientation=np.concatenate([tilted.matrix()[:, 0], tilted.matrix()[:, 1]]))
    np.testing.assert_allclose(grasp(obs)[0][3:6], scripted.ORIENTATION_GAIN * np.array([-0.3, 0, 0]), atol=1e-12)


def test_scripted_releasing_carries_then_opens():
    release = ScriptedReleasing()
    far = observation("releasing", touch=[1.0], object_position=[0.6, 0.0, 0.1], destination=[0.4, 0.3, 0.05])
    mean, _ = release(far)
    np.testing.assert_allclose(mean[:3], scripted.POSITION_GAIN * np.array([-0.2, 0.3, -0.05]))
    assert mean[6] > 0  # keep holding
    near = observation("releasing", touch=[1.0], object_position=[0.4, 0.3, 0.06], destination=[0.4, 0.3, 0.05])
    assert release(near)[0][6] < 0  # open


def test_scripted_meta_policies():
    far = observation("picking", ee_position=[0.4, 0.0, 0.4], object_position=[0.65, 0.0, 0.03])
    near = observation("picking", ee_position=[0.65, 0.0, 0.1], object_position=[0.65, 0.0, 0.03])
    assert ScriptedPickingMeta()(far)[0] > 0.99 and ScriptedPickingMeta()(near)[1] > 0.99
    carrying = observation("placing", object_position=[0.6, 0.0, 0.2], destination=[0.4, 0.3, 0.05])
    above = observation("placing", object_position=[0.4, 0.3, 0.2], destination=[0.4, 0.3, 0.05])
    assert ScriptedPlacingMeta()(carrying)[0] > 0.99 and ScriptedPlacingMeta()(above)[1] > 0.99
    on_table = observation("pick_and_place", object_position=[0.65, 0.0, 0.03], destination=[0.4, 0.3, 0.05])
    lifted = observation("pick_and_place", touch=[1.0], finger_angle=[1.2], object_position=[0.65, 0.0, 0.12],
                         destination=[0.4, 0.3, 0.05])
    np.testing.assert_array_equal(ScriptedPickAndPlaceMeta()(on_table), [1.0, 0.0])
    np.testing.assert_array_equal(ScriptedPickAndPlaceMeta()(lifted), [0.0, 1.0])
    with pytest.raises(ValueError, match="observation has shape"):
        ScriptedPickingMeta()(np.zeros(3))


def test_scripted_level1_direct_meta_is_the_hierarchy_flattened():
    """Over (reaching, grasping, releasing): level 3's stage times that stage's level-2 weights."""
    meta = ScriptedPickAndPlaceLevel1Meta()
    far = dict(ee_position=[0.4, 0.0, 0.4], object_position=[0.65, 0.0, 0.03], destination=[0.4, 0.3, 0.05])
    near = dict(far, ee_position=[0.65, 0.0, 0.1])
    carrying = dict(touch=[1.0], finger_angle=[1.2], ee_position=[0.6, 0.0, 0.25],
                    object_position=[0.6, 0.0, 0.2], destination=[0.4, 0.3, 0.05])
    above = dict(carrying, object_position=[0.4, 0.3, 0.2])
    for features, stage in ((far, 0), (near, 0), (carrying, 1), (above, 1)):
        w = meta(observation("pick_and_place_level1", **features))
        np.testing.assert_allclose(w.sum(), 1.0)
        level2 = (ScriptedPickingMeta()(observation("picking", **{k: v for k, v in features.items() if k != "destination"}))
                  if stage == 0 else ScriptedPlacingMeta()(observation("placing", **features)))
        expected = [level2[0], level2[1], 0.0] if stage == 0 else [level2[0], 0.0, level2[1]]
        np.testing.assert_allclose(w, expected, atol=1e-12)
    np.testing.assert_allclose(meta(observation("pick_and_place_level1", **far)), [1, 0, 0], atol=0.01)
    np.testing.assert_allclose(meta(observation("pick_and_place_level1", **above)), [0, 0, 1], atol=0.01)


def test_level1_direct_controller_composes_three_skills():
    controller = build_compound_controller("pick_and_place_level1", primitives="scripted", policy_period=None)
    context = evaluate(controller, observation=observation("pick_and_place_level1", **SCENE))
    weights = controller.GetOutputPort("weights").Eval(context)
    action = controller.GetOutputPort("action").Eval(context)
    assert weights.shape == (3,) and weights.sum() == pytest.approx(1.0)
    assert weights[0] > 0.99  # far from the box, on the table: reaching
    obs = observation("pick_and_place_level1", **SCENE)
    skills = (("reaching", ScriptedReaching()), ("grasping", ScriptedGrasping()), ("releasing", ScriptedReleasing()))
    means, stds = zip(*(policy(sieve(obs, "pick_and_place_level1", name)) for name, policy in skills))
    mean, _ = compose(list(means), list(stds), ScriptedPickAndPlaceLevel1Meta()(obs),
                      [list(range(6)), list(range(7)), list(range(7))], 7)
    np.testing.assert_allclose(action, np.tanh(mean), rtol=1e-12)


def test_scripted_policies_batched_equals_one_by_one():
    # the 1-D fast path (Python floats) and the batched numpy path agree
    rng = np.random.default_rng(1)
    for task, policy in (("reaching", ScriptedReaching()), ("grasping", ScriptedGrasping()),
                         ("releasing", ScriptedReleasing()), ("picking", ScriptedPickingMeta()),
                         ("placing", ScriptedPlacingMeta()), ("pick_and_place", ScriptedPickAndPlaceMeta()),
                         ("pick_and_place_level1", ScriptedPickAndPlaceLevel1Meta())):
        spec = get_task(task)
        batch = rng.normal(0, 0.3, (20, spec.observation_dim))
        for name, sl in spec.feature_slices.items():
            if name == "touch":
                batch[:, sl] = rng.integers(0, 2, (20, 1))
            elif name == "finger_angle":
                batch[:, sl] = rng.uniform(0, 1.5, (20, 1))
        batch[0, spec.feature_slices["ee_orientation"]] = DOWN_6D  # tool axis already down
        out = policy(batch)
        for i in range(20):
            single = policy(batch[i])
            if isinstance(out, tuple):  # a primitive: (mean, std)
                for a, b in zip(out, single):
                    np.testing.assert_allclose(a[i], b, atol=1e-12)
            else:  # a meta-policy: weights
                np.testing.assert_allclose(out[i], single, atol=1e-12)


def test_latched_controller_has_no_direct_feedthrough_so_it_closes_a_loop():
    # observation -> action goes through the latch's state: a plant can feed the controller
    # its own output without an algebraic loop
    for meta in ("scripted", "input"):
        latched = build_compound_controller("picking", primitives="scripted", meta_policy=meta)
        for i in range(latched.num_input_ports()):
            for j in range(latched.num_output_ports()):
                assert not latched.HasDirectFeedthrough(i, j)
    unlatched = build_compound_controller("picking", primitives="scripted", policy_period=None)
    assert unlatched.HasDirectFeedthrough(0, 0)


def test_negative_input_weights_raise_naming_the_system():
    controller = build_compound_controller("picking", primitives="scripted", meta_policy="input", policy_period=None)
    c = evaluate(controller, observation=observation("picking", **SCENE), weights=[-1.0, 2.0])
    with pytest.raises(ValueError, match="picking_weights_input: weights must be finite and >= 0"):
        controller.GetOutputPort("action").Eval(c)


def test_all_zero_weights_are_the_uniform_weights_as_in_the_env():
    """[0, 0] lies in the meta action space Box(0, 1): the controller takes it as the env does."""
    controller = build_compound_controller("picking", primitives="scripted", meta_policy="input", policy_period=None)
    obs = observation("picking", **SCENE)
    zero, uniform = (evaluate(controller, observation=obs, weights=w) for w in ([0.0, 0.0], [0.5, 0.5]))
    np.testing.assert_array_equal(controller.GetOutputPort("weights").Eval(zero), [0.5, 0.5])
    for port in ("action", "action_mean", "action_std"):
        np.testing.assert_array_equal(controller.GetOutputPort(port).Eval(zero),
                                      controller.GetOutputPort(port).Eval(uniform))
    meta = MetaPolicySystem(lambda obs: np.zeros(3), 4, 3)  # a meta-policy's zeros too
    np.testing.assert_array_equal(meta.GetOutputPort("weights").Eval(evaluate(meta, observation=np.ones(4))),
                                  np.full(3, 1 / 3))
    for bad in ([np.nan, 0.0], [-0.0, -1.0]):
        c = evaluate(controller, observation=obs, weights=bad)
        with pytest.raises(ValueError, match="weights must be finite and >= 0"):
            controller.GetOutputPort("weights").Eval(c)


def test_controller_diagrams_for_the_renderer():
    diagrams = controller_diagrams()
    assert set(diagrams) == {"picking_controller", "placing_controller", "pick_and_place_controller",
                             "pick_and_place_level1_controller", "picking_yawed_auxiliary_controller"}
    assert diagrams["pick_and_place_controller"]().get_name() == "pick_and_place_controller"
    assert diagrams["picking_yawed_auxiliary_controller"]().get_name() == "picking_yawed_controller"


def test_input_weights_only_for_the_outermost_controller():
    with pytest.raises(ValueError, match="only for the outermost controller"):
        build_compound_controller("pick_and_place", primitives={"picking": CompoundSpec("scripted", "input")},
                                  meta_policy="scripted")


def test_fully_scripted_pick_and_place_succeeds_in_an_ideal_kinematic_world():
    """The scripted hierarchy end to end, without physics: the action moves the EE exactly as
    the action convention says, the box sticks to a closed hand at the grasp point and drops
    to the table when let go. Checks that the scripted pieces fit together (phases, switches)."""
    controller = build_compound_controller("pick_and_place", primitives="scripted", policy_period=None)
    context = controller.CreateDefaultContext()
    port = controller.GetInputPort("observation")
    rest_z = scripted.OBJECT_REST_Z
    p, R, finger = np.array([0.4, -0.1, 0.35]), RotationMatrix.MakeXRotation(np.pi + 0.2).matrix(), 0.0
    box, destination, held = np.array([0.65, 0.05, rest_z]), np.array([0.4, 0.3, rest_z + 0.02]), False
    level3 = []
    contact = scripted.robot_grasp.FINGER_CONTACT_ANGLE
    for step in range(400):
        in_hand = p + R @ GRASP_POINT_IN_EE  # where a held box's centre would be
        near = np.linalg.norm(box - in_hand) < 0.02
        if near or held:
            finger = min(finger, contact)  # the box blocks the fingers
        held = finger >= contact - 0.01 and (held or near)
        touch = 1.0 if held else 0.0
        target = (scripted.grasp_ee_position(destination) if held else scripted.grasp_ee_position(box)) + [0, 0, 0.12]
        obs = observation("pick_and_place", touch=[touch], ee_position=p, ee_orientation=np.r_[R[:, 0], R[:, 1]],
                          finger_angle=[finger], object_position=box, destination=destination,
                          reach_target_position=target, reach_target_orientation=DOWN_6D)
        port.FixValue(context, obs)
        a = controller.GetOutputPort("action").Eval(context)
        level3.append(controller.GetOutputPort("weights").Eval(context)[1])
        p = p + a[:3] / 25.0
        angle = np.linalg.norm(a[3:6]) / 5.0  # world-frame rotation vector a[3:6] / 5
        if angle > 0:
            R = RotationMatrix(AngleAxis(angle, a[3:6] / np.linalg.norm(a[3:6]))).matrix() @ R
        finger = float(np.clip(finger + a[6] / 10.0, 0.0, 2.0))
        if held and finger >= contact - 0.01:
            box = p + R @ GRASP_POINT_IN_EE
        else:
            held = False
            box = np.array([box[0], box[1], rest_z])  # falls onto the table
        placed = (np.linalg.norm(box[:2] - destination[:2]) < 0.04 and not held and finger < 0.3)
        if placed:
            break
    assert placed, f"not placed after {step} steps: box {box}, EE {p}, finger {finger}"
    assert max(level3) == 1.0 and level3[0] == 0.0  # picking first, then placing


def test_latch_default_and_initialization_without_inputs():
    """Like DrakeGymEnv: Initialize before the weights port is fixed, then SetDefaultContext;
    outputs read before the first step are finite, latch_inputs makes them current."""
    controller = build_compound_controller("picking", primitives="scripted", meta_policy="input")
    simulator = Simulator(controller)
    context = simulator.get_mutable_context()
    obs = observation("picking", **SCENE)
    controller.GetInputPort("observation").FixValue(context, obs)
    simulator.Initialize()  # the weights port has no value yet: no error
    controller.SetDefaultContext(context)
    assert np.isfinite(controller.GetOutputPort("action_mean").Eval(context)).all()
    np.testing.assert_allclose(controller.GetOutputPort("weights").Eval(context), [0.5, 0.5])
    controller.GetInputPort("weights").FixValue(context, [1.0, 0.0])
    latch_inputs(controller, context)
    mean, _ = ScriptedReaching()(sieve(obs, "picking", "reaching"))
    np.testing.assert_allclose(controller.GetOutputPort("action_mean").Eval(context)[:6], mean)
