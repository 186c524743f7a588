"""Mass properties of an object from its mesh and a density, or from a given mass.

:func:`mass_properties`: the volume is the mesh's own when it encloses one (watertight, consistently
wound: every catalog object) and otherwise its convex hull's (scans with holes), and the body is
treated as solid and of uniform density (the ``uniform_density`` row of the reports).

:func:`real_mass_properties`: masses as the objects have them, from the ontology's ``masses`` section
(:class:`~ccfg.kg.ontology.MassSpec`): the category's mass range read off by the object's size, or a
YCB scan's own published mass; hollow and thin-walled categories (``model: shell``: bottles, mugs,
kettles, pans) carry their mass on the surface (:func:`shell_mass_properties`, exact per triangle),
not as a filled block; heavy parts (a hammer's steel head) take their mass fraction as the convex
hull of their faces (:func:`combine`).

Frames and units: the mesh's own frame, metres, kilograms; the inertia is about the centre of mass
in the mesh frame's axes (kg m^2).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal, TypeAlias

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


def _from_second_moment(mass: float, com: np.ndarray, second: np.ndarray, volume: float, source: str,
                        density: float) -> MassProperties:
    """Mass properties from ``second = sum m x x^T`` about the origin (kg m^2)."""
    c = second - mass * np.outer(com, com)
    inertia = np.trace(c) * np.eye(3) - c
    return MassProperties(mass=float(mass), com=com, inertia=0.5 * (inertia + inertia.T), volume=volume,
                          volume_source=source, density=density)


def shell_mass_properties(mesh, mass: float) -> MassProperties:
    """A thin shell: ``mass`` spread evenly over the surface of ``mesh`` (any triangle soup, metres).

    Exact per triangle: ``int x x^T dA = A / 12 (a a^T + b b^T + c c^T + s s^T)``, ``s = a + b + c``.
    ``volume`` is the enclosed (or hull) volume, for reference; ``density`` is then mass / volume.
    """
    if not mass > 0:
        raise MassError(f"mass must be > 0 kg, got {mass!r}")
    tri = np.asarray(mesh.vertices, dtype=np.float64)[np.asarray(mesh.faces)]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    total = float(area.sum())
    if not total > 0:
        raise MassError("the object has no surface area")
    sigma = mass / total
    s = tri.sum(1)
    com = (area[:, None] * s / 3.0).sum(0) / total
    second = sigma * np.einsum("f,fij->ij", area / 12.0,
                               np.einsum("fki,fkj->fij", tri, tri) + np.einsum("fi,fj->fij", s, s))
    volume = float(mesh.volume) if encloses_volume(mesh) else float(mesh.convex_hull.volume)
    return _from_second_moment(mass, com, second, volume, "shell", mass / max(volume, 1e-12))


def combine(parts: Sequence[MassProperties]) -> MassProperties:
    """Bodies rigidly joined: masses add, inertias by the parallel-axis theorem (about the joint COM)."""
    m = sum(p.mass for p in parts)
    com = sum(p.mass * p.com for p in parts) / m
    inertia = np.zeros((3, 3))
    for p in parts:
        d = p.com - com
        inertia += p.inertia + p.mass * (float(d @ d) * np.eye(3) - np.outer(d, d))
    volume = parts[0].volume
    return MassProperties(mass=float(m), com=np.asarray(com), inertia=inertia, volume=volume,
                          volume_source="+".join(dict.fromkeys(p.volume_source for p in parts)),
                          density=float(m) / max(volume, 1e-12))


def longest_extent(geometry) -> float:
    """The longest extent (m) of a mesh's vertices or of points ``[N, 3]`` along their principal axes
    (frame-free, like the ontology's ``size_m``)."""
    pts = np.asarray(getattr(geometry, "vertices", geometry), dtype=np.float64)
    centred = pts - pts.mean(0)
    axes = np.linalg.svd(centred, full_matrices=False)[2]
    return float(np.ptp(centred @ axes.T, axis=0).max())


def ycb_mass(scan: str, onto=None) -> float | None:
    """A YCB scan's own published mass (kg) by file name or stem (the ontology's ``ycb`` entries)."""
    from ccfg.kg.ontology import default_ontology

    ycb = (onto or default_ontology()).ycb
    entry = ycb.get(scan) or ycb.get(f"{scan}.ply") or {}
    return None if entry.get("mass_kg") is None else float(entry["mass_kg"])


def category_mass(geometry, category: str | None, onto=None) -> float | None:
    """The mass (kg) an object of ``category`` of this size has (the ontology's ``masses``; default the
    packaged ontology), from a mesh or points in metres; ``None`` for no category or one without a mass."""
    from ccfg.kg.ontology import default_ontology

    onto = onto or default_ontology()
    if category is None or category not in onto.masses or category not in onto.categories:
        return None
    return onto.mass_of(category, longest_extent(geometry))[0]


def real_mass_properties(mesh, category: str | None, *, labelled=None, scan: str | None = None,
                         onto=None) -> tuple[MassProperties, dict[str, Any]]:
    """Mass properties of an object as it would weigh (see the module docstring).

    Args:
        mesh: the object (``trimesh.Trimesh``, metres).
        category: its ontology category (``None``: a new category, the median mass model of the
            ontology: solid at :data:`DEFAULT_DENSITY`, said in the info).
        labelled: the :class:`~ccfg.kg.mesh.labelled.LabelledMesh` (for heavy-part fractions).
        scan: a YCB scan's file name: its own ``mass_kg`` wins over the category's range.
        onto: the ontology (default: the packaged one).

    Returns:
        ``(props, info)``: info says the mass, model, parts used and the source.
    """
    from ccfg.kg.ontology import default_ontology

    onto = onto or default_ontology()
    if category is None or category not in onto.masses:
        props = mass_properties(mesh)
        return props, {"mass_kg": props.mass, "model": "solid",
                       "source": f"no category: uniform {DEFAULT_DENSITY} kg/m^3"}
    extent = longest_extent(mesh)
    mass, spec = onto.mass_of(category, extent)
    source = spec.source
    own = ycb_mass(scan, onto) if scan else None
    if own is not None:
        mass, source = own, f"YCB object set (Calli et al. 2015): {scan}"
    heavy = {n: f for n, f in spec.parts.items() if labelled is not None and n in labelled.part_names}
    whole = shell_mass_properties(mesh, mass) if spec.model == "shell" else mass_properties(mesh, mass=mass)
    if heavy:
        pieces = [replace_mass(whole, mass * (1.0 - sum(heavy.values())))]
        for name, frac in heavy.items():
            faces = np.flatnonzero(labelled.face_part == labelled.part_names.index(name))
            if len(faces):
                sub = labelled.mesh.submesh([faces], append=True)
                pieces.append(mass_properties(sub, mass=mass * frac, model="hull"))
        whole = combine(pieces)
    info = {"mass_kg": whole.mass, "model": spec.model, "extent_m": extent, "parts": heavy, "source": source}
    return whole, info


def replace_mass(props: MassProperties, mass: float) -> MassProperties:
    """The same body scaled to ``mass`` (kg): inertia and density scale with it."""
    k = mass / props.mass
    return MassProperties(mass=float(mass), com=props.com, inertia=props.inertia * k, volume=props.volume,
                          volume_source=props.volume_source, density=props.density * k)
