"""benchmarks/release_errors.py: its probes' arguments are checked before any episode runs, and
the place-pose probe reaches the reaching target placing shows its primitives."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from hpc_drake.robot import scene
from hpc_drake.tasks import placing
from hpc_drake.tasks.base import R_DOWN, grasp_ee_position
from hpc_drake.tasks.features import Snapshot

PATH = Path(__file__).resolve().parents[1] / "benchmarks" / "release_errors.py"


def _import():
    spec = importlib.util.spec_from_file_location("release_errors", PATH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture
def release_errors(monkeypatch):
    """The module, with `load` (the first long step) failing the test if it is reached."""
    module = _import()
    monkeypatch.setattr(placing, "PLACE_CLEARANCE", placing.PLACE_CLEARANCE)  # restored after the test
    monkeypatch.setattr(placing, "CARRY_FLAT", placing.CARRY_FLAT)
    monkeypatch.setattr(module, "load", lambda *a: pytest.fail("an episode ran after a bad argument"))
    return module


@pytest.mark.parametrize("argv, message", [
    (["--carry-flat", "-0.01"], "--carry-flat must be in [0, 0.1] m, got -0.01"),
    (["--place-clearance", "0.5"], "--place-clearance must be in [0, 0.1] m, got 0.5"),
    (["--hold-until-within", "0.2"], "--hold-until-within must be in (0, 0.06) m, got 0.2"),
    (["--episodes", "0"], "--episodes must be >= 1, got 0"),
    (["--primitive", "releasing"], "--primitive takes NAME=DIR"),
])
def test_bad_probe_arguments_stop_before_any_episode(release_errors, capsys, argv, message):
    with pytest.raises(SystemExit):
        release_errors.main(argv)
    assert message in capsys.readouterr().err


def test_the_place_pose_probe_moves_placings_reaching_target(release_errors, monkeypatch):
    destination = np.array([0.40, 0.30, scene.BOX_REST_Z])
    box = destination + [0.03, 0.0, 0.05]  # 3 cm out in xy: inside the default CARRY_FLAT (5 cm)
    ee = grasp_ee_position(box, R_DOWN)
    snap = Snapshot(touch=True, ee_position=ee, ee_rotation=R_DOWN, finger_angle=0.7, object_position=box,
                    object_velocity=np.zeros(3), destination=destination,
                    reach_target_position=ee, reach_target_rotation=R_DOWN)
    default_clearance = placing.PLACE_CLEARANCE
    low, _ = placing.place_target(snap)
    np.testing.assert_allclose(low, grasp_ee_position(destination + [0, 0, default_clearance], R_DOWN))
    # the run's overrides are what place_target reads: 2 cm clearance, and the pose low only within
    # 1 cm, so at 3 cm the carry rise 0.5 x (3 - 1) cm = 1 cm adds to it
    monkeypatch.setattr(release_errors, "load", lambda *a: (_ for _ in ()).throw(RuntimeError("stop")))
    with pytest.raises(RuntimeError, match="stop"):
        release_errors.main(["--place-clearance", "0.02", "--carry-flat", "0.01"])
    high, _ = placing.place_target(snap)
    np.testing.assert_allclose(high - low, [0.0, 0.0, 0.02 + 0.5 * 0.02 - default_clearance], atol=1e-12)


def test_a_replaced_compound_takes_its_meta_policy_from_the_given_checkpoint(release_errors):
    shipped_placing = str(Path(__file__).resolve().parents[1] / "training" / "checkpoints" / "placing")
    tree = release_errors.replaced_tree("pick_and_place", {"placing": shipped_placing})
    picking, placing_node = tree.children
    assert placing_node.task == "placing" and placing_node.source == shipped_placing
    assert picking.source != shipped_placing and [c.task for c in placing_node.children] == ["reaching", "releasing"]


def test_a_replacement_outside_the_tree_is_refused_before_the_env_is_built():
    shipped = Path(__file__).resolve().parents[1] / "training" / "checkpoints" / "pick_and_place"
    with pytest.raises(SystemExit, match=r"--primitive pick_and_place: not below 'pick_and_place' \(its tree has \['grasping', "):
        _import().load(shipped, {"pick_and_place": "somewhere"})
