"""placing_bin (hpc_drake/tasks/placing_bin.py): its walls, start and env, and that the walls stop
a box carried at reaching's height where without them it reaches the destination."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import hpc_drake  # noqa: F401  (registers the envs)
from hpc_drake.control.action_to_target import POSITION_SCALE
from hpc_drake.robot import scene
from hpc_drake.tasks import make_task
from hpc_drake.tasks.placing import PLACE_CLEARANCE, CARRY_RISE, START_HEIGHT_LOW
from hpc_drake.tasks.placing_bin import START_CLEARANCE, START_HEIGHT_HIGH, PlacingBinTask, outside_bin
from hpc_drake.tasks.spec import get_task

TASK = "placing_bin"
INNER, WALL, HEIGHT = scene.BIN_INNER_HALF_WIDTH, scene.BIN_WALL_THICKNESS, scene.BIN_WALL_HEIGHT


def test_placing_bin_walls_stand_above_what_reaching_carries_the_box_at_and_leave_room_inside():
    # reaching's target holds the box centre at most 7 cm above the destination (box centre
    # 0.02 above its rest height): its bottom at most 9 cm off the table, 3 cm below the walls' top
    highest_bottom = scene.DESTINATION_CENTER[2] + PLACE_CLEARANCE + CARRY_RISE - scene.BOX_SIZE[2] / 2
    assert highest_bottom == pytest.approx(0.09) and HEIGHT - highest_bottom >= 0.03
    # a destination anywhere in its range is at least 8 cm from every inner face
    assert INNER - scene.DESTINATION_HALF_RANGE[0] == pytest.approx(0.08)
    assert scene.BIN_CENTER_XY == scene.DESTINATION_CENTER[:2]
    assert get_task(TASK).features == get_task("placing").features
    assert get_task(TASK).children == ("reaching", "releasing")


def test_outside_bin_by_hand():
    cx, cy = scene.BIN_CENTER_XY
    edge = INNER + WALL + scene.BOX_SIZE[0] / 2 + START_CLEARANCE  # 0.197 m from the centre
    assert edge == pytest.approx(0.197)
    assert outside_bin([cx + edge + 1e-6, cy]) and outside_bin([cx, cy - edge - 1e-6])
    assert not outside_bin([cx + edge - 1e-3, cy + edge - 1e-3])  # a corner: inside along both axes
    assert not outside_bin([cx, cy])


def test_placing_bin_starts_outside_the_bin_low_and_otherwise_as_placing():
    task = make_task(TASK)
    for seed in range(100):
        start = task.sample_start(np.random.default_rng(seed))
        assert outside_bin(start.box_position[:2]) and start.box_held
        lift = start.box_position[2] - scene.BOX_REST_Z
        assert START_HEIGHT_LOW <= lift <= START_HEIGHT_HIGH
        assert np.max(np.abs(start.destination[:2] - scene.DESTINATION_CENTER[:2])) <= scene.DESTINATION_HALF_RANGE[0]
    # everything else is placing's: the same success rule and reaching target
    assert PlacingBinTask.evaluate is make_task("placing").__class__.evaluate
    assert PlacingBinTask.reach_target is make_task("placing").__class__.reach_target


def test_only_placing_bin_builds_the_walls():
    from pydrake.systems.framework import DiagramBuilder

    from hpc_drake.robot.workcell import make_workcell

    counts = {}
    for with_bin in (False, True):
        builder = DiagramBuilder()
        wc = make_workcell(builder, with_bin=with_bin)
        inspector = wc.scene_graph.model_inspector()
        names = {inspector.GetName(g) for g in inspector.GetAllGeometryIds()}
        counts[with_bin] = len(names)
        walls = sorted(n for n in names if n.startswith("bin_wall"))
        assert wc.has_bin == with_bin
        assert walls == (sorted([f"bin_wall_{i}" for i in range(4)] + [f"bin_wall_{i}_visual" for i in range(4)])
                         if with_bin else [])
        assert wc.plant.num_positions() == 6 + 3 + 7 + 7  # arm, fingers, box, marker: the walls are welded
    assert counts[True] == counts[False] + 8
    assert not make_task("placing").with_bin and make_task(TASK).with_bin


def _carry_towards_destination(env, seed: int, steps: int = 40):
    """Reset, then carry the held box straight at the destination at its start height (the
    gripper kept closed): the box's positions."""
    obs, _ = env.reset(seed=seed)
    base = env.unwrapped
    path = []
    for _ in range(steps):
        snap = base.snapshot()
        path.append(np.array(snap.object_position))
        delta = np.array(snap.destination[:2]) - path[-1][:2]
        action = np.zeros(7, np.float32)
        action[:2] = np.clip(delta / POSITION_SCALE, -0.5, 0.5)
        action[6] = 1.0
        env.step(action)
    return np.array(path)


def test_the_walls_stop_a_box_carried_low_where_without_them_it_reaches_the_destination(monkeypatch):
    seed = 100000
    env = gym.make("hpc_drake/PlacingBin-v0", mode="flat")
    try:
        walled = _carry_towards_destination(env, seed)
    finally:
        env.close()
    monkeypatch.setattr(PlacingBinTask, "with_bin", False)
    env = gym.make("hpc_drake/PlacingBin-v0", mode="flat")
    try:
        assert not env.unwrapped.station.workcell.has_bin
        free = _carry_towards_destination(env, seed)
    finally:
        env.close()
    np.testing.assert_allclose(walled[0], free[0], atol=1e-12)  # the same start
    centre = np.asarray(scene.BIN_CENTER_XY)
    walled_reach = np.max(np.abs(walled[:, :2] - centre), axis=1)
    free_reach = np.max(np.abs(free[:, :2] - centre), axis=1)
    assert walled[:, 2].max() - scene.BOX_SIZE[2] / 2 < HEIGHT  # carried below the walls' top ...
    # ... the box never gets past the outer face's reach (its half-size out, 5 mm of give) ...
    assert walled_reach.min() > INNER + WALL + scene.BOX_SIZE[0] / 2 - 0.005
    # ... where without the walls the same motion carries it well inside
    assert free_reach.min() < INNER - 0.05


def test_placing_bin_env_passes_check_env():
    from gymnasium.utils.env_checker import check_env

    for mode in ("meta", "flat"):
        env = gym.make("hpc_drake/PlacingBin-v0", mode=mode, **({"primitives": "scripted"} if mode == "meta" else {}))
        try:
            check_env(env.unwrapped, skip_render_check=True)
            assert env.unwrapped.station.workcell.has_bin
        finally:
            env.close()
