"""Generators of the hand-tool categories (hammer ... key).

Frames (origin at the bounding-box centre, set by ``generate``):

* long handled tools (hammer, axe, mallet, wrench, screwdriver, saw, paint roller, utility knife, key):
  handle / long axis along z, working end toward +z; the working direction (striking face, axe edge,
  saw teeth, key bitting, wrench jaw opening) toward +x; flat tools thin along y. The utility knife's
  slider is on its top edge (+x), the blade's edge faces -x.
* pivot levers (pliers, scissors): long axis z, jaws / blades toward +z, handles toward -z, the two
  levers spread along x (handle_a / thumb ring on -x), thin along y.
* pistols (drill, glue gun): barrel along x, chuck / nozzle toward +x, grip down (-z), trigger in front
  (+x) of the grip right under the body.
* tape measure: case upright, its round faces normal to y, tape exit at the front bottom (+x, -z), lock
  button on the top front, belt clip on the -y face.

Long (about 860 lines) because it holds the 16 hand-tool generators of one family, each a short self-
contained recipe; a module per generator would be 16 files of ~50 lines sharing the same helpers.
"""

from __future__ import annotations

import numpy as np

from ccfg.kg.catalog.shapes import blocks as b
from ccfg.kg.catalog.shapes import exact as ex
from ccfg.kg.catalog.shapes.registry import Generated, Params, finish, generator


def _lathe_x(profile: np.ndarray, origin=(0, 0, 0), seg: int = b.SEG, axis="x") -> b.Solid:
    """Solid of revolution of an (r, t) profile built along +z, then laid along ``axis`` from ``origin``."""
    return b.frame_to(b.solid_of_revolution(profile, seg), origin, axis, "z" if axis != "z" else "x")


def _teeth(p0: np.ndarray, p1: np.ndarray, pitch: float, depth: float, outward: np.ndarray) -> np.ndarray:
    """Zig-zag points from p0 to p1 (2-D), teeth sticking out along ``outward`` by ``depth``."""
    L = float(ex.norm(p1 - p0))
    n = max(2, int(L / pitch))
    t = np.linspace(0, 1, 2 * n + 1)
    pts = p0[None] + (p1 - p0)[None] * t[:, None]
    off = np.where(np.arange(len(t)) % 2 == 1, depth, 0.0)
    return pts + off[:, None] * outward[None]


# ------------------------------------------------------------------------------------------ hammer


@generator("hammer")
def hammer(rng: np.random.Generator) -> Generated:
    """Claw hammer or double-faced club hammer.

    Frame: handle along z (grip end at -z), head across the top along x, striking face toward +x,
    claw (if any) toward -x curving down; origin at the bounding-box centre.
    """
    p = Params(rng)
    style = p.choice("style", ["claw", "double_face"], [0.65, 0.35])
    claw = style == "claw"
    size = p.uniform("length", 0.28, 0.37) if claw else p.uniform("length", 0.26, 0.33)
    r = p.uniform("handle_radius", 0.0105, 0.0135) * (1.0 if claw else 1.12)
    oval = p.uniform("handle_oval", 1.15, 1.38)
    swell = p.uniform("grip_swell", 0.0, 0.22)
    swell_at = p.uniform("grip_swell_at", 0.15, 0.4)
    taper = p.uniform("handle_taper", 0.66, 0.86)
    head_len = p.uniform("head_length", 0.095, 0.135)
    face_r = p.uniform("face_radius", 0.0115, 0.0155) * (1.0 if claw else 1.5)
    asm = b.Assembly("hammer")
    head_z = size - face_r
    shape = b.GripShape(swell=swell, swell_at=swell_at, taper=taper, knob=0.05, oval=oval, x_hint="x",
                        round_ends=(True, False))
    asm.add("handle", b.handle((0, 0, 0.0), (0, 0, head_z + face_r * 0.4), r, shape))
    if claw:
        claw_curve = p.uniform("claw_curve", 0.3, 1.0)
        front = 0.42 * head_len
        prof = np.array([[face_r * 0.72, 0.0], [face_r * 0.72, front * 0.45], [face_r, front - 0.01],
                         [face_r, front - 0.002], [face_r * 0.9, front]])
        asm.add("head", _lathe_x(prof, (0.0, 0, head_z), seg=28))
        asm.add("head", b.rounded_box((0.03, face_r * 1.7, face_r * 2.8), 0.004, (-0.002, 0, head_z - face_r * 0.35)))
        back = head_len - front
        drop = claw_curve * 0.035
        for side in (-1, 1):
            y = side * face_r * 0.38
            path = b.bezier([(-0.005, y, head_z), (-0.45 * back, y * 1.1, head_z + 0.004),
                             (-0.8 * back, y * 1.25, head_z - drop * 0.45), (-back, y * 1.3, head_z - drop)], 12)
            sc = np.linspace(1.0, 0.32, len(path))
            asm.add(
                "head",
                b.sweep(
                    path,
                    b.ellipse(face_r * 0.85, face_r * 0.42, 14),
                    scale=np.column_stack([sc, 0.6 + 0.4 * sc]),
                    up="z",
                ),
            )
        p.set("claw_drop", drop)
    else:
        octagonal = p.bool("octagonal_head", 0.5)
        half = head_len / 2
        prof = np.array(
            [[face_r * 0.88, -half], [face_r, -half + 0.006], [face_r, half - 0.006], [face_r * 0.88, half]]
        )
        seg = 8 if octagonal else 28
        head = b.frame_to(b.lathe(np.vstack([[0, -half], prof, [0, half]]), seg), (0, 0, head_z), "x", "z")
        asm.add("head", head)
    return finish(asm, p)


# --------------------------------------------------------------------------------------------- axe


@generator("axe")
def axe(rng: np.random.Generator) -> Generated:
    """Felling, bearded or double-bit axe.

    Frame: handle along z (knob at -z), head on top, cutting edge toward +x (and -x for a double bit);
    the blade is thin along y; origin at the bounding-box centre.
    """
    p = Params(rng)
    style = p.choice("style", ["felling", "bearded", "double_bit"], [0.45, 0.3, 0.25])
    L = p.uniform("length", 0.38, 0.57)
    r = p.uniform("handle_radius", 0.013, 0.017)
    oval = p.uniform("handle_oval", 1.3, 1.7)
    curve = p.uniform("handle_curve", -0.015, 0.02)
    blade = p.uniform("blade_length", 0.085, 0.13)
    bit_h = p.uniform("bit_height", 0.075, 0.13)
    eye_h = p.uniform("eye_height", 0.05, 0.07)
    cheek = p.uniform("cheek_thickness", 0.018, 0.026)
    hz = L - eye_h / 2
    asm = b.Assembly("axe")
    path = b.bezier([(0, 0, 0), (curve, 0, 0.3 * L), (-curve * 0.8, 0, 0.7 * L), (0, 0, hz + eye_h * 0.35)], 18)
    asm.add("handle", b.grip(path, r, b.GripShape(taper=0.85, knob=0.28, swell=0.06, swell_at=0.2, oval=oval,
                                                  x_hint="x", round_ends=(True, False))))
    asm.add("head", b.rounded_box((0.042, cheek, eye_h), 0.006, (-0.004, 0, hz)))

    def bit(sign: float, length: float, height: float, beard: float) -> b.Solid:
        base = b.box((0.01, cheek * 0.85, eye_h * 0.92), (sign * 0.017, 0, hz))
        edge_pts = [
            (sign * length + sign * 0.008 * ex.cos(a), -0.0, hz + (height / 2) * ex.sin(a))
            for a in np.linspace(-1.2, 1.2, 9)
        ]
        edges = [b.box((0.0016, 0.0016, 0.0016), e) for e in edge_pts]
        upper = b.hull([base, *edges])
        if beard <= 0:
            return upper
        lower = b.hull(
            [
                b.box((0.01, cheek * 0.8, eye_h * 0.4), (sign * 0.017, 0, hz - eye_h * 0.25)),
                b.box((0.0016, 0.0016, beard), (sign * (length - 0.004), 0, hz - height / 2 - beard / 2 + 0.01)),
            ]
        )
        s = b.union(upper, lower)
        scoop = b.cylinder(
            beard * 1.1, cheek * 3, axis="y", center=(sign * 0.025, 0, hz - eye_h / 2 - beard * 1.05), seg=28
        )
        return b.difference(s, scoop)

    if style == "bearded":
        beard = p.uniform("beard", 0.02, 0.04)
        asm.add("head", bit(1, blade, bit_h * 0.8, beard))
    elif style == "double_bit":
        asm.add("head", bit(1, blade, bit_h, 0.0), bit(-1, blade, bit_h, 0.0))
    else:
        poll = b.rounded_box((0.03, cheek * 1.05, eye_h * 0.9), 0.004, (-0.032, 0, hz))
        asm.add("head", bit(1, blade, bit_h, 0.0), poll)
    return finish(asm, p)


# ------------------------------------------------------------------------------------------ mallet


@generator("mallet")
def mallet(rng: np.random.Generator) -> Generated:
    """Rubber mallet (round head) or carpenter's mallet (tapered wooden block).

    Frame: handle along z (grip end at -z), head across the top along x (faces toward +x and -x);
    origin at the bounding-box centre.
    """
    p = Params(rng)
    style = p.choice("style", ["rubber", "wooden"])
    L = p.uniform("length", 0.27, 0.345)
    r = p.uniform("handle_radius", 0.012, 0.0165)
    oval = p.uniform("handle_oval", 1.0, 1.35)
    swell = p.uniform("grip_swell", 0.0, 0.18)
    head_len = p.uniform("head_length", 0.10, 0.15)
    head_r = p.uniform("head_radius", 0.024, 0.036)
    asm = b.Assembly("mallet")
    hz = L - head_r
    asm.add("handle", b.handle((0, 0, 0), (0, 0, hz), r, b.GripShape(swell=swell, swell_at=0.3, taper=0.85, knob=0.05,
                                                                     oval=oval, round_ends=(True, False))))
    if style == "rubber":
        half = head_len / 2
        ch = p.uniform("face_chamfer", 0.003, 0.009)
        prof = np.array(
            [
                [0, -half],
                [head_r - ch, -half],
                [head_r, -half + ch],
                [head_r, half - ch],
                [head_r - ch, half],
                [0, half],
            ]
        )
        asm.add("head", b.frame_to(b.lathe(prof, 32), (0, 0, hz), "x", "z"))
    else:
        flare = p.uniform("face_flare", 1.0, 1.2)
        h = head_r * 2
        w = head_r * 1.6
        core = b.rounded_box((head_len * 0.3, w, h), 0.004, (0, 0, hz))
        faces = [
            b.rounded_box((0.004, w * flare, h * flare), 0.002, (s * (head_len / 2 - 0.002), 0, hz)) for s in (-1, 1)
        ]
        asm.add("head", b.hull([core, *faces]))
    return finish(asm, p)


# ------------------------------------------------------------------------------------------ wrench


@generator("wrench")
def wrench(rng: np.random.Generator) -> Generated:
    """Open-end or adjustable spanner.

    Frame: a flat tool in the x-z plane (thin along y), handle along z, head at +z, the jaw opening
    toward +z tilted about 15 deg toward +x; origin at the bounding-box centre.
    """
    p = Params(rng)
    style = p.choice("style", ["open_end", "adjustable"])
    L = p.uniform("length", 0.16, 0.285)
    w = p.uniform("handle_width", 0.014, 0.024) * (L / 0.22) ** 0.5
    t = p.uniform("handle_thickness", 0.005, 0.008)
    head_r = p.uniform("head_radius", 0.018, 0.026) * (L / 0.22) ** 0.6
    jaw = p.uniform("jaw_opening", 0.45, 0.7) * head_r
    angle = p.uniform("jaw_angle_deg", 10.0, 22.0)
    asm = b.Assembly("wrench")
    hz = L - head_r
    n = 12
    zs = np.linspace(0.0, hz - head_r * 0.5, n)
    path = np.column_stack([np.zeros(n), np.zeros(n), zs])
    widths = np.interp(zs, [0, hz * 0.15, hz], [1.0, 0.88, 1.05 if style == "open_end" else 1.15])
    sec = b.rounded_rect(w, t, t * 0.45)
    asm.add("handle", b.sweep(path, sec, scale=np.column_stack([widths, np.ones(n)]), up="x"))
    asm.add("handle", b.cylinder(w / 2, t, axis="y", center=(0, 0, 0), seg=24))
    head_t = t * (1.3 if style == "open_end" else 1.8)
    if style == "open_end":
        outline = b.circle(head_r, 40)
    else:
        outline = np.vstack([b.circle(head_r, 40)])
    import manifold3d as mf

    cs = mf.CrossSection([outline]).translate((0.0, hz))
    slot = mf.CrossSection([np.array([[-jaw / 2, 0], [jaw / 2, 0], [jaw / 2, head_r * 2], [-jaw / 2, head_r * 2]])])
    slot = slot + mf.CrossSection([b.circle(jaw / 2, 24)])
    slot = slot.rotate(-angle).translate((0.0, hz + head_r * 0.12))
    neck = mf.CrossSection([np.array([[-w * 0.55, hz - head_r * 1.1], [w * 0.55, hz - head_r * 1.1],
                                      [head_r * 0.8, hz], [-head_r * 0.8, hz]])])
    head_cs = (cs + neck) - slot
    asm.add("head", b.plate(b.round_outline(head_cs, 0.0015), head_t))
    if style == "adjustable":
        worm_r = p.uniform("worm_radius", 0.0045, 0.007)
        asm.add("head", b.cylinder(worm_r, head_r * 0.9, axis=ex.matmul(b.rotation_matrix("y", angle), [1.0, 0, 0]),
                                   center=(0.0, head_t * 0.1, hz - head_r * 0.35), seg=14))
        asm.cut(b.cylinder(w * 0.22, t * 4, axis="y", center=(0, 0, w * 0.9), seg=20), "handle")
    else:
        p.set("worm_radius", 0.0)
        asm.cut(b.cylinder(w * 0.22, t * 4, axis="y", center=(0, 0, 0), seg=20), "handle")
    return finish(asm, p)


# ------------------------------------------------------------------------------------- screwdriver


@generator("screwdriver")
def screwdriver(rng: np.random.Generator) -> Generated:
    """Flat or Phillips screwdriver with a round, ribbed or fluted grip.

    Frame: handle along z (butt at -z), shaft and tip toward +z; a flat tip's blade lies in the x-z
    plane; origin at the bounding-box centre.
    """
    p = Params(rng)
    tip = p.choice("tip", ["flat", "phillips"])
    lobes = int(p.choice("grip_lobes", ["0", "3", "4", "6"]))
    hl = p.uniform("handle_length", 0.085, 0.12)
    hr = p.uniform("handle_radius", 0.0125, 0.0175)
    sl = p.uniform("shaft_length", 0.07, 0.14)
    sr = p.uniform("shaft_radius", 0.0025, 0.0042)
    bulge = p.uniform("grip_bulge", 0.0, 0.18)
    asm = b.Assembly("screwdriver")
    sec = b.circle(1.0, 32) if lobes == 0 else b.lobed(1.0, lobes, 0.08 if lobes > 3 else 0.12, 36)
    zs = np.linspace(0, hl, 16)
    path = np.column_stack([np.zeros(16), np.zeros(16), zs])
    asm.add("handle", b.grip(path, hr, b.GripShape(swell=bulge, swell_at=0.35, taper=0.72, section=sec, x_hint="x",
                                                   round_ends=(True, False))))
    asm.add("handle", b.cylinder(hr * 0.55, hl * 0.12, center=(0, 0, hl + hl * 0.04), r_top=hr * 0.4, seg=24))
    top = hl + sl
    asm.add("shaft", b.cylinder(sr, sl, center=(0, 0, hl + sl / 2 - 0.004), seg=16))
    if tip == "flat":
        asm.add("shaft", b.hull(b.cylinder(sr, 0.002, center=(0, 0, top - 0.016), seg=16),
                                b.box((sr * 2.6, sr * 0.45, 0.001), (0, 0, top))))
    else:
        tip_s = b.cylinder(sr, 0.012, center=(0, 0, top - 0.006), r_top=sr * 0.2, seg=16)
        for ang in (0, 90):
            tip_s = b.difference(tip_s, b.rotate(b.box((sr * 0.5, sr * 3, 0.01), (0, 0, top - 0.001)), "z", ang + 45))
        asm.add("shaft", tip_s)
    return finish(asm, p)


# --------------------------------------------------------------------------------------------- saw


@generator("saw")
def saw(rng: np.random.Generator) -> Generated:
    """Jab (keyhole) saw, pruning saw or panel handsaw with a closed handle.

    Frame: handle at -z, blade along +z, teeth on the +x edge, blade thin along y; origin at the
    bounding-box centre.
    """
    p = Params(rng)
    style = p.choice("style", ["jab", "pruning", "handsaw"], [0.3, 0.3, 0.4])
    pitch = p.uniform("tooth_pitch", 0.003, 0.0055)
    depth = p.uniform("tooth_depth", 0.0018, 0.003)
    bt = 0.0012
    asm = b.Assembly("saw")
    if style == "handsaw":
        L = p.uniform("length", 0.40, 0.53)
        heel = p.uniform("blade_heel_width", 0.09, 0.12)
        toe = p.uniform("blade_toe_width", 0.045, 0.07)
        hh = p.uniform("handle_height", 0.11, 0.13)
        hw = heel * 1.02
        p.set("handle_radius", 0.0)
        blade_len = L - hh * 0.8
        z0 = hh * 0.8
        edge = _teeth(np.array([heel / 2, z0]), np.array([toe / 2, z0 + blade_len]), pitch, depth, np.array([1.0, 0]))
        outline = np.vstack(
            [[[-heel / 2, z0 - 0.02], [heel / 2, z0 - 0.02]], edge, [[-heel / 2 + (heel - toe), z0 + blade_len]]]
        )
        asm.add("blade", b.plate(outline, bt))
        # closed handle: a thick plate with a hand hole, grip inclined
        ho = np.array([[-hw / 2, 0.0], [hw / 2 - 0.01, 0.0], [hw / 2 + 0.005, hh * 0.35], [hw / 2, hh],
                       [-hw / 2 + 0.015, hh + 0.005], [-hw / 2 - 0.012, hh * 0.55]])
        hole = np.array(
            [[-hw / 2 + 0.028, 0.022], [hw / 2 - 0.03, 0.022], [hw / 2 - 0.02, hh - 0.028], [-hw / 2 + 0.03, hh - 0.03]]
        )
        cs = b.round_outline(ho, 0.012) - b.round_outline(hole, 0.009)
        asm.add("handle", b.plate(cs, 0.022))
    else:
        L = p.uniform("length", 0.31, 0.45)
        hl = p.uniform("handle_length", 0.11, 0.15)
        r = p.uniform("handle_radius", 0.0135, 0.017)
        heel = p.uniform("blade_heel_width", 0.022, 0.035) * (1.4 if style == "pruning" else 1.0)
        toe = p.uniform("blade_toe_width", 0.003, 0.008) * (3.0 if style == "pruning" else 1.0)
        p.set("handle_height", 0.0)
        path = b.bezier(
            [(0, 0, 0), (0.004, 0, hl * 0.4), (-0.006 if style == "pruning" else 0.0, 0, hl * 0.8), (0, 0, hl)], 14
        )
        asm.add("handle", b.grip(path, r, b.GripShape(swell=0.12, swell_at=0.45, taper=0.9,
                                                      knob=0.1 if style == "pruning" else 0.0, oval=1.35, x_hint="x",
                                                      round_ends=(True, False))))
        asm.add("handle", b.rounded_box((r * 2.4, r * 1.6, 0.016), 0.004, (0.0, 0, hl)))
        z0 = hl - 0.01
        bl = L - z0
        n = 10
        zz = np.linspace(z0, L, n)
        bend = 0.03 if style == "pruning" else 0.0
        t = (zz - z0) / bl
        spine = -heel / 2 + bend * t ** 2
        edge_x = spine + heel + (toe - heel) * ex.power(t, 1.2)
        edge_segs: list[np.ndarray] = []
        for k in range(n - 1):
            seg_pts = _teeth(
                np.array([edge_x[k], zz[k]]), np.array([edge_x[k + 1], zz[k + 1]]), pitch, depth, np.array([1.0, 0])
            )
            edge_segs.append(seg_pts[:-1])
        edge = np.vstack(edge_segs + [[[edge_x[-1], zz[-1]]]])
        outline = np.vstack([[[-heel / 2, z0]], edge, np.column_stack([spine, zz])[::-1][:-1]])
        asm.add("blade", b.plate(outline, bt * 1.3))
    return finish(asm, p)


# ------------------------------------------------------------------------------------------ pliers


def _pliers(p: Params, category: str, size: tuple[float, float], spread_range=(0.018, 0.03)) -> b.Assembly:
    """Shared body of both pliers: jaws at +z above a pivot at the origin, handles down to -z."""
    style = p.choice("style", ["combination", "needle_nose", "diagonal"])
    L = p.uniform("length", *size)
    jaw_frac = {"combination": (0.25, 0.32), "needle_nose": (0.36, 0.45), "diagonal": (0.2, 0.26)}[style]
    jl = p.uniform("jaw_fraction", *jaw_frac) * L
    pr = p.uniform("pivot_radius", 0.010, 0.014) * (L / 0.19) ** 0.5
    jt = p.uniform("jaw_thickness", 0.008, 0.011)
    tip_w = p.uniform("tip_width", 0.003, 0.006) * (2.2 if style == "combination" else 1.0)
    spread = p.uniform("handle_spread", *spread_range)
    hw = p.uniform("handle_width", 0.013, 0.019)
    bow = p.uniform("handle_bow", 0.0, 0.012)
    hl = L - jl - pr * 0.3
    asm = b.Assembly(category)
    pivot = b.cylinder(pr, jt, axis="y", seg=32)
    tip = b.box((tip_w, jt * 0.7, 0.002), (0, 0, jl - 0.001))
    if style == "diagonal":
        tip = b.box((pr * 1.5, jt * 0.8, 0.002), (0, 0, jl - 0.001))
    jaws = b.hull(pivot, tip)
    jaws = b.difference(jaws, b.box((0.0007, jt * 2, jl), (0, 0, jl * 0.72)))
    if style == "combination":
        jaws = b.difference(jaws, b.cylinder(pr * 0.28, jt * 2, axis="y", center=(0, 0, pr * 0.95), seg=16))
    asm.add("jaws", jaws, b.cylinder(pr * 0.45, jt * 1.25, axis="y", seg=20))
    for name, sgn in (("handle_a", -1.0), ("handle_b", 1.0)):
        path = b.bezier([(sgn * 0.003, 0, -pr * 0.2), (sgn * (spread * 0.45 + bow), 0, -hl * 0.3),
                         (sgn * (spread + bow), 0, -hl * 0.7), (sgn * spread * 0.9, 0, -hl)], 18)
        t = np.linspace(0, 1, len(path))
        sc = np.column_stack([0.55 + 0.45 * np.clip(t * 3, 0, 1), 0.75 + 0.25 * np.clip(t * 3, 0, 1)])
        sec = b.rounded_rect(hw, jt * 1.15, jt * 0.5, 3)
        asm.add(name, b.sweep(path, sec, scale=sc, up="x"))
    p.set("handle_length", hl)
    p.set("jaw_length", jl)
    return asm


@generator("regular_pliers")
def regular_pliers(rng: np.random.Generator) -> Generated:
    """Combination, needle-nose or diagonal-cutting pliers, handles slightly apart.

    Frame: pivot axis along y, jaws toward +z, handles toward -z, handle_a on -x, handle_b on +x;
    thin along y; origin at the bounding-box centre.
    """
    p = Params(rng)
    asm = _pliers(p, "regular_pliers", (0.16, 0.24))
    return finish(asm, p)


@generator("self_opening_pliers")
def self_opening_pliers(rng: np.random.Generator) -> Generated:
    """Small spring-loaded pliers/cutters: a leaf or coil spring pushes the handles apart.

    Frame: as regular pliers (jaws +z, handle_a -x, handle_b +x, thin along y); the spring sits between
    the handles just below the pivot; origin at the bounding-box centre.
    """
    p = Params(rng)
    asm = _pliers(p, "self_opening_pliers", (0.125, 0.19), (0.028, 0.04))
    spring = p.choice("spring", ["leaf", "coil"])
    hl = float(p.values["handle_length"])
    spread = float(p.values["handle_spread"])
    z = -hl * p.uniform("spring_position", 0.42, 0.55)
    # x of the handle centre-line at that height (the handle path's bezier, sampled)
    tt = np.linspace(0, 1, 200)
    bow = float(p.values["handle_bow"])
    ctrl = np.array([(0.003, -0.0), (spread * 0.45 + bow, -hl * 0.3), (spread + bow, -hl * 0.7), (spread * 0.9, -hl)])
    curve = np.array(
        [
            ex.power(1 - t, 3) * ctrl[0] + 3 * (1 - t) ** 2 * t * ctrl[1] + 3 * (1 - t) * t**2 * ctrl[2]
            + ex.power(t, 3) * ctrl[3]
            for t in tt
        ]
    )
    xh = float(np.interp(-z, -curve[:, 1], curve[:, 0])) - float(p.values["handle_width"]) * 0.3
    if spring == "leaf":
        w = p.uniform("spring_width", 0.006, 0.009)
        for sgn in (-1, 1):
            path = b.bezier([(sgn * xh, 0, z), (sgn * xh * 0.45, 0, z * 0.75), (sgn * 0.0015, 0, z * 0.45)], 10)
            asm.add("spring", b.sweep(path, b.rounded_rect(0.0016, w, 0.0006, 2), up="x"))
        asm.add("spring", b.rounded_box((0.006, w, 0.006), 0.0015, (0, 0, z * 0.45)))
    else:
        w = p.uniform("spring_width", 0.0045, 0.0065)
        turns = 4
        n = 64
        t = np.linspace(0, 1, n)
        ang = 2 * np.pi * turns * t
        xs = -xh + 2 * xh * t
        path = np.column_stack([xs, w * ex.cos(ang), z + w * ex.sin(ang)])
        asm.add("spring", b.tube(path, 0.0013, seg=8, up="y"))
    return finish(asm, p)


# ---------------------------------------------------------------------------------------- scissors


@generator("scissors")
def scissors(rng: np.random.Generator) -> Generated:
    """Scissors with equal round rings or a small thumb ring and a long finger ring, slightly open.

    Frame: pivot axis along y, blades toward +z, rings toward -z, thumb ring on -x, finger ring on +x;
    thin along y; origin at the bounding-box centre.
    """
    p = Params(rng)
    unequal = p.bool("unequal_rings", 0.5)
    L = p.uniform("length", 0.16, 0.24)
    bl = p.uniform("blade_fraction", 0.5, 0.62) * L
    bw = p.uniform("blade_width", 0.012, 0.018)
    opening = p.uniform("opening_deg", 3.0, 12.0)
    ring_r = p.uniform("thumb_ring_radius", 0.0095, 0.013)
    tube = p.uniform("ring_tube", 0.0028, 0.004)
    finger_len = p.uniform("finger_ring_elongation", 1.4, 2.0) if unequal else 1.0
    hl = L - bl
    asm = b.Assembly("scissors")
    bt = 0.0018
    for sgn, ring_name in ((-1.0, "thumb_ring"), (1.0, "finger_ring")):
        # blade of the lever whose ring is on side sgn: lies above the pivot, edge toward -sgn
        y = sgn * bt * 0.45
        outline = np.array([[-sgn * 0.001, -0.008], [sgn * bw * 0.55, -0.006], [sgn * bw * 0.6, bl * 0.3],
                            [sgn * bw * 0.25, bl * 0.85], [0.0, bl], [-sgn * 0.0015, bl * 0.6]])
        blade = b.plate(b.round_outline(outline, 0.0012), bt, center_y=y)
        rx = sgn * (ring_r * (1.0 if sgn < 0 else 1.05) + tube + 0.002)
        a = ring_r if sgn < 0 else ring_r * 1.05
        bz = a * (finger_len if sgn > 0 else 1.0)
        rz = -hl + bz + tube
        ring = b.ring((a, bz), tube, center=(rx, y * 2, rz), plane="xz", seg=(32, 12), thickness=tube * 2.2)
        shank = b.sweep(
            b.bezier([(0, y * 2, -0.004), (rx * 0.3, y * 2, rz * 0.45), (rx * 0.75, y * 2, rz + bz * 0.8)], 10),
            b.rounded_rect(0.0065, tube * 2, tube * 0.8, 2),
            up="x",
        )
        lever_blade = b.rotate(blade, "y", -sgn * opening / 2)
        asm.add("blades", lever_blade)
        asm.add(ring_name, b.rotate(b.union(ring, shank), "y", -sgn * opening / 2))
    asm.add("blades", b.cylinder(0.0032, bt * 3.2, axis="y", seg=16))
    return finish(asm, p)


# ------------------------------------------------------------------------------------------- pistols


def _pistol_grip(asm: b.Assembly, top_xz: tuple[float, float], length: float, depth: float, width: float,
                 rake_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """A raked pistol grip from ``top_xz`` (x, z) down; returns its bottom point and its down direction."""
    d = ex.matmul(b.rotation_matrix("y", -rake_deg), [0.0, 0, -1.0])
    p0 = np.array([top_xz[0], 0, top_xz[1]])
    p1 = p0 + d * length
    sec = b.superellipse(depth / 2, width / 2, 2.6, 28)
    path = np.linspace(p0, p1, 10)
    asm.add("handle", b.grip(path, 1.0, b.GripShape(swell=0.06, swell_at=0.55, section=sec, x_hint="x",
                                                    round_ends=(False, True))))
    return p1, d


@generator("drill")
def drill(rng: np.random.Generator) -> Generated:
    """Cordless (battery pack under the grip) or corded power drill.

    Frame: motor body along x, chuck toward +x, pistol grip down (-z) raked back, trigger in front of
    the grip's top under the body, battery (if any) under the grip; origin at the bounding-box centre.
    """
    p = Params(rng)
    battery = p.bool("has_battery", 0.55)
    body_len = p.uniform("body_length", 0.13, 0.17)
    body_r = p.uniform("body_radius", 0.027, 0.036)
    chuck_len = p.uniform("chuck_length", 0.04, 0.06)
    chuck_r = p.uniform("chuck_radius", 0.016, 0.022)
    grip_len = p.uniform("grip_length", 0.09, 0.12)
    rake = p.uniform("grip_rake_deg", 8.0, 22.0)
    grip_d = p.uniform("grip_depth", 0.038, 0.048)
    size = p.uniform("size", 0.2, 0.27)
    asm = b.Assembly("drill")
    x0, x1 = -body_len * 0.55, body_len * 0.45
    # motor body: a lathe along x, rounded at the back, slightly narrower at the front
    prof = np.array([[body_r * 0.55, 0], [body_r * 0.9, 0.006], [body_r, 0.02], [body_r, body_len * 0.6],
                     [body_r * 0.82, body_len - 0.01], [body_r * 0.7, body_len]])
    asm.add("body", _lathe_x(prof, (x0, 0, 0), seg=32))
    vents = b.rounded_box((0.03, body_r * 2.1, body_r * 0.9), 0.006, (x0 + 0.03, 0, body_r * 0.2))
    asm.add("body", vents)
    cprof = np.array(
        [
            [chuck_r * 0.75, 0],
            [chuck_r, chuck_len * 0.15],
            [chuck_r, chuck_len * 0.6],
            [chuck_r * 0.8, chuck_len * 0.85],
            [chuck_r * 0.45, chuck_len],
        ]
    )
    asm.add("chuck", _lathe_x(cprof, (x1 - 0.004, 0, 0), seg=24))
    bit = p.bool("has_bit", 0.5)
    if bit:
        asm.add("chuck", b.cylinder(0.003, 0.05, axis="x", center=(x1 + chuck_len + 0.01, 0, 0), seg=12))
    gx = x0 + body_len * 0.35
    bot, d = _pistol_grip(asm, (gx, -body_r * 0.5), grip_len + body_r * 0.5, grip_d, grip_d * 0.78, rake)
    # trigger: a chunky curved lever in front of the grip top, right under the body
    th = p.uniform("trigger_height", 0.036, 0.046)
    tz = -body_r * 0.75
    tx = gx + grip_d * 0.5 - 0.002
    trig = b.sweep(b.bezier([(tx - 0.006, 0, tz), (tx + 0.026, 0, tz - th * 0.3), (tx + 0.022, 0, tz - th * 0.8),
                             (tx + 0.008, 0, tz - th)], 12),
                   b.rounded_rect(0.022, 0.027, 0.007, 3), up="x")
    asm.add("trigger", trig)
    if battery:
        bw = p.uniform("battery_width", 0.065, 0.08)
        bh = p.uniform("battery_height", 0.035, 0.055)
        asm.add("battery", b.rounded_box((bw * 1.15, bw, bh), 0.008, (bot[0] + 0.012, 0, bot[2] - bh / 2 + 0.006)))
    else:
        p.set("battery_width", 0.0)
        p.set("battery_height", 0.0)
        asm.add("handle", b.rounded_box((grip_d * 1.25, grip_d * 0.9, 0.018), 0.006, (bot[0], 0, bot[2])))
        asm.add(
            "handle", b.capsule((bot[0] - 0.01, 0, bot[2] - 0.004), (bot[0] - 0.03, 0, bot[2] - 0.014), 0.006, 0.004)
        )
    return finish(asm, p, longest=size)


@generator("glue_gun")
def glue_gun(rng: np.random.Generator) -> Generated:
    """Hot-glue gun: a fat barrel with a metal nozzle, a glue stick at the back, a long trigger.

    Frame: barrel along x, nozzle toward +x (tipped down a little), grip down (-z), trigger in front of
    the grip under the barrel; origin at the bounding-box centre.
    """
    p = Params(rng)
    body_len = p.uniform("body_length", 0.11, 0.15)
    body_r = p.uniform("body_radius", 0.022, 0.03)
    nozzle_len = p.uniform("nozzle_length", 0.025, 0.04)
    nozzle_droop = p.uniform("nozzle_droop_deg", 0.0, 25.0)
    grip_len = p.uniform("grip_length", 0.075, 0.1)
    rake = p.uniform("grip_rake_deg", 5.0, 18.0)
    trig_len = p.uniform("trigger_length", 0.03, 0.045)
    size = p.uniform("size", 0.16, 0.24)
    stick = p.bool("glue_stick", 0.6)
    asm = b.Assembly("glue_gun")
    x0 = -body_len * 0.5
    prof = np.array(
        [
            [body_r * 0.6, 0],
            [body_r * 0.95, 0.01],
            [body_r, body_len * 0.35],
            [body_r * 0.9, body_len * 0.75],
            [body_r * 0.55, body_len],
        ]
    )
    asm.add("body", _lathe_x(prof, (x0, 0, 0), seg=32))
    if stick:
        asm.add("body", b.cylinder(0.0056, 0.05, axis="x", center=(x0 - 0.018, 0, 0), seg=16))
    nx = x0 + body_len - 0.006
    axis = ex.matmul(b.rotation_matrix("y", nozzle_droop), [1.0, 0, 0])
    nprof = np.array(
        [[body_r * 0.5, 0], [body_r * 0.45, nozzle_len * 0.3], [0.0045, nozzle_len * 0.85], [0.0025, nozzle_len]]
    )
    asm.add("nozzle", b.frame_to(b.solid_of_revolution(nprof, 20), (nx, 0, 0), axis, "z"))
    asm.add("nozzle", b.cylinder(body_r * 0.62, 0.008, axis="x", center=(nx, 0, 0), seg=24))
    gx = x0 + body_len * 0.3
    gd = body_r * 1.45
    _pistol_grip(asm, (gx, -body_r * 0.4), grip_len + body_r * 0.4, gd, gd * 0.75, rake)
    tx = gx + gd * 0.5 + 0.004
    z_top = -body_r * 0.6
    trig = b.sweep(
        b.bezier(
            [(tx - 0.01, 0, z_top), (tx + 0.014, 0, z_top - trig_len * 0.4), (tx + 0.008, 0, z_top - trig_len)], 10
        ),
        b.rounded_rect(0.016, 0.019, 0.006, 3),
        up="x",
    )
    asm.add("trigger", trig)
    return finish(asm, p, longest=size)


# ------------------------------------------------------------------------------------- paint roller


@generator("paint_roller")
def paint_roller(rng: np.random.Generator) -> Generated:
    """Paint roller: handle, a bent wire frame, and a roller sleeve on the frame's axle.

    Frame: handle along z (end at -z), the frame rising from the handle and turning sideways, the roller
    axis along y at the top, centred over the handle axis; origin at the bounding-box centre.
    """
    p = Params(rng)
    width = p.uniform("roller_width", 0.1, 0.23)
    rr = p.uniform("roller_radius", 0.018, 0.03)
    hl = p.uniform("handle_length", 0.11, 0.15)
    hr = p.uniform("handle_radius", 0.0125, 0.017)
    wire = p.uniform("wire_radius", 0.0028, 0.004)
    rise = p.uniform("frame_rise", 0.07, 0.12)
    offset = p.uniform("frame_offset", 0.012, 0.025)
    asm = b.Assembly("paint_roller")
    asm.add("handle", b.handle((0, 0, 0), (0, 0, hl), hr, b.GripShape(swell=0.12, swell_at=0.45, taper=0.8, knob=0.08,
                                                                      oval=1.0, round_ends=(True, False))))
    asm.add("handle", b.cylinder(hr * 0.55, 0.016, center=(0, 0, hl + 0.004), r_top=hr * 0.4, seg=20))
    zr = hl + rise + rr
    side = -(width / 2 + offset)
    path = np.vstack(
        [
            [[0, 0, hl - 0.01], [0, 0, hl + rise * 0.3]],
            b.bezier([(0, 0, hl + rise * 0.3), (0, 0, hl + rise * 0.8), (0, side, zr - rr - 0.01), (0, side, zr)], 12)[
                1:
            ],
            b.bezier(
                [(0, side, zr), (0, side, zr + 0.012), (0, side + offset * 0.6, zr), (0, -width / 2 + 0.01, zr)], 8
            )[1:],
            [[0, width / 2 - 0.01, zr]],
        ]
    )
    asm.add("frame", b.tube(b.resample(path, 40), wire, seg=10, up="x"))
    asm.add("frame", b.cylinder(rr * 0.5, 0.006, axis="y", center=(0, -width / 2 - 0.001, zr), seg=20))
    asm.add("roller", b.cylinder(rr, width, axis="y", center=(0, 0, zr), seg=36))
    return finish(asm, p)


# ------------------------------------------------------------------------------------- utility knife


@generator("utility_knife")
def utility_knife(rng: np.random.Generator) -> Generated:
    """Retractable (trapezoid blade, fat body) or snap-off (slim body, long segmented blade) cutter.

    Frame: body along z, blade out at +z, the slider on the top edge (+x) under the thumb, the blade's
    edge facing -x; thin along y; origin at the bounding-box centre.
    """
    p = Params(rng)
    style = p.choice("style", ["retractable", "snap_off"])
    L = p.uniform("body_length", 0.12, 0.16) if style == "retractable" else p.uniform("body_length", 0.125, 0.16)
    h = p.uniform("body_height", 0.026, 0.034) if style == "retractable" else p.uniform("body_height", 0.017, 0.022)
    t = (
        p.uniform("body_thickness", 0.016, 0.022)
        if style == "retractable"
        else p.uniform("body_thickness", 0.011, 0.014)
    )
    blade_out = p.uniform("blade_extension", 0.018, 0.03)
    slider_at = p.uniform("slider_position", 0.55, 0.72)
    hump = p.uniform("grip_hump", 0.0, 0.25)
    asm = b.Assembly("utility_knife")
    n = 16
    zs = np.linspace(0, L, n)
    s = zs / L
    height = h * (1 + hump * ex.sin(np.pi * s) ** 2) * np.interp(s, [0, 0.08, 0.85, 1.0], [0.8, 1.0, 1.0, 0.72])
    # keep the top edge (+x) straight-ish, the belly bulging down (-x)
    xc = h / 2 - height / 2
    path = np.column_stack([xc, np.zeros(n), zs])
    sec = b.rounded_rect(1.0, t / h, 0.3, 3)
    asm.add("body", b.sweep(path, sec * h, scale=np.column_stack([height / h, np.ones(n)]), up="x"))
    # blade: trapezoid (retractable) or long strip with a slanted tip (snap-off), edge on -x
    bt = 0.0008
    top_x = h * 0.22
    if style == "retractable":
        outline = np.array([[-h * 0.18, L - 0.012], [top_x, L - 0.012], [top_x, L + blade_out * 0.55],
                            [-h * 0.05, L + blade_out], [-h * 0.22, L + blade_out * 0.15]])
    else:
        outline = np.array([[-h * 0.3, L - 0.02], [top_x, L - 0.02], [top_x, L + blade_out],
                            [-h * 0.3, L + blade_out * 0.55]])
    asm.add("blade", b.plate(outline, bt * (1.6 if style == "retractable" else 1.0)))
    sz = L * slider_at
    sl = 0.02
    slider = b.rounded_box((0.008, t * 0.62, sl), 0.0025, (h / 2 + 0.002, 0, sz))
    ribs = [
        b.box((0.0022, t * 0.5, 0.0016), (h / 2 + 0.0062, 0, sz + dz)) for dz in np.linspace(-sl * 0.32, sl * 0.32, 4)
    ]
    asm.add("slider", slider, ribs)
    return finish(asm, p)


# --------------------------------------------------------------------------------------- tape measure


@generator("tape_measure")
def tape_measure(rng: np.random.Generator) -> Generated:
    """Tape measure: a rounded case, the tape's end and hook at the front bottom, a lock button on the
    top front and (in about half) a belt clip on the back face.

    Frame: the round faces of the case normal to y, tape exit toward +x at the bottom, lock on top
    (+z) near the front; clip on -y; origin at the bounding-box centre.
    """
    p = Params(rng)
    clip = p.bool("has_belt_clip", 0.5)
    R = p.uniform("case_radius", 0.027, 0.037)
    w = p.uniform("case_width", 0.032, 0.045)
    corner = p.uniform("front_corner", 0.6, 1.0)
    tape_w = p.uniform("tape_width", 0.013, 0.02)
    tape_out = p.uniform("tape_out", 0.006, 0.016)
    lock_len = p.uniform("lock_length", 0.018, 0.026)
    asm = b.Assembly("tape_measure")
    e = min(0.007, w * 0.2)
    disc = b.frame_to(
        b.lathe(
            np.array(
                [
                    [0, -w / 2],
                    [R - e, -w / 2],
                    [R, -w / 2 + e],
                    [R, w / 2 - e],
                    [R - e, w / 2],
                    [0, w / 2],
                ]
            ),
            40,
        ),
        (0, 0, 0),
        "y",
        "x",
    )
    cx = R * corner
    cornerbox = b.rounded_box((R * 0.9, w, R * 0.9), e, (cx - R * 0.45 + 0.001, 0, -R + R * 0.45))
    asm.add("case", b.hull(disc, cornerbox))
    # tape: a thin strip leaving the front bottom, with the bent hook
    tz = -R + 0.004
    front = cx + 0.001
    asm.add("tape", b.box((tape_out + 0.01, tape_w, 0.0012), (front + tape_out / 2 - 0.005, 0, tz)))
    asm.add("tape", b.box((0.0016, tape_w * 1.15, 0.011), (front + tape_out, 0, tz - 0.0035)))
    asm.add("tape", b.rounded_box((0.006, tape_w * 1.2, 0.007), 0.0015, (front - 0.001, 0, tz + 0.001)))
    # lock button on the top front
    ang = np.radians(p.uniform("lock_angle_deg", 25.0, 55.0))
    lx, lz = R * ex.sin(ang), R * ex.cos(ang)
    lock = b.rounded_box((lock_len, w * 0.42, 0.012), 0.003)
    lock = b.rotate(lock, "y", np.degrees(ang))
    asm.add("lock_button", b.move(lock, (lx, 0, lz)))
    if clip:
        cw = p.uniform("clip_width", 0.014, 0.02)
        asm.add("belt_clip", b.rounded_box((cw, 0.0022, R * 1.5), 0.001, (-R * 0.15, -w / 2 - 0.0035, -R * 0.1)))
        asm.add("belt_clip", b.rounded_box((cw, 0.007, 0.01), 0.002, (-R * 0.15, -w / 2 - 0.001, R * 0.55)))
    else:
        p.set("clip_width", 0.0)
    return finish(asm, p)


# --------------------------------------------------------------------------------------------- key


@generator("key")
def key(rng: np.random.Generator) -> Generated:
    """House key: a flat bow (round, square or winged, with a ring hole) and a bitted blade.

    Frame: flat in the x-z plane (thin along y), bow at -z, blade toward +z, bitting (cuts) on the +x
    edge; origin at the bounding-box centre.
    """
    p = Params(rng)
    bow_shape = p.choice("bow_shape", ["round", "square", "wing"])
    bow = p.uniform("bow_size", 0.02, 0.03)
    blade_len = p.uniform("blade_length", 0.026, 0.042)
    bw = p.uniform("blade_width", 0.006, 0.0085)
    t = p.uniform("thickness", 0.0018, 0.0026)
    cut_depth = p.uniform("cut_depth", 0.25, 0.45) * bw
    cuts = p.integer("cuts", 4, 6)
    asm = b.Assembly("key")
    import manifold3d as mf

    if bow_shape == "round":
        out = b.circle(bow / 2, 40)
    elif bow_shape == "square":
        out = b.rounded_rect(bow, bow * 0.9, bow * 0.2, 5)
    else:
        out = np.array(
            [
                [-bow * 0.6, bow * 0.1],
                [-bow * 0.35, -bow * 0.45],
                [bow * 0.35, -bow * 0.45],
                [bow * 0.6, bow * 0.1],
                [bow * 0.25, bow * 0.45],
                [-bow * 0.25, bow * 0.45],
            ]
        )
    bow_cs = b.round_outline(out, bow * 0.08) - mf.CrossSection([b.circle(bow * 0.14, 20)]).translate(
        (0.0, -bow * 0.22)
    )
    bow_cs = bow_cs + mf.CrossSection([b.rounded_rect(bw * 1.8, 0.006, 0.001, 2)]).translate((0.0, bow * 0.45))
    asm.add("bow", b.plate(bow_cs.translate((0.0, -bow / 2)), t * 1.15))
    z0 = -0.002
    z1 = z0 + blade_len
    spine = -bw / 2
    rng_cuts = p.rng.uniform(0.2, 1.0, cuts)
    p.set("cut_pattern", ",".join(f"{c:.2f}" for c in rng_cuts))
    edge = [(bw / 2, z0)]
    step = (blade_len * 0.82) / cuts
    for k, c in enumerate(rng_cuts):
        zc = z0 + step * (k + 0.5) + 0.002
        edge += [
            (bw / 2 - cut_depth * c, zc - step * 0.2),
            (bw / 2 - cut_depth * c, zc + step * 0.05),
            (bw / 2, zc + step * 0.45),
        ]
    edge += [(bw / 2, z1 - bw * 0.55), (0.0, z1)]
    outline = np.array([(spine, z0), *edge, (spine, z1 - bw * 0.2)])
    asm.add("blade", b.plate(outline, t))
    asm.cut(b.box((bw * 0.18, t * 0.5, blade_len * 0.85), (-bw * 0.05, t * 0.45, z0 + blade_len * 0.5)), "blade")
    return finish(asm, p)
