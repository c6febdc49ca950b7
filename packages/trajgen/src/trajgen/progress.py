"""The command line's progress bar on stderr, shared by ``trajgen generate`` and ``trajgen import``."""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from rich.console import Console
    from rich.progress import Progress, TaskID

__all__ = ["progress_bar", "stderr_console"]


def stderr_console() -> Console:
    """A rich console on stderr (stdout carries only the manifest's path)."""
    from rich.console import Console

    return Console(stderr=True)


def _bar(description: str) -> Progress:
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    return Progress(
        TextColumn(description),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("trajectories"),
        TextColumn("{task.fields[rate]:>8.1f}/s"),
        TextColumn("ETA"),
        TimeRemainingColumn(),
        transient=False,
        console=stderr_console(),
    )


@contextlib.contextmanager
def progress_bar(description: str, *, quiet: bool = False) -> Iterator[Callable[[int, int], None] | None]:
    """An ``on_progress(done, total)`` callback that draws a bar of trajectories made, or None when ``quiet``.

    The bar starts with the first call, once the writer has locked and checked its folder, so that a refusal is
    one line alone; on an error it is erased (a terminal) or never printed (a log), leaving the error line alone.
    """
    if quiet:
        yield None
        return
    t0 = time.perf_counter()
    bar: Progress | None = None
    task: TaskID | None = None

    def on_progress(done: int, total: int) -> None:
        nonlocal bar, task
        if bar is None or task is None:
            bar = _bar(description)
            bar.start()
            task = bar.add_task("run", total=total, rate=0.0)
        elapsed = time.perf_counter() - t0
        bar.update(task, completed=done, total=total, rate=done / elapsed if elapsed > 0 else 0.0)

    try:
        yield on_progress
    except BaseException:
        if bar is not None:
            if bar.console.is_terminal:
                bar.live.transient = True  # erased on stop (quiet would leave the cursor hidden)
            else:
                bar.console.quiet = True  # a log: the bar would be printed once, on stop
        raise
    finally:
        if bar is not None:
            bar.stop()
