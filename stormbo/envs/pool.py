r"""The env's worker processes: running tasks inline, and workers that exit with their parent."""

from __future__ import annotations

import os
import threading
import time
from concurrent.futures import Executor, Future
from typing import Any, Callable


class InlineExecutor(Executor):
    """Runs each task at once in this process (``SWMMEnv(max_workers=0)``)."""

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future:
        future = Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # the caller sees it through the future, as with a pool
            future.set_exception(exc)
        return future


INLINE = InlineExecutor()


def exit_with_parent(parent: int, poll: float = 1.0) -> None:
    """In a pool worker: exit when the process that made the pool is gone (killed, so it
    could not shut the pool down), instead of waiting for work forever as an orphan."""
    def watch():
        while os.getppid() == parent:
            time.sleep(poll)
        os._exit(1)

    threading.Thread(target=watch, daemon=True, name="stormbo-exit-with-parent").start()


def broken(pool) -> bool:
    return pool is not None and getattr(pool, "_broken", False)


