"""Touch codes: which of the 16 hand parts touch an object part.

A touch code is an integer in ``[0, 2**16)`` where bit ``i`` is ``(code >> i) & 1``. Bits 0-2 are the
thumb's distal, middle and proximal segments, 3-5 the index finger's, 6-8 the middle finger's, 9-11
the ring finger's, 12-14 the little finger's (each distal to proximal) and bit 15 the palm. The text
form groups the bits as ``ttt,iii,mmm,rrr,lll,p`` with character ``k`` equal to bit ``k``; the paper's
trigger touched by the distal index finger is ``000,100,000,000,000,0``.
"""

from __future__ import annotations

from collections.abc import Iterable

from ccfg.kg.errors import CcfgError

FINGERS: tuple[str, ...] = ("thumb", "index", "middle", "ring", "little")
SEGMENTS: tuple[str, ...] = ("distal", "middle", "proximal")
#: The 16 hand parts in bit order, e.g. ``"index.distal"`` is bit 3 and ``"palm"`` bit 15.
HAND_PARTS: tuple[str, ...] = tuple(f"{f}.{s}" for f in FINGERS for s in SEGMENTS) + ("palm",)
N_BITS = len(HAND_PARTS)
MAX_CODE = (1 << N_BITS) - 1
_GROUPS = (3, 3, 3, 3, 3, 1)


class TouchCodeError(CcfgError, ValueError):
    """Raised for a malformed touch code or an unknown hand part."""


def validate(code: int) -> int:
    """Return ``code`` if it is a valid 16-bit touch code, else raise :class:`TouchCodeError`."""
    if isinstance(code, bool) or not isinstance(code, int) or not 0 <= code <= MAX_CODE:
        raise TouchCodeError(f"touch code must be an integer in [0, {MAX_CODE}], got {code!r}")
    return code


def bits(code: int) -> list[int]:
    """The 16 bits of ``code``, bit 0 first."""
    validate(code)
    return [(code >> i) & 1 for i in range(N_BITS)]


def from_bits(values: Iterable[int | bool]) -> int:
    """Inverse of :func:`bits`."""
    values = [int(bool(v)) for v in values]
    if len(values) != N_BITS:
        raise TouchCodeError(f"expected {N_BITS} bits, got {len(values)}")
    return sum(v << i for i, v in enumerate(values))


def to_text(code: int) -> str:
    """Text form ``ttt,iii,mmm,rrr,lll,p`` (character k = bit k)."""
    b = "".join(str(v) for v in bits(code))
    out, i = [], 0
    for n in _GROUPS:
        out.append(b[i : i + n])
        i += n
    return ",".join(out)


def from_text(text: str) -> int:
    """Parse the text form written by :func:`to_text`."""
    groups = text.strip().split(",")
    if [len(g) for g in groups] != list(_GROUPS) or any(c not in "01" for g in groups for c in g):
        raise TouchCodeError(f"touch code text must look like 000,100,000,000,000,0, got {text!r}")
    return from_bits(int(c) for c in "".join(groups))


def from_parts(parts: Iterable[str]) -> int:
    """Code from hand-part names: ``"index.distal"``, a whole finger ``"index"`` or ``"palm"``."""
    code = 0
    for name in parts:
        if name in FINGERS:
            for s in SEGMENTS:
                code |= 1 << HAND_PARTS.index(f"{name}.{s}")
        elif name in HAND_PARTS:
            code |= 1 << HAND_PARTS.index(name)
        else:
            raise TouchCodeError(f"unknown hand part {name!r}; use e.g. 'index.distal', 'index' or 'palm'")
    return code


def to_parts(code: int) -> list[str]:
    """Names of the hand parts whose bit is set, in bit order."""
    return [HAND_PARTS[i] for i, v in enumerate(bits(code)) if v]
