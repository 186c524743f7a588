"""How grasps are made: :class:`GraspOptions`, the one typed record of a grasp request's options.

The same object crosses every layer: ``ccfg grasp`` builds it from its flags, the API from its body
(:class:`ccfg.service.api.schemas.GraspOptionsIn` mirrors the fields a client may set, under a test
that fails on drift), jobs and Celery carry it as :meth:`GraspOptions.to_json`, and
:func:`~ccfg.synthesis.synthesize.synthesize` reads it. Defaults and limits live here and nowhere else;
a new option (a physics-verify flag, squeeze settings) is one field here, one line in the API mirror.

Nothing heavy is imported: the API validates requests with these limits before torch is loaded.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, TypeAlias

from ccfg.kg.errors import CcfgError

if TYPE_CHECKING:
    from ccfg.models.rotation_prior.model import RotationPrior

#: Which rotation prior ranks the 24 palm-rotation candidates: ``"default"`` (the committed prior for a
#: single candidate, the geometric heuristic for ``k > 1``: see :func:`rotation_prior_for`), ``"prior"``
#: (the committed prior picks R0 whatever ``k``), ``"none"`` (the heuristic alone), a checkpoint file, or
#: a loaded model.
RotationPriorChoice: TypeAlias = "Literal['default', 'prior', 'none'] | Path | RotationPrior"
ROTATION_PRIOR_NAMES: tuple[str, ...] = ("default", "prior", "none")
#: What ``success`` means (:mod:`ccfg.synthesis.grasp_types`): ``"holding"`` (every required link within
#: 1 cm, penetration <= 5 mm, the grasp type's criterion and the holding measure, wrap types' candidates
#: with the handle across the palm first) or ``"contact"`` (contact and penetration only, candidates by the
#: heuristic alone, no wrench term unless a tuning's optimiser settings say otherwise: the synthesiser
#: before grasp types, kept for comparisons).
SuccessChoice: TypeAlias = Literal["holding", "contact"]
SUCCESS_CHOICES: tuple[str, ...] = ("holding", "contact")
#: How the success flag judges penetration: the optimiser's estimate, or the mesh measure as well
#: (:func:`~ccfg.synthesis.physics.penetration.judge_by_mesh`: a mesh is needed, 0.06-0.65 s per candidate).
PenetrationChoice: TypeAlias = Literal["estimate", "mesh"]
PENETRATION_CHOICES: tuple[str, ...] = ("estimate", "mesh")

#: Largest seed (numpy and torch take 32-bit seeds).
MAX_SEED = 2**32 - 1
#: Most candidates one request may ask of the library (the service's own cap, ``CCFG_MAX_CANDIDATES``, is lower).
MAX_K = 1024
#: The holding measure's mass range: ``(0, MAX_MASS_KG]`` kg.
MAX_MASS_KG = 50.0
#: Palm-rotation candidates (the 24 axis-aligned rotations).
N_CANDIDATES = 24
#: The physics check's time budget (s) per request when neither the options nor ``$CCFG_VERIFY_BUDGET_S``
#: give one, and the largest allowed (:func:`verify_budget_s`; see :mod:`ccfg.synthesis.physics.verify`).
#: Chosen on 12 training objects, 8 candidates each (``reports/verify/budget.json``, AMD EPYC, 2 shared
#: cores): every check ended within 1.6 s (a held candidate found after 0.5-1.6 s, or all 8 failed after
#: 0.2-0.9 s; p50 0.6 s), so 2 s loses none of them and bounds a request's check at 2 s plus one trial,
#: inside the 4 s p90 the service allows an answer with verify.
DEFAULT_VERIFY_BUDGET_S, MAX_VERIFY_BUDGET_S = 2.0, 60.0
#: The environment variable of the default verify budget (s).
VERIFY_BUDGET_ENV = "CCFG_VERIFY_BUDGET_S"


class OptionsError(CcfgError, ValueError):
    """An option out of its range or of the wrong kind (one-line message)."""


@dataclass(frozen=True, kw_only=True)
class GraspOptions:
    """How many grasp candidates, and how they are made and judged.

    Attributes:
        k: candidates optimised together, returned best first (the top ``k`` rotations; beyond 24 they
            repeat, jittered). ``ccfg grasp --candidates`` has its own default, 8.
        seed: seeds jitter and sampling (same inputs and seed, same grasps).
        steps: optimiser steps ``(stage1, stage2)``, or a total split 1:2; ``None``: the optimiser's own.
        rotation_prior: a :data:`RotationPriorChoice`; the one used is recorded in each grasp's
            ``rotation_candidate.source``.
        support_plane_z: the object rests on the plane ``z = support_plane_z`` of the caller's frame
            (caller units); no hand point goes below it.
        mass_kg: the object's mass for the holding measure; ``None``: the target's own (a stored or
            labelled object's category mass by its size), else the grasp type's typical mass.
        penetration: a :data:`PenetrationChoice`.
        success: a :data:`SuccessChoice`.
        candidates: explicit rotation candidates (0..23) instead of the ranked top ``k`` (library only).
        verify: check the ranked candidates in simulation before answering
            (:func:`~ccfg.synthesis.physics.verify.verify_grasps`: held ones first, ``verified`` set); needs
            a mesh (a point set's grasps say so and stay unverified).
        verify_budget_s: the check's wall-time budget (s), in ``(0, MAX_VERIFY_BUDGET_S]``; ``None``:
            ``$CCFG_VERIFY_BUDGET_S``, else :data:`DEFAULT_VERIFY_BUDGET_S` (:func:`verify_budget_s`).
    """

    k: int = 1
    seed: int = 0
    steps: int | tuple[int, int] | None = None
    rotation_prior: RotationPriorChoice = "default"
    support_plane_z: float | None = None
    mass_kg: float | None = None
    penetration: PenetrationChoice = "estimate"
    success: SuccessChoice = "holding"
    candidates: tuple[int, ...] | None = None
    verify: bool = False
    verify_budget_s: float | None = None

    def __post_init__(self) -> None:
        _check_int("k", self.k, 1, MAX_K)
        _check_int("seed", self.seed, 0, MAX_SEED)
        if self.steps is not None:
            object.__setattr__(self, "steps", _checked_steps(self.steps))
        _check_rotation_prior(self.rotation_prior)
        if self.support_plane_z is not None:
            object.__setattr__(self, "support_plane_z", _finite("support_plane_z", self.support_plane_z))
        if self.mass_kg is not None:
            mass = _finite("mass_kg", self.mass_kg)
            if not 0 < mass <= MAX_MASS_KG:
                raise OptionsError(f"mass_kg must be in (0, {MAX_MASS_KG:g}] kg, got {self.mass_kg!r}")
            object.__setattr__(self, "mass_kg", mass)
        if self.penetration not in PENETRATION_CHOICES:
            raise OptionsError(f"penetration must be one of {', '.join(PENETRATION_CHOICES)}, got {self.penetration!r}")
        if self.success not in SUCCESS_CHOICES:
            raise OptionsError(f"success must be one of {', '.join(SUCCESS_CHOICES)}, got {self.success!r}")
        if self.candidates is not None:
            cands = tuple(self.candidates)
            if not cands or any(isinstance(c, bool) or not isinstance(c, int) or not 0 <= c < N_CANDIDATES
                                for c in cands):
                raise OptionsError(f"candidates must be indices 0..{N_CANDIDATES - 1}")
            object.__setattr__(self, "candidates", cands)
        if not isinstance(self.verify, bool):
            raise OptionsError(f"verify must be true or false, got {self.verify!r}")
        if self.verify_budget_s is not None:
            object.__setattr__(self, "verify_budget_s", _checked_budget(self.verify_budget_s))

    def replace(self, **changes: Any) -> GraspOptions:
        """A copy with ``changes`` (checked like a new one)."""
        return dataclasses.replace(self, **changes)

    def to_json(self) -> dict[str, Any]:
        """The options as JSON data (jobs, Celery); :meth:`from_json` reads it back. A loaded
        :class:`~ccfg.models.rotation_prior.model.RotationPrior` has no JSON form (:class:`OptionsError`)."""
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if f.name == "rotation_prior" and not isinstance(value, str):
                if not isinstance(value, Path):
                    raise OptionsError("a loaded rotation prior cannot be sent as JSON: give its checkpoint path")
                value = {"path": str(value)}
            elif isinstance(value, tuple):
                value = list(value)
            out[f.name] = value
        return out

    @classmethod
    def from_json(cls, doc: dict[str, Any]) -> GraspOptions:
        """Options from :meth:`to_json`'s data (unknown fields are an :class:`OptionsError`)."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(doc) - names)
        if unknown:
            raise OptionsError(f"unknown grasp option(s): {', '.join(unknown)}")
        values = dict(doc)
        prior = values.get("rotation_prior")
        if isinstance(prior, dict):
            values["rotation_prior"] = Path(prior["path"])
        for name in ("steps", "candidates"):
            if isinstance(values.get(name), list):
                values[name] = tuple(values[name])
        return cls(**values)


def parse_rotation_prior(text: str) -> RotationPriorChoice:
    """A rotation-prior choice from text (command line): ``"default"``, ``"prior"``, ``"none"`` or a checkpoint path."""
    return text if text in ROTATION_PRIOR_NAMES else Path(text)  # type: ignore[return-value]


def rotation_prior_for(options: GraspOptions) -> tuple[RotationPriorChoice, str]:
    """The prior ``options`` asks for, ``"default"`` made explicit: ``("prior" | "none" | path | model, why)``.

    ``"default"`` uses the committed prior where it was measured to help: for a single candidate (its
    first pick succeeds more often, 72 % vs 56 %); a batch (``k > 1``) keeps the heuristic's top-K, which
    gave the better best-of-8 (contact 93.2 % vs 88.4 % with the prior's R0 first on 147 test objects,
    seed 0; 92.5 % vs 90.5 % at seed 1). ``"prior"`` asks for the prior's R0 at any ``k``.
    """
    choice = options.rotation_prior
    if isinstance(choice, str) and choice == "default":
        if options.k > 1:
            return "none", "rotation_prior=default with k > 1"
        return "prior", "rotation_prior=default with k = 1"
    return choice, f"rotation_prior={choice if isinstance(choice, str | Path) else 'given model'}"


def _checked_steps(steps: Any) -> int | tuple[int, int]:
    """``steps`` as a total or a ``(stage1, stage2)`` pair of whole numbers >= 0 (else :class:`OptionsError`)."""
    def whole(v: Any) -> bool:
        return isinstance(v, int) and not isinstance(v, bool) and v >= 0

    if whole(steps):
        return int(steps)
    if isinstance(steps, tuple | list) and len(steps) == 2 and all(whole(s) for s in steps):
        return int(steps[0]), int(steps[1])
    raise OptionsError(f"steps must be a whole number or (stage1, stage2) >= 0, got {steps!r}")


def verify_budget_s(options: GraspOptions | None = None) -> float:
    """The verify budget (s) a request gets: its ``verify_budget_s``, else ``$CCFG_VERIFY_BUDGET_S``, else
    :data:`DEFAULT_VERIFY_BUDGET_S` (an environment value out of range is an :class:`OptionsError`)."""
    import os

    if options is not None and options.verify_budget_s is not None:
        return options.verify_budget_s
    raw = os.environ.get(VERIFY_BUDGET_ENV, "").strip()
    if not raw:
        return DEFAULT_VERIFY_BUDGET_S
    try:
        value = float(raw)
    except ValueError:
        raise OptionsError(f"{VERIFY_BUDGET_ENV} must be a number of seconds, got {raw!r}") from None
    return _checked_budget(value, VERIFY_BUDGET_ENV)


def _checked_budget(value: Any, name: str = "verify_budget_s") -> float:
    budget = _finite(name, value)
    if not 0 < budget <= MAX_VERIFY_BUDGET_S:
        raise OptionsError(f"{name} must be in (0, {MAX_VERIFY_BUDGET_S:g}] s, got {value!r}")
    return budget


def _check_int(name: str, value: Any, lo: int, hi: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise OptionsError(f"{name} must be a whole number in {lo}..{hi}, got {value!r}")


def _finite(name: str, value: Any) -> float:
    import math

    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise OptionsError(f"{name} must be a finite number, got {value!r}")
    return float(value)


def _check_rotation_prior(choice: Any) -> None:
    if isinstance(choice, str):
        if choice not in ROTATION_PRIOR_NAMES:
            raise OptionsError(f"rotation_prior must be one of {', '.join(ROTATION_PRIOR_NAMES)} or a checkpoint "
                               f"path, got {choice!r}")
        return
    if isinstance(choice, Path):
        return
    from ccfg.models.rotation_prior.model import RotationPrior

    if not isinstance(choice, RotationPrior):
        raise OptionsError(f"rotation_prior must be 'default', 'prior', 'none', a checkpoint Path or a RotationPrior, "
                           f"got {type(choice).__name__}")
