"""Progress bars and the library's logger.

What facegen says goes to ``logging.getLogger("facegen")`` (the library adds no handler
but a :class:`logging.NullHandler`; ``facegen`` the command sends it to stderr). Long
loops show a tqdm bar on stderr; results go to stdout, so ``facegen evaluate ... > out.txt``
keeps the bars and the log out of the file.
"""

from __future__ import annotations

import contextlib
import logging
import sys
from collections.abc import Iterator
from typing import Any

__all__ = ["LOGGER_NAME", "logger", "progress_bar"]

LOGGER_NAME = "facegen"


def logger() -> logging.Logger:
    """``logging.getLogger("facegen")``."""
    return logging.getLogger(LOGGER_NAME)


class _NoBar:
    """What :func:`progress_bar` gives when disabled: takes the calls, shows nothing."""

    n = 0

    def update(self, k: int = 1) -> None:
        self.n += k

    def set_postfix_str(self, *_a: Any, **_k: Any) -> None:
        pass

    def close(self) -> None:
        pass


@contextlib.contextmanager
def progress_bar(*, total: int, desc: str, unit: str = "it", disable: bool = False,
                 initial: int = 0) -> Iterator[Any]:
    """A tqdm bar on stderr for a long loop (``disable``: a silent stand-in), closed on exit;
    log records emitted meanwhile are printed above the bar instead of through it."""
    if disable or total <= 0:
        yield _NoBar()
        return
    from tqdm import tqdm
    from tqdm.contrib.logging import logging_redirect_tqdm

    bar = tqdm(total=total, initial=initial, desc=desc, unit=unit, file=sys.stderr,
               dynamic_ncols=True, mininterval=0.5)
    try:
        with logging_redirect_tqdm(loggers=[logger()]):
            yield bar
    finally:
        bar.close()
