"""The web page at ``/`` (``service/api/static``, shipped with the package) and the one read it needs beyond ``/v1``.

The page is static HTML and JavaScript modules (the libraries vendored under ``static/vendor``, no CDN):
it calls the same ``/v1`` endpoints as any client. ``GET /ui/touch-code-colours`` gives the fixed colour
the renderer uses for each touch code (:func:`ccfg.kg.render.sheet.touch_code_color`, the colours of the
GLB meshes and scenes), so that legends and the predicted point clouds match the served meshes.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

from fastapi import APIRouter, Query
from fastapi.responses import FileResponse
from fastapi.staticfiles import StaticFiles
from pydantic import BaseModel

from ccfg.kg import touch_code as tc
from ccfg.service.api.openapi import problems
from ccfg.service.api.schemas import Code
from ccfg.service.problems import Problem

STATIC_DIR = Path(__file__).resolve().parent.parent / "static"
MAX_CODES = 256
#: The page's own policy: its scripts, styles and data from this server only (pictures also as blob: URLs made
#: from API answers); no inline script, no framing.
PAGE_CSP = ("default-src 'none'; script-src 'self'; style-src 'self'; img-src 'self' blob: data:; "
            "connect-src 'self'; font-src 'self'; frame-ancestors 'none'; base-uri 'self'; form-action 'self'; "
            "object-src 'none'")

router = APIRouter(tags=["ui"])


class CodeColour(BaseModel):
    code: int
    touch_code_text: str
    hand_parts: list[str]
    words: str
    rgba: list[float]
    hex: str


def static_files() -> StaticFiles:
    """The page's files (``app.mount("/static", ...)``)."""
    return StaticFiles(directory=STATIC_DIR)


@router.api_route("/", methods=["GET", "HEAD"], include_in_schema=False)
def index() -> FileResponse:
    """The page."""
    return FileResponse(STATIC_DIR / "index.html", media_type="text/html",
                        headers={"Cache-Control": "no-cache", "Content-Security-Policy": PAGE_CSP})


@router.get("/ui/touch-code-colours", response_model=list[CodeColour], responses=problems(422))
def touch_code_colours(code: Annotated[list[Code], Query(max_length=MAX_CODES,
                                                        description="touch codes (0..65535), repeated")]
                       ) -> list[dict]:
    """The renderer's colour of each touch code, with its text form, hand parts and short words."""
    from ccfg.kg.render.sheet import describe_code, touch_code_color

    out = []
    for c in dict.fromkeys(code):
        try:
            rgba = [round(float(x), 4) for x in touch_code_color(c)]
        except tc.TouchCodeError as exc:
            raise Problem(422, str(exc), "/problems/validation") from None
        out.append({"code": c, "touch_code_text": tc.to_text(c), "hand_parts": tc.to_parts(c),
                    "words": describe_code(c), "rgba": rgba,
                    "hex": "#" + "".join(f"{round(x * 255):02x}" for x in rgba[:3])})
    return out
