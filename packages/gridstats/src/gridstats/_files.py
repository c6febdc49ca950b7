"""What is at a path: the checks of input files and output folders that the readers, the writers and the
``gridstats`` command share.

Each check names what it expected and what is there instead (no file, a directory, a named pipe, an empty
file, ...), as a :class:`GridstatsInputError`, before anything is read or written.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from ._validation import GridstatsInputError

__all__ = ["what_is_there", "check_input_file", "check_output_folder", "blocking_parent"]


def what_is_there(path: Path) -> str | None:
    """None for a regular file, else what the path is ("no file", "a directory", ...), for the message."""
    try:
        st = os.stat(path)
    except (FileNotFoundError, NotADirectoryError):
        return "a broken symbolic link" if os.path.islink(path) else "no file"
    except OSError as exc:
        return f"a path it cannot look at ({exc.strerror})"
    mode = st.st_mode
    if stat.S_ISREG(mode):
        return None
    for test, name in ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a named pipe"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISSOCK, "a socket")):  # fmt: skip
        if test(mode):
            return name
    return "something that is not a regular file"


def check_input_file(path: str | os.PathLike[str], what: str) -> Path:
    """Refuse, by what is there instead, a path that is not a non-empty readable regular file.

    Parameters
    ----------
    path : str or Path
    what : str
        What the file should be, for the message ("an activations file").

    Returns
    -------
    path : Path

    Raises
    ------
    GridstatsInputError
        "expected <what>, got a directory at <path>" (or no file, a named pipe, an empty file, ...).
    """
    path = Path(path)
    there = what_is_there(path)
    if there == "no file":
        raise GridstatsInputError(f"expected {what}, got no file at {path}")
    if there is not None:
        # A pipe or a device would block or stream forever; a directory is a likely slip of the tab key.
        raise GridstatsInputError(f"expected {what}, got {there} at {path}; name a regular file")
    if path.stat().st_size == 0:
        raise GridstatsInputError(
            f"expected {what}, got an empty file (0 bytes) at {path} (probably cut short while being written): "
            "write it again"
        )
    try:
        with open(path, "rb"):
            pass
    except OSError as exc:
        raise GridstatsInputError(f"expected {what} that can be read, got {exc.strerror} at {path}") from None
    return path


def blocking_parent(path: str | os.PathLike[str]) -> tuple[Path, str] | None:
    """The nearest existing parent of ``path`` when it is not a directory: ``(parent, what it is)``, else None."""
    for parent in Path(path).parents:
        there = what_is_there(parent)
        if there == "a directory":
            return None
        if there != "no file":
            return parent, there or "a file"
    return None


def check_output_folder(folder: str | os.PathLike[str], what: str) -> Path:
    """Refuse, by what is there instead, an output folder that is not an existing directory.

    Parameters
    ----------
    folder : str or Path
    what : str
        For the message ("an existing directory for scores.parquet").

    Raises
    ------
    GridstatsInputError
        "expected <what>, got no directory at <folder>; create it first" (or a file, a named pipe, ...).
    """
    folder = Path(folder)
    there = what_is_there(folder)
    if there == "a directory":
        return folder
    if there is None:
        there = "a file"
    if there == "no file":
        blocked = blocking_parent(folder)
        if blocked is not None:  # "create it first" would not help: name what stands in the way
            raise GridstatsInputError(
                f"expected {what}, got {blocked[1]} at {blocked[0]}, where a directory should be; choose another place"
            )
        raise GridstatsInputError(f"expected {what}, got none at {folder}; create {folder} first")
    raise GridstatsInputError(f"expected {what}, got {there} at {folder}; choose another place")
