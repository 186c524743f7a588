"""The progress bar every long ccfg command shows (catalog build, labelling, training, evaluation)."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager

#: ``progress(done, total, description)``, as the long-running functions call it.
ProgressFn = Callable[[int, int, str], None]


@contextmanager
def progress_bar(label: str, disable: bool = False) -> Iterator[ProgressFn]:
    """A rich bar labelled ``label``; yields the ``progress(done, total, description)`` callback."""
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    columns = (TextColumn(label), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
               TimeRemainingColumn(), TextColumn("{task.description}"))
    with Progress(*columns, transient=False, disable=disable) as bar:
        task = bar.add_task("", total=None)
        yield lambda done, total, desc: bar.update(task, completed=done, total=total, description=desc)
