"""What several commands share: JSON output, option parsers and the one place user errors are shaped.

Nothing here imports more than the standard library and typer, so that ``ccfg --help`` stays fast.
"""

from __future__ import annotations

import contextlib
import importlib.abc
import importlib.machinery
import json
import os
import sys
import warnings
from collections.abc import Iterator, Sequence
from pathlib import Path
from types import ModuleType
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


#: Modules whose C code prints a banner on stderr when imported (pybullet: "pybullet build time: ...").
NOISY_MODULES = ("pybullet",)


def debugging() -> bool:
    """Whether ``CCFG_DEBUG`` asks for everything libraries say (warnings, banners, tracebacks)."""
    return os.environ.get("CCFG_DEBUG", "").strip().lower() not in ("", "0", "false", "no")


@contextlib.contextmanager
def quiet_fd(fd: int = 2) -> Iterator[None]:
    """Point file descriptor ``fd`` at ``/dev/null`` for a while (what C code prints there is dropped)."""
    for stream in (sys.stdout, sys.stderr):
        stream.flush()
    saved = os.dup(fd)
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), fd)
        yield
    finally:
        os.dup2(saved, fd)
        os.close(saved)


class _QuietLoader(importlib.abc.Loader):
    """A module's own loader, run with stderr silenced (:func:`quiet_fd`)."""

    def __init__(self, loader: importlib.abc.Loader) -> None:
        self.loader = loader

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType | None:
        with quiet_fd(2):
            return self.loader.create_module(spec)

    def exec_module(self, module: ModuleType) -> None:
        with quiet_fd(2):
            self.loader.exec_module(module)


class QuietImports(importlib.abc.MetaPathFinder):
    """Finds the modules ``names`` as Python would, and imports them with stderr silenced."""

    def __init__(self, names: Sequence[str]) -> None:
        self.names = frozenset(names)

    def find_spec(self, fullname: str, path: Sequence[str] | None, target: ModuleType | None = None
                  ) -> importlib.machinery.ModuleSpec | None:
        if fullname not in self.names:
            return None
        spec = importlib.machinery.PathFinder.find_spec(fullname, path)
        if spec is not None and spec.loader is not None:
            spec.loader = _QuietLoader(spec.loader)
        return spec


def quiet_libraries() -> None:
    """Keep what libraries print to themselves (unless :func:`debugging`): Python warnings (numpy's
    ``RuntimeWarning``, torch's ``UserWarning``) ignored, the banners of :data:`NOISY_MODULES` dropped."""
    if debugging():
        return
    warnings.simplefilter("ignore")
    if not any(isinstance(f, QuietImports) for f in sys.meta_path):
        sys.meta_path.insert(0, QuietImports(NOISY_MODULES))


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


def parse_shard(text: str) -> tuple[int, int]:
    """``"i/n"`` -> ``(i, n)`` with ``0 <= i < n`` (a one-line error otherwise)."""
    from ccfg.kg.errors import CcfgError

    try:
        i, n = (int(v) for v in text.split("/"))
        if not 0 <= i < n:
            raise ValueError
    except ValueError:
        raise CcfgError(f"--shard must be i/n with 0 <= i < n, got {text!r}") from None
    return i, n


def command_line() -> str:
    """The command line that made a result (recorded in its report or JSON)."""
    import shlex

    return "ccfg " + " ".join(shlex.quote(a) for a in sys.argv[1:])
