"""PyBullet, imported on first use and without its banner.

Importing pybullet prints "pybullet build time: ..." from C, straight to file descriptor 1,
bypassing sys.stdout, once per process: in a training run that is once per rollout worker. The
import is done here, with fd 1 and fd 2 pointed at /dev/null for its duration, and only when a
world is built, so commands that never simulate (`--help`, export) never load it.
"""

from __future__ import annotations

import functools
import os
import sys


@functools.cache
def bullet():
    """The pybullet module, imported quietly (once per process)."""
    for stream in (sys.stdout, sys.stderr):
        stream.flush()
    saved = [os.dup(1), os.dup(2)]
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        import pybullet
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, devnull):
            os.close(fd)
    return pybullet
