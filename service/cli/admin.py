"""``ccfg admin-key``: show or rotate the admin API key that ``ccfg up`` keeps under ``CCFG_HOME``."""

from __future__ import annotations

from typing import Annotated

import typer


def admin_key(
    rotate: Annotated[bool, typer.Option("--rotate", help="replace the kept key with a new one")] = False,
) -> None:
    """Print the admin API key kept in $CCFG_HOME/admin_key (mode 0600); --rotate makes a new one."""
    from ccfg.kg.errors import CcfgError
    from ccfg.service.api.security import read_key_file, write_key_file
    from ccfg.service.settings import get_settings

    settings = get_settings()
    path = settings.admin_key_file
    if rotate:
        key = write_key_file(path)
        typer.echo(key)
        typer.echo(f"rotated: the old key no longer works; kept in {path} (mode 0600)", err=True)
        return
    kept = read_key_file(path)
    if kept is None:
        configured = " (CCFG_ADMIN_KEYS is set: use those keys)" if settings.admin_keys.strip() else ""
        raise CcfgError(f"no admin key kept in {path}{configured}: `ccfg up` makes one on first start, "
                        "`ccfg admin-key --rotate` makes one now")
    typer.echo(kept)


def register(app: typer.Typer) -> None:
    """Add ``admin-key`` to the root app."""
    app.command("admin-key")(admin_key)
