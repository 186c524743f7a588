"""Generators of the kitchenware categories (pan ... pitcher).

Frames (origin at the bounding-box centre, set by ``generate``):

* vessels (pan, teapot, electric teapot, pitcher): standing upright along +z, the (main) handle on -x,
  the spout toward +x.
* long utensils (ladle, knife, spatula, peeler): handle along z, working end toward +z; the working
  direction toward +x: the knife's edge (blade flat in the x-z plane, thin along y), the ladle's bowl
  opening, the spatula's face (its flat head is thin along x, wide along y).
"""

from __future__ import annotations

import manifold3d as mf
import numpy as np

from ccfg.kg.catalog.shapes import blocks as b
from ccfg.kg.catalog.shapes import exact as ex
from ccfg.kg.catalog.shapes.registry import Generated, Params, finish, generator

# --------------------------------------------------------------------------------------------- pan


@generator("pan")
def pan(rng: np.random.Generator) -> Generated:
    """Frying pan (flared walls) or saucepan (straight deeper walls), a long handle, and in about a third
    of the pans a small helper handle opposite (labelled ``pan``: it is not where the hand wraps).

    Frame: upright (+z), handle along -x rising a little, helper handle on +x; origin at the bbox centre.
    """
    p = Params(rng)
    style = p.choice("style", ["skillet", "saucepan"], [0.6, 0.4])
    R = p.uniform("rim_radius", 0.1, 0.14) if style == "skillet" else p.uniform("rim_radius", 0.08, 0.1)
    depth = p.uniform("depth", 0.035, 0.055) if style == "skillet" else p.uniform("depth", 0.07, 0.1)
    flare = p.uniform("wall_flare", 0.75, 0.88) if style == "skillet" else p.uniform("wall_flare", 0.93, 1.0)
    wall = p.uniform("wall", 0.0028, 0.004)
    hl = p.uniform("handle_length", 0.16, 0.21)
    rise = p.uniform("handle_rise_deg", 5.0, 18.0)
    hr = p.uniform("handle_radius", 0.0095, 0.013)
    helper = p.bool("helper_handle", 0.35)
    rb = R * flare
    outer = np.array([[rb, 0.0], [rb + 0.004, 0.0015], [rb + (R - rb) * 0.25 + 0.006, depth * 0.2],
                      [rb + (R - rb) * 0.7, depth * 0.7], [R, depth]])
    asm = b.Assembly("pan")
    asm.add("pan", b.vessel(outer, wall, seg=56))
    zh = depth * 0.75
    x_wall = -b.profile_radius(outer, zh)
    d = np.array([-ex.cos(np.radians(rise)), 0, ex.sin(np.radians(rise))])
    start = np.array([x_wall + wall * 0.5, 0, zh])
    path = np.linspace(start, start + d * hl, 14)
    asm.add("handle", b.grip(path, hr, b.GripShape(taper=1.25, swell=0.08, swell_at=0.75, oval=0.72, x_hint="z",
                                                   round_ends=(False, True))))
    asm.add("handle", b.rounded_box((0.03, hr * 2.6, hr * 2.2), 0.004, (x_wall - 0.008, 0, zh)))
    if helper:
        hp = b.loop_handle((-b.profile_radius(outer, depth * 0.8) * -1, 0, depth * 0.8 + 0.008),
                           (-b.profile_radius(outer, depth * 0.35) * -1, 0, depth * 0.35), 0.03, "round", 16, (1, 0, 0))
        asm.add("pan", b.tube(hp, 0.006, seg=12, up="y"))
    asm.cut(b.vessel_cavity(outer, wall, seg=56), "pan")
    return finish(asm, p)


# ------------------------------------------------------------------------------------------- ladle


@generator("ladle")
def ladle(rng: np.random.Generator) -> Generated:
    """Soup ladle: a deep round bowl on a long flat handle with a hook or hang hole at the end.

    Frame: handle along z (end at -z), bowl at +z, its opening toward +x and tilted back toward the
    handle; the handle's flat faces toward +-x; origin at the bounding-box centre.
    """
    p = Params(rng)
    hl = p.uniform("handle_length", 0.2, 0.28)
    br = p.uniform("bowl_radius", 0.035, 0.05)
    bd = p.uniform("bowl_depth", 0.7, 1.0)
    tilt = p.uniform("bowl_tilt_deg", 15.0, 45.0)
    hw = p.uniform("handle_width", 0.012, 0.02)
    ht = p.uniform("handle_thickness", 0.003, 0.006)
    end = p.choice("handle_end", ["hole", "hook"])
    asm = b.Assembly("ladle")
    wall = 0.0022
    ang = np.linspace(0, np.pi / 2, 9)
    outer = np.column_stack([br * ex.sin(ang), br * bd * (1 - ex.cos(ang))])
    outer[0, 0] = br * 0.25
    bowl = b.vessel(outer, wall, seg=32)
    # bowl built upright (opening +z); turn it so the opening faces +x, tilted back toward -z, and hang it
    # so its rim point nearest the handle sits on the handle's top end
    rot = b.rotation_matrix("y", 90 - tilt)
    rim_local = np.array([br - wall * 0.6, 0, br * bd - wall * 0.3])
    bowl_at = np.array([0.0, 0, hl]) - ex.matmul(rot, rim_local)
    bowl = b.rotate(bowl, "y", 90 - tilt)
    asm.add("bowl", b.move(bowl, bowl_at))
    # the handle: a flat strip rising to the bowl's rim, leaning back a little (-x) at its middle
    lean = p.uniform("handle_lean", 0.0, 0.02)
    path = b.bezier([(0.0, 0, 0), (-lean, 0, hl * 0.4), (-lean * 0.5, 0, hl * 0.8), (0.0, 0, hl)], 20)
    # ... then follows the bowl's outside down from the rim (welded on, like a real ladle)
    zz = np.linspace(br * bd * 0.97, br * bd * 0.55, 5)
    rr = np.interp(zz, outer[:, 1], outer[:, 0]) + ht * 0.5 - wall * 0.5
    down = np.array([ex.matmul(rot, [r_, 0, z_]) + bowl_at for r_, z_ in zip(rr, zz)])
    path = np.vstack([path, down[1:]])
    t = np.linspace(0, 1, len(path))
    sc = np.column_stack([np.ones_like(t), np.interp(t, [0, 0.15, 0.8, 1.0], [1.3, 1.1, 0.75, 0.9])])
    sec = b.rounded_rect(ht, hw, ht * 0.45, 3)
    asm.add("handle", b.sweep(path, sec, scale=sc, up="x"))
    if end == "hole":
        asm.add("handle", b.cylinder(hw * 0.85, ht, axis="x", center=(0, 0, hw * 0.2), seg=24))
        asm.cut(b.cylinder(hw * 0.4, ht * 4, axis="x", center=(0, 0, hw * 0.2), seg=16), "handle")
    else:
        hook = b.arc_path(0.012, (180, 360), 10, center=(0.012, 0, 0.0), plane="xz")[::-1]
        asm.add(
            "handle", b.sweep(np.vstack([[[0, 0, 0.01]], hook]), b.rounded_rect(ht, hw * 1.2, ht * 0.45, 3), up="x")
        )
    return finish(asm, p)


# ------------------------------------------------------------------------------------------- knife


@generator("knife")
def knife(rng: np.random.Generator) -> Generated:
    """Chef's, santoku, utility or paring knife; about half with a bolster between blade and handle.

    Frame: handle along z (butt at -z), blade toward +z, edge toward +x, spine toward -x, the blade flat
    in the x-z plane (thin along y); origin at the bounding-box centre.
    """
    p = Params(rng)
    style = p.choice("style", ["chef", "santoku", "utility", "paring"], [0.35, 0.2, 0.25, 0.2])
    bolster = p.bool("has_bolster", 0.5)
    blade_len = {"chef": (0.15, 0.21), "santoku": (0.13, 0.17), "utility": (0.11, 0.15), "paring": (0.075, 0.1)}[style]
    bl = p.uniform("blade_length", *blade_len)
    bw = p.uniform("blade_width", *{"chef": (0.038, 0.05), "santoku": (0.038, 0.046), "utility": (0.02, 0.028),
                                    "paring": (0.016, 0.022)}[style])
    hl = p.uniform("handle_length", 0.1, 0.13) if style != "paring" else p.uniform("handle_length", 0.085, 0.105)
    hr = p.uniform("handle_radius", 0.009, 0.0115)
    belly = p.uniform("edge_belly", 0.0, 1.0)
    bt = p.uniform("blade_thickness", 0.0016, 0.0026)
    asm = b.Assembly("knife")
    z0 = hl + (0.012 if bolster else 0.0)
    spine = -hr * 0.8
    n = 24
    t = np.linspace(0, 1, n)
    z = z0 + bl * t
    if style == "santoku":
        spine_x = spine + np.where(t > 0.6, (bw * 0.55) * ((t - 0.6) / 0.4) ** 2, 0)
        edge_x = spine + bw - (bw - 0.0) * ex.power(np.clip((t - 0.85) / 0.15, 0, 1), 1.5) * 0.45 - belly * 0.002 * t
    else:
        spine_x = spine + (bw * 0.1 if style == "chef" else bw * 0.2) * ex.power(t, 4)
        curve_from = 0.45 + 0.25 * (1 - belly)
        edge_x = (
            spine + bw - (bw - bw * 0.08) * ex.power(np.clip((t - curve_from) / (1 - curve_from), 0, 1), 1.4 + belly)
        )
    edge_x[-1] = spine_x[-1] + 0.0008
    outline = np.vstack([[[spine, z0 - 0.01], [spine + bw * 0.96, z0 - 0.01]], np.column_stack([edge_x, z]),
                         np.column_stack([spine_x, z])[::-1]])
    asm.add("blade", b.bevel_plate(outline, bt, min(0.006, bw * 0.25)))
    # tang inside the handle keeps the blade attached
    asm.add("blade", b.box((bw * 0.3, bt, 0.03), (spine + bw * 0.35, 0, z0 - 0.012)))
    if bolster:
        asm.add(
            "bolster",
            b.rounded_box((bw * 0.55 + hr * 0.6, hr * 1.25, 0.014), 0.003, (spine + bw * 0.26, 0, hl + 0.005)),
        )
    else:
        p.set("bolster_length", 0.0)
    path = b.bezier(
        [(spine + hr * 0.9, 0, hl + 0.002), (spine + hr * 0.9, 0, hl * 0.5), (spine + hr * 1.1, 0, 0.0)], 14
    )[::-1]
    asm.add("handle", b.grip(path, hr, b.GripShape(swell=0.1, swell_at=0.55, taper=0.9, knob=0.1, oval=1.3,
                                                   x_hint="x", round_ends=(True, False))))
    return finish(asm, p)


# ----------------------------------------------------------------------------------------- spatula


@generator("spatula")
def spatula(rng: np.random.Generator) -> Generated:
    """Kitchen turner: a flat (solid or slotted) head on an angled neck, or a silicone scraper.

    Frame: handle along z (end at -z), head toward +z, the head's flat face toward +x (thin along x,
    wide along y), the neck bending the head toward +x; origin at the bounding-box centre.
    """
    p = Params(rng)
    style = p.choice("style", ["turner", "slotted", "scraper"], [0.4, 0.35, 0.25])
    hl = p.uniform("handle_length", 0.13, 0.18)
    hr = p.uniform("handle_radius", 0.009, 0.0125)
    head_l = p.uniform("head_length", 0.07, 0.11)
    head_w = p.uniform("head_width", 0.055, 0.09) if style != "scraper" else p.uniform("head_width", 0.045, 0.06)
    neck_l = p.uniform("neck_length", 0.02, 0.04)
    bend = p.uniform("neck_bend_deg", 8.0, 25.0) if style != "scraper" else p.uniform("neck_bend_deg", 0.0, 5.0)
    ht = 0.0025 if style != "scraper" else 0.006
    asm = b.Assembly("spatula")
    asm.add("handle", b.handle((0, 0, 0), (0, 0, hl), hr, b.GripShape(swell=0.1, swell_at=0.4, taper=0.75, knob=0.08,
                                                                      oval=0.8, x_hint="x", round_ends=(True, False))))
    # neck: a flat bar bending toward +x, then the head continues along the neck's end direction
    ang = np.radians(bend)
    nz = hl + neck_l
    neck = b.bezier([(0, 0, hl - 0.01), (0, 0, hl + neck_l * 0.5), (neck_l * 0.5 * ex.sin(ang), 0, nz)], 12)
    neck_w = p.uniform("neck_width", 0.014, 0.022)
    asm.add("blade", b.sweep(neck, b.rounded_rect(0.005, neck_w, 0.002, 2), up="x",
                             scale=np.column_stack([np.ones(len(neck)), np.linspace(0.8, 1.6, len(neck))])))
    if style == "scraper":
        out = b.rounded_rect(head_w, head_l, head_w * 0.22, 6)
        out = out + np.array([0, head_l / 2 - 0.004])
    else:
        taper = p.uniform("head_taper", 0.75, 1.0)
        out = np.array([[-head_w * taper / 2, 0], [head_w * taper / 2, 0], [head_w / 2, head_l], [-head_w / 2, head_l]])
        out = b.round_outline(out, 0.006)
    cs = b._cs(out)
    if style == "slotted":
        for k in range(4):
            ux = (k - 1.5) * head_w * 0.2
            cs = cs - mf.CrossSection([b.rounded_rect(head_w * 0.07, head_l * 0.55, head_w * 0.03, 3)]).translate(
                (ux, head_l * 0.52)
            )
    head = b.plate(cs, ht, plane="yz")
    head = b.rotate(head, "y", bend)
    end = neck[-1]
    asm.add("blade", b.move(head, end - np.array([0, 0, 0.004])))
    return finish(asm, p)


# ------------------------------------------------------------------------------------------ peeler


@generator("peeler")
def peeler(rng: np.random.Generator) -> Generated:
    """Vegetable peeler: straight (blade in line between two prongs) or Y-shaped (blade across a yoke).

    Frame: handle along z (end at -z), blade toward +z; a straight peeler's blade runs along z in the
    x-z plane, a Y peeler's blade along y; origin at the bounding-box centre.
    """
    p = Params(rng)
    style = p.choice("style", ["straight", "y"])
    hl = p.uniform("handle_length", 0.09, 0.12)
    hr = p.uniform("handle_radius", 0.009, 0.013)
    blade_l = p.uniform("blade_length", 0.045, 0.065)
    blade_w = p.uniform("blade_width", 0.012, 0.018)
    prong = p.uniform("prong_radius", 0.0022, 0.0035)
    hole = p.bool("hang_hole", 0.6)
    asm = b.Assembly("peeler")
    asm.add("handle", b.handle((0, 0, 0), (0, 0, hl), hr, b.GripShape(swell=0.12, swell_at=0.45, taper=0.8, oval=1.15,
                                                                      x_hint="x", round_ends=(True, False))))
    slot = mf.CrossSection([b.rounded_rect(blade_w * 0.25, blade_l * 0.78, blade_w * 0.1, 3)])
    if style == "straight":
        top = hl + blade_l + 0.012
        for sx in (-1, 1):
            x = sx * (blade_w / 2 + prong * 0.6)
            path = b.bezier([(sx * hr * 0.4, 0, hl - 0.01), (x, 0, hl + 0.008), (x, 0, top - 0.004), (0, 0, top)], 16)
            asm.add("handle", b.tube(path, prong, seg=10, up="y"))
        blade = b.plate(b._cs(b.rounded_rect(blade_w, blade_l, blade_w * 0.3, 3)) - slot, 0.0012, plane="xz")
        asm.add("blade", b.move(blade, (0, 0, hl + 0.008 + blade_l / 2)))
        asm.add("blade", b.cylinder(0.002, blade_w + prong * 2.4, axis="x", center=(0, 0, hl + 0.006), seg=10),
                b.cylinder(0.002, blade_w + prong * 2.4, axis="x", center=(0, 0, top - 0.006), seg=10))
    else:
        yoke_h = p.uniform("yoke_height", 0.03, 0.045)
        half = blade_l / 2 + prong
        top = hl + yoke_h
        for sy in (-1, 1):
            path = b.bezier(
                [
                    (0, 0, hl - 0.008),
                    (0, sy * half * 0.3, hl + 0.004),
                    (0, sy * half, hl + yoke_h * 0.4),
                    (0, sy * half, top),
                ],
                14,
            )
            asm.add("handle", b.tube(path, prong * 1.2, seg=10, up="x"))
        slot_y = mf.CrossSection([b.rounded_rect(blade_l * 0.78, blade_w * 0.25, blade_w * 0.1, 3)])
        blade = b.plate(b._cs(b.rounded_rect(blade_l, blade_w, blade_w * 0.3, 3)) - slot_y, 0.0012, plane="yz")
        asm.add("blade", b.move(blade, (0, 0, top - blade_w * 0.15)))
        asm.add(
            "blade", b.cylinder(0.002, blade_l + prong * 2.4, axis="y", center=(0, 0, top - blade_w * 0.15), seg=10)
        )
    if hole:
        asm.cut(b.cylinder(hr * 0.35, hr * 4, axis="x", center=(0, 0, hr * 1.2), seg=16), "handle")
    return finish(asm, p)


# ------------------------------------------------------------------------------------------- pots


def _side_handle(top: np.ndarray, bottom: np.ndarray, reach: float, shape: str, thick: float,
                 width: float) -> b.Solid:
    """A loop handle on -x from ``top`` to ``bottom`` (points on the body's outer wall)."""
    path = b.loop_handle(top, bottom, reach, shape, 24)
    sec = b.ellipse(width / 2, thick / 2, 16)  # u: across (y), v: in the handle's plane
    return b.sweep(path, sec, up="y")


@generator("teapot")
def teapot(rng: np.random.Generator) -> Generated:
    """Teapot: a round or pear-shaped body, a lid with a knob, a curved spout low on +x, and a loop
    handle on -x (round, ear-shaped or D-shaped).

    Frame: upright (+z), spout toward +x, handle on -x; origin at the bounding-box centre.
    """
    p = Params(rng)
    R = p.uniform("body_radius", 0.055, 0.075)
    H = p.uniform("body_height", 0.08, 0.12)
    belly_at = p.uniform("belly_height", 0.35, 0.55)
    shoulder = p.uniform("shoulder", 0.5, 0.75)
    spout_len = p.uniform("spout_length", 0.05, 0.08)
    spout_rise = p.uniform("spout_rise", 0.6, 1.1)
    handle_shape = p.choice("handle_shape", ["round", "ear", "square"])
    knob = p.choice("knob", ["ball", "button", "loop"])
    reach = p.uniform("handle_reach", 0.03, 0.045)
    asm = b.Assembly("teapot")
    ctrl = [
        (R * 0.55, 0.0),
        (R * 0.85, H * 0.1),
        (R, H * belly_at),
        (R * (shoulder + 0.2), H * 0.85),
        (R * shoulder, H),
    ]
    outer = b.smooth_profile(ctrl, 22)
    body = b.solid_of_revolution(np.vstack([[R * 0.5, 0.0], outer[1:]]), seg=48)
    asm.add("body", body)
    lid_r = R * shoulder
    asm.add("body", b.cylinder(lid_r * 1.02, 0.006, center=(0, 0, H - 0.002), seg=48))
    dome = b.solid_of_revolution(
        np.array([[lid_r * 0.98, H], [lid_r * 0.85, H + 0.012], [lid_r * 0.4, H + 0.02], [0.006, H + 0.022]]), 40
    )
    asm.add("lid", dome)
    kz = H + 0.021
    if knob == "ball":
        asm.add("lid", b.sphere(0.011, (0, 0, kz + 0.008), 20), b.cylinder(0.005, 0.01, center=(0, 0, kz), seg=12))
    elif knob == "button":
        asm.add("lid", b.cylinder(0.012, 0.008, center=(0, 0, kz + 0.004), r_top=0.01, seg=24))
    else:
        asm.add("lid", b.torus(0.009, 0.0035, center=(0, 0, kz + 0.007), axis="y", seg=(20, 8)))
    # spout: tapering tube from low on the body out and up along +x
    zs = H * 0.3
    xs = b.profile_radius(np.vstack([[R * 0.5, 0], outer[1:]]), zs) - 0.012
    tip = np.array([xs + 0.012 + spout_len, 0, zs + spout_len * spout_rise + H * 0.15])
    path = b.bezier(
        [
            (xs, 0, zs),
            (xs + spout_len * 0.6, 0, zs + 0.004),
            (tip[0] - spout_len * 0.2, 0, tip[2] - spout_len * 0.4),
            tuple(tip),
        ],
        16,
    )
    rad = np.linspace(0.016, 0.0055, len(path))
    asm.add("spout", b.tube(path, rad, seg=16, up="y"))
    # handle on -x
    prof = np.vstack([[R * 0.5, 0], outer[1:]])
    zt, zb = H * 0.82, H * 0.25
    top = np.array([-b.profile_radius(prof, zt) + 0.004, 0, zt])
    bot = np.array([-b.profile_radius(prof, zb) + 0.004, 0, zb])
    asm.add("handle", _side_handle(top, bot, reach, handle_shape, 0.011, 0.014))
    return finish(asm, p)


@generator("electric_teapot")
def electric_teapot(rng: np.random.Generator) -> Generated:
    """Electric kettle: a cylindrical or conical jug, a flat lid, a pouring beak at the top front, a tall
    D handle on -x with a large switch on top of the handle under the thumb, and in about half the
    kettles the power base underneath.

    Frame: upright (+z), spout toward +x, handle on -x, switch on the handle's top arm; origin at the
    bounding-box centre.
    """
    p = Params(rng)
    base = p.bool("has_base", 0.5)
    R = p.uniform("body_radius", 0.06, 0.076)
    H = p.uniform("body_height", 0.155, 0.195)
    taper = p.uniform("top_taper", 0.72, 1.0)
    reach = p.uniform("handle_reach", 0.035, 0.045)
    hthick = p.uniform("handle_thickness", 0.018, 0.024)
    beak = p.uniform("beak_length", 0.018, 0.03)
    switch_len = p.uniform("switch_length", 0.045, 0.06)
    asm = b.Assembly("electric_teapot")
    z0 = 0.018 if base else 0.0
    outer = np.array([[R * 0.96, z0], [R, z0 + 0.01], [R * (0.5 * (1 + taper)), z0 + H * 0.55], [R * taper, z0 + H]])
    asm.add("body", b.solid_of_revolution(outer, 56))
    lid_r = R * taper * 0.85
    asm.add(
        "lid",
        b.solid_of_revolution(
            np.array(
                [
                    [lid_r, z0 + H - 0.004],
                    [lid_r * 0.95, z0 + H + 0.008],
                    [lid_r * 0.5, z0 + H + 0.012],
                    [0, z0 + H + 0.012],
                ]
            ),
            40,
        ),
    )
    asm.add("lid", b.rounded_box((0.022, 0.016, 0.01), 0.003, (-lid_r * 0.3, 0, z0 + H + 0.014)))
    # beak: a wedge at the top front
    rt = R * taper
    beak_s = b.hull(b.box((0.024, rt * 0.8, 0.04), (rt - 0.012, 0, z0 + H - 0.02)),
                    b.box((0.004, rt * 0.4, 0.008), (rt + beak, 0, z0 + H - 0.002)))
    asm.add("spout", beak_s)
    # D handle: top arm, vertical grip, bottom arm
    zt, zb = z0 + H - 0.022, z0 + H * 0.18
    xt = -b.profile_radius(outer, zt) + 0.006
    xb = -b.profile_radius(outer, zb) + 0.006
    xg = min(xt, xb) - reach
    path = b._polyline_round(np.array([[xt + 0.01, 0, zt], [xg, 0, zt], [xg - 0.006, 0, zb], [xb + 0.01, 0, zb]]), 30)
    asm.add("handle", b.sweep(path, b.rounded_rect(0.03, hthick, 0.008, 4), up="y"))
    # switch: the top arm's cover, a broad rocker panel where the thumb rests
    arm = path[(path[:, 2] > zt - hthick) & (path[:, 0] > xg + 0.004)]
    arm = arm[arm[:, 0] > xt + 0.01 - switch_len - 0.02]
    arm = b.resample(np.vstack([[xt + 0.004, 0, zt], arm[1:]]), 10) + np.array([0, 0, 0.003])
    asm.add("switch", b.sweep(arm, b.rounded_rect(0.035, hthick + 0.004, 0.008, 4), up="y"))
    if base:
        asm.add(
            "base", b.solid_of_revolution(np.array([[R * 1.12, 0.0], [R * 1.14, 0.012], [R * 1.05, z0 + 0.004]]), 48)
        )
    return finish(asm, p)


@generator("pitcher")
def pitcher(rng: np.random.Generator) -> Generated:
    """Jug / pitcher: an open hollow body (straight, bellied or waisted), a pouring lip on +x and a loop
    handle on -x.

    Frame: upright (+z), spout toward +x, handle on -x; origin at the bounding-box centre.
    """
    p = Params(rng)
    R = p.uniform("body_radius", 0.052, 0.072)
    H = p.uniform("height", 0.16, 0.23)
    belly = p.uniform("belly", -0.12, 0.15)
    top_r = p.uniform("top_ratio", 0.78, 1.0)
    wall = p.uniform("wall", 0.003, 0.005)
    lip = p.uniform("lip_length", 0.035, 0.055)
    handle_shape = p.choice("handle_shape", ["round", "ear", "square"])
    reach = p.uniform("handle_reach", 0.035, 0.05)
    asm = b.Assembly("pitcher")
    outer = b.smooth_profile(
        [(R * 0.9, 0.0), (R * (1 + belly), H * 0.4), (R * top_r * (1 + belly * 0.3), H * 0.8), (R * top_r, H)], 16
    )
    asm.add("body", b.vessel(outer, wall, seg=40))
    rt = R * top_r
    # lip: a tapering trough leaving the rim toward +x and a little up, open on top
    r0 = p.uniform("lip_radius", 0.033, 0.043)
    x0 = rt - r0 * 0.9
    zc = H - r0 * 0.25
    tip = (rt + lip, 0, H + lip * 0.15)
    outer_t = b.hull(b.cylinder(r0, 0.001, axis="x", center=(x0, 0, zc), seg=28),
                     b.cylinder(r0 * 0.5, 0.001, axis="x", center=tip, seg=28))
    inner_t = b.hull(b.cylinder(r0 - wall, 0.004, axis="x", center=(x0 - 0.002, 0, zc), seg=28),
                     b.cylinder(r0 * 0.5 - wall, 0.004, axis="x", center=(tip[0] + 0.002, 0, tip[2]), seg=28))
    above = b.box((0.3, 0.3, 0.1), (rt, 0, zc + 0.05))
    spout = b.difference(outer_t, inner_t, above)
    asm.add("spout", spout)
    asm.cut(b.difference(inner_t, b.box((0.3, 0.3, 0.1), (rt, 0, zc + 0.05 + 0.03))), "spout")
    zt, zb = H * 0.85, H * 0.25
    top = np.array([-b.profile_radius(outer, zt) + wall * 0.5, 0, zt])
    bot = np.array([-b.profile_radius(outer, zb) + wall * 0.5, 0, zb])
    asm.add("handle", _side_handle(top, bot, reach, handle_shape, 0.012, 0.02))
    asm.cut(b.vessel_cavity(outer, wall, seg=40), "body")
    return finish(asm, p)
