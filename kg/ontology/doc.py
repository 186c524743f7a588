"""Render the ontology as a Markdown page (``docs/ontology.md``) for review at a glance."""

from __future__ import annotations

from ccfg.kg import touch_code as tc
from ccfg.kg.ontology import SIMILARITY_KINDS, Ontology

_HEADER = """# The ccfg grasp ontology

Generated from `kg/data/ontology.yaml` by `ccfg ontology doc` — edit the data file, not this page.
Touch codes are written `ttt,iii,mmm,rrr,lll,p`: character k is bit k, bits 0-2 thumb distal/middle/
proximal, 3-5 index, 6-8 middle, 9-11 ring, 12-14 little, 15 palm. A part nobody touches is
`000,000,000,000,000,0`. Optional parts are marked *(opt.)*. Sizes are the range of the longest
bounding-box extent in metres.
"""


def _parts_cell(onto: Ontology, name: str) -> str:
    cells = []
    for p in onto.categories[name].parts:
        opt = " *(opt.)*" if not p.required else ""
        cells.append(f"{p.name}{opt} `{p.touch_text}`")
    cells += [f"*{a} and {b} interchangeable*" for a, b in onto.categories[name].interchangeable]
    return "<br>".join(cells)


def render_markdown(onto: Ontology) -> str:
    """The whole review page: summary, grasp types, groups, category table and the YCB mapping."""
    s = onto.summary()
    out = [_HEADER, "## Summary\n"]
    out.append(
        f"{s['categories']} categories ({s['seen_categories']} seen, {s['unseen_categories']} unseen); "
        f"{s['groups']['shape']} shape, {s['groups']['layout']} layout and {s['groups']['grasp_type']} "
        "grasp-type groups. Each kind of group is a partition of the categories.\n"
    )
    out.append("## Functional grasp types\n")
    out.append("| grasp type | opposition | summary | finger groups | categories |\n|---|---|---|---|---|")
    for g in onto.grasp_types.values():
        groups = "<br>".join(f"**{'+'.join(fg.fingers)}**: {fg.action}" for fg in g.finger_groups)
        members = ", ".join(onto.members("grasp_type", g.name))
        out.append(f"| {g.name} | {g.opposition} | {g.summary} | {groups} | {members} |")
    for kind in ("shape", "layout"):
        out.append(f"\n## {kind.capitalize()} groups\n")
        out.append("| group | meaning | categories |\n|---|---|---|")
        for group, desc in onto.groups[kind].items():
            members = ", ".join(
                f"{m}" if onto.categories[m].seen else f"*{m}*" for m in onto.members(kind, group)
            )
            out.append(f"| {group} | {desc} | {members} |")
        out.append("\n*Italic*: unseen category.")
    out.append("\n## Categories\n")
    out.append("| # | category | parent | split | size (m) | grasp type | shape | layout | parts and touch codes |")
    out.append("|---|---|---|---|---|---|---|---|---|")
    for i, c in enumerate(onto.categories.values(), 1):
        out.append(
            f"| {i} | {c.name} | {c.parent} | {c.split} | {c.size_m[0]:.2f}-{c.size_m[1]:.2f} | "
            f"{c.grasp_type} | {c.shape} | {c.layout} | {_parts_cell(onto, c.name)} |"
        )
    out.append("\n## Touch codes in use\n")
    out.append("| code | hand parts | parts |\n|---|---|---|")
    uses: dict[int, list[str]] = {}
    for c in onto.categories.values():
        for p in c.parts:
            uses.setdefault(p.touch_code, []).append(f"{c.name}.{p.name}")
    for code in sorted(uses):
        hands = ", ".join(tc.to_parts(code)) or "(none)"
        out.append(f"| `{tc.to_text(code)}` | {hands} | {len(uses[code])} |")
    if onto.masses:
        out.append("\n## Masses\n")
        out.append("An object's mass is read off its category's range by where its longest extent falls in "
                   "`size_m` (log-linear); *shell*: hollow or thin-walled, the mass on the surface; heavy parts "
                   "take their fraction of it. Used by the simulated checks (`reports/grasp_types.*`, "
                   "`reports/grasp_success.*`) and the holding measure of a grasp's `success`.\n")
        out.append("| category | mass (kg) | model | heavy parts | source |\n|---|---|---|---|---|")
        for name, m in onto.masses.items():
            parts = ", ".join(f"{k} {v:.0%}" for k, v in m.parts.items()) or "—"
            out.append(f"| {name} | {m.kg[0]:g}-{m.kg[1]:g} | {m.model} | {parts} | {m.source} |")
    out.append("\n## YCB scans in `../shared/meshes/ycb/`\n")
    out.append("| file | category | split | mass (kg) | note |\n|---|---|---|---|---|")
    for fname, entry in onto.ycb.items():
        cat = entry.get("category")
        split = onto.categories[cat].split if cat else "entirely new category"
        mass = "—" if entry.get("mass_kg") is None else f"{entry['mass_kg']:g}"
        out.append(f"| {fname} | {cat or '—'} | {split} | {mass} | {entry.get('note', '')} |")
    return "\n".join(out) + "\n"


def summary_json(onto: Ontology) -> dict:
    """What ``ccfg ontology show --json`` prints."""
    s = onto.summary()
    s["group_members"] = {k: {g: onto.members(k, g) for g in onto.groups[k]} for k in SIMILARITY_KINDS}
    return s
