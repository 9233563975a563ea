"""Location of eunha's small data files (SN II yields, stellar lifetimes, ...).

A data file ``name`` that belongs in the subdirectory ``subdir`` of a data tree (``yields/ww95_elements.csv``,
``lifetimes/tms_hpt2000_raiteri1996.csv``) is searched, in order, in

1. ``directory``, a run parameter (e.g. ``Feedback.data_dir``),
2. ``$EUNHA_DATA_DIR``,
3. the user data directory (:func:`eunha.cooling.tables.user_data_dir`: ``$XDG_DATA_HOME/eunha`` or
   ``~/.local/share/eunha``),

and in each of them both as ``<dir>/<name>`` and ``<dir>/<subdir>/<name>``: a directory that holds the file
itself works, and so does the root of a data tree (``EUNHA_DATA_DIR=/path/to/data`` with the files in
``data/yields/`` and ``data/lifetimes/``).  The cooling tables have their own lookup
(:func:`eunha.cooling.tables.find_table`), with the same three directories.
"""

from __future__ import annotations

import os
from pathlib import Path

from .cooling.tables import user_data_dir

__all__ = ["DataFileError", "data_search_directories", "find_data_file"]


class DataFileError(FileNotFoundError):
    """A data file was not found (one-line message naming the file and every directory searched)."""


def data_search_directories(directory=None, parameter: str = "Feedback.data_dir") -> list[tuple[Path, str]]:
    """The directories :func:`find_data_file` searches, in order, each with where it came from: ``directory``
    (the run parameter ``parameter``), ``$EUNHA_DATA_DIR`` (when set and not empty), the user data directory."""
    out = []
    if directory not in (None, ""):
        out.append((Path(directory).expanduser(), parameter))
    env = os.environ.get("EUNHA_DATA_DIR", "")
    if env:
        out.append((Path(env).expanduser(), "$EUNHA_DATA_DIR"))
    out.append((user_data_dir(), "user data directory"))
    return out


def find_data_file(name: str, subdir: str, directory=None, parameter: str = "Feedback.data_dir") -> Path:
    """Path of the data file ``name``: the first of ``<dir>/<name>``, ``<dir>/<subdir>/<name>`` that is a file,
    for ``dir`` in :func:`data_search_directories` (``directory``, ``$EUNHA_DATA_DIR``, the user data directory).

    Parameters
    ----------
    name : file name, e.g. ``"ww95_elements.csv"``.
    subdir : the subdirectory it has in a data tree, e.g. ``"yields"`` (``""`` or None: the directories only).
    directory : the run parameter's value (None or ``""``: not set).
    parameter : the run parameter's name, for the message (e.g. ``"Feedback.data_dir"``).

    Raises
    ------
    DataFileError
        (a FileNotFoundError) with one line naming the file, every path searched and where its directory came
        from, and how to point eunha at the file.
    """
    tried = []
    for d, why in data_search_directories(directory, parameter):
        candidates = [d / name] + ([d / subdir / name] if subdir else [])
        for p in candidates:
            if p.is_file():
                return p
            tried.append(f"{p.parent} ({why})")
    where = ", ".join(tried)
    sub = f" or a directory with it in {subdir}/" if subdir else ""
    msg = (f"data file {name} not found; searched: {where}; set {parameter} or EUNHA_DATA_DIR to the "
           f"directory that holds {name}{sub}")
    raise DataFileError(" ".join(msg.split("\n")))
