"""The success protocol's world in pybullet (DIRECT mode, one private client per world).

The Shadow hand is the URDF :func:`ccfg.synthesis.physics.assets.hand_urdf` converts from the MJCF
(collision shapes, limits, inertia), loaded with self-collision and the MJCF's collision filter
(:func:`ccfg.synthesis.hand.urdf.apply_self_collision_filter`), its base held by a fixed constraint at
the base's centre-of-mass frame; its joints are under pybullet's position control (velocity-level
motors) with the MJCF actuators' force limits (each coupled J0 gets its J1's limit, as pybullet has no
tendons). The object is one rigid body of convex pieces with the given mass and inertia.

Settings (fixed; with :data:`~ccfg.synthesis.physics.protocol.PROTOCOL` they make the verdict):
:data:`TIME_STEP` 1/240 s, :data:`SOLVER_ITERATIONS` 50, :data:`POSITION_GAIN` 0.1 and
:data:`VELOCITY_GAIN` 1.0 (pybullet's defaults), friction = the protocol's (lateral; pybullet multiplies
the two bodies' coefficients, so both are set to it; no spinning or rolling friction) with
:data:`FRICTION_ANCHOR` on, restitution 0.

World frame: the palm at the origin at the start (see :mod:`ccfg.synthesis.physics.scene`); quaternions
in this module are pybullet's xyzw.
"""

from __future__ import annotations

import numpy as np

from ccfg.synthesis.physics.scene import HandPose, ObjectBody
from ccfg.synthesis.rotation import matrix_to_quat_wxyz, quat_wxyz_to_matrix

TIME_STEP = 1.0 / 240.0
SOLVER_ITERATIONS = 50
POSITION_GAIN = 0.1
VELOCITY_GAIN = 1.0
#: Bullet's friction anchors: a sticking contact keeps its anchor point, so static friction holds
#: without creep (without them a squeezed object creeps ~1 cm/s under its weight; measured).
FRICTION_ANCHOR = 1
#: Force limit of the constraint holding the hand (N): far above anything the grasp meets.
HOLD_FORCE = 1.0e4


def _xyzw(m: np.ndarray) -> list[float]:
    w, x, y, z = matrix_to_quat_wxyz(m[:3, :3])
    return [float(x), float(y), float(z), float(w)]


def _matrix(pos, xyzw) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3] = quat_wxyz_to_matrix(np.array([xyzw[3], xyzw[0], xyzw[1], xyzw[2]]))
    out[:3, 3] = pos
    return out


def joint_force_limits(joint_names: tuple[str, ...]) -> np.ndarray:
    """Force limits ``[22]`` (N m) of the MJCF actuators; an unactuated coupled J0 takes its J1's."""
    from ccfg.synthesis.hand.shadow_hand import TRN_JOINT, load_mjmodel

    model = load_mjmodel()
    by_joint = {int(model.actuator_trnid[a][0]): float(np.abs(model.actuator_forcerange[a]).max())
                for a in range(model.nu) if model.actuator_trntype[a] == TRN_JOINT}
    out = []
    for name in joint_names:
        j = model.joint(name).id
        if j not in by_joint:
            j = model.joint(name[:-1] + "1").id
        out.append(by_joint[j])
    return np.asarray(out)


class BulletWorld:
    """A pybullet world for one grasp (see the module docstring); ``close()`` when done."""

    dt = TIME_STEP

    def __init__(self, pose: HandPose, body: ObjectBody, joint_names: tuple[str, ...], *, friction: float,
                 with_hand: bool = True):
        import pybullet as p

        from ccfg.synthesis.hand.urdf import apply_self_collision_filter, base_inertial_frame, pybullet_indices
        from ccfg.synthesis.physics.assets import hand_urdf, quiet_stdout

        self.p, self.pose, self.body_def, self.with_hand = p, pose, body, with_hand
        with quiet_stdout():
            self.cid = p.connect(p.DIRECT)
        c = self.cid
        p.setTimeStep(TIME_STEP, physicsClientId=c)
        p.setPhysicsEngineParameter(numSolverIterations=SOLVER_ITERATIONS, deterministicOverlappingPairs=1,
                                    physicsClientId=c)
        p.setGravity(0, 0, 0, physicsClientId=c)
        self.hand = -1
        if with_hand:
            flags = p.URDF_USE_INERTIA_FROM_FILE | p.URDF_USE_SELF_COLLISION
            self.hand = p.loadURDF(str(hand_urdf()), [0, 0, 0], [0, 0, 0, 1], useFixedBase=False, flags=flags,
                                   physicsClientId=c)
            apply_self_collision_filter(self.hand, c)
            joints, links = pybullet_indices(self.hand, c)
            self.joint_index = [joints[n] for n in joint_names]
            self.link_name = {i: n for n, i in links.items()}
            pos, quat = base_inertial_frame()
            com = np.eye(4)
            com[:3, :3], com[:3, 3] = quat_wxyz_to_matrix(quat), pos
            self.base_com = com  # palm at the origin: the base's inertial frame in the world
            self.hold = p.createConstraint(self.hand, -1, -1, -1, p.JOINT_FIXED, [0, 0, 0], [0, 0, 0],
                                           com[:3, 3].tolist(), childFrameOrientation=_xyzw(com), physicsClientId=c)
            p.changeConstraint(self.hold, maxForce=HOLD_FORCE, physicsClientId=c)
            self.forces = joint_force_limits(joint_names)
            for link in links.values():
                p.changeDynamics(self.hand, link, lateralFriction=friction, spinningFriction=0.0, rollingFriction=0.0,
                                 restitution=0.0, frictionAnchor=FRICTION_ANCHOR, physicsClientId=c)
        to_body = np.linalg.inv(body.body_in_object)  # the pieces file is in the object frame
        shapes = p.createCollisionShape(p.GEOM_MESH, fileName=str(body.source), collisionFramePosition=to_body[:3, 3],
                                        collisionFrameOrientation=_xyzw(to_body), physicsClientId=c)
        start = np.linalg.inv(pose.palm) @ body.body_in_object  # body frame in the world (palm at origin)
        self.obj = p.createMultiBody(body.mass.mass, shapes, -1, start[:3, 3].tolist(), _xyzw(start),
                                     physicsClientId=c)
        p.changeDynamics(self.obj, -1, localInertiaDiagonal=body.inertia_diagonal.tolist(), lateralFriction=friction,
                         spinningFriction=0.0, rollingFriction=0.0, restitution=0.0, linearDamping=0.0,
                         angularDamping=0.0, frictionAnchor=FRICTION_ANCHOR, physicsClientId=c)
        self._object_from_body = np.linalg.inv(body.body_in_object)
        self._force = np.zeros(3)
        self._state = None

    # ------------------------------------------------------------------ World protocol
    def reset(self) -> None:
        p, c = self.p, self.cid
        if self._state is None:
            self._reset_state()
            self._state = p.saveState(physicsClientId=c)
        else:
            p.restoreState(self._state, physicsClientId=c)
            self._reset_state()
        self._force = np.zeros(3)

    def _reset_state(self) -> None:
        p, c = self.p, self.cid
        p.setGravity(0, 0, 0, physicsClientId=c)
        start = np.linalg.inv(self.pose.palm) @ self.body_def.body_in_object
        p.resetBasePositionAndOrientation(self.obj, start[:3, 3].tolist(), _xyzw(start), physicsClientId=c)
        p.resetBaseVelocity(self.obj, [0, 0, 0], [0, 0, 0], physicsClientId=c)
        if self.with_hand:
            p.resetBasePositionAndOrientation(self.hand, self.base_com[:3, 3].tolist(), _xyzw(self.base_com),
                                              physicsClientId=c)
            p.resetBaseVelocity(self.hand, [0, 0, 0], [0, 0, 0], physicsClientId=c)
            for j, v in zip(self.joint_index, self.pose.q):
                p.resetJointState(self.hand, j, float(v), 0.0, physicsClientId=c)
            p.changeConstraint(self.hold, self.base_com[:3, 3].tolist(), _xyzw(self.base_com), maxForce=HOLD_FORCE,
                               physicsClientId=c)
            self.set_targets(self.pose.q)

    def set_gravity(self, g: np.ndarray) -> None:
        self.p.setGravity(*[float(v) for v in g], physicsClientId=self.cid)

    def set_targets(self, q: np.ndarray) -> None:
        if not self.with_hand:
            return
        n = len(self.joint_index)
        self.p.setJointMotorControlArray(self.hand, self.joint_index, self.p.POSITION_CONTROL,
                                         targetPositions=[float(v) for v in q], targetVelocities=[0.0] * n,
                                         forces=self.forces.tolist(), positionGains=[POSITION_GAIN] * n,
                                         velocityGains=[VELOCITY_GAIN] * n, physicsClientId=self.cid)

    def set_hand_offset(self, offset: np.ndarray) -> None:
        if self.with_hand:
            pos = (self.base_com[:3, 3] + offset).tolist()
            self.p.changeConstraint(self.hold, pos, _xyzw(self.base_com), maxForce=HOLD_FORCE, physicsClientId=self.cid)

    def set_object_force(self, force: np.ndarray) -> None:
        self._force = np.asarray(force, dtype=np.float64)

    def step(self, n: int = 1) -> None:
        p, c = self.p, self.cid
        push = bool(np.any(self._force))
        f = self._force.tolist()
        for _ in range(n):
            if push:
                pos, _ = p.getBasePositionAndOrientation(self.obj, physicsClientId=c)
                p.applyExternalForce(self.obj, -1, f, pos, p.WORLD_FRAME, physicsClientId=c)
            p.stepSimulation(physicsClientId=c)

    def palm_pose(self) -> np.ndarray:
        if not self.with_hand:
            return np.eye(4)
        pos, xyzw = self.p.getBasePositionAndOrientation(self.hand, physicsClientId=self.cid)
        return _matrix(pos, xyzw) @ np.linalg.inv(self.base_com)

    def object_pose(self) -> np.ndarray:
        pos, xyzw = self.p.getBasePositionAndOrientation(self.obj, physicsClientId=self.cid)
        return _matrix(pos, xyzw) @ self._object_from_body

    def joint_positions(self) -> np.ndarray:
        if not self.with_hand:
            return np.asarray(self.pose.q)
        states = self.p.getJointStates(self.hand, self.joint_index, physicsClientId=self.cid)
        return np.array([s[0] for s in states])

    def hand_object_contacts(self, detect: bool = False) -> dict[str, float]:
        if not self.with_hand:
            return {}
        if detect:
            self.p.performCollisionDetection(physicsClientId=self.cid)
        out: dict[str, float] = {}
        for cp in self.p.getContactPoints(self.hand, self.obj, physicsClientId=self.cid):
            name = self.link_name[cp[3]]
            out[name] = max(out.get(name, 0.0), max(0.0, -float(cp[8])))
        return out

    def self_penetration(self, detect: bool = False) -> float:
        if not self.with_hand:
            return 0.0
        if detect:
            self.p.performCollisionDetection(physicsClientId=self.cid)
        pts = self.p.getContactPoints(self.hand, self.hand, physicsClientId=self.cid)
        return max((max(0.0, -float(cp[8])) for cp in pts), default=0.0)

    def close(self) -> None:
        if self.cid is not None:
            self.p.disconnect(physicsClientId=self.cid)
            self.cid = None
