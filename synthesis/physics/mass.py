"""Mass properties of an object from its mesh and a density, or from a given mass.

The volume is the mesh's own when it encloses one (watertight, consistently wound: every catalog
object) and otherwise its convex hull's (scans with holes), and the body is treated as solid and of
uniform density. Hollow and thin objects (shells, per-part densities) are a later refinement: they
come in through :func:`mass_properties`'s ``model`` argument, which names how the volume is read.

Frames and units: the mesh's own frame, metres, kilograms; the inertia is about the centre of mass
in the mesh frame's axes (kg m^2).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, TypeAlias

import numpy as np

from ccfg.kg.errors import CcfgError

#: Default density (kg/m^3): GenDexGrasp's push test (5000 N per m^3 of volume) is the weight of a
#: solid of ~510 kg/m^3; catalog objects are solid meshes of things that are partly hollow.
DEFAULT_DENSITY = 500.0
#: How the volume is taken: ``"auto"`` (the mesh's if it encloses one, else the convex hull's),
#: ``"mesh"`` (refuse meshes that do not enclose a volume) or ``"hull"``.
VolumeModel: TypeAlias = Literal["auto", "mesh", "hull"]


class MassError(CcfgError):
    """Mass properties cannot be computed (no volume, bad density or mass)."""


@dataclass(frozen=True)
class MassProperties:
    """Mass, centre of mass and inertia of a rigid object.

    Attributes:
        mass: kg.
        com: ``[3]`` centre of mass, mesh frame (m).
        inertia: ``[3, 3]`` about ``com``, mesh-frame axes (kg m^2).
        volume: the volume the mass was spread over (m^3).
        volume_source: ``"mesh"`` or ``"convex_hull"``.
        density: effective density (kg/m^3).
    """

    mass: float
    com: np.ndarray
    inertia: np.ndarray
    volume: float
    volume_source: str
    density: float

    def principal(self) -> tuple[np.ndarray, np.ndarray]:
        """``(moments [3] kg m^2, axes [3, 3])``: ``inertia = axes @ diag(moments) @ axes.T``, ``det(axes) = +1``."""
        moments, axes = np.linalg.eigh(0.5 * (self.inertia + self.inertia.T))
        if np.linalg.det(axes) < 0:
            axes[:, 2] *= -1.0
        return np.maximum(moments, 1e-12), axes

    def inertial_frame(self) -> np.ndarray:
        """4x4 pose of the principal inertial frame (origin at the centre of mass) in the mesh frame."""
        out = np.eye(4)
        out[:3, :3], out[:3, 3] = self.principal()[1], self.com
        return out

    def as_dict(self) -> dict[str, object]:
        return {"mass_kg": self.mass, "com_m": [float(v) for v in self.com],
                "inertia_kg_m2": [[float(v) for v in row] for row in self.inertia],
                "volume_m3": self.volume, "volume_source": self.volume_source, "density_kg_m3": self.density}


def encloses_volume(mesh) -> bool:
    """Whether a trimesh encloses a volume (watertight, consistently wound, positive volume)."""
    return bool(mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0)


def mass_properties(mesh, *, density: float | None = DEFAULT_DENSITY, mass: float | None = None,
                    model: VolumeModel = "auto") -> MassProperties:
    """Mass properties of ``mesh`` (a ``trimesh.Trimesh`` in metres) as a uniform solid.

    Args:
        mesh: the object, metres.
        density: kg/m^3 (ignored when ``mass`` is given).
        mass: kg; the density becomes ``mass / volume``.
        model: which volume (see :data:`VolumeModel`).
    """
    if mass is None and (density is None or not density > 0):
        raise MassError(f"density must be > 0 kg/m^3, got {density!r}")
    if mass is not None and not mass > 0:
        raise MassError(f"mass must be > 0 kg, got {mass!r}")
    if model not in ("auto", "mesh", "hull"):
        raise MassError(f"unknown volume model {model!r}")
    closed = encloses_volume(mesh)
    if model == "mesh" and not closed:
        raise MassError("the mesh encloses no volume (not watertight); use the convex hull")
    solid, source = (mesh, "mesh") if closed and model != "hull" else (mesh.convex_hull, "convex_hull")
    volume = float(solid.volume)
    if not volume > 0:
        raise MassError("the object has no volume")
    if mass is not None:
        rho = float(mass) / volume
    else:
        assert density is not None  # checked above
        rho = float(density)
    props = solid.mass_properties  # at density 1
    return MassProperties(mass=rho * volume, com=np.asarray(props["center_mass"], dtype=np.float64),
                          inertia=rho * np.asarray(props["inertia"], dtype=np.float64), volume=volume,
                          volume_source=source, density=rho)
