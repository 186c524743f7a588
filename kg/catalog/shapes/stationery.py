"""Generators for writing, drawing and office objects: pen, paintbrush, stapler, usb_drive.

Frames: slender objects (pen, paintbrush) along z with the working end (tip, bristles) at +z and the pen
clip on -x; the stapler lies along x with the head at the front (+x), the hinge at the back (-x), z up;
the USB drive along z with the connector at +z, thin along y.
"""

from __future__ import annotations

import numpy as np

from ccfg.kg.catalog.shapes import _extra_blocks as xb
from ccfg.kg.catalog.shapes import blocks as b
from ccfg.kg.catalog.shapes import exact as ex
from ccfg.kg.catalog.shapes.registry import Generated, Params, finish, generator

# ---------------------------------------------------------------------------------------------------- pen


@generator("pen")
def pen(rng: np.random.Generator) -> Generated:
    """Frame: long axis z, writing tip at +z, back end (click button or end cap) at z=0, the optional pocket
    clip on the -x side near the back. Styles: slim 'ballpoint' or thick 'marker' (felt tip)."""
    p = Params(rng)
    style = p.choice("style", ["ballpoint", "marker"], [0.6, 0.4])
    L = p.uniform("length", 0.125, 0.155)
    rb = (
        p.uniform("barrel_radius", 0.0045, 0.006)
        if style == "ballpoint"
        else p.uniform("barrel_radius", 0.0075, 0.0095)
    )
    grip_len = p.uniform("grip_length", 0.025, 0.04)
    grip_extra = p.uniform("grip_extra_radius", 0.0005, 0.0012)
    tip_len = p.uniform("tip_length", 0.01, 0.017)
    taper = p.uniform("barrel_taper", 0.0, 0.12)
    ribbed = p.bool("ribbed_grip", 0.4)
    has_clip = p.bool("has_clip", 0.6)
    clicker = style == "ballpoint" and p.bool("click_button", 0.6)
    z_tip0 = L - tip_len
    zg0 = z_tip0 - grip_len
    rg = rb + grip_extra
    asm = b.Assembly("pen")
    # barrel (with its back end)
    e = min(0.0015, rb * 0.3)
    prof = [
        [0, 0],
        [rb * (1 - taper) - e, 0],
        [rb * (1 - taper), e],
        [rb * (1 - taper * 0.3), zg0 * 0.7],
        [rb, zg0 + 0.002],
        [0, zg0 + 0.002],
    ]
    barrel = [b.lathe(np.array(prof), 64)]
    if clicker:
        barrel.append(b.capsule((0, 0, 0.004), (0, 0, -0.007), rb * 0.5, seg=24))
    elif style == "marker":
        barrel.append(
            b.lathe(np.array([[0, -0.004], [rb + 0.0006, -0.004], [rb + 0.0006, 0.022], [rb, 0.023], [0, 0.023]]), 64)
        )
    asm.add("barrel", barrel)
    # grip section
    gp = [[0, zg0], [rb, zg0], [rg, zg0 + 0.003]]
    if ribbed:
        n_r = int(grip_len / 0.004)
        for k in range(n_r):
            zk = zg0 + 0.004 + k * (grip_len - 0.006) / max(n_r, 1)
            gp += [[rg, zk], [rg + 0.0005, zk + 0.001], [rg, zk + 0.002]]
    else:
        gp += [[rg * 0.97, zg0 + grip_len * 0.55]]
    gp += [[rg, z_tip0 - 0.002], [rg * 0.9, z_tip0 + 0.001], [0, z_tip0 + 0.001]]
    asm.add("grip", b.lathe(np.array(gp), 64))
    # tip
    if style == "ballpoint":
        tp = [
            [0, z_tip0 - 0.001],
            [rg * 0.9, z_tip0 - 0.001],
            [rg * 0.55, z_tip0 + tip_len * 0.5],
            [0.0012, L - 0.0015],
            [0.0006, L - 0.0008],
            [0.0004, L],
            [0, L],
        ]
    else:
        rf = p.uniform("felt_radius", 0.0018, 0.0028)
        tp = [
            [0, z_tip0 - 0.001],
            [rg * 0.9, z_tip0 - 0.001],
            [rg * 0.6, z_tip0 + tip_len * 0.45],
            [rf * 1.3, L - 0.005],
            [rf, L - 0.0045],
            [rf, L - 0.0012],
            [rf * 0.6, L],
            [0, L],
        ]
    asm.add("tip", b.lathe(np.array(tp), 64))
    if has_clip:
        cl = p.uniform("clip_length", 0.03, 0.045)
        cw = p.uniform("clip_width", 0.003, 0.0042)
        z_top = 0.006 if style == "ballpoint" else 0.012
        xc = -(rb + 0.0016)
        strip = b.rounded_box((0.0011, cw, cl), 0.0005, center=(xc, 0, z_top + cl / 2), seg=6)
        bridge = b.box((0.0032, cw, 0.005), (-(rb + 0.0004), 0, z_top + 0.0015))
        bead = b.scale(b.sphere(1.0, seg=12), (0.0012, cw * 0.55, 0.0025))
        bead = b.move(bead, (xc + 0.0005, 0, z_top + cl - 0.002))
        asm.add("clip", strip, bridge, bead)
    return finish(asm, p)


# --------------------------------------------------------------------------------------------- paintbrush


@generator("paintbrush")
def paintbrush(rng: np.random.Generator) -> Generated:
    """Frame: long axis z, handle from z=0, the ferrule, the bristle tuft at +z; 'round' brushes taper to a
    point, 'flat' brushes are wide along y and thin along x with a square or rounded (filbert) edge."""
    p = Params(rng)
    style = p.choice("style", ["round", "flat"], [0.5, 0.5])
    Lh = p.uniform("handle_length", 0.11, 0.19)
    r_max = p.uniform("handle_radius", 0.0042, 0.0068)
    swell_at = p.uniform("swell_at", 0.6, 0.8)
    rf = p.uniform("ferrule_radius", 0.0028, 0.0055)
    Lf = p.uniform("ferrule_length", 0.018, 0.03)
    Lb = p.uniform("bristle_length", 0.014, 0.03)
    rf = min(rf, r_max * 0.95)
    zz = np.linspace(0, 1, 22)
    rr = np.where(zz < swell_at, r_max * (0.45 + 0.55 * ex.sin(np.pi / 2 * zz / swell_at)),
                  rf + (r_max - rf) * ex.cos(np.pi / 2 * (zz - swell_at) / (1 - swell_at)))
    prof = np.r_[[[0, 0], [rr[0] * 0.8, 0]], np.column_stack([rr, zz * Lh])[1:], [[0, Lh]]]
    asm = b.Assembly("paintbrush")
    asm.add("handle", b.lathe(prof, 44))
    z0 = Lh - 0.003
    z1 = Lh + Lf
    if style == "round":
        fp = [
            [0, z0],
            [rf, z0],
            [rf, z0 + Lf * 0.3],
            [rf * 1.06, z0 + Lf * 0.33],
            [rf * 1.06, z0 + Lf * 0.4],
            [rf, z0 + Lf * 0.43],
            [rf * 0.93, z1],
            [0, z1],
        ]
        asm.add("ferrule", b.lathe(np.array(fp), 44))
        rt = rf * 0.9
        belly = p.uniform("belly", 0.0, 0.2)
        t = np.linspace(0, 1, 12)
        rb_ = rt * (1 + belly * ex.sin(np.pi * np.clip(t / 0.7, 0, 1))) * ex.power(ex.cos(t * np.pi / 2), 0.9)
        rb_[-1] = 0.0
        bp = np.r_[[[0, z1 - 0.003]], np.column_stack([np.maximum(rb_, 0), z1 - 0.003 + t * (Lb + 0.003)])]
        asm.add("bristles", b.lathe(bp, 44))
    else:
        wf = p.uniform("flat_width", 0.012, 0.03)
        tf = p.uniform("flat_thickness", 0.0035, 0.006)
        filbert = p.bool("filbert", 0.4)
        t = np.linspace(0, 1, 12)
        z = z0 + t * Lf
        g = np.clip(t / 0.6, 0, 1)
        ax = rf + (tf / 2 - rf) * g
        ay = rf + (wf / 2 - rf) * g
        pw = 2.0 + 2.5 * g
        fer = xb.loft(np.column_stack([np.zeros_like(z), np.zeros_like(z), z]), (ax, ay), frame=("x", "y"), power=pw,
                      m=44)
        asm.add("ferrule", fer)
        t2 = np.linspace(0, 1, 10)
        zb2 = z1 - 0.003 + t2 * (Lb + 0.003)
        ax2 = tf / 2 * 0.92 * (1 - 0.75 * ex.power(t2, 1.5))
        if filbert:
            ay2 = wf / 2 * 0.97 * np.sqrt(np.clip(1 - np.clip((t2 - 0.55) / 0.45, 0, 1) ** 2, 0.04, 1))
        else:
            ay2 = wf / 2 * 0.97 * (1 + 0.04 * t2)
        brist = xb.loft(np.column_stack([np.zeros_like(zb2), np.zeros_like(zb2), zb2]), (ax2, ay2), frame=("x", "y"),
                        power=4.0, m=44)
        asm.add("bristles", brist)
    return finish(asm, p)


# -------------------------------------------------------------------------------------------------- stapler


@generator("stapler")
def stapler(rng: np.random.Generator) -> Generated:
    """Frame: long axis x, head at the front (+x), hinge at the back (-x), z up; the base plate lies on
    z=0, the top arm runs from the hinge post over the base, the head hangs from the arm's front end down
    to just above the anvil (paper slot)."""
    p = Params(rng)
    Lb = p.uniform("length", 0.125, 0.19)
    wb = p.uniform("base_width", 0.034, 0.046)
    tb = p.uniform("base_thickness", 0.006, 0.011)
    wa = p.uniform("arm_width", 0.026, 0.036)
    ha = p.uniform("arm_height", 0.012, 0.019)
    rise = p.uniform("arm_gap_front", 0.012, 0.022)
    hump = p.uniform("arm_hump", 0.0, 0.006)
    head_len = p.uniform("head_length", 0.025, 0.04)
    slot = p.uniform("paper_slot", 0.003, 0.006)
    post_len = p.uniform("hinge_length", 0.018, 0.028)
    x_b, x_f = -Lb / 2, Lb / 2
    asm = b.Assembly("stapler")
    t = xb.end_stations(18, 0.05, 0.08)
    x = x_b + t * Lb
    env = xb.round_ends(t, 0.05, 0.08, floor=0.6)
    base = xb.loft(np.column_stack([x, np.zeros_like(x), np.full_like(x, tb / 2)]),
                   (wb / 2 * env, tb / 2 * np.ones_like(x)), frame=("y", "z"), power=4.0, m=28)
    hp = rise + 0.004
    post = b.rounded_box(
        (post_len, wa * 0.9, hp + 0.004), 0.003, center=(x_b + post_len / 2 + 0.004, 0, tb + hp / 2 - 0.001), seg=8
    )
    anvil = b.rounded_box(
        (head_len * 0.8, wa * 0.6, 0.0016), 0.0006, center=(x_f - head_len * 0.5 - 0.004, 0, tb + 0.0006), seg=4
    )
    asm.add("base", base, post, anvil)
    # top arm: from the hinge to the head, its underside at tb + rise, the top with a gentle hump
    xa0 = x_b + 0.003
    xa1 = x_f - head_len * 0.4
    ta = xb.end_stations(22, 0.08, 0.0)
    xa = xa0 + ta * (xa1 - xa0)
    enva = xb.round_ends(ta, 0.08, 0.0, floor=0.5)
    z_under = tb + rise - 0.001 * ta
    top_h = ha + hump * ex.sin(np.pi * np.clip(ta / 0.85, 0, 1)) - 0.002 * ta
    centers = np.column_stack([xa, np.zeros_like(xa), z_under + 0.003])
    arm = xb.loft(centers, (wa / 2 * (1 - 0.08 * ta) * np.sqrt(enva), (top_h - 0.003) * enva, np.full_like(xa, 0.003)),
                  frame=("y", "z"), power=2.6, m=32)
    asm.add("top_arm", arm)
    zt = tb + rise + ha * 0.85
    zb_ = tb + slot
    hw = wa * 1.02
    head = b.rounded_box(
        (head_len, hw, zt - zb_),
        min(0.005, head_len * 0.2),
        center=(x_f - head_len / 2 - 0.003, 0, (zt + zb_) / 2),
        seg=10,
    )
    asm.add("head", head)
    return finish(asm, p)


# ------------------------------------------------------------------------------------------------ usb_drive


@generator("usb_drive")
def usb_drive(rng: np.random.Generator) -> Generated:
    """Frame: long axis z, connector at +z, body thin along y (flat faces normal to y); the optional cap is
    either posted on the back end or a swivel cover turned back past it. Connectors: USB-A or USB-C."""
    p = Params(rng)
    wx = p.uniform("body_width", 0.015, 0.022)
    ty = p.uniform("body_thickness", 0.006, 0.011)
    lz = p.uniform("body_length", 0.028, 0.045)
    pw = p.uniform("section_power", 2.6, 5.0)
    conn = p.choice("connector", ["usb_a", "usb_c"], [0.65, 0.35])
    has_cap = p.bool("has_cap", 0.5)
    style = p.choice("cap_style", ["posted", "swivel"]) if has_cap else "none"
    # a lanyard hole in the back end (not under a swivel cover, whose plates would close it into a void)
    has_hole = p.bool("lanyard_hole", 0.4) and style != "swivel"
    t = xb.end_stations(20, 0.08, 0.03)
    z = t * lz
    env = xb.round_ends(t, 0.08, 0.03, floor=0.55)
    taper = 1 - p.uniform("front_taper", 0.0, 0.25) * np.clip((t - 0.6) / 0.4, 0, 1)
    body = xb.loft(np.column_stack([np.zeros_like(z), np.zeros_like(z), z]), (wx / 2 * env * taper, ty / 2 * env),
                   frame=("x", "y"), power=pw, m=48)
    asm = b.Assembly("usb_drive")
    asm.add("body", body)
    if has_hole:
        asm.cut(b.cylinder(0.0018, ty * 2, axis="y", center=(wx * 0.22, 0, 0.0045), seg=14), "body")
    if conn == "usb_a":
        cw, ct, cl = 0.012, 0.0045, 0.0125
        wall = 0.0004
        shell = b.box((cw, ct, cl + 0.003), (0, 0, lz + cl / 2 - 0.0015))
        cavity = b.box((cw - 2 * wall, ct - 2 * wall, cl), (0, 0, lz + cl / 2 + 0.0005))
        tongue = b.box((cw - 2 * wall - 0.0004, 0.0018, cl - 0.001), (0, -(ct / 2 - wall - 0.0009), lz + cl / 2))
        holes = [b.box((0.002, 0.002, 0.002), (sx * 0.003, ct / 2, lz + cl * 0.65)) for sx in (-1, 1)]
        con = b.union(b.difference(shell, cavity, holes), tongue)
    else:
        cw, ct, cl = 0.0084, 0.0026, 0.0068
        shell = b.plate(b.rounded_rect(cw, ct, ct * 0.49, 4), cl + 0.003, plane="xy")
        shell = b.move(shell, (0, 0, lz + cl / 2 - 0.0015))
        cav = b.move(b.plate(b.rounded_rect(cw - 0.0008, ct - 0.0008, (ct - 0.0008) * 0.49, 4), cl, plane="xy"),
                     (0, 0, lz + cl / 2 + 0.0005))
        tongue = b.box((cw - 0.0025, 0.0007, cl - 0.0008), (0, 0, lz + cl / 2))
        con = b.union(b.difference(shell, cav), tongue)
    asm.add("connector", con)
    if has_cap:
        if style == "posted":
            cl_ = p.uniform("cap_length", 0.014, 0.02)
            tc = np.linspace(0, 1, 10)
            zc = -0.004 - 0.0 * tc + tc * cl_
            envc = xb.round_ends(tc, 0.25, 0.0, floor=0.6)
            cap = xb.loft(np.column_stack([np.zeros_like(zc), np.zeros_like(zc), zc]),
                          ((wx / 2 + 0.0011) * envc, (ty / 2 + 0.0011) * envc), frame=("x", "y"), power=pw, m=48)
            asm.add("cap", cap)
        else:
            sl = p.uniform("cap_length", lz * 0.7, lz * 0.95)
            zp = lz * 0.3
            bw = wx * 0.85
            plates = [
                b.rounded_box((bw, 0.0007, sl), 0.0003, center=(0, s * (ty / 2 + 0.0002), zp - sl / 2 + 0.003), seg=4)
                for s in (-1, 1)
            ]
            end = b.rounded_box((bw, ty + 0.0011, 0.0012), 0.0003, center=(0, 0, zp - sl + 0.0036), seg=4)
            pivot = b.cylinder(0.003, ty + 0.0012, axis="y", center=(0, 0, zp), seg=16)
            asm.add("cap", plates, end, pivot)
    return finish(asm, p)
