"""The humanoid's observation: Gymnasium Humanoid-v5's, in its layout and MuJoCo's conventions.

Humanoid-v5 observes qpos without the torso's x, y and all of qvel (45 numbers), then four
blocks its `include_<block>_in_observation` flags switch on or off (all on by default, 348
numbers); so does this env, with the same flags:

    z (1)                  torso height, m
    orientation (4)        torso quaternion w, x, y, z (world)
    joint_positions (17)   hinges in the file's joint order (abdomen_z ... left_elbow), rad
    linear_velocity (3)    torso origin velocity in world, m/s      (MuJoCo's free-joint qvel[0:3])
    angular_velocity (3)   torso angular velocity in the TORSO frame (MuJoCo's qvel[3:6])
    joint_velocities (17)  rad/s
    cinert (13 x 10)       each body's inertia about the whole body's centre of mass P, in world
                           axes: Ixx Iyy Izz Ixy Ixz Iyz (kg m^2), m d (kg m, d = its com - P), m (kg)
    cvel (13 x 6)          each body's spatial velocity at P, world axes: angular (rad/s), linear (m/s)
    qfrc_actuator (17)     the motors' joint torques over the last plant step, joint order, N m
    cfrc_ext (13 x 6)      the contact wrench on each body over the last plant step, about P, world
                           axes: torque (N m), force (N)

The bodies are the file's 13 (torso ... left_lower_arm), in its order; P is MuJoCo's
subtree_com of the torso, the centre of mass of the whole humanoid. The two force blocks come
from the plant's sampled output ports (the last plant step's actuation and contact results;
zero at reset, as MuJoCo's after a reset). Where this differs from MuJoCo: Humanoid-v5 reads
cinert and cvel from the forward pass before its last 3 ms substep, this env from the state it
returns; and the contact forces are Drake's point contact, not MuJoCo's soft contact.

Drake's state orders the free body as [quaternion, position] and [angular velocity in world,
linear velocity]; `drake_to_mujoco` / `mujoco_to_drake` convert whole states.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, Context, LeafSystem

NUM_JOINTS = 17
NUM_BODIES = 13  # the file's bodies, the world not counted (Humanoid-v5 leaves the world's rows out)
NQ, NV = 7 + NUM_JOINTS, 6 + NUM_JOINTS
STATE_LAYOUT = (("z", 1), ("orientation", 4), ("joint_positions", NUM_JOINTS),
                ("linear_velocity", 3), ("angular_velocity", 3), ("joint_velocities", NUM_JOINTS))
# Humanoid-v5's optional blocks, in its order: include_<name>_in_observation switches each
OPTIONAL_BLOCKS = (("cinert", NUM_BODIES * 10), ("cvel", NUM_BODIES * 6), ("qfrc_actuator", NUM_JOINTS),
                   ("cfrc_ext", NUM_BODIES * 6))
ALL_BLOCKS = tuple(name for name, _ in OPTIONAL_BLOCKS)
INCLUDE_FLAGS = tuple(f"include_{name}_in_observation" for name in ALL_BLOCKS)
STATE_DIM = sum(size for _, size in STATE_LAYOUT)  # 45: every block off
OBSERVATION_DIM = STATE_DIM + sum(size for _, size in OPTIONAL_BLOCKS)  # 348: Humanoid-v5's default


def check_included(included) -> tuple[str, ...]:
    """The optional blocks switched on, in Humanoid-v5's order; ValueError on an unknown name."""
    unknown = set(included) - set(ALL_BLOCKS)
    if unknown:
        raise ValueError(f"unknown observation blocks {sorted(unknown)}; the optional ones are {list(ALL_BLOCKS)}")
    return tuple(name for name in ALL_BLOCKS if name in included)


def observation_layout(included=ALL_BLOCKS) -> tuple[tuple[str, int], ...]:
    """(block, size) in order, with the optional blocks `included` (default: all, Humanoid-v5's)."""
    included = check_included(included)
    return STATE_LAYOUT + tuple((name, size) for name, size in OPTIONAL_BLOCKS if name in included)


def observation_size(included=ALL_BLOCKS) -> int:
    """How many numbers the observation has with the optional blocks `included`."""
    return sum(size for _, size in observation_layout(included))


def observation_slices(included=ALL_BLOCKS) -> dict[str, slice]:
    slices, start = {}, 0
    for name, size in observation_layout(included):
        slices[name] = slice(start, start + size)
        start += size
    return slices


def rotation_from_quaternion(q: np.ndarray) -> np.ndarray:
    w, x, y, z = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def drake_to_mujoco(state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Drake plant state [q (24), v (23)] -> MuJoCo (qpos (24), qvel (23))."""
    q, v = state[:NQ], state[NQ:]
    quat, xyz = q[:4], q[4:7]
    w_world, v_world = v[:3], v[3:6]
    w_body = rotation_from_quaternion(quat).T @ w_world
    return (np.concatenate([xyz, quat, q[7:]]), np.concatenate([v_world, w_body, v[6:]]))


def mujoco_to_drake(qpos: np.ndarray, qvel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """MuJoCo (qpos, qvel) -> Drake (q, v); the quaternion is normalised."""
    quat = np.asarray(qpos[3:7], dtype=float)
    quat = quat / np.linalg.norm(quat)
    w_world = rotation_from_quaternion(quat) @ qvel[3:6]
    return (np.concatenate([quat, qpos[:3], qpos[7:]]), np.concatenate([w_world, qvel[:3], qvel[6:]]))


def observation_from_state(state: np.ndarray) -> np.ndarray:
    qpos, qvel = drake_to_mujoco(np.asarray(state, dtype=float))
    return np.concatenate([qpos[2:], qvel])


def inertia_about_point(mass: np.ndarray, com: np.ndarray, inertia_com: np.ndarray, point: np.ndarray) -> np.ndarray:
    """MuJoCo's cinert rows of bodies (world axes): each one's rotational inertia `inertia_com`
    (n, 3, 3) about its centre of mass `com` (n, 3) shifted to `point` (parallel axes), then
    m d and m (`mass`, n), d = com - point. Returns (n, 10)."""
    d = np.asarray(com) - np.asarray(point)
    m = np.asarray(mass)[:, None, None]
    inertia = inertia_com + m * (np.einsum("ni,ni->n", d, d)[:, None, None] * np.eye(3) - d[:, :, None] * d[:, None, :])
    return np.column_stack([inertia[:, 0, 0], inertia[:, 1, 1], inertia[:, 2, 2], inertia[:, 0, 1],
                            inertia[:, 0, 2], inertia[:, 1, 2], mass[:, None] * d, mass])


def _inertia_about_com(body) -> np.ndarray:
    """A body's rotational inertia about its centre of mass, in its own frame (3 x 3)."""
    M = body.default_spatial_inertia()
    return M.Shift(M.get_com()).CalcRotationalInertia().CopyToFullMatrix3()


class HumanoidObservation(LeafSystem):
    """Input `plant_state` (the humanoid's [q, v], Drake order) and, for the optional blocks
    `included`, the plant's `body_poses` (cinert, cvel, cfrc_ext), `body_spatial_velocities`
    (cvel), `contact_results` (cfrc_ext) and the humanoid's `net_actuation` (qfrc_actuator);
    output `observation` (module doc). `humanoid` (hpc_drake.humanoid.model.Humanoid) gives the
    bodies, their inertias and the motors' joints; `connect` wires the inputs to its plant."""

    def __init__(self, humanoid, included=ALL_BLOCKS):
        super().__init__()
        self.included = check_included(included)
        plant = humanoid.plant
        self._state = self.DeclareVectorInputPort("plant_state", NQ + NV)
        self._ports = {}
        needs = {"body_poses": ("cinert", "cvel", "cfrc_ext"), "body_spatial_velocities": ("cvel",),
                 "contact_results": ("cfrc_ext",), "net_actuation": ("qfrc_actuator",)}
        for port, blocks in needs.items():
            if not set(blocks) & set(self.included):
                continue
            if port == "net_actuation":
                self._ports[port] = self.DeclareVectorInputPort(port, NUM_JOINTS)
            else:
                self._ports[port] = self.DeclareAbstractInputPort(port, plant.GetOutputPort(port).Allocate())
        # the whole model's bodies (the massless ones between multi-joint bodies add nothing to P)
        bodies = [plant.get_body(i) for i in plant.GetBodyIndices(humanoid.model)]
        self._indices = [int(b.index()) for b in bodies]
        self._mass = np.array([b.default_mass() for b in bodies])
        self._com_in_body = np.array([b.default_com() for b in bodies])
        names = [b.name() for b in bodies]
        if not set(humanoid.mjcf.bodies) <= set(names) or len(humanoid.mjcf.bodies) != NUM_BODIES:
            raise ValueError(f"expected the {NUM_BODIES} bodies of {humanoid.mjcf.path} in the plant")
        # the file's bodies, in its order: their rows among the model's, their inertias about their com
        self._named = np.array([names.index(name) for name in humanoid.mjcf.bodies])
        self._row_of_body = {self._indices[k]: row for row, k in enumerate(self._named)}
        self._inertia_com = np.array([_inertia_about_com(bodies[k]) for k in self._named])
        # qfrc_actuator in MuJoCo's dof (file joint) order from the actuators' (motor) order
        hinges = [j.name for j in humanoid.mjcf.joints if j.type == "hinge"]
        self._motor_of_dof = np.array([[m.joint for m in humanoid.mjcf.motors].index(name) for name in hinges])
        tickets = {self.input_port_ticket(p.get_index()) for p in (self._state, *self._ports.values())}
        self.DeclareVectorOutputPort("observation", observation_size(self.included), self._calc, tickets)
        self.set_name("humanoid_observation")

    def connect(self, builder, humanoid) -> None:
        """Wire every input to `humanoid`'s plant (in `builder`)."""
        plant = humanoid.plant
        builder.Connect(plant.get_state_output_port(humanoid.model), self._state)
        for name, port in self._ports.items():
            source = plant.get_net_actuation_output_port(humanoid.model) if name == "net_actuation" \
                else plant.GetOutputPort(name)
            builder.Connect(source, port)

    def _calc(self, context: Context, output: BasicVector) -> None:
        parts = [observation_from_state(self._state.Eval(context))]
        if "body_poses" in self._ports:  # cinert, cvel and cfrc_ext need the centre of mass P
            poses = self._ports["body_poses"].Eval(context)
            X = [poses[i] for i in self._indices]
            R = np.array([x.rotation().matrix() for x in X])
            origin = np.array([x.translation() for x in X])
            com = origin + np.einsum("nij,nj->ni", R, self._com_in_body)
            P = self._mass @ com / self._mass.sum()
        n = self._named
        for block in self.included:
            if block == "cinert":
                inertia = np.einsum("nij,njk,nlk->nil", R[n], self._inertia_com, R[n])  # R I R^T
                parts.append(inertia_about_point(self._mass[n], com[n], inertia, P).ravel())
            elif block == "cvel":
                velocities = self._ports["body_spatial_velocities"].Eval(context)
                V = [velocities[self._indices[k]] for k in n]
                w = np.array([v.rotational() for v in V])
                v = np.array([v.translational() for v in V])
                parts.append(np.hstack([w, v + np.cross(w, P - origin[n])]).ravel())
            elif block == "qfrc_actuator":
                parts.append(np.asarray(self._ports["net_actuation"].Eval(context))[self._motor_of_dof])
            elif block == "cfrc_ext":
                parts.append(self._contact_wrenches(self._ports["contact_results"].Eval(context), P).ravel())
        output.SetFromVector(np.concatenate(parts))

    def _contact_wrenches(self, results, P: np.ndarray) -> np.ndarray:
        """(13, 6): per body, the contact forces on it and their torques about P."""
        rows, forces, points = [], [], []
        for k in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(k)
            f, c = info.contact_force(), info.contact_point()  # on body B, at the contact point
            for body, sign in ((int(info.bodyB_index()), 1.0), (int(info.bodyA_index()), -1.0)):
                if body in self._row_of_body:
                    rows.append(self._row_of_body[body])
                    forces.append(sign * f)
                    points.append(c)
        wrenches = np.zeros((NUM_BODIES, 6))
        if rows:
            forces = np.array(forces)
            np.add.at(wrenches, rows, np.hstack([np.cross(np.array(points) - P, forces), forces]))
        return wrenches
