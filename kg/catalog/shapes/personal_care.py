"""Generators for grooming and body-care objects: electric_shaver, electric_toothbrush, scratcher, hairbrush,
perfume, tweezers.

Frames: long handled objects along z with the working end at +z and the working face / bristles / thumb
switch toward +x (shaver, toothbrush, scratcher, hairbrush); the perfume bottle stands upright along +z
with its spray nozzle toward +x; tweezers have the joint at -z, tips at +z, the two arms spread along x
and their flat faces normal to x (thin along y).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ccfg.kg.catalog.shapes import _extra_blocks as xb
from ccfg.kg.catalog.shapes import blocks as b
from ccfg.kg.catalog.shapes import exact as ex
from ccfg.kg.catalog.shapes.registry import Generated, Params, finish, generator


def _handle_loft(z: np.ndarray, ax: np.ndarray, ay: np.ndarray, power: float, delta: float = 0.0,
                 m: int = 32) -> b.Solid:
    centers = np.column_stack([np.zeros_like(z), np.zeros_like(z), z])
    return xb.loft(centers, (ax + delta, ay + delta), frame=("x", "y"), power=power, m=m)


@dataclass(frozen=True)
class _Pad:
    """A switch pad's extent: heights ``z0`` to ``z1``, ``half_w`` either side in y, ``delta`` proud."""

    z0: float
    z1: float
    half_w: float
    delta: float = 0.002


def _front_patch(z: np.ndarray, ax: np.ndarray, ay: np.ndarray, power: float, pad: _Pad) -> b.Solid:
    """A raised pad hugging the +x face of a z-loft (stations ``z``, half-axes ``ax``/``ay``) over ``pad``."""
    z0, z1, half_w, delta = pad.z0, pad.z1, pad.half_w, pad.delta
    shell = _handle_loft(z, ax, ay, power, delta, m=40)
    region = b.box((0.05, 2 * half_w, z1 - z0), (0.025 + float(np.min(ax)) * 0.2, 0, (z0 + z1) / 2))
    return b.intersection(shell, region)


def _surface_x(z: np.ndarray, ax: np.ndarray, zq: float) -> float:
    return float(np.interp(zq, z, ax))


# ------------------------------------------------------------------------------------------ electric_shaver


@generator("electric_shaver")
def electric_shaver(rng: np.random.Generator) -> Generated:
    """Frame: body along z, cutting head at +z, the power switch on the +x face mid-body (under the thumb).
    Heads: 'foil' (a block across y carrying 2-3 foil cylinders) or 'rotary' (three round cutters on a
    triangular platform tilted toward +x)."""
    p = Params(rng)
    style = p.choice("head_style", ["foil", "rotary"], [0.55, 0.45])
    Lb = p.uniform("body_length", 0.085, 0.115)
    D = p.uniform("body_depth", 0.028, 0.038)
    W = p.uniform("body_width", 0.038, 0.05)
    flare = p.uniform("top_flare", 0.0, 0.25)
    waist = p.uniform("waist", 0.0, 0.1)
    power = p.uniform("section_power", 2.2, 3.0)
    sw_at = p.uniform("switch_at", 0.5, 0.68)
    sw_len = p.uniform("switch_length", 0.032, 0.042)
    t = xb.end_stations(22, 0.08, 0.0)
    z = t * Lb
    env = xb.round_ends(t, 0.08, 0.0, floor=0.4)
    prof = (1 + flare * t ** 2) * (1 - waist * ex.sin(np.pi * t) ** 2)
    ax = D / 2 * env * (1 + 0.5 * flare * t ** 2) * (1 - waist * ex.sin(np.pi * t) ** 2)
    ay = W / 2 * env * prof
    asm = b.Assembly("electric_shaver")
    asm.add("body", _handle_loft(z, ax, ay, power))
    zt = Lb - 0.002
    if style == "foil":
        n_f = p.integer("foils", 2, 3)
        hw = max(ay[-1] * 2 + 0.004, p.uniform("head_width", 0.045, 0.058))
        hd = ax[-1] * 2 + 0.002
        hh = p.uniform("head_height", 0.016, 0.024)
        frame = b.rounded_box((hd, hw, hh), 0.004, center=(0, 0, zt + hh / 2 - 0.002), seg=10)
        rf = min(hd / (2 * n_f) * 1.05, 0.0065)
        foils = []
        for k in range(n_f):
            xk = (k - (n_f - 1) / 2) * (hd - 2 * rf) / max(n_f - 1, 1) * 0.9
            foils.append(
                b.capsule(
                    (xk, -hw / 2 + rf + 0.002, zt + hh - 0.002), (xk, hw / 2 - rf - 0.002, zt + hh - 0.002), rf, seg=20
                )
            )
        head = b.union(frame, *foils)
    else:
        tilt = p.uniform("head_tilt_deg", 12.0, 32.0)
        rc = p.uniform("cutter_radius", 0.0105, 0.013)
        rp = rc * 1.2  # cutter centres from the platform centre
        centres = [(rp * ex.cos(a), rp * ex.sin(a)) for a in np.radians([0, 120, 240])]
        plat = b.hull([b.cylinder(rc + 0.0035, 0.01, center=(cx, cy, 0.0), seg=28) for cx, cy in centres])
        cutters = [b.cylinder(rc, 0.006, center=(cx, cy, 0.007), seg=28) for cx, cy in centres]
        rings = [b.cylinder(rc * 0.45, 0.0072, center=(cx, cy, 0.0075), seg=16) for cx, cy in centres]
        h = b.union(plat, *cutters, *rings)
        neck = b.hull(
            b.cylinder(max(ax[-1], ay[-1]) * 0.9, 0.002, center=(0, 0, -0.014)),
            b.cylinder(rp + rc * 0.6, 0.002, center=(0, 0, -0.004)),
        )
        h = b.union(h, b.scale(neck, (ax[-1] / max(ax[-1], ay[-1]), 1.0, 1.0)))
        h = b.rotate(h, "z", 180.0)
        head = b.move(b.rotate(h, "y", tilt), (0, 0, zt + 0.012))
    asm.add("head", head)
    zs = Lb * sw_at
    half_w = min(float(np.interp(zs, z, ay)) * 0.62, 0.014)
    pad = _front_patch(z, ax, ay, power, _Pad(zs - sw_len / 2, zs + sw_len / 2, half_w, delta=0.0025))
    x_s = _surface_x(z, ax, zs) + 0.0025
    btn = b.rounded_box((0.007, half_w * 1.2, sw_len * 0.45), 0.0022, center=(x_s, 0, zs + sw_len * 0.08), seg=8)
    asm.add("switch", pad, btn)
    return finish(asm, p)


# --------------------------------------------------------------------------------------- electric_toothbrush


@generator("electric_toothbrush")
def electric_toothbrush(rng: np.random.Generator) -> Generated:
    """Frame: handle along z from z=0, neck and brush head at +z, bristles facing +x, the power button on
    the +x face of the handle where the thumb lies. Heads: 'round' (oscillating disc) or 'sonic' (oval)."""
    p = Params(rng)
    Lh = p.uniform("handle_length", 0.11, 0.14)
    rx = p.uniform("handle_depth", 0.024, 0.031) / 2
    ry = p.uniform("handle_width", 0.026, 0.034) / 2
    taper = p.uniform("top_taper", 0.6, 0.8)
    power = p.uniform("section_power", 2.0, 2.6)
    Ln = p.uniform("neck_length", 0.05, 0.07)
    rn = p.uniform("neck_radius", 0.0035, 0.0048)
    style = p.choice("head_style", ["round", "sonic"], [0.5, 0.5])
    bristle_len = p.uniform("bristle_length", 0.007, 0.01)
    sw_at = p.uniform("switch_at", 0.6, 0.75)
    has_mode = p.bool("has_mode_button", 0.45)
    t = xb.end_stations(22, 0.06, 0.12)
    z = t * Lh
    env = xb.round_ends(t, 0.06, 0.12, floor=0.45)
    sh = 1 - (1 - taper) * ex.power(np.clip((t - 0.55) / 0.45, 0, 1), 1.5)
    ax, ay = rx * sh * env, ry * sh * env
    asm = b.Assembly("electric_toothbrush")
    asm.add("handle", _handle_loft(z, ax, ay, power))
    z0 = Lh - 0.008
    z1 = Lh + Ln
    r_base = min(ax[-3], ay[-3]) * 0.85
    neck = b.lathe(np.array([[0, z0], [r_base, z0], [r_base * 0.85, z0 + 0.01], [rn * 1.25, z0 + Ln * 0.45],
                             [rn, z1 + 0.002], [0, z1 + 0.002]]), 28)
    asm.add("neck", neck)
    xh = 0.0
    if style == "round":
        rh = p.uniform("head_radius", 0.0065, 0.0085)
        zc = z1 + rh * 0.75
        disc = b.cylinder(rh, 0.006, axis="x", center=(xh, 0, zc), seg=28)
        back = b.capsule((xh - 0.001, 0, z1 - 0.004), (xh - 0.001, 0, zc), rn * 1.1, seg=16)
        tufts = [(0.0, 0.0)] + [
            (rh * 0.6 * ex.cos(a), rh * 0.6 * ex.sin(a)) for a in np.linspace(0, 2 * np.pi, 8, endpoint=False)
        ]
        pts = np.array([[xh + 0.0028, y, zc + zz] for y, zz in tufts])
        brist = xb.grid_pins(pts, np.tile([1.0, 0, 0], (len(pts), 1)), bristle_len, 0.0013, seg=8)
        asm.add("brush_head", disc, back, brist)
    else:
        hl = p.uniform("head_length", 0.02, 0.027)
        hw = p.uniform("head_width", 0.009, 0.012)
        zc = z1 + hl / 2 - 0.002
        plate = b.rounded_box((0.006, hw, hl), 0.0025, center=(xh, 0, zc), seg=10)
        tuft_pts: list[list[float]] = []
        for i in range(5):
            for j in (-1, 0, 1) if i % 2 == 0 else (-0.5, 0.5):
                tuft_pts.append([xh + 0.0028, j * hw * 0.3, zc - hl * 0.36 + i * hl * 0.18])
        pts = np.array(tuft_pts)
        brist = xb.grid_pins(pts, np.tile([1.0, 0, 0], (len(pts), 1)), bristle_len, 0.0012, seg=8)
        asm.add("brush_head", plate, brist)
    zs = Lh * sw_at
    sw_l = 0.032 if has_mode else 0.025
    half_w = min(float(np.interp(zs, z, ay)) * 0.62, 0.0105)
    pad = _front_patch(z, ax, ay, power, _Pad(zs - sw_l / 2, zs + sw_l / 2, half_w, delta=0.002))
    xs = _surface_x(z, ax, zs) + 0.002
    btn_r = p.uniform("button_radius", 0.0045, 0.006)
    btns = [b.scale(b.sphere(1.0, (0, 0, 0), seg=16), (0.003, btn_r, btn_r))]
    btns[0] = b.move(btns[0], (xs, 0, zs + (sw_l / 2 - btn_r - 0.002 if has_mode else 0.0)))
    if has_mode:
        btns.append(
            b.rounded_box(
                (0.004, btn_r * 1.4, btn_r * 0.9), 0.0015, center=(xs, 0, zs - sw_l / 2 + btn_r * 0.6 + 0.002), seg=6
            )
        )
    asm.add("switch", pad, btns)
    return finish(asm, p)


# ------------------------------------------------------------------------------------------------- scratcher


@generator("scratcher")
def scratcher(rng: np.random.Generator) -> Generated:
    """Frame: long axis z, handle at the -z end (z=0), the claw at +z curling toward +x: a palm that bends
    forward and 3-5 fingers that curl further. Shafts are plain or bamboo-like (nodes)."""
    p = Params(rng)
    total = p.uniform("length", 0.37, 0.48)
    hl = p.uniform("handle_length", 0.09, 0.13)
    rh = p.uniform("handle_radius", 0.008, 0.012)
    rs = p.uniform("shaft_radius", 0.0035, 0.0055)
    bamboo = p.bool("bamboo", 0.35)
    palm_len = p.uniform("palm_length", 0.035, 0.05)
    curl_deg = p.uniform("curl_deg", 28.0, 50.0)
    palm_w = p.uniform("palm_width", 0.03, 0.045)
    n_f = p.integer("fingers", 3, 5)
    finger_len = p.uniform("finger_length", 0.014, 0.024)
    finger_deg = p.uniform("finger_curl_deg", 25.0, 50.0)
    cup = p.uniform("palm_cup", 0.0, 0.004)
    curl_r = palm_len / np.radians(curl_deg)
    zs1 = total - palm_len * 0.8 - finger_len * 0.6
    prof = [[0, 0], [rh * 0.8, 0], [rh, 0.006], [rh * 1.08, hl * 0.4], [rh, hl * 0.85], [rh * 1.1, hl * 0.92],
            [rh * 1.1, hl], [rs, hl + 0.006], [0, hl + 0.006]]
    asm = b.Assembly("scratcher")
    asm.add("handle", b.lathe(np.array(prof), 48))
    shaft = [b.cylinder(rs, zs1 - hl + 0.004, center=(0, 0, (zs1 + hl) / 2), seg=28)]
    if bamboo:
        for k in range(1, 4):
            zk = hl + (zs1 - hl) * k / 4
            shaft.append(b.cylinder(rs * 1.3, 0.004, center=(0, 0, zk), seg=16))
    asm.add("shaft", shaft)
    # claw: a palm bending toward +x along an arc (x-z plane) from the shaft top, widening to palm_w,
    # slightly cupped (concave toward +x); fingers continue the curl on a tighter arc
    z0 = zs1 - 0.006
    th = np.radians(np.linspace(0, curl_deg, 12))
    path = np.column_stack([curl_r * (1 - ex.cos(th)), np.zeros_like(th), z0 + curl_r * ex.sin(th)])
    path = np.vstack([[0, 0, zs1 - 0.016], path])
    g = np.r_[0.0, np.clip(np.linspace(0, 1, len(th)) / 0.6, 0, 1)]
    wsc = rs * 2.2 + (palm_w - rs * 2.2) * ex.sin(g * np.pi / 2)
    # a shallow cupped section: a rounded rectangle bowed along u
    sec = b.rounded_rect(1.0, 1.0, 0.3, 3)
    sec = np.column_stack([sec[:, 0] - (cup / 0.0045) * 0.5 * (2 * sec[:, 1]) ** 2, sec[:, 1]])
    palm = b.sweep(path, sec, scale=np.column_stack([np.full(len(path), 0.0045), wsc]), up="x")
    fingers = []
    t1 = np.radians(curl_deg)
    p1 = np.array([curl_r * (1 - ex.cos(t1)), z0 + curl_r * ex.sin(t1)])
    rf_arc = finger_len / np.radians(finger_deg)
    c2 = p1 + rf_arc * np.array([ex.cos(t1), -ex.sin(t1)])
    phi = t1 + np.radians(np.linspace(0, finger_deg, 7))
    fp2 = c2[None, :] + rf_arc * np.column_stack([-ex.cos(phi), ex.sin(phi)])
    back = np.array([curl_r * (1 - ex.cos(t1 - 0.12)), z0 + curl_r * ex.sin(t1 - 0.12)])
    fp2 = np.vstack([back, fp2])
    for k in range(n_f):
        y = (k - (n_f - 1) / 2) * (palm_w - 0.007) / max(n_f - 1, 1)
        fp = np.column_stack(
            [fp2[:, 0] - (cup / 0.0045) * 0.5 * 0.0045 * (2 * y / palm_w) ** 2 * 2, np.full(len(fp2), y), fp2[:, 1]]
        )
        fl = finger_len * (1 - 0.25 * abs(2 * k / max(n_f - 1, 1) - 1))
        keep = np.r_[0, np.cumsum(ex.norm(np.diff(fp, axis=0), axis=1))] <= fl + 0.004
        fp = fp[keep]
        fingers.append(b.tube(fp, np.linspace(0.0032, 0.0025, len(fp)), seg=10, up="x"))
        fingers.append(b.sphere(0.0027, fp[-1], seg=10))
    asm.add("claw", palm, fingers)
    return finish(asm, p)


# ------------------------------------------------------------------------------------------------- hairbrush


@generator("hairbrush")
def hairbrush(rng: np.random.Generator) -> Generated:
    """Frame: handle along z from z=0, head at +z; 'paddle' heads are flat (thin along x) with a cushion and
    a field of pins on the +x face; 'round' heads are a barrel along z with pins all round."""
    p = Params(rng)
    style = p.choice("head_style", ["paddle", "round"], [0.6, 0.4])
    Lh = p.uniform("handle_length", 0.1, 0.13)
    hw = p.uniform("handle_width", 0.022, 0.03)
    ht = p.uniform("handle_thickness", 0.014, 0.02)
    pin_len = p.uniform("pin_length", 0.011, 0.017)
    ball_tips = p.bool("ball_tips", 0.5)
    asm = b.Assembly("hairbrush")
    if style == "paddle":
        Lp = p.uniform("head_length", 0.075, 0.105)
        Wp = p.uniform("head_width", 0.055, 0.085)
        Tp = p.uniform("head_thickness", 0.011, 0.016)
        squareness = p.uniform("head_squareness", 2.0, 4.0)
        t = np.linspace(0, 1, 20)
        z = Lh - 0.015 + t * (Lp + 0.015)
        u = np.clip(2 * t - 1, -1, 1)
        plan = ex.power(np.maximum(1 - ex.power(np.abs(u), squareness), 0.0), 1 / squareness)
        plan = np.maximum(plan, 0.12)
        neck_w = hw / 2 / (Wp / 2)
        plan = np.where(t < 0.5, np.maximum(plan, neck_w * (1 - t)), plan)
        ay = Wp / 2 * plan
        ax = np.full_like(z, Tp / 2) * ex.power(np.maximum(plan, 0.6), 0.3)
        head = _handle_loft(z, ax, ay, 3.0, m=40)
        asm.add("head", head)
        # cushion: a lower oval pad on the +x face
        zc0 = Lh + Lp * 0.08
        zc1 = Lh + Lp - 0.004
        tc = np.linspace(0, 1, 14)
        zc = zc0 + tc * (zc1 - zc0)
        uc = 2 * tc - 1
        planc = ex.power(np.maximum(1 - ex.power(np.abs(uc), squareness), 0.02), 1 / squareness)
        cush_w = np.interp(zc, z, ay) * 0.86 * np.maximum(planc, 0.25)
        xc = Tp / 2 * 0.8
        cush = xb.loft(np.column_stack([np.full_like(zc, xc), np.zeros_like(zc), zc]),
                       (np.full_like(zc, 0.0025), cush_w), frame=("x", "y"), power=2.6, m=32)
        # pins on a grid inside the cushion outline
        pin_pts: list[list[float]] = []
        nz = int(np.clip(round((zc1 - zc0) / 0.009), 7, 11))
        for i in range(nz):
            zq = zc0 + (zc1 - zc0) * (i + 0.5) / nz
            half = float(np.interp(zq, zc, cush_w)) - 0.004
            ny = int(max(1, np.floor(2 * half / 0.0092)))
            for j in range(ny + 1):
                y = -half + 2 * half * j / max(ny, 1) if ny > 0 else 0.0
                pin_pts.append([xc - 0.001, y + (0.002 if i % 2 else 0.0), zq])
        pts = np.array(pin_pts)
        dirs = np.tile([1.0, 0, 0], (len(pts), 1))
        pins = xb.grid_pins(pts, dirs, pin_len + 0.0025, 0.0009, seg=6, tip=0.0016 if ball_tips else 0.0)
        asm.add("bristles", cush, pins)
    else:
        Lr = p.uniform("head_length", 0.075, 0.1)
        rr = p.uniform("barrel_radius", 0.01, 0.016)
        zb0 = Lh - 0.006
        prof = np.array([[0, zb0], [hw * 0.5, zb0], [rr, zb0 + 0.012], [rr, zb0 + Lr - 0.004], [rr * 0.7, zb0 + Lr],
                         [0, zb0 + Lr]])
        asm.add("head", b.lathe(prof, 32))
        ring_pts: list[np.ndarray] = []
        ring_dirs: list[np.ndarray] = []
        n_al = int(np.clip(round((Lr - 0.02) / 0.009), 6, 9))
        n_ar = p.integer("pins_around", 8, 11)
        for i in range(n_al):
            zq = zb0 + 0.016 + (Lr - 0.024) * i / max(n_al - 1, 1)
            for j in range(n_ar):
                a = 2 * np.pi * (j + 0.5 * (i % 2)) / n_ar
                d = np.array([ex.cos(a), ex.sin(a), 0.0])
                ring_pts.append(d * (rr - 0.001) + np.array([0, 0, zq]))
                ring_dirs.append(d)
        pins = xb.grid_pins(
            np.array(ring_pts), np.array(ring_dirs), pin_len + 0.001, 0.0009, seg=6, tip=0.0016 if ball_tips else 0.0
        )
        asm.add("bristles", pins)
    t = xb.end_stations(18, 0.06, 0.0)
    zh = t * Lh
    env = xb.round_ends(t, 0.06, 0.0, floor=0.5)
    sw = 1 + 0.12 * ex.sin(np.pi * np.clip(t / 0.8, 0, 1)) - 0.15 * t ** 2
    asm.add("handle", _handle_loft(zh, ht / 2 * env * sw, hw / 2 * env * sw, 2.4))
    return finish(asm, p)


# --------------------------------------------------------------------------------------------------- perfume


@generator("perfume")
def perfume(rng: np.random.Generator) -> Generated:
    """Frame: upright along +z, base at z=0, the atomizer button on top with its nozzle toward +x; bodies are
    'round' (a body of revolution, from cylinder to flask or ball) or 'box' (a thick rounded glass block);
    the metal collar that crimps the pump onto the neck is optional."""
    p = Params(rng)
    style = p.choice("body_style", ["round", "box"], [0.5, 0.5])
    bh = p.uniform("body_height", 0.05, 0.1)
    has_collar = p.bool("has_collar", 0.55)
    rn = p.uniform("neck_radius", 0.0055, 0.0075)
    ra = p.uniform("atomizer_radius", 0.0065, 0.009)
    ah = p.uniform("atomizer_height", 0.009, 0.013)
    asm = b.Assembly("perfume")
    if style == "round":
        r = p.uniform("body_radius", 0.022, 0.04)
        bulge = p.uniform("bulge", -0.05, 0.3)
        sh = p.uniform("shoulder", 0.12, 0.35)
        zz = np.linspace(0, 1, 16)
        rr = r * (1 + bulge * ex.sin(np.pi * zz) - 0.0 * zz)
        top = zz > 1 - sh
        tt = np.clip((zz - (1 - sh)) / sh, 0, 1)
        rr = np.where(top, rn * 1.3 + (rr - rn * 1.3) * ex.cos(tt * np.pi / 2), rr)
        prof = np.r_[
            [[0, 0], [r * 0.9, 0], [r * 0.98, 0.002]], np.column_stack([rr, 0.004 + zz * (bh - 0.004)])[1:], [[0, bh]]
        ]
        body = b.lathe(prof, 64)
    else:
        wb = p.uniform("body_width", 0.04, 0.075)
        db = p.uniform("body_depth", 0.022, 0.04)
        pw = p.uniform("section_power", 3.0, 6.0)
        t = xb.end_stations(18, 0.05, 0.08)
        zs = t * bh
        env = xb.round_ends(t, 0.05, 0.08, floor=0.75)
        body = xb.loft(np.column_stack([np.zeros_like(zs), np.zeros_like(zs), zs]), (db / 2 * env, wb / 2 * env),
                       frame=("x", "y"), power=pw, m=56)
    neck_h = 0.006
    neck = b.cylinder(rn, neck_h + 0.004, center=(0, 0, bh + neck_h / 2 - 0.002), seg=28)
    asm.add("body", body, neck)
    z = bh + neck_h
    if has_collar:
        rc = p.uniform("collar_radius", 0.009, 0.014)
        hc = p.uniform("collar_height", 0.007, 0.014)
        e = 0.001
        collar = b.lathe(np.array([[0, z - neck_h - 0.001], [rc, z - neck_h - 0.001], [rc, z - neck_h + hc - e],
                                   [rc - e, z - neck_h + hc], [0, z - neck_h + hc]]), 40)
        asm.add("collar", collar)
        z = z - neck_h + hc
    stem = b.cylinder(0.002, 0.004, center=(0, 0, z + 0.0015), seg=12)
    za = z + 0.0025
    e = 0.0015
    btn = b.lathe(np.array([[0, za], [ra - e * 0.5, za], [ra, za + e], [ra, za + ah - e], [ra - e, za + ah],
                            [0, za + ah + 0.0005]]), 36)
    nozzle = b.cylinder(0.0018, 0.002, axis="x", center=(ra, 0, za + ah * 0.6), seg=12)
    asm.add("atomizer", stem, btn, nozzle)
    return finish(asm, p)


# -------------------------------------------------------------------------------------------------- tweezers


@generator("tweezers")
def tweezers(rng: np.random.Generator) -> Generated:
    """Frame: the joint at -z (z=0), tips at +z; the two flat arms spread along x (their flat faces normal to
    x) and are ``width`` wide along y. Tips: 'pointed', 'slant' or 'flat'."""
    p = Params(rng)
    L = p.uniform("length", 0.085, 0.13)
    w = p.uniform("arm_width", 0.0065, 0.0095)
    th = p.uniform("arm_thickness", 0.0008, 0.0012)
    spread = p.uniform("spread", 0.01, 0.017)
    jl = p.uniform("joint_length", 0.012, 0.02)
    tip_style = p.choice("tip_style", ["pointed", "slant", "flat"])
    tip_len = p.uniform("tip_length", 0.016, 0.024)
    bulge_at = p.uniform("widest_at", 0.55, 0.75)
    tip_w = {"pointed": 0.0012, "slant": 0.003, "flat": 0.0035}[tip_style]
    asm = b.Assembly("tweezers")
    e = min(0.002, jl * 0.2)
    jx = 2 * th + 0.0012
    joint = b.rounded_box((jx, w, jl), min(jx * 0.45, 0.001), center=(0, 0, jl / 2), seg=8)
    asm.add("joint", joint)
    arms, tips = [], []
    for sgn in (1.0, -1.0):
        x0 = sgn * (th / 2 + 0.0003)
        ctrl = np.array(
            [
                [x0, jl * 0.4],
                [x0, jl + 0.01],
                [sgn * spread / 2, L * bulge_at],
                [sgn * spread / 2 * 0.85, L * 0.85],
                [sgn * 0.0004, L],
            ]
        )
        path2 = b.bezier(ctrl, 40)
        path = np.column_stack([path2[:, 0], np.zeros(len(path2)), path2[:, 1]])
        s = np.r_[0, np.cumsum(ex.norm(np.diff(path, axis=0), axis=1))]
        s /= s[-1]
        zt = path[:, 2]
        wv = np.where(
            zt < L - tip_len, w, w + (tip_w - w) * ex.power(np.clip((zt - (L - tip_len)) / tip_len, 0, 1), 0.8)
        )
        wv = np.where(
            zt > L - tip_len - 0.02,
            np.minimum(wv, w + (tip_w - w) * np.clip((zt - (L - tip_len - 0.02)) / (tip_len + 0.02), 0, 1)),
            wv,
        )
        sec = b.rounded_rect(1.0, 1.0, 0.3, 3)
        scl = np.column_stack([np.full(len(path), th), wv])
        k = int(np.searchsorted(zt, L - tip_len))
        arms.append(b.sweep(path[: k + 2], sec, scale=scl[: k + 2], up="x"))
        tip = b.sweep(path[k - 1:], sec, scale=scl[k - 1:] * np.array([1.04, 1.04]), up="x")
        if tip_style == "slant":
            cut = b.rotate(b.box((0.04, 0.04, 0.04), (0, 0, L + 0.02)), "x", 30.0, about=(0, 0, L - 0.0015))
            tip = b.difference(tip, cut)
        tips.append(tip)
    asm.add("arms", arms)
    asm.add("tips", tips)
    del e, s
    return finish(asm, p)
