"""The page plays a candidate's execution: pre-grasp -> grasp -> squeeze in the 3D scene (its GLB carries the
three hands), says whether the physics check held it (here: not verified) and gives the execution targets as JSON.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from tests.browser.conftest import Server
from tests.browser.test_page import open_page, shot


def test_play_cycles_the_execution_stages(page: Any, ui_server: Server, shots: Path) -> None:
    open_page(page, "#/category/drill")
    page.locator("#category-objects a", has_text="drill/0000").click()
    page.locator("#object-viewer[data-state=loaded]").wait_for()
    page.fill("#object-k", "1")
    page.click("#object-grasp")
    scene = page.locator("#object-scene[data-state=loaded]")
    scene.wait_for(timeout=150_000)
    assert scene.get_attribute("data-stage") == "grasp"  # the contact posture first
    facts = page.locator("#object-candidates dl.facts").inner_text()
    assert "not verified" in facts and "pre-grasp → grasp → squeeze" in facts
    record = json.loads(page.locator("#object-json").inner_text())
    for stage in ("pregrasp", "grasp", "squeeze"):
        assert len(record["execution"][stage]["joint_positions_rad"]) == 22
        assert len(record["execution"][stage]["actuator_targets"]) == 20
    assert record["execution"]["grasp"]["joint_positions_rad"] == record["joint_positions_rad"]
    page.click("#object-play")
    seen = []
    for stage in ("pregrasp", "grasp", "squeeze"):  # in this order, one after the other
        page.wait_for_selector(f"#object-scene[data-stage={stage}]", timeout=10_000)
        seen.append((stage, int(scene.get_attribute("data-stage-nodes"))))
        if stage == "pregrasp":
            assert "opened" in page.locator("#object-stages .stage-text").inner_text()
    assert all(n > 15 for _, n in seen), seen  # each stage shows its own hand's links
    page.wait_for_selector("#object-play:not([disabled])", timeout=10_000)
    assert scene.get_attribute("data-stage") == "squeeze"
    assert "past contact" in page.locator("#object-stages .stage-text").inner_text()
    page.locator("#object-stages [data-stage=pregrasp]").click()  # a stage picked by hand
    assert scene.get_attribute("data-stage") == "pregrasp"
    shot(page, shots, "grasp_stages")
