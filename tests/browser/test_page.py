"""The page at ``/`` in a real browser (headless Chromium): the knowledge graph, a category, an object in 3D with
its grasps, a YCB scan's touch codes and grasp, a bad upload's problem, an admin link drawn, a narrow window.

Every test fails on a console error it did not provoke (see ``Console`` in the conftest). The YCB test runs the
touch-code predictor (the shipped checkpoints) and grasp synthesis through the page.
"""

from __future__ import annotations

import io
import json
import re
import time
from pathlib import Path
from typing import Any

from tests.browser.conftest import ADMIN_KEY, Console, Server

SCAN = "035_power_drill.ply"
NOT_A_MESH = b"solid nonsense\nthis is not a mesh\n"


def shot(page: Any, shots: Path, name: str, full_page: bool = False) -> None:
    page.screenshot(path=str(shots / f"{name}.png"), full_page=full_page)


def open_page(page: Any, hash_: str = "") -> None:
    page.goto(f"/{hash_}")
    page.wait_for_selector("body[data-ready=true]")


def problem_of(page: Any, selector: str) -> tuple[str, str]:
    box = page.locator(selector)
    return box.locator(".problem-title").inner_text(), box.locator(".problem-detail").inner_text()


def wait_problem(page: Any, selector: str, status: int) -> tuple[str, str]:
    page.wait_for_selector(f"{selector}[data-status='{status}']:not([hidden])")
    return problem_of(page, selector)


def canvas_colours(page: Any, selector: str) -> int:
    """How many distinct colours a 3D view shows (a blank canvas has one or two)."""
    from PIL import Image

    img = Image.open(io.BytesIO(page.locator(selector).screenshot())).convert("RGB").quantize(64)
    return len([c for c in img.getcolors() if c[0] > 20])


def load_times(page: Any) -> dict[str, int]:
    drawn = page.evaluate("performance.getEntriesByName('ccfg:graph-drawn')[0].startTime")
    nav = page.evaluate("JSON.parse(JSON.stringify(performance.getEntriesByType('navigation')[0]))")
    return {"graph_drawn_ms": round(drawn), "dom_content_loaded_ms": round(nav["domContentLoadedEventEnd"]),
            "load_event_ms": round(nav["loadEventEnd"])}


def pairs(groups: list[dict[str, Any]], kind: str) -> int:
    return sum(len(g["categories"]) * (len(g["categories"]) - 1) // 2 for g in groups if g["kind"] == kind)


# ------------------------------------------------------------------------------------ graph


def test_graph_loads_and_toggles(page: Any, ui_server: Server, shots: Path, record_property: Any) -> None:
    api = ui_server.client
    categories = api.get("/v1/categories").json()
    groups = api.get("/v1/groups").json()
    links = api.get("/v1/similarity-links").json()["total"]
    open_page(page)
    graph = page.locator("#graph")
    assert graph.get_attribute("data-state") == "ready"
    assert int(graph.get_attribute("data-nodes")) == len(categories) == 51
    unseen = page.evaluate("[...document.querySelectorAll('#graph .node.unseen')].map(n => n.dataset.category).sort()")
    assert unseen == sorted(c["name"] for c in categories if c["split"] == "unseen")
    fill = "name => getComputedStyle(document.querySelector(`#graph .node[data-category=${name}] .mark`)).fill"
    assert page.evaluate(fill, "drill") != page.evaluate(fill, "hammer")  # unseen and seen drawn apart
    assert "unseen category" in page.locator("#graph .node[data-category=drill]").get_attribute("aria-label")
    shown = pairs(groups, "shape") + pairs(groups, "layout") + links
    assert int(graph.get_attribute("data-edges-shown")) == shown
    # the kinds toggle, from the keyboard
    page.focus("input[name=kind][value=grasp_type]")
    page.keyboard.press("Space")
    shown += pairs(groups, "grasp_type")
    page.wait_for_function(f"document.querySelector('#graph').dataset.edgesShown == {shown}")
    page.focus("input[name=kind][value=shape]")
    page.keyboard.press("Space")
    shown -= pairs(groups, "shape")
    page.wait_for_function(f"document.querySelector('#graph').dataset.edgesShown == {shown}")
    assert "grasp type" in graph.get_attribute("aria-label")  # the text alternative follows the toggles
    page.keyboard.press("Space")
    page.focus("input[name=kind][value=grasp_type]")
    page.keyboard.press("Space")
    shot(page, shots, "graph")
    # load time, the page loaded again (the first load of a fresh browser and server is also recorded):
    # navigation start to the graph drawn with every answer in (performance marks)
    times = {"first": load_times(page)}
    open_page(page)
    times["again"] = load_times(page)
    record_property("load_times_ms", json.dumps(times))
    print(f"page load (ms): {times}")
    assert times["again"]["graph_drawn_ms"] < 5000  # loose, for a shared CI machine; the README has measured times


def test_open_category(page: Any, ui_server: Server, shots: Path) -> None:
    open_page(page)
    page.locator("#graph .node[data-category=drill]").click()  # a click on the node in the graph
    panel = page.locator("#category-panel[data-category=drill][data-state=ready]")
    panel.wait_for()
    assert page.evaluate("location.hash") == "#/category/drill"
    parts = page.locator("#category-parts").inner_text()
    drill = ui_server.client.get("/v1/categories/drill").json()
    for p in drill["parts"]:
        assert p["name"] in parts and p["touch_code_text"] in parts
    assert "000,100,000,000,000,0" in parts and "index distal" in parts  # the trigger, in text and hand-part names
    text = panel.inner_text()
    assert not re.search(r"\b(null|undefined|NaN)\b", text)
    assert "pistol" in text and "trigger below barrel" in text and "drill (palm opposition)" in text
    img = page.locator("#pregrasp-img")
    img.wait_for()
    assert page.evaluate("document.querySelector('#pregrasp-img').naturalWidth") > 100
    assert "pre-grasp" in img.get_attribute("alt")
    assert page.locator("#category-objects a", has_text="drill/0000").count() == 1
    shot(page, shots, "category", full_page=True)
    # the keyboard ways: from node to node with the arrow keys, Enter opens; the category list
    page.focus("#graph .node[data-category=drill]")
    page.keyboard.press("ArrowRight")
    after = page.evaluate("document.activeElement.dataset.category")
    assert after and after != "drill"
    page.keyboard.press("Enter")
    page.locator(f"#category-panel[data-category={after}][data-state=ready]").wait_for()
    page.focus("#category-select")
    page.select_option("#category-select", "mug")
    page.locator("#category-panel[data-category=mug][data-state=ready]").wait_for()
    assert "handle" in page.locator("#category-parts").inner_text()


# ------------------------------------------------------------------------------------ object


def test_view_object_and_grasp_it(page: Any, ui_server: Server, shots: Path) -> None:
    open_page(page, "#/category/drill")
    page.locator("#category-objects a", has_text="drill/0000").click()
    page.locator("#object-viewer[data-state=loaded]").wait_for()
    obj = ui_server.client.get("/v1/objects/drill/0000").json()
    assert int(page.locator("#object-viewer").get_attribute("data-nodes")) == len(obj["parts"])
    legend = page.locator("#object-legend").inner_text()
    for p in obj["parts"]:
        assert p["touch_code_text"] in legend
    label = page.locator("#object-viewer canvas").get_attribute("aria-label")
    assert "drill/0000" in label and "000,100,000,000,000,0" in label
    assert canvas_colours(page, "#object-viewer canvas") > 4  # drawn, not blank
    page.locator("#object-neighbours li").first.wait_for()
    assert page.locator("#object-neighbours li").count() > 0
    page.select_option("#neighbour-kind", "layout")
    page.wait_for_function("[...document.querySelectorAll('#object-neighbours li')].every("
                           "li => li.textContent.includes('layout'))")
    page.select_option("#neighbour-kind", "")
    shot(page, shots, "object")
    # grasp it: the candidates, each a GLB scene with the hand, joint angles and palm pose as JSON
    page.fill("#object-k", "1")
    page.click("#object-grasp")
    scene = page.locator("#object-scene[data-state=loaded]")
    scene.wait_for(timeout=150_000)
    assert int(scene.get_attribute("data-nodes")) > len(obj["parts"])  # the parts and the hand's links
    record = json.loads(page.locator("#object-json").inner_text())
    assert len(record["joint_positions_rad"]) == 22 and len(record["palm_pose"]["position"]) == 3
    assert canvas_colours(page, "#object-scene canvas") > 4
    page.locator("#object-candidates").scroll_into_view_if_needed()
    shot(page, shots, "grasp")


# ------------------------------------------------------------------------------------ try it


def test_upload_ycb_scan_touch_codes_and_grasp(page: Any, ui_server: Server, console: Console, ycb_dir: Path,
                                               shots: Path) -> None:
    assert ui_server.client.get("/readyz").status_code == 200  # the touch-code model is loaded
    open_page(page, "#/try")
    page.set_input_files("#try-file", str(ycb_dir / SCAN))
    page.click("#try-predict")
    result = page.locator("#try-result[data-state=ready]")
    result.wait_for(timeout=150_000)
    assert int(page.locator("#try-viewer").get_attribute("data-points")) > 100
    assert page.locator("#try-explanation li").count() > 0
    assert page.locator("#try-retrieved li").count() > 0  # the served retrieval names the objects that voted
    assert page.locator("#try-parts tbody tr").count() > 0
    assert canvas_colours(page, "#try-viewer canvas") > 4
    shot(page, shots, "try")
    page.fill("#try-k", "1")
    page.click("#try-grasp")
    page.locator("#try-scene[data-state=loaded]").wait_for(timeout=150_000)
    assert len(json.loads(page.locator("#try-json").inner_text())["joint_positions_rad"]) == 22
    page.locator("#try-candidates").scroll_into_view_if_needed()
    shot(page, shots, "try-grasp")


def test_bad_upload_shows_the_problem(page: Any, ui_server: Server, console: Console, shots: Path) -> None:
    api = ui_server.client.post("/v1/touch-codes", files={"mesh": ("broken.stl", NOT_A_MESH, "model/stl")})
    assert api.status_code == 422
    console.allow(422, "/v1/touch-codes")
    console.allow(415, "/v1/touch-codes")
    open_page(page, "#/try")
    page.set_input_files("#try-file", files=[{"name": "broken.stl", "mimeType": "model/stl", "buffer": NOT_A_MESH}])
    page.click("#try-predict")
    title, detail = wait_problem(page, "#try-problem", 422)
    assert (title, detail) == (api.json()["title"], api.json()["detail"])
    shot(page, shots, "bad-upload")
    page.set_input_files("#try-file", files=[{"name": "notes.txt", "mimeType": "text/plain", "buffer": b"hello"}])
    page.click("#try-predict")
    title, detail = wait_problem(page, "#try-problem", 415)
    assert title == "Unsupported Media Type" and "OBJ, STL, PLY, GLB or OFF" in detail


# ------------------------------------------------------------------------------------ admin


def test_admin_link_is_drawn(page: Any, ui_server: Server, console: Console, shots: Path) -> None:
    console.allow(403, "/v1/admin/similarity-links")
    open_page(page, "#/admin")
    page.fill("#link-a", "drill")
    page.fill("#link-b", "mug")
    page.select_option("#link-kind", "shape")
    page.click("#link-submit")  # no key yet: refused in the page, nothing sent
    assert wait_problem(page, "#link-problem", 401)[0] == "Unauthorized"
    page.fill("#admin-key", "not-the-key")
    page.click("#key-form button[type=submit]")
    page.click("#link-submit")
    assert wait_problem(page, "#link-problem", 403)[0] == "Forbidden"
    page.fill("#admin-key", ADMIN_KEY)
    page.keyboard.press("Enter")  # the key form submits from the keyboard
    assert page.input_value("#admin-key") == ""  # kept in sessionStorage, not left in the field
    assert page.evaluate("sessionStorage.getItem('ccfg.adminKey')") == ADMIN_KEY
    page.fill("#link-note", "both held round a body (browser test)")
    page.click("#link-submit")
    page.wait_for_selector("#link-result[data-link-id]")
    link_id = page.locator("#link-result").get_attribute("data-link-id")
    stored = ui_server.client.get("/v1/similarity-links?kind=shape").json()["items"]
    assert any(str(link["id"]) == link_id and link["categories"] == ["drill", "mug"] for link in stored)
    shot(page, shots, "admin")
    page.click("nav a[data-nav=graph]")
    edge = page.locator(f"#graph path.edge.admin[data-link-id='{link_id}']")
    edge.wait_for()
    assert (edge.get_attribute("data-source"), edge.get_attribute("data-target")) == ("drill", "mug")
    assert edge.evaluate("e => getComputedStyle(e).strokeDasharray") not in ("", "none")  # dashed, apart
    page.uncheck("input[name=kind][value=admin]")
    assert edge.is_hidden()
    page.check("input[name=kind][value=admin]")
    assert edge.is_visible()
    assert "drill – mug" in page.locator("#admin-link-list").text_content()
    shot(page, shots, "graph-admin-link")


def test_admin_adds_a_labelled_object(page: Any, ui_server: Server, tmp_path: Path) -> None:
    ply = tmp_path / "mug_copy.ply"
    ply.write_bytes(ui_server.client.get("/v1/objects/mug/0000/mesh?format=ply").content)
    open_page(page, "#/admin")
    page.fill("#admin-key", ADMIN_KEY)
    page.keyboard.press("Enter")
    page.wait_for_selector("#object-category option[value=mug]", state="attached")
    page.set_input_files("#object-mesh", str(ply))
    page.select_option("#object-category", "mug")
    page.click("#object-submit")
    link = page.locator("#object-result a")
    link.wait_for(timeout=120_000)
    key = link.inner_text()
    assert key.startswith("mug/") and ui_server.client.get(f"/v1/objects/{key}").status_code == 200
    page.click("nav a[data-nav=graph]")
    page.select_option("#category-select", "mug")
    page.locator(f"#category-objects a:text-is('{key}')").wait_for()


# ------------------------------------------------------------------------------------ narrow window


def test_narrow_window(page: Any, shots: Path) -> None:
    page.set_viewport_size({"width": 400, "height": 800})
    for view in ("", "#/object/drill/0000", "#/try", "#/admin"):
        open_page(page, view)
        if view.startswith("#/object"):
            page.locator("#object-viewer[data-state=loaded]").wait_for()
        time.sleep(0.2)
        overflow = page.evaluate("document.documentElement.scrollWidth - window.innerWidth")
        assert overflow <= 0, f"{view or 'graph'}: {overflow} px wider than the window"
    open_page(page, "#/category/drill")
    page.locator("#category-panel[data-state=ready]").wait_for()
    shot(page, shots, "graph-narrow")
    open_page(page, "#/object/drill/0000")
    page.locator("#object-viewer[data-state=loaded]").wait_for()
    shot(page, shots, "object-narrow")
