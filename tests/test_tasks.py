"""The tasks' rewards, success checks and shaping on hand-made snapshots (no simulation)."""

from __future__ import annotations

import numpy as np
import pytest

from hpc_drake.robot import scene
from hpc_drake.tasks import grasping, make_task, pick_and_place, reaching, releasing
from hpc_drake.tasks.base import R_DOWN, grasp_ee_position
from hpc_drake.tasks.features import Snapshot, observation, rotation_from_6d, rotation_to_6d
from hpc_drake.tasks.spec import get_task

BOX = np.array([0.65, 0.0, scene.BOX_REST_Z])
DEST = np.array([0.40, 0.30, scene.BOX_REST_Z + 0.02])


def snap(ee=(0.5, 0.0, 0.3), box=BOX, touch=False, R=R_DOWN, target=(0.5, 0.0, 0.3),
         velocity=(0, 0, 0), finger=0.0):
    return Snapshot(touch=touch, ee_position=np.array(ee, float), ee_rotation=np.asarray(R, float),
                    finger_angle=finger, object_position=np.array(box, float),
                    object_velocity=np.array(velocity, float), destination=DEST,
                    reach_target_position=np.array(target, float), reach_target_rotation=R_DOWN)


def test_rotation_6d_round_trip():
    R = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # 90 deg about z
    np.testing.assert_array_equal(rotation_to_6d(R), [0, 1, 0, -1, 0, 0])
    np.testing.assert_allclose(rotation_from_6d(rotation_to_6d(R)), R, atol=1e-15)


def test_observation_is_the_features_in_table_order():
    s = snap(touch=True, finger=0.7)
    obs = observation(get_task("grasping"), s)
    # touch, ee_position, ee_orientation (6), finger_angle, object_position
    np.testing.assert_array_equal(obs, np.concatenate([[1.0], s.ee_position, rotation_to_6d(R_DOWN),
                                                       [0.7], BOX]))


def test_reaching_dense_reward_and_success_bonus():
    task = make_task("reaching")
    task.begin(snap(ee=(0.5, 0.0, 0.3)))
    # 10 cm away, aligned: exp(-5 * 0.1) + 0.5 * exp(0) = 0.6065 + 0.5
    outcome = task.step(snap(ee=(0.5, 0.1, 0.3)))
    assert outcome.reward == pytest.approx(np.exp(-0.5) + 0.5) and not outcome.terminated
    # within 2.5 cm and 30 deg at the second step: +200 - 0.1 * 2, episode ends
    outcome = task.step(snap(ee=(0.5, 0.02, 0.3)))
    assert outcome.success and outcome.terminated and outcome.reward == pytest.approx(199.8)


def test_reaching_penalises_the_table_and_the_base():
    task = make_task("reaching")
    task.begin(snap())
    low = task.step(snap(ee=(0.5, 0.0, 0.02), target=(0.5, 0.0, 0.3))).reward
    assert low == pytest.approx(np.exp(-5 * 0.28) + 0.5 - reaching.PENALTY)


def test_shaping_telescopes_and_leaves_success_alone():
    plain, shaped = make_task("reaching"), make_task("reaching", reward_shaping=True)
    path = [snap(ee=(0.5, y, 0.3)) for y in (0.3, 0.2, 0.1, 0.05, 0.0)]
    for task in (plain, shaped):
        task.begin(path[0])
    total = 0.0
    for s in path[1:]:
        a, b = plain.step(s), shaped.step(s)
        assert a.success == b.success and a.terminated == b.terminated
        total += b.reward - a.reward
    # sum of potential differences = potential(end) - potential(start) = 20 * 0.3 m
    assert total == pytest.approx(reaching.SHAPING_DISTANCE * 0.3)
    assert b.success


def test_grasping_success_drop_and_leaving():
    task = make_task("grasping")
    grasp = grasp_ee_position(BOX)
    task.begin(snap(ee=grasp + [0, 0, 0.05]))
    lifted = BOX + [0, 0, 0.07]
    outcome = task.step(snap(ee=grasp + [0, 0, 0.07], box=lifted, touch=True))
    assert outcome.success and outcome.reward == pytest.approx(200 - 0.1)
    task.begin(snap(ee=grasp + [0, 0, 0.05]))
    task.step(snap(ee=grasp + [0, 0, 0.03], box=BOX + [0, 0, 0.03], touch=True))  # lifted 3 cm
    dropped = task.step(snap(ee=grasp + [0, 0, 0.03], box=BOX, touch=False))
    assert dropped.terminated and not dropped.success and dropped.info["failure"] == "drop"
    task.begin(snap(ee=grasp + [0, 0, 0.05]))
    left = task.step(snap(ee=grasp + [0, 0, 0.3]))
    assert left.terminated and left.reward == -20.0 and left.info["failure"] == "left the object"


def test_releasing_is_sparse_and_checks_placement():
    task = make_task("releasing")
    held = snap(box=DEST + [0, 0, 0.02], touch=True)
    task.begin(held)
    assert task.step(held).reward == 0.0
    on_table = DEST.copy()
    on_table[2] = scene.BOX_REST_Z
    still_held = task.step(snap(box=on_table, touch=True))  # at rest but still touched
    assert not still_held.success and not still_held.terminated
    moving = task.step(snap(box=on_table, velocity=(0.2, 0, 0)))
    assert not moving.success
    placed = task.step(snap(box=on_table + [0.03, 0, 0]))  # 3 cm off: inside the 4 cm
    assert placed.success and placed.reward == pytest.approx(200 - 0.4)
    task.begin(held)
    missed = task.step(snap(box=on_table + [0.05, 0, 0]))
    assert missed.terminated and missed.reward == -20.0
    assert releasing.SUCCESS_XY == 0.04


@pytest.mark.parametrize("name", ["pick_and_place", "pick_and_place_level1"])
def test_pick_and_place_rewards_the_pick_once_then_the_place(name):
    task = make_task(name)
    task.begin(snap())
    assert task.step(snap(box=BOX + [0, 0, 0.01], touch=True)).reward == 0.0  # not off the table yet
    first = task.step(snap(box=BOX + [0, 0, 0.03], touch=True))
    assert first.reward == pick_and_place.PICK_REWARD and first.info["picked"]
    assert task.step(snap(box=BOX + [0, 0, 0.05], touch=True)).reward == 0.0
    on_table = DEST.copy()
    on_table[2] = scene.BOX_REST_Z
    done = task.step(snap(box=on_table))
    assert done.success and done.reward == pytest.approx(pick_and_place.PLACE_REWARD - 0.1 * 4)


@pytest.mark.parametrize("name", ["picking", "placing", "pick_and_place", "pick_and_place_level1"])
def test_reach_target_rules(name):
    task = make_task(name)
    p, R = task.reach_target(snap(), np.zeros(3), np.eye(3))
    np.testing.assert_array_equal(R, R_DOWN)
    def held(box):  # the box at the nominal grasp point
        return snap(ee=grasp_ee_position(box), box=box, touch=True)

    if name == "placing":  # the box 0.39 m from the destination: carried 6 cm higher
        p, _ = task.reach_target(held(BOX + [0, 0, 0.05]), np.zeros(3), np.eye(3))
        np.testing.assert_allclose(p, grasp_ee_position(DEST + [0, 0, 0.01 + 0.06]))
        for off, rise in ((0.04, 0.0), (0.09, 0.02)):  # 0.5 x the distance beyond 5 cm
            over = held(DEST + [off, 0.0, 0.05])
            np.testing.assert_allclose(task.reach_target(over, np.zeros(3), np.eye(3))[0],
                                       grasp_ee_position(DEST + [0, 0, 0.01 + rise]))
    else:  # the pre-grasp pose 12 cm above the grasp
        np.testing.assert_allclose(p, grasp_ee_position(BOX) + [0, 0, 0.12])
    if name.startswith("pick_and_place"):  # once the box is in the hand and off the table: the place pose
        lifted = BOX + [0, 0, 0.05]
        p, _ = task.reach_target(snap(ee=grasp_ee_position(lifted), box=lifted, touch=True),
                                 np.zeros(3), np.eye(3))
        np.testing.assert_allclose(p, grasp_ee_position(DEST + [0, 0, 0.07]))


def test_place_target_follows_the_box_in_the_hand():
    """A real grasp holds the box off the nominal point: the place pose carries that offset, so
    the box (not the nominal grasp point) ends 1 cm above the destination."""
    task = make_task("placing")
    box = DEST + [0.0, 0.0, 0.03]  # right above the destination: no carry rise
    off = np.array([0.02, 0.0, 0.015])  # in the ee frame
    ee = grasp_ee_position(box, R_DOWN) - R_DOWN @ off
    p, _ = task.reach_target(snap(ee=ee, box=box, touch=True), np.zeros(3), np.eye(3))
    np.testing.assert_allclose(p, grasp_ee_position(DEST + [0, 0, 0.01]) - R_DOWN @ off, atol=1e-12)
    # the same once let go (no jump when the fingers open); an implausible offset is capped at 4 cm
    p, _ = task.reach_target(snap(ee=ee, box=box, touch=False), np.zeros(3), np.eye(3))
    np.testing.assert_allclose(p, grasp_ee_position(DEST + [0, 0, 0.01]) - R_DOWN @ off, atol=1e-12)
    far = grasp_ee_position(box, R_DOWN) - R_DOWN @ np.array([0.3, 0.0, 0.0])
    p, _ = task.reach_target(snap(ee=far, box=box, touch=True), np.zeros(3), np.eye(3))
    np.testing.assert_allclose(p, grasp_ee_position(DEST + [0, 0, 0.01]) - R_DOWN @ [0.04, 0, 0], atol=1e-12)


def test_unknown_task_raises():
    with pytest.raises(ValueError, match="unknown task 'stacking'"):
        make_task("stacking")


def test_grasping_pays_the_height_gain_once():
    """Holding the box just under the success height earns no more lift reward."""
    task = make_task("grasping")
    grasp = grasp_ee_position(BOX)
    task.begin(snap(ee=grasp, touch=True))
    held = dict(ee=grasp + [0, 0, 0.069], box=BOX + [0, 0, 0.069], touch=True)
    first, second = task.step(snap(**held)), task.step(snap(**held))
    assert first.reward - second.reward == pytest.approx(grasping.LIFT_WEIGHT * 0.069)
    assert second.reward == pytest.approx(1.0 + 0.5 + 0.5)  # at the grasp, pointing down, touching


def test_placing_pays_less_for_a_box_at_rest_off_the_centre():
    """200 x (1 - 0.5 d / 4 cm) - 0.1 per step, at rest within releasing's tolerance; the yawed
    variant keeps the flat bonus its experiments trained with; the success check is unchanged."""
    rest = np.array([DEST[0], DEST[1], scene.BOX_REST_Z])
    for name, d, expected in [("placing", 0.0, 199.9), ("placing", 0.02, 149.9), ("placing", 0.039, 102.4),
                              ("releasing", 0.02, 199.9)]:
        task = make_task(name)
        task.begin(snap(box=rest + [0, 0, 0.05], touch=True))
        outcome = task.step(snap(box=rest + [d, 0, 0], touch=False))
        assert outcome.success and outcome.reward == pytest.approx(expected), (name, d)
    task = make_task("placing")
    task.begin(snap(box=rest + [0, 0, 0.05], touch=True))
    outcome = task.step(snap(box=rest + [0.041, 0, 0], touch=False))
    assert not outcome.success and outcome.reward == task.failure_penalty  # misplaced, as releasing
    assert make_task("placing_yawed").precision_share == 0.0
