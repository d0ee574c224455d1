"""The demo (hpc-drake demo), the policy resolution it shares (hpc_drake.hierarchy), diagrams.

(That the scripted level-3 controller's weights sum to 1 at every level is in test_systems.)
"""

import argparse
import json

import matplotlib.pyplot as plt
import numpy as np
import pytest
import torch

from hpc_drake import checkpoints, demo
from hpc_drake.checkpoints import CheckpointError
from hpc_drake.hierarchy import GaussianLeaf, policy_tree
from hpc_drake.systems import ScriptedGrasping, ScriptedPickAndPlaceMeta, ScriptedPickingMeta, build_compound_controller
from hpc_drake.systems.compound import neutral_observation
from policy_checkpoints import save_random_policy


def _save(root, task, seed=0):
    """A small random checkpoint for `task` (primitive or meta-policy) under root/task."""
    return save_random_policy(root, task, seed, training_steps=123, evaluation={"success_rate": 0.5})


def test_auto_uses_the_checkpoints_that_exist_and_scripted_policies_elsewhere(tmp_path):
    _save(tmp_path, "reaching")
    top = _save(tmp_path, "pick_and_place")
    tree = policy_tree("pick_and_place", "auto", checkpoint_root=tmp_path)
    nodes = tree.nodes()
    assert list(nodes) == ["pick_and_place", "picking", "placing", "reaching", "grasping", "releasing"]
    assert {t for t, n in nodes.items() if n.source != "scripted"} == {"pick_and_place", "reaching"}
    assert nodes["reaching"].source == str(tmp_path / "reaching")
    assert nodes["reaching"].detail == "123 steps, success 0.50"
    # one reaching node (one loaded checkpoint) under both level-2 skills; scripted meta-policies for them
    picking, placing = tree.children
    assert picking.children[0] is placing.children[0] is nodes["reaching"]
    assert isinstance(picking.meta_policy, ScriptedPickingMeta) and isinstance(picking.children[1].policy,
                                                                               ScriptedGrasping)
    obs = neutral_observation("pick_and_place")
    with torch.no_grad():
        expected = top(torch.tensor(obs, dtype=torch.float32)[None])[0].double().numpy()
    np.testing.assert_allclose(tree.weights(obs), expected, rtol=1e-6)
    assert "| reaching | 1 | primitive | checkpoint " in tree.describe()
    assert "| grasping | 1 | primitive | scripted |" in tree.describe()
    assert tree.as_dict()["pick_and_place"] == {"level": 3, "kind": "meta_policy", "detail": "123 steps, success 0.50",
                                                "source": str(tmp_path / "pick_and_place")}
    # the tree is what build_compound_controller takes
    controller = build_compound_controller(tree, policy_period=None)
    context = controller.CreateDefaultContext()
    controller.GetInputPort("observation").FixValue(context, obs)
    np.testing.assert_allclose(controller.GetOutputPort("weights").Eval(context), expected, rtol=1e-6)


def test_scripted_and_shipped_modes_and_bad_input(tmp_path):
    _save(tmp_path, "reaching")
    scripted = policy_tree("pick_and_place", "scripted", checkpoint_root=tmp_path)
    assert all(n.source == "scripted" for n in scripted.nodes().values())
    np.testing.assert_array_equal(scripted.weights(neutral_observation("pick_and_place")),
                                  ScriptedPickAndPlaceMeta()(neutral_observation("pick_and_place")))
    with pytest.raises(CheckpointError, match=r"pick_and_place/policy.json does not exist"):
        policy_tree("pick_and_place", "shipped", checkpoint_root=tmp_path)
    with pytest.raises(ValueError, match="mode must be one of"):
        policy_tree("pick_and_place", "trained")
    level_one = policy_tree("reaching", "auto", checkpoint_root=tmp_path)
    assert isinstance(level_one, GaussianLeaf) and level_one.source == str(tmp_path / "reaching")
    # a checkpoint that is there but broken is an error, never silently replaced by a script
    (tmp_path / "grasping").mkdir()
    (tmp_path / "grasping" / "policy.json").write_text("{not json")
    with pytest.raises(CheckpointError, match="grasping/policy.json: corrupt JSON"):
        policy_tree("pick_and_place", "auto", checkpoint_root=tmp_path)


def test_demo_writes_its_files_for_one_scripted_episode(tmp_path):
    out = tmp_path / "demo"
    args = argparse.Namespace(out=str(out), episodes=1, seed=0, primitives="scripted")
    assert demo.run(args) == 0
    for name in ("success.md", "success.json", "weights.png", "frames.png", "episode.html", "hierarchy.svg",
                 "hierarchy.png"):
        assert (out / name).stat().st_size > 0, name
    result = json.loads((out / "success.json").read_text())
    [episode] = result["episodes"]
    # frames.png: a frame at the reset and every FRAME_EVERY s (20 steps of 50 ms), 8 to a row
    count = 1 + episode["length"] // round(demo.FRAME_EVERY / 0.05)
    cols, rows = min(count, 8), -(-count // 8)
    height, width = plt.imread(out / "frames.png").shape[:2]
    assert width / height == pytest.approx(2 * cols / (2 * 0.75 * rows + 0.5), rel=0.15)
    assert episode["seed"] == 0 and result["mode"] == "scripted"
    assert episode["success"] and result["successes"] == 1  # the scripted hierarchy places the box
    assert result["policies"]["reaching"]["source"] == "scripted"
    table = (out / "success.md").read_text()
    assert f"| 0 | 0 | yes | {episode['episode_return']:.1f} | {episode['length']} |" in table
    assert "set_animation" in (out / "episode.html").read_text()  # the recording is in the page
    assert "pick_and_place_controller" in (out / "hierarchy.svg").read_text()


def test_demo_without_checkpoints_in_shipped_mode_fails_with_the_path(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(checkpoints, "DEFAULT_CHECKPOINT_ROOT", tmp_path / "none")
    args = argparse.Namespace(out=str(tmp_path / "demo"), episodes=1, seed=0, primitives="shipped")
    assert demo.run(args) == 2
    assert "none/pick_and_place/policy.json does not exist" in capsys.readouterr().err
    assert demo.run(argparse.Namespace(out=str(tmp_path), episodes=0, seed=0, primitives="scripted")) == 2


def test_demo_out_under_a_dangling_symlink_is_a_one_line_error(tmp_path, capsys):
    (tmp_path / "runs").symlink_to(tmp_path / "gone")
    args = argparse.Namespace(out=str(tmp_path / "runs" / "demo"), episodes=1, seed=0, primitives="scripted")
    assert demo.run(args) == 2
    [line] = capsys.readouterr().err.splitlines()
    assert line == f"hpc-drake demo: error: --out '{tmp_path}/runs/demo/success.json' cannot be written: File exists"


def test_three_levels_are_nested_diagrams():
    controller = build_compound_controller("pick_and_place", primitives="scripted")
    inner = {s.get_name(): s for s in controller.GetSystems()}
    picking = inner["picking_controller"]
    assert hasattr(picking, "GetSystems")  # level 2 is a Diagram inside level 3 ...
    leaves = {s.get_name() for s in picking.GetSystems()}
    assert {"reaching_primitive", "grasping_primitive", "picking_meta_policy"} <= leaves  # ... over level 1
    # below level 2 only the sievers are Diagrams (a C++ selection inside each)
    assert {s.get_name() for s in picking.GetSystems() if hasattr(s, "GetSystems")} == {
        "reaching_siever", "grasping_siever"}


def test_diagram_registry_has_the_controllers_and_envs(tmp_path):
    from hpc_drake import diagrams

    diagrams._load_plugins()
    tasks = ("reaching", "grasping", "releasing", "picking", "placing", "pick_and_place")
    assert {f"{t}_env" for t in tasks} | {"picking_controller", "placing_controller",
                                          "pick_and_place_controller"} <= set(diagrams.DIAGRAMS)
    assert diagrams.MAX_DEPTHS["pick_and_place_env"] == 1
    svg, png = diagrams.render(diagrams.DIAGRAMS["placing_controller"](), tmp_path / "a", "placing_controller")
    assert "placing_composer" in svg.read_text() and png.stat().st_size > 0
    # the same file whatever was built before (Drake's system ids are global counters)
    diagrams.DIAGRAMS["picking_controller"]()
    again, _ = diagrams.render(diagrams.DIAGRAMS["placing_controller"](), tmp_path / "b", "placing_controller")
    assert again.read_text() == svg.read_text()
