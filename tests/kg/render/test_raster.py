"""Tests for ccfg.kg.render.raster: z-buffered pictures, touch-code palette, contact sheets, GLB export."""

from __future__ import annotations

import itertools
import tracemalloc

import numpy as np
import pybullet as p
import pytest
import trimesh
from PIL import Image

from ccfg.kg.catalog.sheet import render_labelled_sheet
from ccfg.kg.mesh.labelled import LabelledMesh
from ccfg.kg.render import raster as R
from ccfg.kg.render.raster import (
    COMMON_CODES,
    GREY,
    Camera,
    Piece,
    Style,
    contact_sheet,
    describe_code,
    export_glb,
    legend_for_codes,
    pieces_from_labelled,
    render,
    touch_code_color,
)
from ccfg.kg.touch_code import from_parts, from_text

RED, GREEN, BLUE = (1.0, 0.0, 0.0, 1.0), (0.0, 0.8, 0.0, 1.0), (0.0, 0.0, 1.0, 1.0)


def box_piece(size=1.0, center=(0.0, 0.0, 0.0), rgba=RED, name=None) -> Piece:
    m = trimesh.creation.box((size, size, size))
    m.apply_translation(center)
    return Piece.from_trimesh(m, rgba, name)


def sphere_piece(radius, center, rgba, subdivisions=2, name=None) -> Piece:
    m = trimesh.creation.icosphere(subdivisions, radius)
    m.apply_translation(center)
    return Piece.from_trimesh(m, rgba, name)


def is_red(px) -> bool:
    r, g, b = (int(c) for c in px)
    return r > 100 and g < 40 and b < 40


def is_blue(px) -> bool:
    r, g, b = (int(c) for c in px)
    return b > 100 and r < 40 and g < 40


def srgb_to_lab(rgb) -> np.ndarray:
    c = np.asarray(rgb, dtype=float)
    c = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    m = np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]])
    xyz = c @ m.T / np.array([0.95047, 1.0, 1.08883])
    f = np.where(xyz > 216 / 24389, np.cbrt(xyz), (24389 / 27 * xyz + 16) / 116)
    return np.stack([116 * f[..., 1] - 16, 500 * (f[..., 0] - f[..., 1]), 200 * (f[..., 1] - f[..., 2])], -1)


# ---------------------------------------------------------------------------------------------
# rendering


def test_red_box_red_centre_white_corners():
    img = render([box_piece()], 64, 64, "iso")
    assert img.shape == (64, 64, 3) and img.dtype == np.uint8
    assert is_red(img[32, 32])
    for y, x in [(0, 0), (0, 63), (63, 0), (63, 63)]:
        assert tuple(img[y, x]) == (255, 255, 255)
    # the faces are shaded differently (lighting reads shape), but none is black
    flat = render([box_piece()], 64, 64, "iso", Style(outline=False))
    reds = flat[..., 0][np.any(flat < 250, axis=2)]
    assert np.percentile(reds, 2) > 110 and reds.max() - np.percentile(reds, 5) > 40


@pytest.mark.parametrize("order", [0, 1])
def test_box_in_front_occludes_sphere(order):
    # front view: camera on -y looking along +y
    box = box_piece(0.2, (0.0, -0.3, 0.0), RED)  # nearer
    ball = sphere_piece(0.08, (0.0, 0.3, 0.0), BLUE)  # farther, drawn over if there were no z-buffer
    pieces = [box, ball] if order == 0 else [ball, box]
    img = render(pieces, 64, 64, "front")
    assert is_red(img[32, 32])
    assert not np.any([is_blue(px) for px in img.reshape(-1, 3)])
    # move the ball in front: now it hides the box centre
    ball2 = sphere_piece(0.08, (0.0, -0.6, 0.0), BLUE)
    img2 = render([box, ball2] if order == 0 else [ball2, box], 64, 64, "front")
    assert is_blue(img2[32, 32])
    assert np.any([is_red(px) for px in img2.reshape(-1, 3)])


@pytest.mark.parametrize("size", [0.05, 0.5])
@pytest.mark.parametrize("view", ["iso", "front", "side", "top"])
def test_autofit_keeps_object_inside_frame(size, view):
    img = render([box_piece(size, (3 * size, -2 * size, 5 * size))], 64, 48, view)
    mask = np.any(img < 250, axis=2)
    assert mask.any()
    border = np.concatenate([mask[0], mask[-1], mask[:, 0], mask[:, -1]])
    assert not border.any(), "object touches the frame"
    ys, xs = np.nonzero(mask)
    assert (ys.max() - ys.min()) > 0.35 * 48  # and it is not tiny


def test_views_and_explicit_angles():
    pieces = [box_piece(0.1, (0, 0, 0), RED), sphere_piece(0.03, (0.1, 0, 0), BLUE)]
    # sphere on +x: right of the box in the front view, hidden behind the box seen from -x
    front = render(pieces, 64, 64, "front")
    cols = np.nonzero([is_blue(px) for px in front.reshape(-1, 3)])[0] % 64
    assert cols.size and cols.mean() > 32
    behind = render(pieces, 64, 64, Camera(azimuth=180.0, elevation=0.0))
    assert not any(is_blue(px) for px in behind.reshape(-1, 3))
    with pytest.raises(ValueError):
        render(pieces, 32, 32, "nowhere")
    assert render([], 8, 8).min() == 255


def test_double_sided_open_mesh_is_lit_from_behind():
    tri = Piece(np.array([[-1, 0, -1], [1, 0, -1], [0, 0, 1]], float), np.array([[0, 1, 2]]), GREEN)
    # the triangle's winding faces -y; look at it from +y (its back)
    back = render([tri], 32, 32, Camera(azimuth=90.0, elevation=0.0))
    assert back[16, 16, 1] > 100 and back[16, 16, 0] < 60
    culled = render([tri], 32, 32, Camera(azimuth=90.0, elevation=0.0), Style(double_sided=False))
    assert tuple(culled[16, 16]) == (255, 255, 255)


def test_large_pieces_are_split_without_changing_the_picture(monkeypatch):
    pieces = [sphere_piece(0.1, (0, 0, 0), RED, subdivisions=3)]  # 1280 faces
    whole = render(pieces, 48, 48, "iso")
    monkeypatch.setattr(R, "_MAX_FACES_PER_SHAPE", 100)  # 13 shapes
    split = render(pieces, 48, 48, "iso")
    assert np.abs(whole.astype(int) - split.astype(int)).max() <= 2


def test_repeated_renders_leave_no_bodies_and_leak_nothing():
    pieces = [sphere_piece(0.1, (0, 0, 0), RED, subdivisions=4), box_piece(0.1, (0.2, 0, 0), BLUE)]
    render(pieces, 32, 32, style=Style(supersample=1))
    tracemalloc.start()
    try:
        before = tracemalloc.get_traced_memory()[0]
        for _ in range(10):
            render(pieces, 32, 32, style=Style(supersample=1))
        grown = tracemalloc.get_traced_memory()[0] - before
    finally:
        tracemalloc.stop()
    # pybullet's list-reference leak alone would keep ~10 x 6 MB alive here
    assert grown < 1_000_000
    assert p.getNumBodies(physicsClientId=R._client()) == 0


# ---------------------------------------------------------------------------------------------
# palette


def test_code_zero_is_neutral_grey():
    r, g, b, a = touch_code_color(0)
    assert r == g == b and 0.7 <= r <= 0.9 and a == 1.0
    assert touch_code_color(0) == GREY


def test_common_codes_are_pairwise_distinct():
    codes = list(COMMON_CODES)[:20]
    assert len(codes) == 20
    labs = [srgb_to_lab(touch_code_color(c)[:3]) for c in codes]
    grey = srgb_to_lab(GREY[:3])
    for a, b in itertools.combinations(range(20), 2):
        assert np.linalg.norm(labs[a] - labs[b]) > 15, (codes[a], codes[b])
    for lab in labs:
        assert np.linalg.norm(lab - grey) > 30
    # the three commonest codes of the ontology (wrap, index distal, trigger grip) are far apart
    top = list(COMMON_CODES)[:3]
    assert top == [
        from_text("110,111,111,111,111,1"), from_text("000,100,000,000,000,0"), from_text("110,000,111,111,111,1")
    ]
    for a, b in itertools.combinations(top, 2):
        assert np.linalg.norm(srgb_to_lab(touch_code_color(a)[:3]) - srgb_to_lab(touch_code_color(b)[:3])) > 60


def test_palette_is_fixed_and_valid_for_every_code():
    # pinned values: colours must not change between runs or releases
    assert touch_code_color(from_text("110,111,111,111,111,1")) == pytest.approx((0.0, 114 / 255, 178 / 255, 1.0))
    assert touch_code_color(8) == pytest.approx((213 / 255, 94 / 255, 0.0, 1.0))
    assert touch_code_color(1) == pytest.approx((240 / 255, 50 / 255, 230 / 255, 1.0))
    assert touch_code_color(from_parts(["index", "middle"])) == pytest.approx((126 / 255, 230 / 255, 92 / 255, 1.0))
    common = {touch_code_color(c) for c in COMMON_CODES}
    assert len(common) == len(COMMON_CODES)
    rng = np.random.default_rng(0)
    for code in rng.integers(1, 1 << 16, 300):
        c = touch_code_color(int(code))
        assert len(c) == 4 and all(0.0 <= v <= 1.0 for v in c)
        assert max(c[:3]) - min(c[:3]) > 0.2  # saturated, never grey
        if int(code) not in COMMON_CODES:
            assert c not in common  # uncommon codes never look like a common one
    with pytest.raises(ValueError):
        touch_code_color(1 << 16)


def test_describe_and_legend_text():
    assert describe_code(0) == "untouched"
    assert describe_code(8) == "index distal"
    assert describe_code(0xFFFF) == "whole hand"
    assert describe_code(from_parts(["thumb", "palm"])) == "thumb, palm"
    assert describe_code(from_parts(["index.distal", "index.middle"])) == "index distal+middle"
    (rgba, text), = legend_for_codes([8])
    assert text == "000,100,000,000,000,0  index distal" and rgba == touch_code_color(8)


# ---------------------------------------------------------------------------------------------
# pieces, GLB, sheets


def two_part_box() -> LabelledMesh:
    m = trimesh.creation.box((0.1, 0.1, 0.1))
    part = (m.face_normals[:, 2] > 0.5).astype(int)  # the top face is part 1
    return LabelledMesh(m, part, ["bottom", "top"])


def test_pieces_from_labelled():
    lm = two_part_box()
    pcs = pieces_from_labelled(lm, [0, 8])
    assert [pc.name for pc in pcs] == ["bottom", "top"]
    assert sum(len(pc.faces) for pc in pcs) == len(lm.mesh.faces)
    assert tuple(pcs[0].rgba) == GREY and tuple(pcs[1].rgba) == touch_code_color(8)
    assert np.allclose(pcs[1].vertices[:, 2], 0.05)  # only the vertices the part uses
    with pytest.raises(ValueError):
        pieces_from_labelled(lm, [0])


def test_glb_round_trip(tmp_path):
    pieces = [box_piece(0.1, (0, 0, 0), RED, "handle"), sphere_piece(0.05, (0.2, 0, 0), GREEN, 1, "head"),
              box_piece(0.05, (0, 0.2, 0), (0.2, 0.4, 0.6, 0.5), "handle")]
    out = export_glb(pieces, tmp_path / "sub" / "scene.glb")
    assert out.exists() and out.read_bytes()[:4] == b"glTF"
    scene = trimesh.load(out, force="scene", process=False)
    nodes = scene.graph.nodes_geometry
    assert sorted(nodes) == ["handle", "handle_1", "head"]
    for name, pc in zip(["handle", "head", "handle_1"], pieces):
        _, geom_name = scene.graph[name]
        geom = scene.geometry[geom_name]
        assert len(geom.vertices) == len(pc.vertices) and len(geom.faces) == len(pc.faces)
        base = np.asarray(geom.visual.material.baseColorFactor, dtype=float)
        base = base / 255.0 if base.max() > 1.0 else base
        assert np.allclose(base, pc.rgba, atol=1 / 255 + 1e-6)


def test_contact_sheet_layout():
    rng = np.random.default_rng(1)
    images = [rng.integers(0, 255, (32, 80, 3), dtype=np.uint8) for _ in range(5)]
    labels = [f"tile {i}" for i in range(5)]
    plain = contact_sheet(images, labels, 3)
    assert isinstance(plain, Image.Image) and plain.width == 3 * 80
    band = plain.height / 2 - 32
    assert 10 <= band <= 30  # two rows of 32-px tiles plus one one-line label band each
    arr = np.asarray(plain)
    assert np.array_equal(arr[:32, :79], images[0][:, :79])  # tiles are pasted untouched
    assert np.any(arr[32 : 32 + int(band)] < 128)  # label text is drawn under the tile
    legend = [(touch_code_color(c), f"code {c}") for c in (0, 1, 8, 9)]
    with_legend = contact_sheet(images, labels, 3, legend)
    assert with_legend.width == 3 * 80 and with_legend.height > plain.height
    strip = np.asarray(with_legend)[plain.height :]
    assert np.any(np.all(strip == (213, 94, 0), axis=2))  # the code-8 swatch
    with pytest.raises(ValueError):
        contact_sheet(images, labels[:2], 3)


def test_render_labelled_sheet_writes_png(tmp_path):
    lm = two_part_box()
    items = [(lm, [0, 8], "box, index on top"), (lm, [1, 0xFFFF], "box, wrap top")]
    out = tmp_path / "sheet.png"
    sheet = render_labelled_sheet(items, out, ncols=2, tile=64)
    reread = Image.open(out)
    assert reread.size == sheet.size and reread.width == 128 and reread.height > 64
    arr = np.asarray(reread.convert("RGB"))
    # every code that appears gets a swatch in the legend strip
    for code in (0, 8, 1, 0xFFFF):
        rgb = tuple(int(round(255 * v)) for v in touch_code_color(code)[:3])
        assert np.any(np.all(arr[64:] == rgb, axis=2)), code
