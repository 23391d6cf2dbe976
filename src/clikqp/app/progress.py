"""The progress bar of the commands that run many jobs (`clikqp run`/`bench`, `clikqp sweep`)."""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Callable, Iterator


@contextlib.contextmanager
def progress_bar(
    total: int, quiet: bool, description: str | None = None
) -> Iterator[Callable[[int], object]]:
    """Yield the update function of a bar of `total` runs on stderr (none when quiet); a bar
    stderr cannot take is dropped instead of failing the command."""
    from tqdm import tqdm

    try:
        bar = tqdm(total=total, unit="run", file=sys.stderr, disable=quiet or not sys.stderr,
                   desc=description)
    except OSError:
        bar = tqdm(total=total, disable=True)
    try:
        yield bar.update
    finally:
        with contextlib.suppress(OSError):
            bar.close()
