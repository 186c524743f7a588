"""The Shadow hand of gymnasium-robotics 1.4.2 as a differentiable model for grasp synthesis.

The MJCF (``envs/assets/hand/robot.xml`` with ``shared.xml`` and ``shared_asset.xml``; see the
``envs/assets/LICENSE.md`` that must travel with anything derived) is compiled by MuJoCo and read
from the compiled model: the chain rooted at ``robot0:palm`` with its 22 finger hinges, the limits,
the J0/J1 tendon couplings, the actuators, and the collision geoms from which the surface points
and self-collision spheres are drawn.

Frames and units: metres, radians. The *palm frame* is the ``robot0:palm`` body frame; at zero joints
the fingers point along its +z, the palm normal is -y and the thumb is on +x. A palm pose is the
world pose of that frame: ``translation [B, 3]`` and ``rotation [B, 3, 3]`` (or the 6-D form of
:func:`~ccfg.synthesis.rotation.rotation_6d_to_matrix`, the first two rows). Quaternions are wxyz.

Joint names: the MJCF numbers each finger's joints from 0 (J0 distal) while the real hand numbers
from 1 (J1 distal), i.e. real = MJCF + 1 (``robot0:FFJ3`` is the real ``FFJ4``); see
:func:`real_joint_name`. The sign conventions of the real hand's driver were not checked.
"""

from __future__ import annotations

import importlib.util
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Literal, overload

import numpy as np
import torch
from torch import Tensor

from ccfg.kg.touch_code import FINGERS, HAND_PARTS
from ccfg.synthesis.hand.geometry import (
    N_SURFACE_POINTS,
    collision_geoms,
    sample_link_surface,
)
from ccfg.synthesis.hand.kinematics import ForwardKinematics, tree_from_mjmodel

#: Root body of the finger chain.
ROOT_BODY = "robot0:palm"
#: MJCF body prefix of each finger of :data:`ccfg.kg.touch_code.FINGERS`.
FINGER_PREFIX: dict[str, str] = {"thumb": "th", "index": "ff", "middle": "mf", "ring": "rf", "little": "lf"}
#: The 16 touch-code links in bit order (thumb distal, middle, proximal, index ..., palm last).
TOUCH_LINKS: tuple[str, ...] = tuple(
    ROOT_BODY if part == "palm" else "robot0:{}{}".format(FINGER_PREFIX[part.split(".")[0]], part.split(".")[1])
    for part in HAND_PARTS
)
#: Fingertip sites in :data:`FINGERS` order.
TIP_SITES: tuple[str, ...] = tuple(f"robot0:S_{FINGER_PREFIX[f]}tip" for f in FINGERS)
#: Files of the MJCF under ``gymnasium_robotics/envs/assets``.
HAND_DIR, MESH_DIR, LICENSE_FILE = "hand", "stls/hand", "LICENSE.md"
#: MuJoCo enum values of tendon wraps, transmissions and equalities (ints: mujoco 4 enums do not hash like ints).
WRAP_JOINT, TRN_JOINT, EQ_JOINT = 1, 0, 2

OptTensor = Tensor | None


def assets_dir() -> Path:
    """``gymnasium_robotics/envs/assets``, located without importing the package (or gymnasium)."""
    spec = importlib.util.find_spec("gymnasium_robotics")
    if spec is None or not spec.submodule_search_locations:
        raise FileNotFoundError("gymnasium-robotics is not installed; it ships the Shadow hand MJCF")
    return Path(next(iter(spec.submodule_search_locations))) / "envs" / "assets"


def license_path() -> Path:
    """The ``LICENSE.md`` that must be kept with the MJCF and anything derived from it."""
    return assets_dir() / LICENSE_FILE


def mjcf_xml() -> str:
    """A top-level MJCF string for the hand alone (no floor, no objects), with absolute paths."""
    root = assets_dir()
    hand = root / HAND_DIR
    return f"""<mujoco model="shadow_hand">
  <compiler angle="radian" coordinate="local" meshdir="{root / MESH_DIR}"/>
  <include file="{hand / 'shared.xml'}"/>
  <asset><include file="{hand / 'shared_asset.xml'}"/></asset>
  <worldbody><include file="{hand / 'robot.xml'}"/></worldbody>
</mujoco>"""


def load_mjmodel():
    """A freshly compiled ``mujoco.MjModel`` of :func:`mjcf_xml`."""
    import mujoco

    return mujoco.MjModel.from_xml_string(mjcf_xml())


_JOINT_NAME = re.compile(r"^(?:robot0:)?([A-Z]+J)(\d)$")


def real_joint_name(mjcf_name: str) -> str:
    """Real Shadow hand name of an MJCF joint: ``robot0:FFJ3`` -> ``FFJ4`` (number + 1)."""
    match = _JOINT_NAME.match(mjcf_name)
    if match is None:
        raise ValueError(f"not a Shadow hand joint name: {mjcf_name!r}")
    return f"{match.group(1)}{int(match.group(2)) + 1}"


@dataclass(frozen=True)
class Coupling:
    """The fixed tendons tying each finger's J0 (follower) to its J1 (driver).

    MuJoCo keeps ``lower <= coef_follower * q[follower] + coef_driver * q[driver] <= upper``; indices
    are into the 22 finger joints.
    """

    names: tuple[str, ...]
    follower: tuple[int, ...]
    driver: tuple[int, ...]
    coef_follower: tuple[float, ...]
    coef_driver: tuple[float, ...]
    lower: tuple[float, ...]
    upper: tuple[float, ...]

    @property
    def ratio(self) -> np.ndarray:
        """``d q[follower] / d q[driver]`` along the band centre (1.1418 for 0.00805 / 0.00705)."""
        return -np.asarray(self.coef_driver) / np.asarray(self.coef_follower)


def coupling_from_mjmodel(model, joint_names: tuple[str, ...]) -> Coupling:
    """Joint couplings among ``joint_names`` read from the compiled model.

    Two kinds are read: limited two-joint fixed tendons with opposite-sign coefficients (the Shadow
    hand's ``T_*J1c``; the driver is the joint with an actuator, the follower the one without) and
    linear joint equalities (``q1 = c0 + c1 q2``: follower ``q1``, an exact band).
    """
    index = {model.joint(n).id: k for k, n in enumerate(joint_names)}
    actuated = {int(model.actuator_trnid[a][0]) for a in range(model.nu) if model.actuator_trntype[a] == TRN_JOINT}
    rows = []
    for t in range(model.ntendon):
        adr, num = int(model.tendon_adr[t]), int(model.tendon_num[t])
        wraps = range(adr, adr + num)
        if num != 2 or not model.tendon_limited[t] or any(model.wrap_type[w] != WRAP_JOINT for w in wraps):
            continue
        (ja, ca), (jb, cb) = ((int(model.wrap_objid[w]), float(model.wrap_prm[w])) for w in wraps)
        if ca * cb >= 0 or ja not in index or jb not in index:
            continue
        if (ja in actuated) == (jb in actuated):
            raise ValueError(f"tendon {model.tendon(t).name!r}: cannot tell driver from follower")
        (jf, cf), (jd, cd) = ((ja, ca), (jb, cb)) if jb in actuated else ((jb, cb), (ja, ca))
        lo, hi = (float(v) for v in model.tendon_range[t])
        rows.append((model.tendon(t).name, index[jf], index[jd], cf, cd, lo, hi))
    for e in range(model.neq):
        jf, jd = int(model.eq_obj1id[e]), int(model.eq_obj2id[e])
        if model.eq_type[e] != EQ_JOINT or not model.eq_active0[e] or jf not in index or jd not in index:
            continue
        c0, c1, *higher = (float(v) for v in model.eq_data[e][:5])
        if any(higher):
            raise ValueError(f"equality {model.eq(e).name!r}: only linear joint couplings are supported")
        rows.append((model.eq(e).name, index[jf], index[jd], 1.0, -c1, c0, c0))
    if not rows:
        return Coupling((), (), (), (), (), (), ())
    return Coupling(*(tuple(col) for col in zip(*rows)))


class ShadowHand(torch.nn.Module):
    """Differentiable Shadow hand rooted at ``robot0:palm`` with 22 finger joints (MJCF order).

    Args:
        n_surface_points: surface points per touch link.
        dtype: dtype of all tensors (``.to(device)`` moves the model as any module).
        model: a compiled ``mujoco.MjModel`` of the hand (default: :func:`load_mjmodel`).
        max_threads: torch threads inside the FK (see :func:`~ccfg.synthesis.hand.kinematics.limit_threads`).

    Attributes:
        joint_names: the 22 MJCF joint names, the order of ``q``.
        real_joint_names: the same joints named as on the real hand (number + 1).
        link_names: the 23 bodies of the chain (MuJoCo order, palm first); the order of :meth:`forward`.
        touch_links: the 16 touch-code links in bit order; ``touch_link_index`` their link indices.
        coupling: the J0/J1 tendons (:class:`Coupling`).
        actuator_names, real_actuator_names: the 20 actuators (2 wrist + 18 finger).
        lower, upper: ``[22]`` joint limits; ``free_lower``, ``free_upper``: ``[18]`` limits of the
            free joints (:meth:`expand_free`) with each driver limited to where its tendon band meets
            the follower's limits (J1 <= 1.50 rad).
        surface_points_local, surface_normals_local: ``[16, P, 3]`` per touch link, link frame.
        sphere_centres_local ``[S, 3]``, sphere_radii ``[S]``, sphere_link ``[S]`` (link index):
            self-collision spheres of every link with collision geoms (the 16 and ``lfmetacarpal``).
        self_collision_pairs: ``[K, 2]`` sphere index pairs to test: different links, not
            neighbours (parent/child once geom-less links are skipped), not touching at zero joints.
        tip_points_local ``[5, 3]``, tip_link_index ``[5]``: fingertip sites in FINGERS order.
    """

    # buffers, registered in __init__ and the _init_* helpers (declared here for the type checker)
    lower: Tensor
    upper: Tensor
    touch_link_index: Tensor
    _c_follower: Tensor
    _c_driver: Tensor
    _c_coef_follower: Tensor
    _c_coef_driver: Tensor
    _c_lower: Tensor
    _c_upper: Tensor
    free_joint_index: Tensor
    _c_driver_free: Tensor
    _expand_order: Tensor
    free_lower: Tensor
    free_upper: Tensor
    _act_joint: Tensor
    _act_follower: Tensor
    _act_gear: Tensor
    _act_lower: Tensor
    _act_upper: Tensor
    surface_points_local: Tensor
    surface_normals_local: Tensor
    _surface_h: Tensor
    sphere_centres_local: Tensor
    sphere_radii: Tensor
    sphere_link: Tensor
    self_collision_pairs: Tensor
    tip_points_local: Tensor
    tip_link_index: Tensor

    def __init__(self, n_surface_points: int = N_SURFACE_POINTS, dtype: torch.dtype = torch.float32, model=None,
                 max_threads: int | None = 1) -> None:
        super().__init__()
        model = load_mjmodel() if model is None else model
        tree = tree_from_mjmodel(model, ROOT_BODY)
        self.fk = ForwardKinematics(tree, dtype=dtype, max_threads=max_threads)
        self.joint_names: tuple[str, ...] = tree.joint_names
        self.real_joint_names: tuple[str, ...] = tuple(real_joint_name(n) for n in tree.joint_names)
        self.link_names: tuple[str, ...] = tree.link_names
        self.touch_links: tuple[str, ...] = TOUCH_LINKS
        self.coupling = coupling_from_mjmodel(model, tree.joint_names)
        link_ids = {n: model.body(n).id for n in self.link_names}
        as_t = lambda a: torch.as_tensor(np.asarray(a), dtype=dtype)  # noqa: E731
        self.register_buffer("lower", as_t(tree.lower), persistent=False)
        self.register_buffer("upper", as_t(tree.upper), persistent=False)
        touch = torch.tensor([self.link_names.index(n) for n in TOUCH_LINKS])
        self.register_buffer("touch_link_index", touch, persistent=False)
        self._init_coupling(as_t)
        self._init_actuators(model)
        self._init_geometry(model, link_ids, n_surface_points, as_t)

    # ----------------------------------------------------------------------------------- set-up
    def _init_coupling(self, as_t) -> None:
        c = self.coupling
        for name in ("follower", "driver"):
            self.register_buffer(f"_c_{name}", torch.tensor(getattr(c, name)), persistent=False)
        for name in ("coef_follower", "coef_driver", "lower", "upper"):
            self.register_buffer(f"_c_{name}", as_t(getattr(c, name)), persistent=False)
        free = [j for j in range(len(self.joint_names)) if j not in c.follower]
        self.register_buffer("free_joint_index", torch.tensor(free), persistent=False)
        self.register_buffer("_c_driver_free", torch.tensor([free.index(d) for d in c.driver]), persistent=False)
        # q22 = cat(q_free, q_follower)[:, _expand_order]
        self.register_buffer("_expand_order", torch.tensor(np.argsort(free + list(c.follower))), persistent=False)
        lo, hi = self.lower.clone(), self.upper.clone()
        for f, d, cf, cd, tlo, thi in zip(c.follower, c.driver, c.coef_follower, c.coef_driver, c.lower, c.upper):
            span = sorted(cf * float(x) for x in (self.lower[f], self.upper[f]))  # cf * q_f
            bounds = sorted(((tlo - span[1]) / cd, (thi - span[0]) / cd))  # cd * q_d in [tlo - max, thi - min]
            lo[d], hi[d] = max(float(lo[d]), bounds[0]), min(float(hi[d]), bounds[1])
        self.register_buffer("free_lower", lo[self.free_joint_index], persistent=False)
        self.register_buffer("free_upper", hi[self.free_joint_index], persistent=False)

    def _init_actuators(self, model) -> None:
        self.wrist_joint_names: tuple[str, ...] = tuple(
            model.joint(j).name for j in range(model.njnt) if model.joint(j).name not in self.joint_names
        )
        full = {n: k for k, n in enumerate(self.joint_names + self.wrist_joint_names)}  # q then wrist
        follower_of = dict(zip(self.coupling.driver, self.coupling.follower))
        names, real, joint, follower, gear, lo, hi = [], [], [], [], [], [], []
        for a in range(model.nu):
            if model.actuator_trntype[a] != TRN_JOINT:
                raise ValueError(f"actuator {model.actuator(a).name!r} does not drive a joint")
            jname = model.joint(int(model.actuator_trnid[a][0])).name
            k = full[jname]
            names.append(model.actuator(a).name)
            # the real hand drives a coupled pair as one joint named ...J0 (its J1 + J2)
            real.append(real_joint_name(jname)[:-1] + "0" if k in follower_of else real_joint_name(jname))
            joint.append(k)
            follower.append(follower_of.get(k, -1))
            gear.append(float(model.actuator_gear[a][0]))
            limited = bool(model.actuator_ctrllimited[a])
            lo.append(float(model.actuator_ctrlrange[a][0]) if limited else -np.inf)
            hi.append(float(model.actuator_ctrlrange[a][1]) if limited else np.inf)
        self.actuator_names: tuple[str, ...] = tuple(names)
        self.real_actuator_names: tuple[str, ...] = tuple(real)
        self.register_buffer("_act_joint", torch.tensor(joint), persistent=False)
        self.register_buffer("_act_follower", torch.tensor(follower), persistent=False)
        dtype = self.lower.dtype
        for name, values in (("gear", gear), ("lower", lo), ("upper", hi)):
            self.register_buffer(f"_act_{name}", torch.tensor(values, dtype=dtype), persistent=False)
        self._qpos_adr = {model.joint(j).name: int(model.jnt_qposadr[j]) for j in range(model.njnt)}
        self._nq = int(model.nq)

    def _init_geometry(self, model, link_ids: dict[str, int], n_points: int, as_t) -> None:
        geoms = {n: collision_geoms(model, link_ids[n]) for n in self.link_names}
        pts, nrm = zip(*(sample_link_surface(geoms[n], n_points, seed=k) for k, n in enumerate(TOUCH_LINKS)))
        self.register_buffer("surface_points_local", as_t(np.stack(pts)), persistent=False)
        self.register_buffer("surface_normals_local", as_t(np.stack(nrm)), persistent=False)
        ones = torch.ones_like(self.surface_points_local[..., :1])
        self.register_buffer("_surface_h", torch.cat((self.surface_points_local, ones), -1), persistent=False)
        centres, radii, owner = [], [], []
        for k, n in enumerate(self.link_names):
            for g in geoms[n]:
                c, r = g.spheres()
                centres.append(c)
                radii.append(r)
                owner.append(np.full(len(r), k))
        self.register_buffer("sphere_centres_local", as_t(np.concatenate(centres)), persistent=False)
        self.register_buffer("sphere_radii", as_t(np.concatenate(radii)), persistent=False)
        self.register_buffer("sphere_link", torch.as_tensor(np.concatenate(owner)), persistent=False)
        pairs = self._sphere_pairs({n for n in self.link_names if geoms[n]})
        self.register_buffer("self_collision_pairs", pairs, persistent=False)
        sites = [model.site(s) for s in TIP_SITES]
        self.register_buffer("tip_points_local", as_t(np.stack([s.pos for s in sites])), persistent=False)
        tip_links = [self.link_names.index(model.body(int(s.bodyid[0])).name) for s in sites]
        self.register_buffer("tip_link_index", torch.tensor(tip_links), persistent=False)

    def _sphere_pairs(self, with_geoms: set[str]) -> Tensor:
        parents = self.fk.tree.parents

        def geom_parent(k: int) -> int:
            k = parents[k]
            while k >= 0 and self.link_names[k] not in with_geoms:
                k = parents[k]
            return k

        neighbours = {(k, geom_parent(k)) for k in range(len(self.link_names))}
        with torch.no_grad():
            centres = self.sphere_points(torch.zeros(1, len(self.joint_names), dtype=self.lower.dtype))[0]
        i, j = torch.triu_indices(len(centres), len(centres), offset=1)
        li, lj = self.sphere_link[i], self.sphere_link[j]
        link_pairs = list(zip(li.tolist(), lj.tolist()))
        keep = (li != lj) & torch.tensor([(a, b) not in neighbours and (b, a) not in neighbours for a, b in link_pairs])
        touching = (centres[i] - centres[j]).norm(dim=-1) < self.sphere_radii[i] + self.sphere_radii[j]
        link_touching = set(zip(li[touching].tolist(), lj[touching].tolist()))
        keep &= torch.tensor([pair not in link_touching for pair in link_pairs])
        return torch.stack((i[keep], j[keep]), -1)

    # ------------------------------------------------------------------------------ kinematics
    @property
    def n_joints(self) -> int:
        """22."""
        return len(self.joint_names)

    def forward(self, q: Tensor, translation: OptTensor = None, rotation: OptTensor = None) -> Tensor:
        """World transforms ``[B, 23, 4, 4]`` of all links (``link_names`` order).

        Args:
            q: ``[B, 22]`` joint angles.
            translation: ``[B, 3]`` palm position, default zero.
            rotation: ``[B, 3, 3]`` palm rotation or its 6-D form ``[B, 6]``, default identity.
        """
        return self.fk(q, translation, rotation)

    def link_transforms(
        self, q: Tensor, links: Tensor, translation: OptTensor = None, rotation: OptTensor = None
    ) -> Tensor:
        """World transforms ``[B, K, 4, 4]`` of the links with indices ``links [K]``."""
        return self.fk(q, translation, rotation, links=links)

    @overload
    def surface_points(
        self, q: Tensor, translation: OptTensor = ..., rotation: OptTensor = ..., with_normals: Literal[False] = ...
    ) -> Tensor: ...

    @overload
    def surface_points(
        self, q: Tensor, translation: OptTensor = ..., rotation: OptTensor = ..., *, with_normals: Literal[True]
    ) -> tuple[Tensor, Tensor]: ...

    @overload
    def surface_points(
        self, q: Tensor, translation: OptTensor = ..., rotation: OptTensor = ..., with_normals: bool = ...
    ) -> Tensor | tuple[Tensor, Tensor]: ...

    def surface_points(
        self, q: Tensor, translation: OptTensor = None, rotation: OptTensor = None, with_normals: bool = False
    ) -> Tensor | tuple[Tensor, Tensor]:
        """World surface points ``[B, 16, P, 3]`` of the touch links (bit order), differentiable.

        With ``with_normals`` also the outward unit normals ``[B, 16, P, 3]``.
        """
        if not with_normals:
            return self.fk.points(q, self._surface_h, self.touch_link_index, translation, rotation)
        tf = self.link_transforms(q, self.touch_link_index, translation, rotation)
        rot = tf[..., :3, :3].transpose(-1, -2)
        return (torch.matmul(self.surface_points_local, rot) + tf[..., None, :3, 3],
                torch.matmul(self.surface_normals_local, rot))

    def surface_points_twice(self, q: Tensor, translation: OptTensor = None, rotation: OptTensor = None
                             ) -> tuple[Tensor, Tensor, Tensor]:
        """From one forward-kinematics pass (no gradient): the touch links' surface points ``[B, 16, P, 3]``
        as :meth:`surface_points` gives them plainly (bit for bit: the same GEMM on the same transforms,
        under the FK's thread limit), and the points and outward unit normals as ``with_normals=True``
        gives them (``R p + t``, ``R n``; the two point sets may differ by float32 round-off).

        :meth:`ccfg.synthesis.optimizer.GraspOptimizer.evaluate` measures with the first and hands the other
        two to the grasp-type assessment, instead of a second pass.
        """
        from ccfg.synthesis.hand.kinematics import _points_matmul, limit_threads

        tf = self.link_transforms(q, self.touch_link_index, translation, rotation)  # [B, 16, 4, 4]
        with limit_threads(self.fk.max_threads):
            plain = _points_matmul(self._surface_h, tf)
        rot = tf[..., :3, :3].transpose(-1, -2)
        return (plain, torch.matmul(self.surface_points_local, rot) + tf[..., None, :3, 3],
                torch.matmul(self.surface_normals_local, rot))

    def points(
        self, q: Tensor, points_local: Tensor, link_index: Tensor, translation: OptTensor = None,
        rotation: OptTensor = None,
    ) -> Tensor:
        """World positions ``[B, N, 3]`` of link-local points ``[N, 3]`` fixed to links ``link_index [N]``."""
        return self.fk.points(q, points_local.unsqueeze(1), link_index, translation, rotation).squeeze(2)

    def fingertips(self, q: Tensor, translation: OptTensor = None, rotation: OptTensor = None) -> Tensor:
        """World positions ``[B, 5, 3]`` of the fingertip sites (thumb, index, middle, ring, little)."""
        return self.points(q, self.tip_points_local, self.tip_link_index, translation, rotation)

    def sphere_points(self, q: Tensor, translation: OptTensor = None, rotation: OptTensor = None) -> Tensor:
        """World centres ``[B, S, 3]`` of the self-collision spheres (radii: ``sphere_radii``)."""
        return self.points(q, self.sphere_centres_local, self.sphere_link, translation, rotation)

    # ---------------------------------------------------------------------------------- joints
    def random_q(self, batch: int, generator: torch.Generator | None = None, coupled: bool = True) -> Tensor:
        """``[B, 22]`` uniform within the limits; with ``coupled`` each J0 tied to its J1."""
        u = torch.rand(batch, self.n_joints, generator=generator, dtype=self.lower.dtype).to(self.lower.device)
        q = self.lower + u * (self.upper - self.lower)
        if coupled:
            q = q.clone()
            q[:, self.free_joint_index] = q[:, self.free_joint_index].clamp(self.free_lower, self.free_upper)
            q = self.tie_coupled(q)
        return q

    def clamp(self, q: Tensor) -> Tensor:
        """``q`` clamped to the joint limits."""
        return torch.clamp(q, self.lower, self.upper)

    def _tendon(self, q: Tensor) -> Tensor:
        return self._c_coef_follower * q[:, self._c_follower] + self._c_coef_driver * q[:, self._c_driver]

    def coupling_violation(self, q: Tensor) -> Tensor:
        """``[B, 4]`` how far (rad of J0) each J0 lies outside its tendon band around ``ratio * J1``."""
        length = self._tendon(q)
        excess = torch.relu(self._c_lower - length) + torch.relu(length - self._c_upper)
        return excess / self._c_coef_follower.abs()

    def _follower_from(self, q_driver: Tensor, tendon_length: Tensor) -> Tensor:
        q_f = (tendon_length - self._c_coef_driver * q_driver) / self._c_coef_follower
        return torch.clamp(q_f, self.lower[self._c_follower], self.upper[self._c_follower])

    def tie_coupled(self, q: Tensor) -> Tensor:
        """``q`` with each J0 set to the band centre for its J1 (``ratio * J1``), clamped to its limits."""
        q_f = self._follower_from(q[:, self._c_driver], 0.5 * (self._c_lower + self._c_upper))
        return self._with_followers(q, q_f)

    def project_coupling(self, q: Tensor) -> Tensor:
        """``q`` with each J0 moved the least to enter its tendon band (then clamped to its limits)."""
        length = torch.clamp(self._tendon(q), self._c_lower, self._c_upper)
        return self._with_followers(q, self._follower_from(q[:, self._c_driver], length))

    def _with_followers(self, q: Tensor, q_f: Tensor) -> Tensor:
        return torch.cat((q[:, self.free_joint_index], q_f), -1)[:, self._expand_order]

    def expand_free(self, q_free: Tensor) -> Tensor:
        """``[B, 22]`` from the 18 free joints ``[B, 18]`` (``free_joint_index`` order), J0s tied."""
        q_f = self._follower_from(q_free[:, self._c_driver_free], 0.5 * (self._c_lower + self._c_upper))
        return torch.cat((q_free, q_f), -1)[:, self._expand_order]

    # ------------------------------------------------------------------------------- actuators
    def actuator_targets(self, q: Tensor, wrist: OptTensor = None, real: bool = False) -> Tensor:
        """``[B, 20]`` position targets of the actuators (``actuator_names`` order).

        Args:
            q: ``[B, 22]`` finger joints.
            wrist: ``[B, 2]`` wrist joints in ``wrist_joint_names`` order (default zero).
            real: if true, targets for the real hand (``real_actuator_names``), unclamped: a coupled
                actuator gets its ``J1 + J2`` (MJCF ``J0 + J1``, range ``[0, pi]``), the others their
                joint; else the MJCF's: ``gear * q`` of the actuated joint (the driver J1 of a coupled
                pair, whose J0 the tendon drags along), clamped to the ctrlrange.
        """
        wrist = q.new_zeros(q.shape[0], len(self.wrist_joint_names)) if wrist is None else wrist
        full = torch.cat((q, wrist), -1)
        target = full[:, self._act_joint] * self._act_gear
        if real:
            coupled = self._act_follower >= 0
            paired = full[:, self._act_joint[coupled]] + full[:, self._act_follower[coupled]]
            target = target.clone()
            target[:, coupled] = paired
            return target
        return torch.clamp(target, self._act_lower, self._act_upper)

    def to_qpos(self, q: Tensor, wrist: OptTensor = None) -> np.ndarray:
        """MuJoCo ``qpos [B, nq]`` of the full MJCF (wrist joints default zero)."""
        q_np = q.detach().cpu().double().numpy()
        out = np.zeros((q_np.shape[0], self._nq))
        for k, name in enumerate(self.joint_names):
            out[:, self._qpos_adr[name]] = q_np[:, k]
        if wrist is not None:
            for k, name in enumerate(self.wrist_joint_names):
                out[:, self._qpos_adr[name]] = wrist.detach().cpu().double().numpy()[:, k]
        return out
