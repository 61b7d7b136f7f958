"""A spawn-context process pool whose workers also stop when the parent gets SIGTERM."""
from __future__ import annotations

import contextlib
import multiprocessing as mp
import multiprocessing.pool
from collections.abc import Iterator
import signal
import sys

from .host_memory import keep_freed_host_memory


@contextlib.contextmanager
def spawn_pool(workers: int, **kwargs) -> Iterator[mp.pool.Pool]:
    """``multiprocessing`` pool (spawn: safe with torch and gmsh). A SIGTERM (job scheduler, ``kill``)
    becomes ``SystemExit(143)``, so leaving the ``with`` terminates the workers instead of orphaning them.
    Each worker keeps freed host memory, as the CLI's process does (:func:`keep_freed_host_memory`)."""
    previous = signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    pool = mp.get_context("spawn").Pool(workers, keep_freed_host_memory, **kwargs)
    try:
        yield pool
        pool.close()  # finished work: let the workers exit on their own (a terminated one leaks its semaphores)
    except BaseException:
        pool.terminate()
        raise
    finally:
        pool.join()
        signal.signal(signal.SIGTERM, previous)
