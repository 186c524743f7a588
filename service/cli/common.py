"""What several commands share: JSON output, option parsers and the one place user errors are shaped.

Nothing here imports more than the standard library and typer, so that ``ccfg --help`` stays fast.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any

import typer
from typer.core import TyperGroup


class CcfgGroup(TyperGroup):
    """A command group that turns a user error (:class:`~ccfg.kg.errors.CcfgError`) into one ``error:``
    line on stderr and exit code 1, whoever invokes it (the ``ccfg`` entry point or a test runner)."""

    def invoke(self, ctx: Any) -> Any:
        from ccfg.kg.errors import CcfgError

        try:
            return super().invoke(ctx)
        except CcfgError as exc:
            typer.echo(f"error: {exc}", err=True)
            raise typer.Exit(1) from None


def new_app(help: str, no_args_is_help: bool = True) -> typer.Typer:
    """A command group with the settings every ccfg group shares: help when called bare (unless the group
    itself does something, like ``ccfg train``), plain-text help (click's formatter: rich's would add
    ~0.25 s of imports to every ``--help``), user errors as one line."""
    return typer.Typer(help=help, no_args_is_help=no_args_is_help, rich_markup_mode=None,
                       pretty_exceptions_enable=False,
                       cls=CcfgGroup)


#: ``--rotation-prior``: which prior ranks the 24 candidate palm rotations.
RotationPriorOpt = Annotated[
    str, typer.Option("--rotation-prior", help="'default' (the committed prior for one candidate, the heuristic for "
                                              "more), 'prior' (the committed prior at any count), 'none' (the "
                                              "heuristic) or a checkpoint path")
]
#: ``--json``: print JSON instead of a summary line.
JsonOpt = Annotated[bool, typer.Option("--json", help="print JSON")]
#: ``--out``: also write the JSON here.
OutOpt = Annotated[Path | None, typer.Option("--out", help="also write the JSON to this file")]


def write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` (parents created); an OS error becomes a one-line user error."""
    from ccfg.kg.errors import CcfgError

    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    except OSError as exc:
        raise CcfgError(f"cannot write {path}: {exc.strerror}") from exc


def emit_json(data: Any, *, out: Path | None = None, echo: bool = True) -> str:
    """``data`` as indented JSON: written to ``out`` if given, printed if ``echo``."""
    text = json.dumps(data, indent=2)
    if out is not None:
        write_text(out, text + "\n")
    if echo:
        typer.echo(text)
    return text


def parse_support_plane(text: str | None) -> float | None:
    """``"z=0.0"`` (caller units) -> 0.0."""
    from ccfg.kg.errors import CcfgError

    if text is None:
        return None
    key, _, value = text.partition("=")
    try:
        if key.strip() != "z":
            raise ValueError
        return float(value)
    except ValueError:
        raise CcfgError(f"--support-plane must look like z=0.0, got {text!r}") from None
