"""Progress bars for long jobs: rich bars on a terminal, nothing in CI or when piped.

Jobs take a ``progress(description, done, total)`` callable; ``bars()`` gives one that draws a
bar per description (or ``None`` where nobody watches, which the jobs take as silence).
"""

from __future__ import annotations

import os
import sys
from contextlib import contextmanager


def watched() -> bool:
    """A person at a terminal (stderr is a TTY and no CI variable is set)."""
    return sys.stderr.isatty() and not os.environ.get("CI")


@contextmanager
def bars():
    """Yields ``progress(description, done, total)``, or ``None`` when not ``watched()``."""
    if not watched():
        yield None
        return
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

    tasks: dict[str, int] = {}
    with Progress(
        "[progress.description]{task.description}",
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=Console(stderr=True),
        transient=True,
    ) as live:

        def progress(description: str, done: int, total: int) -> None:
            if description not in tasks:
                tasks[description] = live.add_task(description, total=total)
            live.update(tasks[description], completed=done, total=total)

        yield progress


def report(progress, description: str, done: int, total: int) -> None:
    """Call ``progress`` when there is one."""
    if progress is not None:
        progress(description, done, total)
