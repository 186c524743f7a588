"""Touch-code colours and labelled picture grids (contact sheets); used by :mod:`ccfg.kg.render.raster`."""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import lru_cache
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from ccfg.kg.touch_code import FINGERS, SEGMENTS, from_parts, to_parts, to_text, validate

#: Colour of code 0 (no hand part touches the part).
GREY: tuple[float, float, float, float] = (0.80, 0.80, 0.80, 1.0)

# Saturated qualitative colours; minimum pairwise CIELAB distance ~22, all >= 43 from GREY.
_PALETTE_HEX: tuple[str, ...] = (
    "0072B2", "D55E00", "009E73", "F032E6", "DCD300", "B3446C", "FDBF6F", "66A61E",
    "9467BD", "E6194B", "9A6324", "B2DF8A", "00CED1", "F6A600", "F99379", "808000",
    "911EB4", "1E90FF", "E7298A", "E377C2", "E31A1C", "4363D8",
)  # fmt: skip
# Colours for all other codes (picked by a fixed hash): >= 20 CIELAB from each other and from the above.
_EXTRA_HEX: tuple[str, ...] = (
    "22E684", "66C6FF", "48732E", "99493D", "FF8CA9", "22E6B5", "7EE65C", "E28CFF", "BFB469",
    "269943", "E6D45C", "BF4230", "BF309B", "BF971D", "7E98E6", "E65C6D", "995488", "FF66D9",
)  # fmt: skip


def _rgba(h: str) -> tuple[float, float, float, float]:
    return (int(h[0:2], 16) / 255, int(h[2:4], 16) / 255, int(h[4:6], 16) / 255, 1.0)


_PALETTE = tuple(_rgba(h) for h in _PALETTE_HEX)
_EXTRA = tuple(_rgba(h) for h in _EXTRA_HEX)

_ALL = [f"{f}.{s}" for f in FINGERS for s in SEGMENTS] + ["palm"]
_FOUR = ["index", "middle", "ring", "little"]

#: Generic common codes; the ontology's own codes come first in :data:`COMMON_CODES`.
_GENERIC_CODES: dict[int, str] = {
    from_parts(_ALL): "whole hand",
    from_parts(["thumb.distal"]): "thumb distal",
    from_parts(["index.distal"]): "index distal",
    from_parts(["thumb", "middle", "ring", "little", "palm"]): "hand without index",  # trigger grip
    from_parts(["thumb.distal", "index.distal"]): "pinch",
    from_parts(["palm"]): "palm",
    from_parts(["index"]): "index",
    from_parts(["thumb"]): "thumb",
    from_parts(["middle.distal"]): "middle distal",
    from_parts(["thumb.distal", "index.distal", "middle.distal"]): "tripod",
    from_parts([f"{f}.distal" for f in FINGERS]): "all distal",
    from_parts(_FOUR): "four fingers",
    from_parts(_FOUR + ["palm"]): "four fingers, palm",
    from_parts(["thumb", "palm"]): "thumb, palm",
    from_parts(list(FINGERS)): "all fingers",
    from_parts(["index.distal", "middle.distal"]): "index, middle distal",
    from_parts(["middle", "ring", "little", "palm"]): "middle, ring, little, palm",
    from_parts(["ring.distal"]): "ring distal",
    from_parts(["little.distal"]): "little distal",
    from_parts(["index.distal", "index.middle"]): "index distal+middle",
    from_parts(["thumb.distal", "thumb.middle"]): "thumb distal+middle",
    from_parts(["middle"]): "middle",
}



def _mix32(x: int) -> int:
    """A fixed 32-bit integer hash (stable across runs and Python versions)."""
    x = (x ^ 0x9E3779B9) & 0xFFFFFFFF
    x = ((x ^ (x >> 16)) * 0x7FEB352D) & 0xFFFFFFFF
    x = ((x ^ (x >> 15)) * 0x846CA68B) & 0xFFFFFFFF
    return x ^ (x >> 16)


def touch_code_color(code: int) -> tuple[float, float, float, float]:
    """Fixed RGBA (0..1) for a touch code.

    Code 0 is a neutral light grey; the codes in :data:`COMMON_CODES` get hand-picked, well separated
    saturated colours; any other code gets one of 18 further colours, chosen by a fixed hash of the
    code (distinct from the common ones; two uncommon codes can share one, the legend text tells them
    apart).
    """
    validate(code)
    if code == 0:
        return GREY
    if code in _COMMON_INDEX:
        return _PALETTE[_COMMON_INDEX[code]]
    return _EXTRA[_mix32(code) % len(_EXTRA)]


def describe_code(code: int) -> str:
    """Short words for the hand parts of a code, e.g. ``'index distal'``, ``'thumb, palm'``, ``'whole hand'``."""
    parts = set(to_parts(code))
    if not parts:
        return "untouched"
    if len(parts) == len(_ALL):
        return "whole hand"
    words = []
    for f in FINGERS:
        segs = [s for s in SEGMENTS if f"{f}.{s}" in parts]
        if len(segs) == len(SEGMENTS):
            words.append(f)
        elif segs:
            words.append(f"{f} {'+'.join(segs)}")
    if "palm" in parts:
        words.append("palm")
    return ", ".join(words)



def _ontology_codes() -> list[int]:
    """Non-zero touch codes of the packaged ontology, most used first (then by value)."""
    from collections import Counter

    from ccfg.kg.ontology import default_ontology

    uses = Counter(p.touch_code for c in default_ontology().categories.values() for p in c.parts if p.touch_code)
    return sorted(uses, key=lambda code: (-uses[code], code))


#: The commonest codes, commonest first; the i-th gets the i-th palette colour (well separated):
#: the ontology's codes (so every part of the catalog gets a distinct colour), then generic ones.
COMMON_CODES: dict[int, str] = dict(
    list(({code: describe_code(code) for code in _ontology_codes()} | _GENERIC_CODES).items())[: len(_PALETTE)]
)
_COMMON_INDEX = {code: i for i, code in enumerate(COMMON_CODES)}
assert len(_COMMON_INDEX) <= len(_PALETTE)


def legend_for_codes(codes: Sequence[int]) -> list[tuple[tuple[float, float, float, float], str]]:
    """Legend entries ``(rgba, '000,100,000,000,000,0  index distal')`` for the given codes, in order."""
    return [(touch_code_color(int(c)), f"{to_text(int(c))}  {describe_code(int(c))}") for c in codes]


# ----------------------------------------------------------------------------------------------
# contact sheet


@lru_cache(maxsize=16)
def _font(size: int, mono: bool = False) -> ImageFont.FreeTypeFont | ImageFont.ImageFont:
    """DejaVu (Sans or Sans Mono) from matplotlib's font folder, else PIL's default font."""
    name = "DejaVuSansMono.ttf" if mono else "DejaVuSans.ttf"
    try:
        import matplotlib

        return ImageFont.truetype(str(Path(matplotlib.get_data_path()) / "fonts" / "ttf" / name), size)
    except (ImportError, OSError):
        return ImageFont.load_default(size=size)


def _wrap(draw: ImageDraw.ImageDraw, text: str, font, width: float) -> list[str]:
    """Greedy word wrap of ``text`` (explicit newlines kept) to ``width`` pixels."""
    lines: list[str] = []
    for para in text.split("\n"):
        cur = ""
        for word in para.split(" "):
            trial = word if not cur else f"{cur} {word}"
            if draw.textlength(trial, font=font) <= width or not cur:
                cur = trial
            else:
                lines.append(cur)
                cur = word
        lines.append(_fit(draw, cur, font, width))
    return lines


def _fit(draw: ImageDraw.ImageDraw, text: str, font, width: float) -> str:
    """``text`` cut with an ellipsis to fit ``width`` pixels."""
    if draw.textlength(text, font=font) <= width:
        return text
    while text and draw.textlength(text + "…", font=font) > width:
        text = text[:-1]
    return text + "…"


def _rgb8(rgba: Sequence[float]) -> tuple[int, int, int]:
    return tuple(int(round(255 * min(max(float(c), 0.0), 1.0))) for c in list(rgba)[:3])  # type: ignore[return-value]


def contact_sheet(
    images: Sequence[np.ndarray],
    labels: Sequence[str],
    ncols: int,
    legend: Sequence[tuple[Sequence[float], str]] | None = None,
    *,
    font_size: int = 13,
) -> Image.Image:
    """Lay images out in a labelled grid, with an optional colour legend strip below.

    The sheet is exactly ``ncols * tile_width`` wide (tiles are the largest image size; smaller images
    are centred). Each tile has its label, word-wrapped, in a band under it; the legend lists a colour
    swatch and text per entry, in as many columns as fit.

    Args:
        images: ``(H, W, 3)`` (or ``(H, W, 4)``) uint8 images.
        labels: one label per image.
        ncols: tiles per row.
        legend: ``(rgba 0..1, text)`` entries, or None for no legend.
        font_size: label font size in pixels (the legend uses the same size, monospaced).

    Returns:
        An RGB PIL image.
    """
    if ncols < 1:
        raise ValueError("ncols must be >= 1")
    if len(labels) != len(images):
        raise ValueError(f"{len(labels)} labels for {len(images)} images")
    tiles = [Image.fromarray(np.asarray(im, dtype=np.uint8)).convert("RGB") for im in images]
    tw = max((t.width for t in tiles), default=256)
    th = max((t.height for t in tiles), default=0)
    width = ncols * tw
    nrows = math.ceil(len(tiles) / ncols)
    font, mono = _font(font_size), _font(font_size, mono=True)
    scratch = ImageDraw.Draw(Image.new("RGB", (1, 1)))
    line_h = int(round(font_size * 1.35))
    pad = max(3, font_size // 3)
    wrapped = [_wrap(scratch, lab, font, tw - 2 * pad) for lab in labels]
    band = (max((len(w) for w in wrapped), default=0) * line_h + 2 * pad) if any(labels) else 0
    cell_h = th + band

    entries = list(legend or [])
    sw = line_h - 4
    leg_cols = leg_rows = leg_h = 0
    entry_w = 0
    if entries:
        text_w = max(scratch.textlength(t, font=mono) for _, t in entries)
        entry_w = int(sw + 8 + text_w + 3 * pad)
        leg_cols = max(1, min(len(entries), (width - 2 * pad) // max(entry_w, 1)))
        leg_rows = math.ceil(len(entries) / leg_cols)
        leg_h = leg_rows * (line_h + 2) + 2 * pad + 1

    sheet = Image.new("RGB", (width, nrows * cell_h + leg_h), (255, 255, 255))
    draw = ImageDraw.Draw(sheet)
    for i, (tile, lines) in enumerate(zip(tiles, wrapped)):
        x0, y0 = (i % ncols) * tw, (i // ncols) * cell_h
        sheet.paste(tile, (x0 + (tw - tile.width) // 2, y0 + (th - tile.height) // 2))
        for j, line in enumerate(lines):
            lw = draw.textlength(line, font=font)
            draw.text((x0 + (tw - lw) / 2, y0 + th + pad + j * line_h), line, fill=(20, 20, 20), font=font)
    grid = (222, 222, 222)
    for c in range(1, ncols):
        draw.line([(c * tw, 0), (c * tw, nrows * cell_h - 1)], fill=grid)
    for r in range(1, nrows + 1 if entries else nrows):
        draw.line([(0, r * cell_h), (width - 1, r * cell_h)], fill=grid)
    if entries:
        col_w = (width - 2 * pad) // leg_cols
        for i, (rgba, text) in enumerate(entries):
            r, c = i % leg_rows, i // leg_rows  # fill column by column
            x = pad + c * col_w
            y = nrows * cell_h + 1 + pad + r * (line_h + 2)
            draw.rectangle([x, y + 2, x + sw, y + 2 + sw], fill=_rgb8(rgba), outline=(60, 60, 60))
            draw.text((x + sw + 8, y + 1), _fit(draw, text, mono, col_w - sw - 8 - pad), fill=(20, 20, 20), font=mono)
    return sheet
