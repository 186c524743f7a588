"""The YCB scans and their ground-truth part labels (``kg/scans/ycb_labels.yaml``).

Tests that need the scans skip when their folder is missing, except under ``CI=true``, where they fail.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ccfg.kg.mesh.labelled import read_ply
from ccfg.kg.ontology import default_ontology
from ccfg.kg.scans import sheet, ycb
from ccfg.kg.scans.rules import rule_mask
from tests.conftest import in_ci

UNMAPPED = ["024_bowl", "028_skillet_lid", "050_medium_clamp"]
#: A required part must own at least this share of its scan's surface.
MIN_AREA = 0.015


@pytest.fixture(scope="module")
def folder() -> Path:
    try:
        return ycb.scan_folder()
    except ycb.ScanFolderError as exc:
        if in_ci():
            pytest.fail(f"CI=true, so the YCB scans must be there: {exc}", pytrace=False)
        pytest.skip(str(exc))


@pytest.fixture(scope="module")
def scans(folder: Path) -> list[ycb.LabelledScan]:
    return ycb.labelled_scans(folder)


# ------------------------------------------------------------------------------ no scans needed


def test_the_labels_file_is_sound() -> None:
    """Mapping as in the ontology's YCB table, every rule names a part of its scan's category and says
    why, every required part is labelled or declared absent with a reason."""
    assert ycb.check_labels() == []


def test_every_rule_names_a_part_of_its_category() -> None:
    onto = default_ontology()
    for name, spec in ycb.scan_specs().items():
        if not spec["category"]:
            continue
        parts = onto.categories[spec["category"]].part_names
        assert spec["default"] in parts, name
        for rule in spec["rules"]:
            assert rule["part"] in parts, (name, rule)
            assert len(rule["why"].split()) >= 5, (name, rule)


def test_the_mapping_is_the_ontologys() -> None:
    table = {Path(f).stem: e["category"] for f, e in default_ontology().ycb.items()}
    specs = ycb.scan_specs()
    assert len(specs) == 20
    assert {n: s["category"] for n, s in specs.items()} == table
    assert len(ycb.labelled_names()) == 17


def test_the_three_unmapped_scans_are_listed() -> None:
    assert ycb.unlabelled_names() == UNMAPPED
    assert not set(UNMAPPED) & set(ycb.labelled_names())


def test_the_default_folder_is_next_to_the_repository_not_the_cwd(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    repo = Path(ycb.__file__).resolve().parents[2]
    assert (repo / "pyproject.toml").is_file()
    assert ycb.default_folder() == (repo.parent / "shared" / "meshes" / "ycb").resolve()


def test_a_missing_folder_gives_a_clear_error(tmp_path: Path, monkeypatch) -> None:
    gone = tmp_path / "no_scans_here"
    with pytest.raises(ycb.ScanFolderError, match="no_scans_here.*does not exist"):
        ycb.labelled_scans(gone)
    with pytest.raises(ycb.ScanFolderError, match="no_scans_here"):
        ycb.unlabelled_scans(gone)
    monkeypatch.setenv(ycb.ENV_VAR, str(gone))
    with pytest.raises(ycb.ScanFolderError, match=f"no_scans_here.*from {ycb.ENV_VAR}"):
        ycb.scan_folder()
    assert sheet.main(["--out", str(tmp_path / "x.png")]) == 1
    assert not (tmp_path / "x.png").exists()


def test_a_missing_scan_in_an_existing_folder_is_named(tmp_path: Path) -> None:
    with pytest.raises(ycb.ScanFolderError, match="035_power_drill.ply is missing"):
        ycb.load_scan("035_power_drill", tmp_path)
    with pytest.raises(KeyError, match="no YCB scan"):
        ycb.load_scan("036_wood_block", tmp_path)


# ---------------------------------------------------------------------------------- the scans


def test_scans_load_in_file_order(folder: Path) -> None:
    for name in ("035_power_drill", "065-a_cups"):
        mesh = ycb.load_scan(name, folder)
        raw = read_ply(folder / f"{name}.ply").mesh
        assert np.array_equal(np.asarray(mesh.faces), np.asarray(raw.faces))
        assert np.allclose(mesh.vertices, raw.vertices)


def test_each_labelled_scan_matches_its_category(scans: list[ycb.LabelledScan]) -> None:
    onto = default_ontology()
    assert [s.name for s in scans] == ycb.labelled_names()
    for s in scans:
        cat = onto.categories[s.category]
        assert s.mesh.part_names == cat.part_names
        assert s.touch_codes == [p.touch_code for p in cat.parts]
        assert s.units == "m"
        assert 0.05 < float(np.ptp(s.mesh.mesh.vertices, axis=0).max()) < 0.4, s.name  # metres, not mm
        assert len(s.face_touch_codes()) == len(s.mesh.mesh.faces)


def test_every_required_part_is_there_with_enough_surface(scans: list[ycb.LabelledScan]) -> None:
    onto = default_ontology()
    for s in scans:
        spec = ycb.scan_specs()[s.name]
        absent = spec.get("absent") or {}
        frac = s.mesh.part_area_fractions()
        for p in onto.categories[s.category].parts:
            if p.name in absent:
                assert frac[p.name] == 0.0, (s.name, p.name)
                assert p.name in s.note, (s.name, p.name)
            elif p.required:
                assert frac[p.name] >= MIN_AREA, (s.name, p.name, frac[p.name])
        assert sum(frac.values()) == pytest.approx(1.0)


def test_no_scan_lacks_a_required_part() -> None:
    """Every mapped scan has every required part of its category (the handle-free bleach bottle is a
    bottle, not a detergent bottle)."""
    declared = {n: sorted(s.get("absent") or {}) for n, s in ycb.scan_specs().items() if s.get("absent")}
    assert declared == {}


def test_every_rule_claims_some_faces(scans: list[ycb.LabelledScan]) -> None:
    """No rule is dead (matches nothing) or wholly shadowed by the rules before it."""
    for s in scans:
        spec = ycb.scan_specs()[s.name]
        frame = ycb.rule_frame(s.name, s.mesh.mesh)
        p = frame.to_local(s.mesh.mesh.triangles_center)
        n = frame.dirs_to_local(s.mesh.mesh.face_normals)
        free = np.ones(len(p), dtype=bool)
        for i, rule in enumerate(spec["rules"]):
            hit = free & rule_mask(rule, p, n)
            assert hit.sum() >= 5, (s.name, i, rule["part"])
            free &= ~hit


def test_labels_are_deterministic(folder: Path, scans: list[ycb.LabelledScan]) -> None:
    again = ycb.labelled_scans(folder)
    for a, b in zip(scans, again):
        assert a.name == b.name
        assert np.array_equal(a.mesh.face_part, b.mesh.face_part)
        assert a.mesh.sha256() == b.mesh.sha256()


def test_the_unlabelled_scans_load(folder: Path) -> None:
    got = ycb.unlabelled_scans(folder)
    assert [u.name for u in got] == UNMAPPED
    for u in got:
        assert len(u.mesh.faces) > 1000 and u.units == "m" and u.note.startswith("new:")


def test_the_sheet_draws_a_scan(tmp_path: Path, scans: list[ycb.LabelledScan]) -> None:
    drill = next(s for s in scans if s.name == "035_power_drill")
    img = sheet.render_ycb_sheet(tmp_path / "sheet.png", scans=[drill], tile=64)
    assert (tmp_path / "sheet.png").is_file()
    assert img.width == 3 * 64
    tile = np.asarray(img)[:64]
    assert (tile < 250).any()  # something was drawn


def test_the_review_page_is_up_to_date(scans: list[ycb.LabelledScan]) -> None:
    """docs/ycb_labels.md is generated from the rules: regenerate it (see its first line) after editing them."""
    page = Path(ycb.REPO_ROOT) / "docs" / "ycb_labels.md"
    assert page.read_text(encoding="utf-8") == sheet.labels_page(scans)
