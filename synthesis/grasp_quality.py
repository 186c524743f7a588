"""Whether the contacts of a grasp can hold the object's weight: a grasp-wrench-space measure.

:func:`holding_margin` builds the grasp wrench space of the hand's contacts (Ferrari & Canny 1992):
each touching link (:data:`~ccfg.synthesis.grasp_types.CONTACT_M`) presses at the object sample it is
nearest, along the inward normal, with Coulomb friction ``mu`` (a cone of :data:`CONE_EDGES` edges),
the normal forces summing to one (the L1 model); torques are about the centre of mass, divided by the
object's radius ``rho`` (its farthest sample from the centre of mass) so forces and torques compare.
What the success protocol does to the object is a pure force at its centre of mass (gravity, then
a disturbance of one weight in any direction), so the measure is the force-only slice of the space:
for each of :data:`N_DIRECTIONS` directions ``d`` the largest ``s`` with ``(s d, 0)`` inside the hull,
and its minimum over ``d`` - newtons of resistible force per newton of total squeeze, 0 when some
direction cannot be resisted at all. The grasp *holds* when that margin times the hand's squeeze
(:data:`LINK_FORCE_N` per touching link) is at least the protocol's worst load ``(1 + disturb) m g``.

The friction coefficient is :data:`MU` (0.5: rubber-like pads on plastic, wood or steel are 0.4-0.8;
the simulator's 1.0 is generous), the squeeze per link :data:`LINK_FORCE_N`. Cost: one 6-D convex hull
of ``6 x contacts`` points (qhull): 11 ms for 6 contacts, 38 ms for 10, 89-93 ms for 15-16 (AMD EPYC, the
other core busy), once per candidate that passes contact and penetration.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from ccfg.synthesis.grasp import HoldingRecord

__all__ = ["CONE_EDGES", "LINK_FORCE_N", "MU", "N_DIRECTIONS", "Holding", "holding_margin", "wrench_margin"]

MU = 0.5
CONE_EDGES = 6
N_DIRECTIONS = 64
#: Normal force (N) one touching link is counted on: the MJCF's finger torque limits (``forcerange``
#: 0.9 N m at J2, 0.72 N m at J1) over the 0.05-0.1 m from the joint to a contact give 7-18 N for a
#: finger; a finger's torque is shared by its touching segments, so each counts 5 N.
LINK_FORCE_N = 5.0
#: The protocol's worst load in weights: gravity plus a disturbance of one weight.
LOAD_IN_WEIGHTS = 2.0
GRAVITY = 9.81


class Holding(HoldingRecord):
    """The holding measure of one grasp, the record the grasp carries (:class:`~ccfg.synthesis.grasp.HoldingRecord`):
    ``holds`` (``margin * squeeze_n >= load_n``), ``margin`` (resistible force per unit of total normal
    force, worst direction; 0: not force closure), touching ``contacts``, ``squeeze_n`` (``contacts *
    LINK_FORCE_N``), ``load_n`` (``LOAD_IN_WEIGHTS * m g``), ``mass_kg``, ``reason`` (``None`` when it
    holds), ``mu``, ``units``."""

    def as_dict(self) -> dict[str, Any]:
        return self.model_dump()


def _directions(n: int) -> np.ndarray:
    """``n`` near-uniform unit vectors (a Fibonacci sphere)."""
    i = np.arange(n) + 0.5
    phi = np.arccos(1 - 2 * i / n)
    theta = np.pi * (1 + 5**0.5) * i
    return np.stack((np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi), np.cos(phi)), 1)


_DIRS = _directions(N_DIRECTIONS)


def wrench_margin(points: np.ndarray, inward: np.ndarray, com: np.ndarray, rho: float, mu: float = MU) -> float:
    """The force-only margin of contacts at ``points [C, 3]`` pressing along unit ``inward [C, 3]``
    (see the module docstring); 0 when the contacts cannot resist every direction."""
    c = len(points)
    if c < 2:
        return 0.0
    n = inward / np.linalg.norm(inward, axis=1, keepdims=True)
    a = np.cross(n, np.where(np.abs(n[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]]))
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    b = np.cross(n, a)
    ang = 2 * np.pi * np.arange(CONE_EDGES) / CONE_EDGES
    f = n[:, None] + mu * (np.cos(ang)[None, :, None] * a[:, None] + np.sin(ang)[None, :, None] * b[:, None])
    tau = np.cross((points - com)[:, None], f) / max(rho, 1e-6)
    w = np.concatenate((f, tau), 2).reshape(-1, 6)
    try:
        hull = ConvexHull(np.vstack((w, np.zeros((1, 6)))), qhull_options="QJ Pp")
    except (QhullError, ValueError):
        return 0.0
    normal, offset = hull.equations[:, :6], -hull.equations[:, 6]  # inside: normal . x <= offset
    if offset.min() <= 1e-9:  # the origin is on the boundary: some wrench cannot be resisted
        return 0.0
    proj = _DIRS @ normal[:, :3].T  # [D, F] for w = (d, 0)
    with np.errstate(divide="ignore"):
        s = np.where(proj > 1e-12, offset[None] / proj, np.inf).min(1)
    return float(np.min(s)) if np.isfinite(s).all() else 0.0


def holding_margin(points: np.ndarray, inward: np.ndarray, com: np.ndarray, rho: float, mass_kg: float,
                   mu: float = MU) -> Holding:
    """:class:`Holding` of contacts (see :func:`wrench_margin`) for an object of ``mass_kg``."""
    margin = wrench_margin(points, inward, com, rho, mu) if len(points) else 0.0
    squeeze = len(points) * LINK_FORCE_N
    load = LOAD_IN_WEIGHTS * mass_kg * GRAVITY
    holds = margin * squeeze >= load and margin > 0
    reason = None
    if margin <= 0:
        reason = f"no force closure with {len(points)} contacts (mu {mu})"
    elif not holds:
        reason = f"resists {margin * squeeze:.1f} N < {load:.1f} N (2 m g at {mass_kg:.2f} kg)"
    return Holding(holds=bool(holds), margin=margin, contacts=len(points), squeeze_n=squeeze, load_n=load,
                   mass_kg=float(mass_kg), reason=reason, mu=mu,
                   units="newtons; margin in N resisted per N of total normal force")
