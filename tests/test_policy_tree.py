"""The policy tree (hpc_drake.systems.tree) and its constructors (hpc_drake.hierarchy): the
`primitives=` forms resolve into the tree the builder, the envs and the demo take, each
checkpoint loaded once, and a tree gives the same controller as the forms it replaces."""

import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
import torch

import hpc_drake  # noqa: F401
from hpc_drake import checkpoints, hierarchy
from hpc_drake.hierarchy import CompoundSpec, GaussianLeaf, TaskNode, policy_tree, tree_from_sources
from hpc_drake.rl.inference import NumpyGaussianPolicy, NumpyWeightsPolicy
from hpc_drake.rl.networks import GaussianActor
from hpc_drake.systems import ScriptedGrasping, ScriptedReaching, build_compound_controller
from hpc_drake.tasks.spec import get_task
from policy_checkpoints import save_random_policy


@pytest.fixture
def checkpoint_root(tmp_path, monkeypatch):
    """Random checkpoints for every task of pick_and_place, as the shipped ones."""
    for task in ("reaching", "grasping", "releasing", "picking", "placing", "pick_and_place"):
        save_random_policy(tmp_path, task, seed=len(task))
    monkeypatch.setattr(checkpoints, "DEFAULT_CHECKPOINT_ROOT", tmp_path)
    return tmp_path


def _outputs(controller, obs_list):
    context = controller.CreateDefaultContext()
    rows = []
    for obs in obs_list:
        controller.GetInputPort("observation").FixValue(context, obs)
        rows.append({controller.get_output_port(i).get_name(): controller.get_output_port(i).Eval(context).copy()
                     for i in range(controller.num_output_ports())})
    return rows


def _observations(task, n=4, seed=0):
    return np.random.default_rng(seed).uniform(-0.5, 0.8, (n, get_task(task).observation_dim))


def test_each_primitives_form_is_a_tree_with_the_same_outputs(checkpoint_root):
    obs = _observations("pick_and_place")
    tree = policy_tree("pick_and_place", "shipped")
    reference = _outputs(build_compound_controller(tree, policy_period=None), obs)
    forms = [
        {},  # the shipped checkpoints by default
        {"primitives": {"picking": None, "placing": None}},
        {"primitives": {c: CompoundSpec({p: checkpoint_root / p for p in get_task(c).children}, checkpoint_root / c)
                        for c in ("picking", "placing")}, "meta_policy": str(checkpoint_root / "pick_and_place")},
        {"primitives": {"picking": checkpoint_root / "picking", "placing": {"reaching": None}}},
    ]
    for kwargs in forms:
        rows = _outputs(build_compound_controller("pick_and_place", policy_period=None, **kwargs), obs)
        for got, want in zip(rows, reference):
            assert got.keys() == want.keys()
            for name in want:  # bit for bit: the same numpy policies in the same systems
                np.testing.assert_array_equal(got[name], want[name], err_msg=f"{kwargs}: {name}")


def test_a_checkpoint_is_loaded_once_and_again_when_rewritten(checkpoint_root, monkeypatch):
    loads = []
    real = hierarchy.load_policy
    monkeypatch.setattr(hierarchy, "load_policy", lambda *a, **k: loads.append(a[0]) or real(*a, **k))
    hierarchy._LOADED.clear()
    first = policy_tree("pick_and_place", "shipped")
    second = tree_from_sources("pick_and_place")
    assert sorted(p.name for p in loads) == ["grasping", "pick_and_place", "picking", "placing", "reaching",
                                            "releasing"]  # six checkpoints, reaching under two parents once
    reaching = first.nodes()["reaching"]
    assert isinstance(reaching.policy, NumpyGaussianPolicy) and isinstance(first.meta_policy, NumpyWeightsPolicy)
    assert second.nodes()["reaching"].policy is reaching.policy
    save_random_policy(checkpoint_root, "reaching", seed=99)  # written again: another policy
    third = policy_tree("pick_and_place", "shipped")
    assert len(loads) == 7 and third.nodes()["reaching"].policy is not reaching.policy
    obs = _observations("reaching", 1)[0]
    assert not np.array_equal(third.nodes()["reaching"].policy(obs)[0], reaching.policy(obs)[0])


def test_torch_modules_and_callables_become_numpy_callables_once():
    spec = get_task("reaching")
    actor = GaussianActor(spec.observation_dim, spec.action_dim, (8,))
    tree = tree_from_sources("picking", {"reaching": actor, "grasping": ScriptedGrasping()}, "scripted")
    reaching, grasping = tree.children
    assert isinstance(reaching.policy, NumpyGaussianPolicy) and reaching.source == "callable"
    assert isinstance(grasping.policy, ScriptedGrasping)
    obs = _observations("reaching", 1)[0]
    with torch.no_grad():
        mean, _ = actor(torch.tensor(obs, dtype=torch.float32)[None])
    np.testing.assert_allclose(reaching.policy(obs)[0], mean[0].double().numpy(), rtol=1e-5, atol=1e-6)


def test_the_env_takes_a_tree_and_gives_the_episode_of_the_sources_it_replaces():
    tree = policy_tree("picking", "scripted")
    runs = []
    for primitives in (tree, "scripted"):
        env = gym.make("hpc_drake/Picking-v0", mode="meta", primitives=primitives, deterministic=False)
        obs, _ = env.reset(seed=3)
        run = [obs]
        for _ in range(8):
            obs, reward, _, _, info = env.step(tree.weights(obs).astype(np.float32))
            run += [obs, reward, info["action_mean"], info["action_std"]]
        env.close()
        runs.append(run)
    for a, b in zip(*runs):
        np.testing.assert_array_equal(a, b)
    # the env's action is the top weights: the tree's own top meta-policy is left out
    env = gym.make("hpc_drake/Picking-v0", mode="meta", primitives=tree).unwrapped
    names = {s.get_name() for s in env.controller.GetSystems()}
    assert "picking_weights_input" in names and "picking_meta_policy" not in names
    env.close()
    with pytest.raises(ValueError, match="the policy tree composes 'picking' by 'hpc'"):
        gym.make("hpc_drake/Picking-v0", mode="meta", primitives=tree, composition="mcp")
    with pytest.raises(ValueError, match="the policy tree is of 'picking', not of 'placing'"):
        gym.make("hpc_drake/Placing-v0", mode="meta", primitives=tree)


def test_a_tree_holds_its_rules_and_checks_its_shape():
    mcp = policy_tree("pick_and_place", "scripted", composition="mcp")
    assert {n.composition for n in mcp.nodes().values() if isinstance(n, TaskNode)} == {"mcp"}
    with pytest.raises(ValueError, match="do not pass primitives, composition with it"):
        build_compound_controller(mcp, primitives="scripted", composition="hpc")
    with pytest.raises(ValueError, match=r"children must be the nodes of \['reaching', 'grasping'\]"):
        TaskNode("picking", (GaussianLeaf("grasping", ScriptedGrasping()),), None)
    with pytest.raises(ValueError, match="'reaching' is a level-1 skill; it takes a GaussianLeaf"):
        TaskNode("reaching", ())
    with pytest.raises(ValueError, match="'picking' is a compound task"):
        GaussianLeaf("picking", ScriptedReaching())
    with pytest.raises(ValueError, match="weights input is only for the outermost controller"):
        TaskNode("pick_and_place", (policy_tree("picking", "scripted").with_weights_input(),
                                    policy_tree("placing", "scripted")), None)
    with pytest.raises(ValueError, match="unknown composition rule 'sum'"):
        policy_tree("picking", "scripted", composition="sum")
    with pytest.raises(ValueError, match="has no meta-policy"):
        policy_tree("picking", "scripted").with_weights_input().weights(_observations("picking", 1)[0])
    # all-zero weights from a meta-policy are the uniform weights, as in the env
    zero = TaskNode("picking", policy_tree("picking", "scripted").children, lambda obs: np.zeros(2))
    np.testing.assert_array_equal(zero.weights(_observations("picking", 1)[0]), [0.5, 0.5])


def test_the_systems_layer_loads_no_checkpoint():
    """The systems take numpy callables; loading checkpoints (and their torch networks) is above."""
    code = ("import sys, hpc_drake.systems; "
            "print(sorted(m for m in ('hpc_drake.checkpoints', 'hpc_drake.rl.networks', 'hpc_drake.hierarchy') "
            "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
