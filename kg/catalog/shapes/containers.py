"""Generators for containers and dispensers: bottle, detergent_bottle, lotion_pump, spray_can, trigger_sprayer.

Frame (all of them): standing upright along +z with the base at z = 0 (``generate`` recentres), a side
handle on -x, spouts / nozzles toward +x. Bodies are lofts of superellipse stations (round, oval or
rounded-rectangle sections) or lathes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ccfg.kg.catalog.shapes import _extra_blocks as xb
from ccfg.kg.catalog.shapes import blocks as b
from ccfg.kg.catalog.shapes import exact as ex
from ccfg.kg.catalog.shapes.registry import Generated, Params, finish, generator


@dataclass(frozen=True, kw_only=True)
class _BottleForm:
    """A bottle body's form besides its size (see :func:`_bottle_body`); ``n`` stations of ``m`` points."""

    shoulder: float
    cone: float
    heel: float
    waist: float
    waist_at: float
    power: float
    center_top_x: float = 0.0
    n: int = 30
    m: int = 48


def _bottle_body(height: float, ax: float, ay: float, top_r: float, form: _BottleForm) -> b.Solid:
    """Loft of a bottle body from z=0 to ``height``: half-axes ``ax``/``ay`` below the shoulder, closing to a
    round mouth of radius ``top_r`` over the top ``form.shoulder`` fraction (``cone`` 0 = dome, 1 = straight
    cone) whose centre moves to x = ``center_top_x``; rounded heel of ``heel`` metres, optional grip
    ``waist`` (fraction of the half-axes) centred at ``waist_at`` (fraction of the straight part)."""
    shoulder, cone, heel, waist, waist_at = form.shoulder, form.cone, form.heel, form.waist, form.waist_at
    power, n, m, center_top_x = form.power, form.n, form.m, form.center_top_x
    z_s = height * (1 - shoulder)
    z_low = np.r_[heel * (1 - ex.cos(np.linspace(0, np.pi / 2, 5))), np.linspace(heel, z_s, 10)[1:]]
    t = np.linspace(0, 1, max(n - len(z_low), 6) + 1)[1:]
    ang = t * np.pi / 2
    fz = (1 - cone) * ex.sin(ang) + cone * t
    fr = (1 - cone) * ex.cos(ang) + cone * (1 - t)
    # lower part: heel rounding (quarter circle of radius heel) and grip waist
    hz = np.clip(z_low / max(heel, 1e-9), 0, 1)
    heel_in = heel * (1 - np.sqrt(np.clip(1 - (1 - hz) ** 2, 0, 1)))
    wz = np.clip((z_low - heel) / max(z_s - heel, 1e-9), 0, 1)
    waist_f = 1 - waist * ex.exp(-((wz - waist_at) / 0.25) ** 2) * ex.sin(np.pi * wz) ** 0.5
    ax_low = ax * waist_f - heel_in
    ay_low = ay * waist_f - heel_in
    # shoulder: blend the section into a circle of radius top_r
    ax_up = top_r + (ax - top_r) * fr
    ay_up = top_r + (ay - top_r) * fr
    z = np.r_[z_low, z_s + (height - z_s) * fz]
    pw = np.r_[np.full(len(z_low), power), power + (2.0 - power) * ex.power(t, 0.7)]
    cx = np.r_[np.zeros(len(z_low)), center_top_x * ex.power(t, 1.5)]
    centers = np.column_stack([cx, np.zeros_like(z), z])
    return xb.loft(centers, (np.r_[ax_low, ax_up], np.r_[ay_low, ay_up]), frame=("x", "y"), power=pw, m=m)


def _screw_cap(r: float, h: float, z0: float, style: str, x: float = 0.0, seg: int = 40) -> b.Solid:
    """A cap from z0 up: 'screw' (ribbed cylinder, rounded top edge), 'sport' (stepped with a nozzle) or
    'flip' (lid with a sloped top and a hinge lip)."""
    e = min(0.0025, h * 0.2, r * 0.2)
    prof = [[r * 0.98, 0], [r, e * 0.5], [r, h - e], [r - e * 0.4, h - e * 0.25], [r - e, h]]
    if style == "sport":
        hb = h * 0.55
        r2 = r * 0.55
        prof = [[r * 0.98, 0], [r, e * 0.5], [r, hb - e], [r - e, hb], [r2, hb + 0.001], [r2, h - 0.002],
                [r2 * 0.7, h]]
    cap = b.lathe(np.array([[0, 0]] + prof + [[0, prof[-1][1]]]), seg)
    if style == "screw":
        ribs = [b.box((0.0016, 0.0016, h * 0.7), (r * ex.cos(a), r * ex.sin(a), h * 0.45))
                for a in np.linspace(0, 2 * np.pi, 18, endpoint=False)]
        cap = b.union([cap, *[b.rotate(rb, "z", np.degrees(a), about=(r * ex.cos(a), r * ex.sin(a), 0))
                              for rb, a in zip(ribs, np.linspace(0, 2 * np.pi, 18, endpoint=False))]])
    elif style == "flip":
        cut = b.rotate(b.box((4 * r, 4 * r, 2 * h), (0, 0, h + h * 0.35 + h)), "y", -16, about=(0, 0, h * 1.0))
        cap = b.difference(cap, cut)
        cap = b.union(cap, b.box((0.004, r * 0.9, h * 0.35), (-r - 0.0012, 0, h * 0.45)))
    return b.move(cap, (x, 0, z0))


# ------------------------------------------------------------------------------------------------ bottle


@generator("bottle")
def bottle(rng: np.random.Generator) -> Generated:
    """Frame: upright along +z, base at z=0, cap on top; oval sections are wider along x (labels, grip
    across y). With a neck: a narrow cylindrical neck between the shoulder and the cap (water/wine style);
    without: the shoulder closes straight onto a wider cap (shampoo, ketchup, mustard)."""
    p = Params(rng)
    total = p.uniform("height", 0.165, 0.305)
    has_neck = p.bool("has_neck", 0.5)
    r = p.uniform("body_radius", 0.027, 0.043) * min(1.0, total / 0.2) ** 0.5
    oval = p.uniform("oval", 0.62, 1.0)
    power = p.uniform("section_power", 2.0, 3.2)
    cap_h = p.uniform("cap_height", 0.016, 0.028)
    cap_style = p.choice("cap_style", ["screw", "sport", "flip"], [0.5, 0.25, 0.25])
    shoulder_frac = p.uniform("shoulder", 0.12, 0.3)
    cone = p.uniform("shoulder_cone", 0.0, 0.8)
    waist = p.uniform("waist", 0.0, 0.12)
    waist_at = p.uniform("waist_at", 0.35, 0.65)
    heel = p.uniform("heel", 0.003, 0.008)
    asm = b.Assembly("bottle")
    if has_neck:
        rn = p.uniform("neck_radius", 0.011, 0.016)
        neck_len = p.uniform("neck_length", 0.03, 0.075) * (total / 0.25)
        body_h = total - cap_h - neck_len
        body = _bottle_body(body_h, r, r * oval, rn, _BottleForm(shoulder=shoulder_frac, cone=cone, heel=heel,
                                                              waist=waist, waist_at=waist_at, power=power))
        asm.add("body", body)
        z0, z1 = body_h - 0.006, body_h + neck_len
        ring_z = z1 - 0.006
        neck = b.lathe(np.array([[0, z0], [rn, z0], [rn, ring_z - 0.0015], [rn + 0.0022, ring_z - 0.0005],
                                 [rn + 0.0022, ring_z + 0.0015], [rn, ring_z + 0.0025], [rn, z1], [0, z1]]), 40)
        asm.add("neck", neck)
        cap_r = rn + 0.0016
        asm.add("cap", _screw_cap(cap_r, cap_h, z1 - 0.004, cap_style))
    else:
        rm = p.uniform("mouth_radius", 0.013, 0.021)
        rm = min(rm, r * 0.75)
        body_h = total - cap_h
        body = _bottle_body(body_h, r, r * oval, rm, _BottleForm(shoulder=shoulder_frac, cone=cone, heel=heel,
                                                              waist=waist, waist_at=waist_at, power=power))
        finish_ring = b.cylinder(rm * 0.92, 0.012, center=(0, 0, body_h - 0.002))
        asm.add("body", body, finish_ring)
        asm.add("cap", _screw_cap(rm * 1.04, cap_h, body_h - 0.005, cap_style))
    return finish(asm, p)


# -------------------------------------------------------------------------------------- detergent_bottle


@generator("detergent_bottle")
def detergent_bottle(rng: np.random.Generator) -> Generated:
    """Frame: upright along +z, base at z=0; the shoulder slopes up toward the spout and cap at the front
    (+x), the moulded loop handle bridges the top-back corner on -x (the hand passes between handle and
    shoulder); the body is thin along y."""
    p = Params(rng)
    total = p.uniform("height", 0.215, 0.305)
    depth = p.uniform("depth", 0.12, 0.17) * (total / 0.26) ** 0.5  # along x
    width = p.uniform("width", 0.07, 0.105)  # along y
    power = p.uniform("section_power", 2.4, 4.0)
    cap_r = p.uniform("cap_radius", 0.02, 0.028)
    cap_h = p.uniform("cap_height", 0.025, 0.04)
    shoulder = p.uniform("shoulder", 0.36, 0.48)
    handle_t = p.uniform("handle_thickness", 0.02, 0.026)
    clear = p.uniform("handle_clearance", 0.03, 0.045)
    cap_style = p.choice("cap_style", ["screw", "sport"], [0.7, 0.3])
    ax, ay = depth / 2, width / 2
    body_h = total - cap_h - 0.008
    r_sp = cap_r - 0.003
    x_sp = ax - r_sp - 0.006
    body = _bottle_body(body_h, ax, ay, r_sp, _BottleForm(shoulder=shoulder, cone=0.9, heel=0.006, waist=0.0,
                                                          waist_at=0.5, power=power, center_top_x=x_sp))
    spout = b.cylinder(r_sp, 0.014, center=(x_sp, 0, body_h + 0.003))
    asm = b.Assembly("detergent_bottle")
    asm.add("body", body, spout)
    asm.add("cap", _screw_cap(cap_r, cap_h, body_h + 0.006, cap_style, x=x_sp))
    # handle: the back wall rises into a vertical leg, a grip bar runs forward over the sloping shoulder
    # (the hand passes through the gap between bar and shoulder) and dives into the base of the spout
    z_s = body_h * (1 - shoulder)
    xl = -ax + handle_t * 0.55
    z_bar = body_h + p.uniform("handle_rise", 0.008, 0.018)
    x_end = x_sp - r_sp * 0.6
    ctrl = np.array([
        [xl + 0.003, z_s - 0.035],
        [xl, z_s - 0.01],
        [xl - 0.002, z_bar - handle_t * 0.3],
        [xl + clear * 0.5, z_bar],
        [x_end - 0.02, z_bar - 0.004],
        [x_end, body_h - 0.018],
    ])
    path2 = xb.smooth_polyline(ctrl, 26)
    path = np.column_stack([path2[:, 0], np.zeros(len(path2)), path2[:, 1]])
    sec = b.rounded_rect(handle_t, min(width * 0.42, 0.034), handle_t * 0.45, 3)
    asm.add("handle", b.sweep(path, sec, up="y"))
    return finish(asm, p)


# ------------------------------------------------------------------------------------------- lotion_pump


@generator("lotion_pump")
def lotion_pump(rng: np.random.Generator) -> Generated:
    """Frame: upright along +z, base at z=0; the pump head on top with its nozzle toward +x; the stem is
    the screw collar plus the exposed plunger tube between collar and head."""
    p = Params(rng)
    total = p.uniform("height", 0.16, 0.24)
    r = p.uniform("body_radius", 0.026, 0.04)
    oval = p.uniform("oval", 0.6, 1.0)
    power = p.uniform("section_power", 2.0, 3.0)
    shoulder = p.uniform("shoulder", 0.08, 0.22)
    stem_len = p.uniform("stem_length", 0.012, 0.03)
    stem_r = p.uniform("stem_radius", 0.004, 0.0055)
    collar_r = p.uniform("collar_radius", 0.014, 0.019)
    collar_h = p.uniform("collar_height", 0.012, 0.018)
    head_r = p.uniform("head_radius", 0.011, 0.016)
    head_h = p.uniform("head_height", 0.014, 0.02)
    nozzle_len = p.uniform("nozzle_length", 0.018, 0.035)
    nozzle_drop = p.uniform("nozzle_drop_deg", 0.0, 15.0)
    square_head = p.bool("square_head", 0.4)
    body_h = total - collar_h - stem_len - head_h + 0.006
    body = _bottle_body(body_h, r, r * oval, collar_r * 0.8, _BottleForm(shoulder=shoulder, cone=0.2, heel=0.005,
                                                                         waist=0.0, waist_at=0.5, power=power))
    asm = b.Assembly("lotion_pump")
    asm.add("body", body)
    zc = body_h - 0.003
    e = 0.0015
    collar = b.lathe(np.array([[0, zc], [collar_r, zc], [collar_r, zc + collar_h - e], [collar_r - e, zc + collar_h],
                               [stem_r * 1.8, zc + collar_h], [stem_r * 1.8, zc + collar_h + 0.003],
                               [0, zc + collar_h + 0.003]]), 40)
    ribs = [b.rotate(b.box((0.0014, 0.0014, collar_h * 0.75), (collar_r, 0, zc + collar_h * 0.45)), "z", a)
            for a in np.linspace(0, 360, 20, endpoint=False)]
    zt = zc + collar_h
    tube = b.cylinder(stem_r, stem_len + 0.006, center=(0, 0, zt + stem_len / 2))
    asm.add("stem", collar, ribs, tube)
    zh = zt + stem_len
    if square_head:
        head = b.rounded_box(
            (head_r * 2.1, head_r * 1.7, head_h), min(head_h * 0.35, 0.005), center=(head_r * 0.2, 0, zh + head_h / 2)
        )
    else:
        prof = np.array([[0, 0], [head_r * 0.9, 0], [head_r, head_h * 0.25], [head_r, head_h * 0.7],
                         [head_r * 0.9, head_h * 0.92], [head_r * 0.6, head_h], [0, head_h]])
        head = b.move(b.lathe(prof, 40), (0, 0, zh))
    zn = zh + head_h * 0.55
    x0 = head_r * 0.5
    d = np.array([ex.cos(np.radians(nozzle_drop)), 0, -ex.sin(np.radians(nozzle_drop))])
    tip = np.array([x0, 0, zn]) + d * (nozzle_len + head_r * 0.5)
    nozzle_r = min(0.0045, head_h * 0.28)
    nozzle = b.union(b.capsule((x0, 0, zn), tip, nozzle_r, nozzle_r * 0.85, seg=16),
                     b.capsule(tip, tip + np.array([0.002, 0, -0.006]), nozzle_r * 0.85, seg=16))
    asm.add("pump_head", head, nozzle)
    return finish(asm, p)


# --------------------------------------------------------------------------------------------- spray_can


@generator("spray_can")
def spray_can(rng: np.random.Generator) -> Generated:
    """Frame: upright along +z, base at z=0; the actuator on top with its spray orifice toward +x and its
    finger pad sloping down to -x."""
    p = Params(rng)
    total = p.uniform("height", 0.13, 0.24)
    r = p.uniform("radius", 0.023, 0.034)
    dome = p.choice("shoulder_style", ["dome", "cone"], [0.6, 0.4])
    sh = p.uniform("shoulder_height", 0.45, 0.8) * r
    r_cup = p.uniform("valve_cup_radius", 0.0115, 0.0135)
    act_style = p.choice("actuator_style", ["button", "hood"], [0.55, 0.45])
    act_r = (
        p.uniform("actuator_radius", 0.011, 0.016)
        if act_style == "button"
        else p.uniform("actuator_radius", 0.016, 0.021)
    )
    act_h = p.uniform("actuator_height", 0.014, 0.022)
    pad_slope = p.uniform("pad_slope_deg", 6.0, 20.0)
    body_h = total - sh - act_h - 0.004
    c = 0.0025
    body = b.lathe(np.array([[0, 0], [r - c * 1.6, 0], [r - c * 1.6, 0.002], [r - c * 0.4, 0.003], [r, c * 2],
                             [r, body_h - 0.002], [r + 0.0009, body_h - 0.0005], [r + 0.0009, body_h + 0.0012],
                             [r * 0.97, body_h + 0.002], [0, body_h + 0.002]]), 56)
    t = np.linspace(0, 1, 12)
    if dome == "dome":
        rr = r_cup + (r * 0.97 - r_cup) * ex.cos(t * np.pi / 2)
        zz = body_h + sh * ex.sin(t * np.pi / 2)
    else:
        rr = r_cup + (r * 0.97 - r_cup) * ex.power(1 - t, 1.2)
        zz = body_h + sh * (0.15 * ex.sin(t * np.pi / 2) + 0.85 * t)
    prof = np.r_[[[0, body_h - 0.002], [r * 0.97, body_h - 0.002]], np.column_stack([rr, zz])[1:],
                 [[r_cup + 0.0012, zz[-1] + 0.0005], [r_cup + 0.0012, zz[-1] + 0.003], [r_cup, zz[-1] + 0.004],
                  [0, zz[-1] + 0.004]]]
    shoulder = b.lathe(prof, 56)
    asm = b.Assembly("spray_can")
    asm.add("body", body)
    asm.add("shoulder", shoulder)
    z0 = zz[-1] + 0.002
    act = b.lathe(np.array([[0, 0], [act_r * 0.92, 0], [act_r, 0.003], [act_r, act_h * 1.6], [0, act_h * 1.6]]), 40)
    cut = b.rotate(
        b.box((8 * act_r, 8 * act_r, act_h * 2), (0, 0, act_h + act_h)), "y", -pad_slope, about=(0, 0, act_h)
    )
    act = b.difference(act, cut)
    orifice = b.cylinder(0.003, 0.005, axis="x", center=(act_r, 0, act_h * 0.62), seg=16)
    asm.add("actuator", b.move(b.union(act, orifice), (0, 0, z0)))
    return finish(asm, p)


# --------------------------------------------------------------------------------------- trigger_sprayer


@generator("trigger_sprayer")
def trigger_sprayer(rng: np.random.Generator) -> Generated:
    """Frame: upright along +z, base at z=0; the sprayer head on top with its nozzle toward +x, the trigger
    hanging under the head in front (+x) of the neck shroud that the hand wraps."""
    p = Params(rng)
    total = p.uniform("height", 0.235, 0.31)
    ax = p.uniform("body_depth", 0.07, 0.095) / 2
    ay = p.uniform("body_width", 0.05, 0.08) / 2
    power = p.uniform("section_power", 2.0, 3.2)
    waist = p.uniform("waist", 0.0, 0.1)
    rn = p.uniform("neck_radius", 0.015, 0.019)
    neck_len = p.uniform("neck_length", 0.045, 0.062)
    head_len = p.uniform("head_length", 0.08, 0.1)
    head_h = p.uniform("head_height", 0.03, 0.04)
    head_w = p.uniform("head_width", 0.024, 0.032)
    trig_len = p.uniform("trigger_length", 0.038, 0.052)
    trig_w = p.uniform("trigger_width", 0.018, 0.024)
    trig_curve = p.uniform("trigger_curve", 0.002, 0.008)
    trig_len = min(trig_len, neck_len - 0.002)
    body_h = total - neck_len - head_h
    body = _bottle_body(body_h, ax, ay, rn * 0.92, _BottleForm(shoulder=0.18, cone=0.3, heel=0.006, waist=waist,
                                                               waist_at=0.55, power=power))
    asm = b.Assembly("trigger_sprayer")
    asm.add("body", body)
    z0 = body_h - 0.004
    z1 = body_h + neck_len
    rc = rn + 0.004
    shroud = b.lathe(np.array([[0, z0], [rc, z0], [rc, z0 + 0.012], [rn + 0.001, z0 + 0.016],
                               [rn * 0.92, z1 - 0.01], [rn * 0.88, z1 + 0.006], [0, z1 + 0.006]]), 40)
    asm.add("neck", shroud)
    # head: a housing from behind the neck to the nozzle, lower and narrower at the front
    xb0 = -rn * 1.3
    xf = xb0 + head_len
    t = xb.end_stations(22, 0.12, 0.0)
    x = xb0 + t * (head_len - 0.006)
    env = xb.round_ends(t, 0.12, 0.0, floor=0.25)
    hz = head_h * (1 - 0.35 * t) / 2
    zc = z1 - 0.002 + head_h / 2 - (head_h / 2 - hz) * 0.6 + 0.0 * t
    centers = np.column_stack([x, np.zeros_like(x), zc])
    head = xb.loft(centers, (head_w / 2 * (1 - 0.25 * t) * env, hz * env), frame=("y", "z"), power=2.8, m=28)
    zn = zc[-1]
    nozzle = b.rounded_box((0.012, head_w * 0.62, hz[-1] * 2 * 0.95), 0.002, center=(xf - 0.002, 0, zn))
    asm.add("head", head, nozzle)
    # trigger: pivots under the head in front of the shroud; concave front, lower end flicked forward
    xp = rn + 0.006 + 0.004
    ztop = z1 + 0.004
    ctrl = np.array(
        [
            [xp, ztop],
            [xp - trig_curve, ztop - trig_len * 0.55],
            [xp + trig_curve * 0.2, ztop - trig_len * 0.9],
            [xp + 0.008, ztop - trig_len],
        ]
    )
    path2 = b.bezier(ctrl, 14)
    path = np.column_stack([path2[:, 0], np.zeros(len(path2)), path2[:, 1]])
    sec = b.rounded_rect(0.0095, trig_w, 0.003, 3)
    asm.add("trigger", b.sweep(path, sec, up="x"))
    return finish(asm, p)
