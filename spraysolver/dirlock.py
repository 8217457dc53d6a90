"""One process at a time per output directory: an exclusive ``flock`` on the directory.

``spraysolver run`` (new, ``--overwrite`` and ``--resume``) and ``spraysolver campaign run``
take the lock on their output directory before they touch anything in it and hold it for
their whole lifetime; each campaign run also locks its own run directory. A second process
asking for a locked directory is refused at once (exit status 2, one line), before it
writes anything, so two runs can never mix their outputs in one ``fields.nc``. The kernel
drops the lock when the holder exits in any way (SIGKILL included), so there is no stale
lock to clean up. The lock is on the directory itself (``flock`` on a directory
descriptor, Linux and the BSDs), so no lock file is left behind. On a file system that
does not support ``flock`` (some network file systems) the directory is not protected.
"""

from __future__ import annotations

import errno
import fcntl
import os
from pathlib import Path

from spraysolver.case.errors import BadInput


class DirectoryLock:
    """The exclusive lock on ``directory`` (which must exist) while the block runs."""

    def __init__(self, directory: Path, what: str = "run") -> None:
        self.directory = Path(directory)
        self.what = what
        self._fd: int | None = None

    def __enter__(self) -> DirectoryLock:
        fd = os.open(self.directory, os.O_RDONLY | os.O_DIRECTORY)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as err:
            os.close(fd)
            if err.errno in (errno.EWOULDBLOCK, errno.EAGAIN):
                raise BadInput(
                    self.directory,
                    "",
                    "is in use by another spraysolver run or campaign (it holds the "
                    f"directory's lock); wait for it to end or stop it before this {self.what}",
                ) from None
            if err.errno in (errno.ENOLCK, errno.EOPNOTSUPP, errno.EINVAL):
                return self  # no flock on this file system: unprotected (module docstring)
            raise
        self._fd = fd
        return self

    def __exit__(self, *exc: object) -> None:
        if self._fd is not None:
            os.close(self._fd)  # closing the descriptor releases the lock
            self._fd = None
