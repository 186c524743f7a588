"""Generators for powered hand-held devices: mouse, gun, barcode_scanner, hair_dryer, flashlight,
microphone, remote_control, camera.

Frames (see each docstring): pistols (gun, barcode_scanner, hair_dryer) have the barrel / head / nozzle
toward +x, the grip down (-z) and raked back, the trigger or switch in front (+x) of the grip; sticks
(flashlight, microphone, remote_control) have their long axis along z, head / window at +z and the thumb
control on the +x face; the mouse has its front (buttons) toward +x, left button on +y; the camera's long
axis is x with the lens toward +y, grip on the +x end and the shutter on top.

Over 500 lines because it holds the whole electronics family of generators, each a short recipe over the
shared blocks.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ccfg.kg.catalog.shapes import _extra_blocks as xb
from ccfg.kg.catalog.shapes import blocks as b
from ccfg.kg.catalog.shapes import exact as ex
from ccfg.kg.catalog.shapes.registry import Generated, Params, finish, generator


def _dir_xz(deg_from_down: float) -> np.ndarray:
    """Unit vector pointing down (-z), tilted back toward -x by ``deg_from_down``."""
    t = np.radians(deg_from_down)
    return np.array([-ex.sin(t), 0.0, -ex.cos(t)])


@dataclass(frozen=True, kw_only=True)
class _GripForm:
    """A pistol grip's form besides its size: palm ``swell``, ``bottom_flare``, ``taper`` (end scale),
    ``n`` stations of ``m`` points, superellipse ``power``, and ``delta`` (metres) added to every half-axis."""

    swell: float = 0.06
    bottom_flare: float = 0.0
    taper: float = 0.9
    n: int = 16
    m: int = 24
    power: float = 2.4
    delta: float = 0.0


def _pistol_grip(top: np.ndarray, rake_deg: float, length: float, depth: float, width: float,
                 form: _GripForm = _GripForm()) -> tuple[b.Solid, np.ndarray, np.ndarray]:
    """A grip from ``top`` going down, raked back by ``rake_deg``: superellipse sections ``depth`` (in the
    x-z plane, across the axis) by ``width`` (y), a palm swell, a rounded bottom (``form``). Returns (solid,
    axis direction, front direction)."""
    swell, bottom_flare, taper, n, m = form.swell, form.bottom_flare, form.taper, form.n, form.m
    power, delta = form.power, form.delta
    d = _dir_xz(rake_deg)
    front = np.array([-d[2], 0.0, d[0]])  # perpendicular to the axis, toward +x
    front = front if front[0] > 0 else -front
    t = xb.end_stations(n, 0.0, 0.1)
    env = xb.round_ends(t, 0.0, 0.1, floor=0.35)
    prof = (1 + swell * ex.sin(np.pi * np.clip(t / 0.9, 0, 1)) + bottom_flare * np.clip((t - 0.8) / 0.2, 0, 1) ** 2)
    prof = prof * (1 - (1 - taper) * t)
    centers = top[None, :] + (t * length)[:, None] * d[None, :]
    s = xb.loft(centers, (depth / 2 * prof * env + delta, width / 2 * prof * env + delta), frame=(front, "y"),
                power=power, m=m)
    return s, d, front


def _local_box(origin: np.ndarray, u: np.ndarray, w: np.ndarray, lo: tuple, hi: tuple) -> b.Solid:
    """A box given by (u, y, w) bounds in the frame (u, y, w) at ``origin`` (u, w in the x-z plane)."""
    lo_, hi_ = np.asarray(lo, float), np.asarray(hi, float)
    bx = b.box(hi_ - lo_, (lo_ + hi_) / 2)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2] = u, (0, 1, 0), w
    m[:3, 3] = origin
    return b.transform(bx, m)


def _curved_bar(ctrl_xz: b.Points, thick_x: float, width_y: float, n: int = 14, r: float | None = None) -> b.Solid:
    """A bar (trigger, guard) swept along a Bezier in the x-z plane with a rounded-rectangle section."""
    path2 = b.bezier(np.asarray(ctrl_xz, float), n)
    path = np.column_stack([path2[:, 0], np.zeros(len(path2)), path2[:, 1]])
    rr = min(thick_x, width_y) * 0.4 if r is None else r
    return b.sweep(path, b.rounded_rect(thick_x, width_y, rr, 3), up="y")


# ------------------------------------------------------------------------------------------------- mouse


@generator("mouse")
def mouse(rng: np.random.Generator) -> Generated:
    """Frame: z up, front (buttons, cable end) toward +x, left button on +y; a low body with a flat bottom
    at z=0, the two buttons are separate raised shells over the front top, split along y=0, the scroll
    wheel (optional) in the gap between them."""
    p = Params(rng)
    L = p.uniform("length", 0.103, 0.127)
    W = p.uniform("width", 0.054, 0.068)
    H = p.uniform("height", 0.031, 0.041)
    hump = p.uniform("hump_at", 0.3, 0.45)
    front_w = p.uniform("front_width", 0.72, 0.92)
    split = p.uniform("button_split", 0.42, 0.56)
    power = p.uniform("section_power", 2.2, 3.0)
    has_wheel = p.bool("has_wheel", 0.6)
    gap = p.uniform("button_gap", 0.0012, 0.0025)
    t = xb.end_stations(34, 0.16, 0.12)
    x = -L / 2 + t * L
    taper = 1 - (1 - front_w) * ex.power(np.clip((t - 0.4) / 0.6, 0, 1), 1.3)
    env = xb.round_ends(t, 0.16, 0.12, floor=0.05)
    w = W / 2 * taper * env
    h = np.where(
        t < hump,
        0.5 + 0.5 * ex.sin(np.pi / 2 * t / hump),
        0.4 + 0.6 * ex.power(np.clip(ex.cos(np.pi / 2 * np.clip((t - hump) / (1 - hump), 0, 1)), 0, 1), 0.9),
    )
    h = H * h * np.sqrt(env) - 0.004
    bot = 0.004
    centers = np.column_stack([x, np.zeros_like(x), np.full_like(x, bot)])

    def shell(delta: float) -> b.Solid:
        return xb.loft(centers, (w + delta, np.maximum(h, 0.002) + delta, np.full_like(x, bot) + min(delta, 0.0005)),
                       frame=("y", "z"), power=power, m=40)

    body = shell(0.0)
    asm = b.Assembly("mouse")
    asm.add("body", body)
    outer = shell(0.0016)
    wheel_w = p.uniform("wheel_width", 0.007, 0.009) if has_wheel else 0.0
    half_gap = (wheel_w / 2 + 0.0012) if has_wheel else gap / 2
    xs = -L / 2 + split * L
    i_s = np.searchsorted(x, xs)
    za = bot + h[i_s] * 0.45
    zb = bot + h[-3] * 0.2
    region_outline = np.array([[xs, za], [L / 2 + 0.01, zb], [L / 2 + 0.01, 0.1], [xs, 0.1]])
    for name, sgn in (("left_button", 1.0), ("right_button", -1.0)):
        yc = sgn * (half_gap + W / 2)
        region = b.plate(region_outline, W, center_y=yc)
        asm.add(name, b.intersection(outer, region))
    if has_wheel:
        r_w = p.uniform("wheel_radius", 0.009, 0.011)
        xw = xs + (L / 2 - xs) * 0.28
        zt = bot + np.interp(xw, x, h) + 0.0016
        asm.cut(b.box((2 * r_w + 0.003, wheel_w + 0.0016, 0.02), (xw, 0, zt - 0.006 + 0.01)), "wheel")
        e = 0.0012
        prof = np.array([[0, -wheel_w / 2], [r_w - e, -wheel_w / 2], [r_w, -wheel_w / 2 + e], [r_w, wheel_w / 2 - e],
                         [r_w - e, wheel_w / 2], [0, wheel_w / 2]])
        wheel = b.rotate(b.lathe(prof, 28), "x", 90)
        asm.add("wheel", b.move(wheel, (xw, 0, zt + 0.0045 - r_w)))
    return finish(asm, p)


# --------------------------------------------------------------------------------------------------- gun


@generator("gun")
def gun(rng: np.random.Generator) -> Generated:
    """Frame: barrel along +x (muzzle at +x), grip down and raked back, trigger under the barrel just in
    front of the grip, optional trigger guard looping from the frame to the grip front; thin along y.
    Styles: a slide pistol or a revolver (cylinder, round barrel, ejector housing, hammer)."""
    p = Params(rng)
    style = p.choice("style", ["pistol", "revolver"], [0.65, 0.35])
    L = p.uniform("length", 0.165, 0.21) if style == "pistol" else p.uniform("length", 0.2, 0.265)
    grip_len = p.uniform("grip_length", 0.08, 0.105)
    rake = p.uniform("grip_rake_deg", 10.0, 24.0) + (6.0 if style == "revolver" else 0.0)
    gd = p.uniform("grip_depth", 0.04, 0.05)
    gw = p.uniform("grip_width", 0.025, 0.031)
    trig_gap = p.uniform("trigger_offset", 0.012, 0.02)
    has_guard = p.bool("has_trigger_guard", 0.65)
    asm = b.Assembly("gun")
    xb_ = -0.018  # back end of the barrel block, behind the grip top
    if style == "pistol":
        hs = p.uniform("slide_height", 0.026, 0.034)
        ws = p.uniform("slide_width", 0.022, 0.028)
        hf = p.uniform("frame_height", 0.009, 0.014)
        xf = xb_ + L - 0.006
        slide = b.rounded_box((xf - xb_, ws, hs), 0.004, center=((xf + xb_) / 2, 0, hs / 2), seg=20)
        muzzle = b.cylinder(0.0065, 0.012, axis="x", center=(xf, 0, hs * 0.45), seg=20)
        sights = [
            b.box((0.006, 0.004, 0.004), (xf - 0.01, 0, hs + 0.001)),
            b.box((0.007, 0.012, 0.004), (xb_ + 0.01, 0, hs + 0.001)),
        ]
        x_frame0 = xb_ + 0.01
        frame = b.rounded_box(
            (xf - 0.012 - x_frame0, ws * 0.92, hf + 0.006),
            0.003,
            center=((xf - 0.012 + x_frame0) / 2, 0, -hf / 2 + 0.002),
        )
        asm.add("barrel", slide, muzzle, sights, frame)
        z_bottom = -hf
    else:
        rb = p.uniform("barrel_radius", 0.0075, 0.0105)
        rc = p.uniform("cylinder_radius", 0.016, 0.02)
        xc0 = 0.012
        lc = 0.036
        frame_h = 2 * rc + 0.008
        zc = frame_h / 2 - 0.004
        frame = b.rounded_box((lc + 0.03, gw * 0.9, frame_h), 0.004, center=(xc0 + lc / 2 - 0.006, 0, zc))
        cyl = b.cylinder(rc, lc, axis="x", center=(xc0 + lc / 2, 0, zc), seg=28)
        flutes = [
            b.cylinder(
                rc * 0.22, lc * 0.7, axis="x", center=(xc0 + lc / 2, rc * ex.cos(a), zc + rc * ex.sin(a)), seg=10
            )
            for a in np.linspace(0, 2 * np.pi, 6, endpoint=False)
        ]
        cyl = b.difference(cyl, flutes)
        xf = xb_ + L - 0.004
        x0b = xc0 + lc - 0.004
        barrel = b.cylinder(rb, xf - x0b, axis="x", center=((xf + x0b) / 2, 0, zc + rc - rb - 0.002), seg=24)
        rib = b.box((xf - x0b, rb * 0.9, 0.005), ((xf + x0b) / 2, 0, zc + rc - 0.002))
        ejector = b.cylinder(
            rb * 0.6, (xf - x0b) * 0.6, axis="x", center=(x0b + (xf - x0b) * 0.3, 0, zc + rc - 2 * rb - 0.002), seg=16
        )
        back = b.rounded_box((0.03, gw * 0.85, frame_h * 0.8), 0.005, center=(xb_ + 0.017, 0, zc - frame_h * 0.05))
        hammer = b.rotate(
            b.box((0.008, 0.006, 0.016), (xb_ + 0.006, 0, zc + frame_h * 0.45)),
            "y",
            -25,
            about=(xb_ + 0.01, 0, zc + frame_h * 0.3),
        )
        asm.add("barrel", frame, cyl, barrel, rib, ejector, back, hammer)
        z_bottom = 0.0
    top = np.array([-0.002, 0.0, z_bottom + 0.006])
    grip, d, front = _pistol_grip(top, rake, grip_len, gd, gw, _GripForm(swell=0.05, n=22, m=36))
    asm.add("grip", grip)
    grip_front_x = top[0] + gd / 2 * front[0]
    xt = grip_front_x + trig_gap + 0.004
    z0 = z_bottom + 0.004
    trig_len = p.uniform("trigger_length", 0.025, 0.031)
    trig_w = p.uniform("trigger_width", 0.013, 0.015)
    trig = _curved_bar([[xt, z0], [xt - 0.007, z0 - trig_len * 0.55], [xt + 0.003, z0 - trig_len]], 0.0105, trig_w)
    asm.add("trigger", trig)
    if has_guard:
        xg = xt + 0.017
        zg = z0 - trig_len - 0.006
        zb_ = zg - 0.002
        # where the guard meets the grip front at height zb_
        s = (top[2] - zb_) / -d[2]
        xgrip = top[0] + s * d[0] + gd / 2 * front[0] - 0.005
        guard = _curved_bar(
            [[xg, z0 + 0.003], [xg + 0.004, zg - 0.004], [xg - 0.01, zb_ - 0.003], [xgrip, zb_]], 0.005, 0.009, n=18
        )
        asm.add("trigger_guard", guard)
    return finish(asm, p)


# ------------------------------------------------------------------------------------------ barcode_scanner


@generator("barcode_scanner")
def barcode_scanner(rng: np.random.Generator) -> Generated:
    """Frame: pistol; the head runs along +x and flares to the scan window at its +x end, the grip goes
    down and back from under the head's rear half, a large trigger sits on the grip front just under the
    head."""
    p = Params(rng)
    head_len = p.uniform("head_length", 0.115, 0.15)
    head_w0 = p.uniform("head_rear_width", 0.034, 0.042)
    head_w1 = p.uniform("window_width", 0.058, 0.078)
    head_h0 = p.uniform("head_rear_height", 0.034, 0.042)
    head_h1 = p.uniform("window_height", 0.042, 0.056)
    tilt = p.uniform("head_tilt_deg", 0.0, 12.0)
    grip_len = p.uniform("grip_length", 0.095, 0.12)
    rake = p.uniform("grip_rake_deg", 12.0, 28.0)
    gd = p.uniform("grip_depth", 0.034, 0.042)
    gw = p.uniform("grip_width", 0.028, 0.034)
    trig_len = p.uniform("trigger_length", 0.026, 0.034)
    power = p.uniform("head_power", 2.4, 3.6)
    flare = p.uniform("base_flare", 0.0, 0.25)
    t = xb.end_stations(22, 0.14, 0.05)
    x = -0.03 + t * head_len
    env = xb.round_ends(t, 0.14, 0.05, floor=0.3)
    g = ex.power(t, 1.6)
    wy = (head_w0 + (head_w1 - head_w0) * g) / 2
    hz = (head_h0 + (head_h1 - head_h0) * g) / 2
    zc = head_h0 / 2 + ex.tan(np.radians(tilt)) * (x - x[0])
    centers = np.column_stack([x, np.zeros_like(x), zc])
    head = xb.loft(centers, (wy * env, hz * env), frame=("y", "z"), power=power, m=32)
    asm = b.Assembly("barcode_scanner")
    window = b.box((0.004, head_w1 * 0.8, head_h1 * 0.7), (x[-1] - 0.0015, 0, zc[-1]))
    asm.add("head", head, window)
    top = np.array([0.0, 0.0, 0.01])
    grip, d, front = _pistol_grip(top, rake, grip_len, gd, gw, _GripForm(swell=0.04, bottom_flare=flare, taper=0.95))
    asm.add("grip", grip)
    xt = top[0] + gd / 2 * front[0] - 0.002
    z0 = 0.006
    trig = _curved_bar(
        [[xt, z0], [xt + 0.008, z0 - trig_len * 0.5], [xt + 0.001, z0 - trig_len]], 0.011, min(gw * 0.75, 0.024)
    )
    asm.add("trigger", trig)
    return finish(asm, p)


# ----------------------------------------------------------------------------------------------- hair_dryer


@generator("hair_dryer")
def hair_dryer(rng: np.random.Generator) -> Generated:
    """Frame: the body is a cylinder along x with the air intake at -x and the nozzle toward +x, the handle
    goes down from under the body, the slide switch panel on the handle's front (+x) face where the index
    finger lies. Nozzle styles: a flat concentrator or a round cone."""
    p = Params(rng)
    rb = p.uniform("body_radius", 0.034, 0.045)
    Lb = p.uniform("body_length", 0.1, 0.15)
    bulge = p.uniform("body_bulge", 0.0, 0.12)
    nozzle_style = p.choice("nozzle_style", ["flat", "round"], [0.6, 0.4])
    Ln = p.uniform("nozzle_length", 0.04, 0.065)
    hl = p.uniform("handle_length", 0.08, 0.11)
    rake = p.uniform("handle_rake_deg", -4.0, 14.0)
    hd = p.uniform("handle_depth", 0.032, 0.04)
    hw = p.uniform("handle_width", 0.028, 0.034)
    h_at = p.uniform("handle_at", 0.3, 0.5)
    sw_len = p.uniform("switch_length", 0.035, 0.05)
    two_sliders = p.bool("two_sliders", 0.5)
    # body of revolution along z, then turned to x
    zz = np.linspace(0, 1, 14)
    rr = rb * (1 + bulge * ex.sin(np.pi * zz)) * (1 - 0.18 * ex.power(zz, 3))
    e = 0.006
    prof = np.r_[[[0, 0.004], [rb * 0.72, 0.004], [rb * 0.72, 0.0], [rb * 0.9, 0.0], [rb - e * 0.3, e * 0.2]],
                 np.column_stack([rr, e + zz * (Lb - e)])[1:], [[0, Lb]]]
    body = b.rotate(b.lathe(prof, 48), "y", 90)
    grille = [b.box((0.006, rb * 1.4, 0.0022), (0.002, 0, k)) for k in np.linspace(-rb * 0.55, rb * 0.55, 5)]
    asm = b.Assembly("hair_dryer")
    asm.add("body", body, grille)
    r_end = rr[-1]
    if nozzle_style == "flat":
        nw = p.uniform("slot_width", 0.048, 0.064) / 2
        nh = p.uniform("slot_height", 0.011, 0.017) / 2
        t = np.linspace(0, 1, 12)
        x = Lb - 0.006 + t * Ln
        a = r_end * 0.95 + (nw - r_end * 0.95) * ex.power(t, 0.8)
        bb = r_end * 0.95 + (nh - r_end * 0.95) * ex.sin(t * np.pi / 2)
        pw = 2.0 + 2.5 * t
        noz = xb.loft(np.column_stack([x, np.zeros_like(x), np.zeros_like(x)]), (a, bb), frame=("y", "z"), power=pw,
                      m=40)
    else:
        rtip = p.uniform("nozzle_tip_radius", 0.55, 0.75) * r_end
        prof = np.array(
            [[0, 0], [r_end * 0.95, 0], [rtip, Ln - 0.004], [rtip + 0.002, Ln - 0.003], [rtip + 0.002, Ln], [0, Ln]]
        )
        noz = b.move(b.rotate(b.lathe(prof, 40), "y", 90), (Lb - 0.006, 0, 0))
    asm.add("nozzle", noz)
    top = np.array([h_at * Lb + hd * 0.2, 0.0, -rb * 0.6])
    form = _GripForm(swell=0.03, taper=0.88, bottom_flare=0.12)
    handle, d, front = _pistol_grip(top, rake, hl + rb * 0.4, hd, hw, form)
    relief = b.capsule(top + d * (hl + rb * 0.4 - 0.004), top + d * (hl + rb * 0.4 + 0.012), 0.0055, 0.004, seg=16)
    asm.add("handle", handle, relief)
    # switch: a panel hugging the front third of the handle just below the body, with slider knobs
    s0 = rb * 0.4 + 0.004
    hl_all = hl + rb * 0.4
    shell, _, _ = _pistol_grip(top, rake, hl_all, hd, hw,
                                _GripForm(swell=0.03, taper=0.88, bottom_flare=0.12, delta=0.0025))
    region = _local_box(top, front, d, (hd * 0.12, -hw, s0), (hd, hw, s0 + sw_len))
    parts = [b.intersection(shell, region)]
    n_k = 2 if two_sliders else 1
    sw_w = min(hw * 0.5, 0.016)
    for k in range(n_k):
        sk = s0 + sw_len * ((0.3 + 0.4 * k) if n_k == 2 else 0.45)
        knob = _local_box(
            top, front, d, (hd / 2 - 0.001, -sw_w / 2, sk - 0.005), (hd / 2 + 0.0055, sw_w / 2, sk + 0.005)
        )
        parts.append(knob)
    asm.add("switch", parts)
    return finish(asm, p)


# ----------------------------------------------------------------------------------------------- flashlight


@generator("flashlight")
def flashlight(rng: np.random.Generator) -> Generated:
    """Frame: long axis z, head (reflector, lens) at +z, tail at z=0, a switch housing with a button on the
    +x face of the body where the thumb lies. Head styles: flared (cone to a wide bezel) or straight."""
    p = Params(rng)
    L = p.uniform("length", 0.13, 0.29)
    rb = p.uniform("body_radius", 0.011, 0.019) * (0.8 + 0.2 * L / 0.2)
    style = p.choice("head_style", ["flared", "straight"], [0.6, 0.4])
    rh = rb * (p.uniform("head_ratio", 1.3, 1.8) if style == "flared" else p.uniform("head_ratio", 1.05, 1.18))
    head_len = p.uniform("head_length", 0.028, 0.05) * (0.7 + 0.3 * L / 0.2)
    sw_at = p.uniform("switch_at", 0.45, 0.7)
    grooves = p.integer("grip_grooves", 0, 5)
    tail_len = p.uniform("tail_length", 0.012, 0.022)
    zb = L - head_len
    e = 0.0015
    prof = [[0, 0], [rb + 0.0006 - e, 0], [rb + 0.0006, e], [rb + 0.0006, tail_len], [rb, tail_len + 0.001]]
    g0, g1 = tail_len + 0.01, zb * 0.45
    for k in range(grooves):
        zc = g0 + (g1 - g0) * (k + 0.5) / max(grooves, 1)
        prof += [[rb, zc - 0.002], [rb - 0.0008, zc - 0.001], [rb - 0.0008, zc + 0.001], [rb, zc + 0.002]]
    prof += [[rb, zb + 0.003], [0, zb + 0.003]]
    body = b.lathe(np.array(prof), 56)
    flare = head_len * (0.45 if style == "flared" else 0.15)
    hp = [[0, zb - 0.002], [rb, zb - 0.002]]
    for t in np.linspace(0, 1, 7)[1:]:
        hp.append([rb + (rh - rb) * (0.5 - 0.5 * ex.cos(np.pi * t)), zb + flare * t])
    hp += [[rh, L - 0.0015], [rh - 0.0012, L], [rh - 0.003, L], [rh - 0.003, L - 0.002], [0, L - 0.002]]
    head = b.lathe(np.array(hp), 64)
    asm = b.Assembly("flashlight")
    asm.add("body", body)
    asm.add("head", head)
    zs = tail_len + (zb - tail_len) * sw_at
    sw_l = p.uniform("switch_length", 0.026, 0.036) * (0.85 + 0.15 * L / 0.2)
    arc = p.uniform("switch_arc_deg", 65.0, 95.0)
    housing = xb.saddle((rb - 0.002, rb + 0.003), (zs - sw_l / 2, zs + sw_l / 2), arc, 0.0, seg=12, edge=0.0012)
    btn_r = min(sw_l * 0.3, rb * 0.6)
    button = b.scale(b.sphere(1.0, seg=16), (0.004, btn_r, btn_r))
    button = b.move(button, (rb + 0.003, 0, zs))
    asm.add("switch", housing, button)
    return finish(asm, p)


# ----------------------------------------------------------------------------------------------- microphone


@generator("microphone")
def microphone(rng: np.random.Generator) -> Generated:
    """Frame: long axis z, connector end at z=0, the grille head at +z (ball or capsule), an on/off slide
    switch on the +x face of the handle, mid-handle under the thumb."""
    p = Params(rng)
    hl = p.uniform("handle_length", 0.12, 0.165)
    r0 = p.uniform("bottom_radius", 0.01, 0.013)
    r1 = p.uniform("top_radius", 0.016, 0.021)
    head_style = p.choice("head_style", ["ball", "capsule"], [0.65, 0.35])
    rg = p.uniform("grille_radius", 0.022, 0.029)
    band_h = p.uniform("band_height", 0.008, 0.016)
    sw_at = p.uniform("switch_at", 0.45, 0.65)
    concave = p.uniform("concave", 0.0, 0.12)
    zz = np.linspace(0, 1, 16)
    rr = r0 + (r1 - r0) * ex.power(zz, 1.3) - concave * (r1 - r0) * ex.sin(np.pi * zz)
    prof = np.r_[[[0, 0], [r0 * 0.8, 0], [r0, 0.003]], np.column_stack([rr, zz * hl])[1:], [[0, hl]]]
    handle = b.lathe(prof, 40)
    asm = b.Assembly("microphone")
    asm.add("handle", handle)
    zb = hl - 0.004
    rband = max(r1 + 0.002, rg * 0.82)
    band = b.lathe(
        np.array([[0, zb], [r1, zb], [rband, zb + band_h * 0.4], [rband, zb + band_h], [0, zb + band_h]]), 40
    )
    if head_style == "ball":
        grille = b.sphere(rg, (0, 0, zb + band_h + rg * 0.72), seg=40)
    else:
        hc = p.uniform("capsule_height", 0.025, 0.04)
        grille = b.capsule((0, 0, zb + band_h + rg * 0.5), (0, 0, zb + band_h + hc), rg * 0.9, seg=40)
    asm.add("head", band, grille)
    zs = hl * sw_at
    sw_l = p.uniform("switch_length", 0.03, 0.04)
    r_at = r0 + (r1 - r0) * sw_at ** 1.3 - concave * (r1 - r0) * ex.sin(np.pi * sw_at)
    arc = p.uniform("switch_arc_deg", 60.0, 85.0)
    plate = xb.saddle((r_at - 0.003, r_at + 0.0025), (zs - sw_l / 2, zs + sw_l / 2), arc, 0.0, seg=10, edge=0.001)
    knob = b.rounded_box((0.008, r_at * 0.6, 0.011), 0.002, center=(r_at + 0.0035, 0, zs + sw_l * 0.15), seg=8)
    asm.add("switch", plate, knob)
    return finish(asm, p)


# ------------------------------------------------------------------------------------------- remote_control


@generator("remote_control")
def remote_control(rng: np.random.Generator) -> Generated:
    """Frame: long axis z, the IR window at the +z end, buttons on the +x face (the face the thumb sees),
    thin along x. Layouts vary: power button, optional D-pad ring, a grid of keys, optional rockers."""
    p = Params(rng)
    L = p.uniform("length", 0.145, 0.215)
    W = p.uniform("width", 0.038, 0.054)
    T = p.uniform("thickness", 0.016, 0.024)
    waist = p.uniform("waist", 0.0, 0.1)
    power = p.uniform("section_power", 2.6, 4.0)
    key = p.uniform("key_size", 0.0075, 0.0095)
    rows = p.integer("key_rows", 3, 5)
    has_dpad = p.bool("has_dpad", 0.6)
    has_rockers = p.bool("has_rockers", 0.5)
    win = p.uniform("window_length", 0.008, 0.014)
    zw = L - win
    t = np.unique(np.r_[xb.end_stations(24, 0.04, 0.05), np.linspace(zw / L, 1, 8)])
    z = t * L
    env = xb.round_ends(t, 0.04, 0.05, floor=0.5)
    wf = 1 - waist * ex.sin(np.pi * np.clip((t - 0.2) / 0.6, 0, 1)) ** 2
    th = T / 2 * (1 + 0.15 * (1 - t))
    centers = np.column_stack([np.zeros_like(z), np.zeros_like(z), z])
    lo = z <= zw + 1e-9
    hi = z >= zw - 1e-9
    body = xb.loft(centers[lo], ((th * env)[lo], (W / 2 * wf * env)[lo]), frame=("x", "y"), power=power, m=36)
    cap = xb.loft(centers[hi], ((th * env)[hi] + 0.0003, (W / 2 * wf * env)[hi] + 0.0003), frame=("x", "y"),
                  power=power, m=36)
    asm = b.Assembly("remote_control")
    asm.add("body", body)
    asm.add("ir_window", cap)

    def face_x(y: float, zq: float) -> float:
        a = np.interp(zq, z, th * env)
        bb = np.interp(zq, z, W / 2 * wf * env)
        return float(a * ex.power(max(1 - ex.power(abs(y / bb), power), 0.0), 1 / power))

    keys = []

    def rect_key(y: float, zq: float, w: float, h: float) -> None:
        x0 = face_x(y, zq)
        s = b.plate(b.rounded_rect(w, h, min(w, h) * 0.3, 2), 0.003, center_y=x0 + 0.0008, plane="yz")
        keys.append(b.move(s, (0, y, zq)))

    def round_key(y: float, zq: float, r: float) -> None:
        x0 = face_x(y, zq)
        keys.append(b.cylinder(r, 0.003, axis="x", center=(x0 + 0.0008, y, zq), seg=14))

    zc = L - win - 0.012
    round_key(W * 0.25, zc, 0.0045)  # power
    rect_key(-W * 0.18, zc, key * 1.2, key * 0.7)
    zc -= 0.016
    if has_dpad:
        rd = min(W * 0.34, 0.017)
        x0 = face_x(0, zc - rd)
        ring = b.lathe(np.array([[rd * 0.55, 0], [rd, 0], [rd, 0.003], [rd * 0.55, 0.003]]), 28)
        keys.append(b.move(b.rotate(ring, "y", 90), (x0 - 0.0007, 0, zc - rd)))
        round_key(0.0, zc - rd, rd * 0.38)
        zc -= 2 * rd + 0.01
    if has_rockers:
        for y in (-W * 0.28, W * 0.28):
            rect_key(y, zc - 0.014, key * 0.9, 0.028)
        round_key(0.0, zc - 0.006, 0.0035)
        zc -= 0.034
    pitch_y = min(W * 0.28, key * 1.6)
    pitch_z = key * 1.35
    for r in range(rows):
        zq = zc - r * pitch_z - key * 0.3
        if zq < 0.018:
            break
        for cidx in (-1, 0, 1):
            rect_key(cidx * pitch_y, zq, key, key * 0.72)
    asm.add("buttons", keys)
    return finish(asm, p)


# --------------------------------------------------------------------------------------------------- camera


@generator("camera")
def camera(rng: np.random.Generator) -> Generated:
    """Frame: compact camera, long axis x, lens toward +y (the subject), top +z; the grip bulge on the front
    at the +x end (the photographer's right) and the shutter button (with its zoom collar) on top above
    the grip. Lens styles: flat (retracted) or an extended zoom of stepped barrels."""
    p = Params(rng)
    bw = p.uniform("width", 0.095, 0.135)
    bh = p.uniform("height", 0.055, 0.075)
    bd = p.uniform("depth", 0.022, 0.034)
    rad = p.uniform("corner_radius", 0.004, 0.01)
    rl = p.uniform("lens_radius", 0.015, 0.022)
    lens_x = p.uniform("lens_offset", -0.2, 0.02) * bw
    lens_style = p.choice("lens_style", ["flat", "zoom"], [0.45, 0.55])
    grip_w = p.uniform("grip_width", 0.016, 0.026)
    grip_d = p.uniform("grip_depth", 0.007, 0.014)
    sh_r = p.uniform("shutter_radius", 0.0065, 0.0085)
    has_hump = p.bool("has_viewfinder_hump", 0.3)
    rl = min(rl, bh * 0.42)
    asm = b.Assembly("camera")
    body = b.rounded_box((bw, bd, bh), rad, seg=36)
    parts = [body]
    if has_hump:
        parts.append(b.rounded_box((bw * 0.3, bd * 0.9, 0.012), 0.004, center=(lens_x, 0, bh / 2 + 0.002), seg=10))
    asm.add("body", parts)
    y0 = bd / 2 - 0.001
    if lens_style == "flat":
        steps = [(rl, 0.004), (rl * 0.86, 0.0035)]
    else:
        ll = p.uniform("zoom_length", 0.012, 0.03)
        steps = [(rl, ll * 0.35), (rl * 0.86, ll * 0.35), (rl * 0.74, ll * 0.3)]
    prof: list[list[float]] = [[0, 0]]
    yy = 0.0
    for r_, l_ in steps:
        prof += [[r_, yy], [r_, yy + l_]]
        yy += l_
    rg = steps[-1][0] * 0.75
    prof += [[steps[-1][0] * 0.92, yy + 0.0008], [rg, yy + 0.0008], [rg, yy - 0.0012], [0, yy - 0.0012]]
    lens = b.rotate(b.lathe(np.array(prof), 56), "x", -90)
    asm.add("lens", b.move(lens, (lens_x, y0, 0)))
    xg = bw / 2 - grip_w / 2 - 0.003
    grip = b.rounded_box(
        (grip_w, grip_d + 0.002, bh - 0.02), grip_d * 0.45, center=(xg, y0 + grip_d / 2 - 0.001, -0.003), seg=16
    )
    asm.add("grip", grip)
    xs = bw / 2 - max(grip_w / 2, sh_r + 0.004) - 0.004
    ys = 0.0
    zt = bh / 2 - 0.001
    collar = b.lathe(
        np.array(
            [[sh_r * 0.9, 0], [sh_r + 0.0055, 0], [sh_r + 0.0055, 0.004], [sh_r + 0.004, 0.0052], [sh_r * 0.9, 0.0052]]
        ),
        32,
    )
    button = b.lathe(np.array([[0, 0], [sh_r, 0], [sh_r, 0.0058], [sh_r * 0.75, 0.0075], [0, 0.0078]]), 32)
    # a small lever lug on the collar (zoom rocker)
    lug = b.rounded_box((0.004, 0.005, 0.0035), 0.0012, center=(sh_r + 0.005, 0, 0.0018), seg=6)
    asm.add("shutter_button", b.move(b.union(collar, button, lug), (xs, ys, zt)))
    return finish(asm, p)
