"""File modes for files written through a temporary file (every layer's atomic writes).

``tempfile.mkstemp`` creates files readable by their owner alone (0600) and ``mkdtemp``
folders to match (0700): renamed into place they would make a results folder, a report or a
policy unreadable to anyone else sharing it (a group, an NFS folder, Ray nodes under another
user). These give them the mode an ordinary ``open()`` or ``mkdir()`` would have given.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def give_default_mode(tmp: Path | str, target: Path | str) -> None:
    """Give ``tmp``, about to replace ``target``, the mode of the file it replaces, or that
    of a new file under the process's umask."""
    try:
        mode = stat.S_IMODE(os.stat(target).st_mode)
    except OSError:
        mode = 0o666 & ~_umask()
    os.chmod(tmp, mode)


def give_default_folder_mode(folder: Path | str) -> None:
    """Give a folder made by ``mkdtemp`` the mode of an ordinary ``mkdir``."""
    os.chmod(folder, 0o777 & ~_umask())
