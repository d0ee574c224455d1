"""TaskFeatures: plant state + contact results -> the task's observation (Appendix B features).

Output ports (both cached, computed only when pulled: by the compound controller at its
policy tick and by the env after each step):
  snapshot     (abstract Snapshot): every quantity the tasks' rewards need
  observation  (vector): the task's features in table order (hpc_drake.tasks.features)
The sampled reaching target (reaching task) is a numeric parameter, set per episode.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem

from hpc_drake.robot.workcell import bodies_touch
from hpc_drake.tasks.base import R_DOWN
from hpc_drake.tasks.features import Snapshot, observation


class TaskFeatures(LeafSystem):
    def __init__(self, workcell, task):
        super().__init__()
        self._wc = workcell
        self._task = task
        self._spec = task.spec
        self._context = workcell.plant.CreateDefaultContext()  # our own, for kinematics
        plant = workcell.plant
        # The box and the destination marker are free bodies and the fingers are joints, so
        # their features are read straight off the state (same numbers as the plant's
        # kinematics queries, at a fraction of the cost): only the ee pose needs kinematics.
        self._nq = plant.num_positions()
        # where in the state vector each read-off feature sits (a free body's positions are
        # [quaternion (4), position in world (3)], its velocities [angular (3), linear (3)])
        indices = np.arange(plant.num_positions())
        self._box_q = plant.GetPositionsFromArray(workcell.box, indices)[4:].astype(int)
        self._box_quaternion = plant.GetPositionsFromArray(workcell.box, indices)[:4].astype(int)
        self._destination_q = plant.GetPositionsFromArray(workcell.destination_instance, indices)[4:].astype(int)
        self._destination_quaternion = plant.GetPositionsFromArray(workcell.destination_instance, indices)[:4].astype(int)
        self._finger_q = plant.GetPositionsFromArray(workcell.hand, indices).astype(int)
        self._box_v = (plant.num_positions()
                       + plant.GetVelocitiesFromArray(workcell.box, np.arange(plant.num_velocities()))[3:].astype(int))
        self._state_port = self.DeclareVectorInputPort(
            "plant_state", plant.num_positions() + plant.num_velocities())
        self._contact_port = self.DeclareAbstractInputPort(
            "contact_results", plant.get_contact_results_output_port().Allocate())
        # [p_r (3), R_r (9, row-major)]: the sampled reaching target (used by reaching only)
        self._target_index = self.DeclareNumericParameter(
            BasicVector(np.concatenate([np.zeros(3), R_DOWN.ravel()])))
        self.DeclareAbstractOutputPort(
            "snapshot", lambda: AbstractValue.Make(self._make_snapshot_placeholder()),
            self._calc_snapshot)
        snapshot_ticket = {self.all_input_ports_ticket(), self.all_parameters_ticket()}
        self._snapshot_port = self.get_output_port(0)
        self.DeclareVectorOutputPort("observation", self._spec.observation_dim,
                                     self._calc_observation, snapshot_ticket)

    @staticmethod
    def _make_snapshot_placeholder() -> Snapshot:
        z = np.zeros(3)
        return Snapshot(False, z, np.eye(3), 0.0, z, z, z, z, np.eye(3))

    def set_reach_target(self, context, position, rotation) -> None:
        """Set the fixed reaching target (a parameter) in this system's context."""
        value = np.concatenate([np.asarray(position, float), np.asarray(rotation, float).ravel()])
        if value.shape != (12,) or not np.all(np.isfinite(value)):
            raise ValueError("reach target must be a finite position (3,) and rotation (3, 3)")
        context.get_mutable_numeric_parameter(self._target_index).SetFromVector(value)

    def _calc_snapshot(self, context, output):
        wc, pc = self._wc, self._context
        x = self._state_port.Eval(context)
        wc.plant.SetPositions(pc, x[:self._nq])  # the ee pose is the one feature that needs kinematics
        ee_p, ee_R = wc.ee_pose(pc)
        target = context.get_numeric_parameter(self._target_index).get_value()
        touch = bodies_touch(self._contact_port.Eval(context), wc.box_body.index(), wc.hand_bodies)
        fixed_p, fixed_R = target[:3], target[3:].reshape(3, 3)
        snap = Snapshot(
            touch=touch,
            ee_position=ee_p, ee_rotation=ee_R, finger_angle=float(x[self._finger_q].mean()),
            object_position=x[self._box_q], object_velocity=x[self._box_v],
            destination=x[self._destination_q],
            reach_target_position=fixed_p, reach_target_rotation=fixed_R,
            object_quaternion=x[self._box_quaternion], destination_quaternion=x[self._destination_quaternion])
        reach_p, reach_R = self._task.reach_target(snap, fixed_p, fixed_R)
        snap.reach_target_position = np.asarray(reach_p, float)
        snap.reach_target_rotation = np.asarray(reach_R, float)
        output.set_value(snap)

    def _calc_observation(self, context, output):
        output.SetFromVector(observation(self._spec, self._snapshot_port.Eval(context)))
