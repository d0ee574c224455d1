"""The Jaco2 model: parses, masses match the facts, FK matches a hand computation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hpc_drake.robot.kinematics import REACH_MARGIN, ReachBound
from hpc_drake.robot.model import ARM_INSTANCE, EE_FRAME, HAND_INSTANCE, MODEL_PATH, make_control_plant

PI = math.pi
# Kinova's ROS description (docs/robot.md): link masses base..link_6 (kg), base included
FACT_MASSES = [0.46784, 0.7477, 0.99, 0.6763, 0.1785, 0.1785, 0.727]
# Kinova's ROS description (docs/robot.md): origin xyz, rpy (child in parent); ee last (fixed)
CHAIN = [
    ((0, 0, 0.15675), (0, PI, 0)),
    ((0, 0.0016, -0.11875), (-PI / 2, PI, PI)),
    ((0, -0.410, 0), (0, PI, PI)),
    ((0, 0.2073, -0.0114), (-PI / 2, 0, PI)),
    ((0, -0.03703, -0.06414), (PI / 3, 0, PI)),
    ((0, -0.03703, -0.06414), (PI / 3, 0, PI)),
]
EE = ((0, 0, -0.16), (PI, 0, 0))


def _rpy(r, p, y):
    """Fixed-axis roll-pitch-yaw: Rz(y) Ry(p) Rx(r) (URDF/SDFormat convention)."""
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def _T(xyz, R):
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, xyz
    return T


def hand_fk(q):
    """World pose of the ee frame by composing the table's transforms (no Drake)."""
    T = np.eye(4)
    for (xyz, rpy), qi in zip(CHAIN, q):
        T = T @ _T(xyz, _rpy(*rpy)) @ _T((0, 0, 0), _rpy(0, 0, qi))  # joint about local z
    return T @ _T(EE[0], _rpy(*EE[1]))


@pytest.fixture(scope="module")
def plant():
    return make_control_plant()


def test_model_parses_with_expected_structure(plant):
    arm = plant.GetModelInstanceByName(ARM_INSTANCE)
    hand = plant.GetModelInstanceByName(HAND_INSTANCE)
    assert plant.num_positions(arm) == 6 and plant.num_positions(hand) == 3
    assert plant.num_actuators(arm) == 6 and plant.num_actuators(hand) == 3
    lower, upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    # j1, j4, j5, j6 continuous; j2, j3 bounded; fingers [0, 2]
    assert np.all(np.isinf(lower[[0, 3, 4, 5]])) and np.all(np.isinf(upper[[0, 3, 4, 5]]))
    np.testing.assert_allclose(lower[[1, 2]], -2.618)
    np.testing.assert_allclose(upper[[1, 2]], 2.613)
    np.testing.assert_allclose(lower[6:], 0.0)
    np.testing.assert_allclose(upper[6:], 2.0)
    np.testing.assert_allclose(plant.GetEffortUpperLimits()[:6], [30, 30, 30, 15, 15, 15])
    for i in range(6):
        actuator = plant.get_joint_actuator(plant.GetJointActuatorIndices(arm)[i])
        reflected = actuator.default_rotor_inertia() * actuator.default_gear_ratio() ** 2
        assert reflected > 5e-3  # the geared wrist is not as light as its links alone
    for index in plant.GetJointActuatorIndices(hand):
        assert plant.get_joint_actuator(index).has_controller()  # plant-side finger PD


def test_arm_mass_matches_facts(plant):
    # Links base..link_6 (base included) plus the three ~10 g fingers, against the table's sum.
    arm = plant.GetModelInstanceByName(ARM_INSTANCE)
    hand = plant.GetModelInstanceByName(HAND_INSTANCE)
    context = plant.CreateDefaultContext()
    total = plant.CalcTotalMass(context, [arm, hand])
    expected = sum(FACT_MASSES)
    assert abs(total - expected) / expected < 0.05
    assert abs(plant.CalcTotalMass(context, [arm]) - expected) < 1e-9


def test_finger_inertia_is_physical(plant):
    hand = plant.GetModelInstanceByName(HAND_INSTANCE)
    body = plant.GetBodyByName("finger_1", hand)
    inertia = body.default_spatial_inertia()
    assert abs(inertia.get_mass() - 0.01) < 1e-9
    moments = np.linalg.eigvalsh(inertia.CalcRotationalInertia().CopyToFullMatrix3())
    assert moments.max() < 5e-5  # a 10 g, 8 cm finger: ~1e-5 kg m^2, not the published 0.0026
    a, b, c = sorted(moments)
    assert a + b >= c - 1e-12  # triangle inequality of a real body


@pytest.mark.parametrize("q", [
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [0.3, -0.8, 1.2, -0.5, 0.9, 1.4],
])
def test_forward_kinematics_matches_hand_computation(plant, q):
    arm = plant.GetModelInstanceByName(ARM_INSTANCE)
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, arm, q)
    X = plant.GetFrameByName(EE_FRAME, arm).CalcPoseInWorld(context)
    T = hand_fk(q)
    np.testing.assert_allclose(X.translation(), T[:3, 3], atol=1e-7)  # SDF numbers: 9 digits
    np.testing.assert_allclose(X.rotation().matrix(), T[:3, :3], atol=1e-7)


def test_zero_pose_is_straight_up():
    # At q = 0 the table's chain points straight up: ee z axis up, ~0.9 m above the shoulder.
    T = hand_fk(np.zeros(6))
    assert T[2, 2] > 0.999  # ee z axis up
    assert 0.85 < T[2, 3] - (0.15675 + 0.11875) < 0.95


def _reach_bound(plant):
    arm = plant.GetModelInstanceByName(ARM_INSTANCE)
    return ReachBound(plant, arm, plant.GetFrameByName(EE_FRAME, arm))


def test_reach_bound_matches_hand_computation(plant):
    # The table's chain: joint 2 sits 1.6 mm off joint 1's axis, 0.15675 + 0.11875 m up; then
    # the segments joint 2-3, 3-4, 4-5, 5-6; the wrist point (joint 6) is 0.16 m behind the ee.
    bound = _reach_bound(plant)
    lengths = [0.0016, 0.410, math.hypot(0.2073, 0.0114), 2 * math.hypot(0.03703, 0.06414)]
    assert bound.radius == pytest.approx(sum(lengths), abs=1e-7)
    np.testing.assert_allclose(bound.center, [0, 0, 0.15675 + 0.11875], atol=1e-7)
    np.testing.assert_allclose(bound.wrist_in_ee, [0, 0, -0.16], atol=1e-7)


def test_reach_bound_accepts_every_reachable_pose_and_rejects_beyond_it(plant):
    bound = _reach_bound(plant)
    rng = np.random.default_rng(0)
    distances = []
    for _ in range(300):
        q = rng.uniform(-PI, PI, 6)
        q[1:3] = rng.uniform(-2.6, 2.6, 2)  # j2, j3 inside their limits
        T = hand_fk(q)
        assert bound.may_reach(T[:3, 3], T[:3, :3])
        distances.append(np.linalg.norm(T[:3, 3] + T[:3, :3] @ [0, 0, -0.16] - bound.center))
    assert max(distances) > 0.9 * bound.radius  # the bound is near what the arm attains
    R = np.eye(3)  # wrist point 0.16 m below the ee: put it just beyond the radius, sideways
    for extra, expected in ((REACH_MARGIN / 2, True), (2 * REACH_MARGIN, False)):
        ee = bound.center + [bound.radius + extra, 0, 0.16]
        assert bound.may_reach(ee, R) is expected


def test_checked_in_sdf_matches_generator():
    import importlib.util

    spec = importlib.util.spec_from_file_location("generate_sdf", MODEL_PATH.parent / "generate_sdf.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert MODEL_PATH.read_text() == module.sdf_text(), "run models/jaco2/generate_sdf.py"
