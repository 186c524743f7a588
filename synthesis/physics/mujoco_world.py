"""The success protocol's world in MuJoCo: the gymnasium-robotics MJCF loaded natively, plus the object.

The hand is the MJCF of :func:`ccfg.synthesis.hand.shadow_hand.mjcf_xml` edited through ``MjSpec``: the
wrist joints (with their tendons, actuators and sensors) are removed so that the palm is rigid on the
``robot0:hand mount`` body, which gets a free joint and is held by a weld equality to a mocap anchor,
the constraint that holds and lifts the hand (a mocap body moved directly would teleport the hand: its
contacts would not see the lift's velocity and the object would be left behind); the forearm and wrist
stop colliding (the pybullet URDF starts at the palm, and synthesis knows no forearm). Everything else
is the MJCF's: collision geoms and margins, the explicit contact pairs and contype/conaffinity filter,
the J0/J1 coupling tendons, joint damping and armature, the 20 position actuators with their force
ranges. The object is a free body of mesh geoms, one per convex piece (MuJoCo collides mesh geoms by
their convex hulls), with the given mass and inertia.

Settings (fixed; with the protocol they make the verdict): :data:`TIME_STEP` 2 ms, integrator
``implicitfast``, elliptic friction cones with :data:`IMPRATIO` 10 (MuJoCo's advice for grasping),
actuator stiffness ``kp = force limit / KP_REFERENCE_RAD`` (so a 0.1 rad step past a blocked finger
asks for each actuator's full force, as pybullet's velocity-level motors do), no extra actuator
damping; friction: the protocol's coefficient on every hand and object geom (MuJoCo takes the larger of
the two), the MJCF's torsional and rolling coefficients. The verify trial
(:mod:`ccfg.synthesis.physics.verify`) builds its worlds inside :func:`time_step` with a coarser step.

Compiled models are kept per thread (:func:`compiled_model`, a small LRU keyed by the object body, the
friction, the hand switch and the time step): a world is then a fresh ``MjData`` on a cached model,
which saves the ~30 ms ``MjSpec`` compile when one object is tried many times (the verify trial tries
up to six axes of several candidates). A trial resets everything it changes in the model (gravity), so
a reused model gives the same result as a new one.

World frame: the palm at the origin at the start; quaternions wxyz (MuJoCo's).
"""

from __future__ import annotations

import contextlib
import hashlib
import threading
from collections import OrderedDict
from collections.abc import Iterator
from contextvars import ContextVar
from typing import Any

import numpy as np

from ccfg.synthesis.physics.scene import HandPose, ObjectBody
from ccfg.synthesis.rotation import matrix_to_quat_wxyz, quat_wxyz_to_matrix

TIME_STEP = 0.002
IMPRATIO = 10.0
#: Actuator stiffness ``kp = force limit / KP_REFERENCE_RAD`` (N m / rad): a finger blocked this far (rad)
#: short of its target pushes with its actuator's full force (the former protocol's 0.1 rad closing step).
KP_REFERENCE_RAD = 0.1
#: Compiled models kept per thread (see the module docstring).
MODEL_CACHE_SIZE = 8
_STEP: ContextVar[float] = ContextVar("ccfg_mujoco_time_step", default=TIME_STEP)
_LOCAL = threading.local()
MOUNT, OBJECT, ANCHOR = "robot0:hand mount", "ccfg_object", "ccfg_anchor"
#: Bodies of the MJCF that are not part of the simulated hand (rigid with the mount, no collision).
NON_COLLIDING = ("robot0:hand mount", "robot0:forearm", "robot0:wrist")


def settings() -> dict[str, object]:
    """The fixed MuJoCo settings (for reports)."""
    return {"time_step_s": _STEP.get(), "integrator": "implicitfast", "cone": "elliptic", "impratio": IMPRATIO,
            "actuator_kp": f"force limit / {KP_REFERENCE_RAD} rad", "actuator_kv": 0.0,
            "wrist": "removed (palm rigid on a mocap mount)", "forearm_and_wrist_collide": False}


@contextlib.contextmanager
def time_step(dt: float) -> Iterator[float]:
    """Worlds built (and :func:`settings` read) inside this block step ``dt`` seconds (the verify trial's
    coarser step); the protocol's phase lengths should be whole multiples of it."""
    if not 0.0 < dt <= 0.01:
        raise ValueError(f"a MuJoCo time step must be in (0, 0.01] s, got {dt!r}")
    token = _STEP.set(float(dt))
    try:
        yield float(dt)
    finally:
        _STEP.reset(token)


def _body_key(body: ObjectBody) -> str:
    """sha256 of a body's convex pieces and mass properties (what its compiled model depends on)."""
    h = hashlib.sha256()
    for v in body.pieces:
        h.update(np.ascontiguousarray(v, dtype="<f8").tobytes())
    m = body.mass
    h.update(np.asarray([m.mass, *m.com, *np.ravel(m.inertia)], dtype="<f8").tobytes())
    return h.hexdigest()


def compiled_model(body: ObjectBody, friction: float, dt: float | None = None, with_hand: bool = True) -> Any:
    """The compiled ``MjModel`` of the hand and ``body`` (:func:`build_spec`), from this thread's cache.

    Keyed by ``with_hand`` too: :class:`MujocoWorld` switches the hand's collisions off in the model
    itself for the no-hand control (its edits are the same every time for one key)."""
    dt = _STEP.get() if dt is None else dt
    cache: OrderedDict[tuple, Any] = getattr(_LOCAL, "models", None) or OrderedDict()
    _LOCAL.models = cache
    key = (_body_key(body), float(friction), float(dt), bool(with_hand))
    if key in cache:
        cache.move_to_end(key)
        return cache[key]
    model = cache[key] = build_spec(body, friction, dt=dt)[1]
    while len(cache) > MODEL_CACHE_SIZE:
        cache.popitem(last=False)
    return model


def _pose(pos, quat_wxyz) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3], out[:3, 3] = quat_wxyz_to_matrix(np.asarray(quat_wxyz)), pos
    return out


def build_spec(body: ObjectBody, friction: float, with_hand: bool = True, dt: float = TIME_STEP):
    """The ``MjSpec`` of the hand and the object (object body frame at the origin; placed at reset) and its
    compiled model, stepping ``dt`` seconds (``with_hand`` is applied by :class:`MujocoWorld`)."""
    import mujoco

    from ccfg.synthesis.hand.shadow_hand import mjcf_xml

    spec = mujoco.MjSpec.from_string(mjcf_xml())
    spec.option.timestep = dt
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = IMPRATIO
    spec.option.gravity = [0.0, 0.0, 0.0]
    for sensor in [s for s in spec.sensors if "WRJ" in (s.objname or "")]:
        spec.delete(sensor)
    for act in [a for a in spec.actuators if "WRJ" in a.target]:
        spec.delete(act)
    for tendon in [t for t in spec.tendons if "WRJ" in t.name]:
        spec.delete(tendon)
    for joint in [j for j in spec.joints if "WRJ" in j.name]:
        spec.delete(joint)
    mount = spec.body(MOUNT)
    mount.add_freejoint(name="ccfg_mount")
    anchor = spec.worldbody.add_body(name=ANCHOR, mocap=True)
    anchor.pos, anchor.quat = [0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]
    spec.add_equality(type=mujoco.mjtEq.mjEQ_WELD, name1=ANCHOR, name2=MOUNT, objtype=mujoco.mjtObj.mjOBJ_BODY,
                      data=[0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 1, 0])
    for act in spec.actuators:
        kp = float(np.abs(act.forcerange).max()) / KP_REFERENCE_RAD
        act.gainprm[0], act.biasprm[1], act.biasprm[2] = kp, -kp, 0.0
    for k, v in enumerate(body.pieces_in_body()):
        spec.add_mesh(name=f"ccfg_piece_{k}", uservert=np.asarray(v, dtype=np.float64).ravel().tolist())
    obj = spec.worldbody.add_body(name=OBJECT)
    obj.add_freejoint()
    obj.explicitinertial = True
    obj.mass = float(body.mass.mass)
    obj.ipos, obj.iquat = [0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]
    obj.inertia = body.inertia_diagonal.tolist()
    for k in range(len(body.pieces)):
        obj.add_geom(name=f"ccfg_piece_{k}", type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"ccfg_piece_{k}",
                     friction=[friction, 0.005, 0.0001], condim=3, contype=1, conaffinity=1, density=0.0,
                     group=2)
    model = spec.compile()
    return spec, model


class MujocoWorld:
    """A MuJoCo world for one grasp (see the module docstring); it steps :data:`TIME_STEP` seconds, or the
    step of the enclosing :func:`time_step` block."""

    dt = TIME_STEP

    def __init__(self, pose: HandPose, body: ObjectBody, joint_names: tuple[str, ...], *, friction: float,
                 with_hand: bool = True):
        import mujoco

        self.mj, self.pose, self.with_hand = mujoco, pose, with_hand
        self.dt = _STEP.get()
        m = compiled_model(body, friction, self.dt, with_hand)
        self.model = m
        self.data = mujoco.MjData(m)
        self.obj_body = m.body(OBJECT).id
        self.mocap = int(m.body_mocapid[m.body(ANCHOR).id])
        self.mount_q = int(m.jnt_qposadr[m.body_jntadr[m.body(MOUNT).id]])
        hand_bodies = set(range(m.body("robot0:palm").id, m.nbody)) - {self.obj_body}
        self.hand_body = {b: m.body(b).name for b in hand_bodies}
        for g in range(m.ngeom):
            b = int(m.geom_bodyid[g])
            if m.body(b).name in NON_COLLIDING or (not with_hand and b in hand_bodies):
                m.geom_contype[g] = m.geom_conaffinity[g] = 0
            elif (m.geom_contype[g] or m.geom_conaffinity[g]) and b in hand_bodies:
                m.geom_friction[g, 0] = friction
        self.qadr = np.array([m.jnt_qposadr[m.joint(n).id] for n in joint_names])
        self.dadr = np.array([m.jnt_dofadr[m.joint(n).id] for n in joint_names])
        self.act_joint = np.array([m.actuator_trnid[a][0] for a in range(m.nu)])
        self.act_index = np.array([list(m.jnt_qposadr[self.act_joint]).index(m.jnt_qposadr[j])
                                   for j in self.act_joint])
        self.q_of_act = np.array([list(self.qadr).index(m.jnt_qposadr[j]) for j in self.act_joint])
        self.obj_q = int(m.jnt_qposadr[m.body_jntadr[self.obj_body]])
        self.obj_d = int(m.jnt_dofadr[m.body_jntadr[self.obj_body]])
        # mount pose that puts the palm at the origin
        d = self.data
        d.qpos[self.mount_q : self.mount_q + 7] = [0, 0, 0, 1, 0, 0, 0]
        mujoco.mj_kinematics(m, d)
        palm = m.body("robot0:palm").id
        mount_palm = np.eye(4)
        mount_palm[:3, :3], mount_palm[:3, 3] = d.xmat[palm].reshape(3, 3), d.xpos[palm]
        self.mount0 = np.linalg.inv(mount_palm)
        self.palm_id = palm
        self.start_body = np.linalg.inv(pose.palm) @ body.body_in_object
        self._object_from_body = np.linalg.inv(body.body_in_object)

    def reset(self) -> None:
        mj, m, d = self.mj, self.model, self.data
        mj.mj_resetData(m, d)
        m.opt.gravity[:] = 0.0
        mount = np.concatenate([self.mount0[:3, 3], matrix_to_quat_wxyz(self.mount0[:3, :3])])
        d.mocap_pos[self.mocap], d.mocap_quat[self.mocap] = mount[:3], mount[3:]
        d.qpos[self.mount_q : self.mount_q + 7] = mount
        d.qpos[self.qadr] = self.pose.q
        d.qpos[self.obj_q : self.obj_q + 3] = self.start_body[:3, 3]
        d.qpos[self.obj_q + 3 : self.obj_q + 7] = matrix_to_quat_wxyz(self.start_body[:3, :3])
        d.qvel[:] = 0.0
        self.set_targets(self.pose.q)
        d.xfrc_applied[:] = 0.0
        mj.mj_forward(m, d)

    def set_gravity(self, g: np.ndarray) -> None:
        self.model.opt.gravity[:] = g

    def set_targets(self, q: np.ndarray) -> None:
        if self.with_hand:
            self.data.ctrl[:] = np.asarray(q)[self.q_of_act]

    def set_hand_offset(self, offset: np.ndarray) -> None:
        self.data.mocap_pos[self.mocap] = self.mount0[:3, 3] + offset

    def set_object_force(self, force: np.ndarray) -> None:
        self.data.xfrc_applied[self.obj_body, :3] = force
        self.data.xfrc_applied[self.obj_body, 3:] = 0.0

    def step(self, n: int = 1) -> None:
        self.mj.mj_step(self.model, self.data, nstep=n)

    def palm_pose(self) -> np.ndarray:
        d = self.data
        out = np.eye(4)
        out[:3, :3], out[:3, 3] = d.xmat[self.palm_id].reshape(3, 3), d.xpos[self.palm_id]
        return out

    def object_pose(self) -> np.ndarray:
        d = self.data
        body = np.eye(4)
        body[:3, :3], body[:3, 3] = d.xmat[self.obj_body].reshape(3, 3), d.xpos[self.obj_body]
        return body @ self._object_from_body

    def joint_positions(self) -> np.ndarray:
        return np.array(self.data.qpos[self.qadr])

    def _contacts(self, detect: bool):
        if detect:
            self.mj.mj_forward(self.model, self.data)
        m, d = self.model, self.data
        for c in d.contact[: d.ncon]:
            yield int(m.geom_bodyid[c.geom[0]]), int(m.geom_bodyid[c.geom[1]]), float(c.dist), float(m.geom_margin[
                c.geom[0]] + m.geom_margin[c.geom[1]])

    def hand_object_contacts(self, detect: bool = False) -> dict[str, float]:
        if not self.with_hand:
            return {}
        out: dict[str, float] = {}
        for b1, b2, dist, _ in self._contacts(detect):
            if dist > 0.0:  # within the margin, not yet touching
                continue
            if self.obj_body in (b1, b2):
                other = b2 if b1 == self.obj_body else b1
                if other in self.hand_body:
                    name = self.hand_body[other]
                    out[name] = max(out.get(name, 0.0), -dist)
        return out

    def self_penetration(self, detect: bool = False) -> float:
        deepest = 0.0
        for b1, b2, dist, _ in self._contacts(detect):
            if b1 in self.hand_body and b2 in self.hand_body:
                deepest = max(deepest, -dist)
        return deepest

    def close(self) -> None:
        self.data = None
