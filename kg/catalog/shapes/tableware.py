"""Generators of the tableware categories (mug, cup, wine glass, spoon, fork).

Frames (origin at the bounding-box centre, set by ``generate``):

* vessels (mug, cup, wine glass): standing upright along +z; the mug's handle on -x.
* utensils (spoon, fork): handle along z (end at -z), bowl / tines toward +z; the bowl's opening (the
  fork's concave side) toward +x, the utensil's width along y, its thickness along x.
"""

from __future__ import annotations

import manifold3d as mf
import numpy as np

from ccfg.kg.catalog.shapes import blocks as b
from ccfg.kg.catalog.shapes import exact as ex
from ccfg.kg.catalog.shapes.registry import Generated, Params, finish, generator


@generator("mug")
def mug(rng: np.random.Generator) -> Generated:
    """Mug: a hollow straight, tapered or bellied body and a side handle (round C, square D, or a tall ear),
    with a round, oval or flat handle section.

    Frame: upright (+z), handle on -x; origin at the bounding-box centre.
    """
    p = Params(rng)
    R = p.uniform("radius", 0.036, 0.048)
    H = p.uniform("height", 0.08, 0.115)
    taper = p.uniform("taper", 0.85, 1.08)
    belly = p.uniform("belly", -0.04, 0.08)
    wall = p.uniform("wall", 0.0035, 0.006)
    shape = p.choice("handle_shape", ["round", "square", "ear"])
    section = p.choice("handle_section", ["round", "oval", "flat"])
    reach = p.uniform("handle_reach", 0.022, 0.034)
    span = p.uniform("handle_span", 0.55, 0.8)
    asm = b.Assembly("mug")
    rb = R * taper
    outer = b.smooth_profile([(rb, 0.0), (0.5 * (R + rb) * (1 + belly), H * 0.5), (R, H)], 10)
    asm.add("body", b.vessel(outer, wall, seg=48, bottom=wall * 1.6))
    mid = H * 0.52
    zt, zb = mid + H * span / 2, mid - H * span / 2
    top = np.array([-b.profile_radius(outer, zt) + wall * 0.5, 0, zt])
    bot = np.array([-b.profile_radius(outer, zb) + wall * 0.5, 0, zb])
    th = p.uniform("handle_thickness", 0.008, 0.012)
    sec = {"round": b.ellipse(th / 2, th / 2, 14), "oval": b.ellipse(th * 0.8, th / 2, 16),
           "flat": b.rounded_rect(th * 1.9, th * 0.75, th * 0.3, 3)}[section]
    path = b.loop_handle(top, bot, reach, shape, 24)
    asm.add("handle", b.sweep(path, sec, up="y"))
    return finish(asm, p)


@generator("cup")
def cup(rng: np.random.Generator) -> Generated:
    """Handle-less cup: tumbler (tapered), paper cup (tapered with a rolled rim) or a round tea bowl; the
    rim is the top band (outside and inside) of the wall.

    Frame: upright (+z); origin at the bounding-box centre.
    """
    p = Params(rng)
    style = p.choice("style", ["tumbler", "paper", "bowl"])
    R = p.uniform("rim_radius", 0.032, 0.045)
    H = p.uniform("height", 0.07, 0.12) if style != "bowl" else p.uniform("height", 0.05, 0.07)
    base = p.uniform("base_ratio", 0.62, 0.85)
    wall = p.uniform("wall", 0.002, 0.0045) if style != "paper" else p.uniform("wall", 0.0012, 0.0018)
    band = p.uniform("rim_band", 0.006, 0.01)
    asm = b.Assembly("cup")
    if style == "bowl":
        outer = b.smooth_profile([(R * base * 0.7, 0.0), (R * 0.92, H * 0.45), (R, H)], 14)
    else:
        outer = b.smooth_profile([(R * base, 0.0), (R * (base + 1) / 2 * 1.01, H * 0.5), (R, H)], 12)
    shell = b.vessel(outer, wall, seg=48, bottom=wall * 2.2)
    if style == "paper":
        shell = b.union(shell, b.torus(R - wall * 0.2, 0.0018, center=(0, 0, H - 0.0012), seg=(48, 8)))
    if style == "bowl":
        shell = b.union(shell, b.solid_of_revolution(np.array([[R * 0.5, -0.006], [R * 0.52, 0.002]]), 40))
    rim, body = b.split(shell, "z", H - band)
    asm.add("body", body)
    asm.add("rim", rim)
    return finish(asm, p)


@generator("wine_glass")
def wine_glass(rng: np.random.Generator) -> Generated:
    """Stemmed glass: a bordeaux, flute or coupe bowl on a slim stem and a round foot.

    Frame: upright (+z), foot at the bottom; origin at the bounding-box centre.
    """
    p = Params(rng)
    style = p.choice("style", ["bordeaux", "flute", "coupe"], [0.5, 0.25, 0.25])
    R = {"bordeaux": (0.038, 0.048), "flute": (0.024, 0.03), "coupe": (0.045, 0.055)}[style]
    Rb = p.uniform("bowl_radius", *R)
    Hb = {"bordeaux": (0.085, 0.11), "flute": (0.1, 0.13), "coupe": (0.035, 0.05)}[style]
    hb = p.uniform("bowl_height", *Hb)
    stem_l = p.uniform("stem_length", 0.055, 0.085)
    stem_r = p.uniform("stem_radius", 0.0045, 0.006)
    foot_r = p.uniform("foot_radius", 0.03, 0.042)
    mouth = p.uniform("mouth_ratio", 0.7, 0.88) if style == "bordeaux" else p.uniform("mouth_ratio", 0.92, 1.0)
    asm = b.Assembly("wine_glass")
    foot_t = 0.004
    z0 = foot_t + stem_l
    wall = 0.0018
    if style == "coupe":
        ctrl = [(stem_r * 1.6, 0.0), (Rb * 0.75, hb * 0.35), (Rb, hb * mouth)]
    elif style == "flute":
        ctrl = [(stem_r * 1.4, 0.0), (Rb * 0.9, hb * 0.3), (Rb, hb * 0.7), (Rb * mouth, hb)]
    else:
        ctrl = [(stem_r * 1.5, 0.0), (Rb * 0.85, hb * 0.22), (Rb, hb * 0.5), (Rb * mouth, hb)]
    outer = b.smooth_profile(ctrl, 16) + np.array([0, z0])
    asm.add("bowl", b.vessel(outer, wall, seg=48, bottom=0.008))
    asm.add(
        "stem",
        b.solid_of_revolution(
            np.array(
                [
                    [stem_r * 1.6, foot_t - 0.001],
                    [stem_r, foot_t + 0.012],
                    [stem_r * 0.9, foot_t + stem_l * 0.5],
                    [stem_r, z0 - 0.006],
                    [stem_r * 1.4, z0 + 0.002],
                ]
            ),
            28,
        ),
    )
    asm.add("foot", b.solid_of_revolution(np.array([[foot_r, 0.0], [foot_r, 0.0015], [foot_r * 0.5, foot_t * 0.8],
                                                    [stem_r * 1.8, foot_t + 0.0025]]), 48))
    return finish(asm, p)


def _utensil_handle(p: Params, hl: float, neck_z: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Centre line (x(z) bends toward +x at the end), width and thickness profiles of a flat handle."""
    n = 24
    z = np.linspace(0.0, neck_z, n)
    curve = p.uniform("handle_curve", -0.008, 0.004)
    t = z / neck_z
    x = curve * ex.sin(np.pi * t) + 0.003 * ex.power(t, 3)
    return np.column_stack([x, np.zeros(n), z]), t, x


@generator("spoon")
def spoon(rng: np.random.Generator) -> Generated:
    """Table/soup spoon or teaspoon: an oval bowl on a flat handle widening toward its end.

    Frame: handle along z (end at -z), bowl at +z opening toward +x, width along y; origin at the
    bounding-box centre.
    """
    p = Params(rng)
    L = p.uniform("length", 0.145, 0.215)
    bowl_l = p.uniform("bowl_length_ratio", 0.3, 0.38) * L
    bowl_w = p.uniform("bowl_width_ratio", 0.55, 0.72) * bowl_l
    depth = p.uniform("bowl_depth", 0.006, 0.011)
    end_w = p.uniform("handle_end_width", 0.016, 0.026)
    neck_w = p.uniform("neck_width", 0.0055, 0.008)
    ht = p.uniform("handle_thickness", 0.0025, 0.0038)
    asm = b.Assembly("spoon")
    hl = L - bowl_l
    path, t, x = _utensil_handle(p, hl, hl + 0.004)
    w = np.interp(t, [0, 0.08, 0.35, 0.85, 1.0], [end_w * 0.7, end_w, end_w * 0.8, neck_w, neck_w * 1.1])
    sec = b.rounded_rect(1.0, 1.0, 0.35, 3)
    sc = np.column_stack([np.full(len(t), ht), w])
    asm.add("handle", b.sweep(path, sec, scale=sc, up="x"))
    # bowl: half of an ellipsoid shell, rim in the plane x = x_rim, concave toward +x
    cz = hl + bowl_l / 2 - 0.002
    xr = float(x[-1]) + ht * 0.3
    wall = 0.0016
    outer = b.ellipsoid((depth, bowl_w / 2, bowl_l / 2), (xr, 0, cz), 28)
    inner = b.ellipsoid((depth - wall, bowl_w / 2 - wall, bowl_l / 2 - wall), (xr, 0, cz), 28)
    keep = b.box((depth * 2, bowl_w * 2, bowl_l * 2), (xr - depth, 0, cz))
    shell = b.intersection(b.difference(outer, inner), keep)
    asm.add("bowl", shell)
    return finish(asm, p)


@generator("fork")
def fork(rng: np.random.Generator) -> Generated:
    """Table fork: three or four tines on a palm, a flat handle widening toward its end.

    Frame: handle along z (end at -z), tines toward +z, their concave side toward +x, width along y;
    origin at the bounding-box centre.
    """
    p = Params(rng)
    L = p.uniform("length", 0.16, 0.21)
    tines = p.integer("tines", 3, 4)
    head_l = p.uniform("head_length_ratio", 0.28, 0.36) * L
    head_w = p.uniform("head_width", 0.02, 0.028)
    tine_frac = p.uniform("tine_fraction", 0.5, 0.65)
    end_w = p.uniform("handle_end_width", 0.015, 0.024)
    ht = p.uniform("handle_thickness", 0.0025, 0.0038)
    lift = p.uniform("head_lift", 0.002, 0.007)
    asm = b.Assembly("fork")
    hl = L - head_l
    path, t, x = _utensil_handle(p, hl, hl + 0.004)
    w = np.interp(t, [0, 0.08, 0.35, 0.85, 1.0], [end_w * 0.7, end_w, end_w * 0.8, head_w * 0.3, head_w * 0.36])
    sec = b.rounded_rect(1.0, 1.0, 0.35, 3)
    asm.add("handle", b.sweep(path, sec, scale=np.column_stack([np.full(len(t), ht), w]), up="x"))
    # head: palm then tines, a plate in the y-z plane bent toward +x (concave side +x)
    x0 = float(x[-1])
    palm_l = head_l * (1 - tine_frac)
    tine_l = head_l * tine_frac
    gap = head_w * p.uniform("gap_ratio", 0.08, 0.12)
    tw = (head_w - gap * (tines - 1)) / tines
    poly = [(-head_w * 0.18, -0.004), (head_w * 0.18, -0.004)]
    poly += [(head_w / 2, palm_l)]
    for k in range(tines - 1, -1, -1):
        y_right = -head_w / 2 + (k + 1) * tw + k * gap
        y_left = y_right - tw
        poly += [
            (y_right, palm_l + tine_l - tw * 0.3),
            (y_right - tw * 0.5, palm_l + tine_l),
            (y_left, palm_l + tine_l - tw * 0.3),
        ]
        if k > 0:
            poly += [(y_left, palm_l + gap * 0.6), (y_left - gap / 2, palm_l), (y_left - gap, palm_l + gap * 0.6)]
    poly += [(-head_w / 2, palm_l)]
    cs = mf.CrossSection([np.array(poly)])
    head = b.plate(cs, ht * 0.85, plane="yz")
    head = head.refine_to_length(0.004)
    z_start = hl + 0.004

    def bend(v: np.ndarray) -> np.ndarray:
        out = np.array(v, dtype=float)
        s = np.clip(out[:, 2] / head_l, 0, 1)
        out[:, 0] += x0 + lift * s * s - 0.003 * ex.sin(np.pi * np.clip(out[:, 1] / head_w + 0.5, 0, 1)) * 0.4
        out[:, 2] += z_start
        return out

    head = head.warp_batch(bend)
    asm.add("tines", head)
    return finish(asm, p)
