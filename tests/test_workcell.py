"""The workcell: ready pose, grasp constants, box at rest, scripted pick, resets, features."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from hpc_drake.control.station import build_station
from hpc_drake.robot import scene
from hpc_drake.robot.grasp import FINGER_CONTACT_ANGLE, GRASP_DEPTH, GRASP_Y_OFFSET, compute_grasp
from hpc_drake.robot.ready_pose import compute_ready_q
from hpc_drake.control.scripted_pick import run_scripted_pick
from hpc_drake.robot.workcell import make_workcell


@pytest.fixture(scope="module")
def station():
    diagram, station = build_station()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    diagram.GetInputPort("action").FixValue(context, np.zeros(7))
    simulator.Initialize()
    default = context.Clone()
    return diagram, station, simulator, default


def fresh(station_fixture):
    """Fast reset: copy the stored default context into the simulator's context."""
    diagram, station, simulator, default = station_fixture
    context = simulator.get_mutable_context()
    context.SetTimeStateAndParametersFrom(default)  # time back to 0: the simulator must know
    simulator.Initialize()
    return context


def test_ready_pose_is_ik_of_the_named_ee_pose():
    np.testing.assert_allclose(compute_ready_q(), scene.READY_Q, atol=1e-4)
    builder = DiagramBuilder()
    wc = make_workcell(builder)
    context = wc.plant.CreateDefaultContext()
    p, R = wc.ee_pose(context)
    np.testing.assert_allclose(p, scene.READY_EE_POSITION, atol=1e-4)
    assert R[:, 2] @ [0, 0, -1] > 0.9999  # pointing down
    assert wc.finger_angle(context) == 0.0 and not wc.touch(context)


def test_grasp_constants_match_the_geometry():
    angles, points = compute_grasp(GRASP_DEPTH, GRASP_Y_OFFSET, tol=1e-5)
    np.testing.assert_allclose(angles, FINGER_CONTACT_ANGLE, atol=2e-3)
    assert np.all(np.abs(points[:, 2] - 0.034) < 0.002)  # fingertips close at ee z ~ 0.034


def test_box_at_rest_stays_put(station):
    diagram, st, simulator, _ = station
    context = fresh(station)
    pc = st.plant_context(context)
    p0, _ = st.workcell.box_pose(pc)
    simulator.AdvanceTo(context.get_time() + 5.0)
    p, _ = st.workcell.box_pose(pc)
    assert np.linalg.norm(p - p0) < 1e-3
    assert abs(p[2] - scene.BOX_REST_Z) < 1e-3
    np.testing.assert_allclose(st.workcell.destination(pc), scene.DESTINATION_CENTER, atol=1e-9)


def test_scripted_pick_lifts_and_holds(station):
    diagram, st, simulator, _ = station
    fresh(station)
    result = run_scripted_pick(simulator, diagram, st, box_xy=(0.65, 0.05))
    assert result.lifted, result
    assert result.hold_height_min >= 0.07 and result.hold_duration >= 2.0
    assert result.touch[-1]


def test_box_held_reset_keeps_the_box_in_the_hand(station):
    diagram, st, simulator, _ = station
    context = fresh(station)
    pc = st.plant_context(context)
    st.reset(context, arm_q=scene.READY_Q, box_held=True, destination=[0.4, 0.3, 0.05])
    simulator.Initialize()  # re-latches the controllers on the new state, as reset() did
    p_box0 = st.workcell.box_pose(pc)[0]
    simulator.AdvanceTo(context.get_time() + 0.05)
    assert st.workcell.touch(pc)  # contact results: from the first step after the reset
    simulator.AdvanceTo(context.get_time() + 2.0)
    p_ee, R = st.workcell.ee_pose(pc)
    p_box = st.workcell.box_pose(pc)[0]
    assert st.workcell.touch(pc)
    # still in the hand, not dropped (SAP's regularised friction lets it creep a few mm/s)
    assert np.linalg.norm(p_box - p_box0) < 0.015
    assert p_box[2] > 0.2
    np.testing.assert_allclose(st.workcell.destination(pc), [0.4, 0.3, 0.05], atol=1e-9)


def test_setters_and_features(station):
    diagram, st, simulator, _ = station
    context = fresh(station)
    pc = st.plant_context(context)
    wc = st.workcell
    wc.set_box_on_table(pc, (0.6, -0.05), yaw=0.3)
    p, R = wc.box_pose(pc)
    np.testing.assert_allclose(p, [0.6, -0.05, scene.BOX_REST_Z])
    assert np.arctan2(R[1, 0], R[0, 0]) == pytest.approx(0.3)
    wc.set_finger_angles(pc, 0.5)
    assert wc.finger_angle(pc) == pytest.approx(0.5)
    with pytest.raises(ValueError, match="finger"):
        wc.set_finger_angles(pc, 2.5)
    with pytest.raises(ValueError, match="arm q"):
        wc.set_arm_q(pc, [0.0] * 5)
    with pytest.raises(ValueError, match="destination"):
        wc.set_destination(pc, [0.4, np.nan, 0.1])
    with pytest.raises(ValueError, match="contact_approximation"):
        make_workcell(DiagramBuilder(), contact_approximation="tamsi")
