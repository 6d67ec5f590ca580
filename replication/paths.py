"""Where the package's own files are, and the checks that keep a build's output and cache away from them.

A build writes only into its output folder (``--out``) and its cache (``--cache-dir``).  Neither may be, or lie
inside, the archive (``results/``), the package's source (``replication/``, ``figures/``, ``tests/``, ``docs/``,
``.git/``) or the checkout's root, where a build's ``figures/`` would land on the figure scripts.  Each folder is
checked before anything is computed: that it can be written (by making and removing a probe folder, which finds
read-only file systems and ``/proc`` as root alike), that no name in it is longer than the file system allows,
and that no file sits where the build needs a folder (or the reverse).  Every refusal is one line naming the
option, the value and what is allowed.
"""

from __future__ import annotations

import importlib.util
import os
import shutil
import tempfile
from collections.abc import Iterable
from pathlib import Path

#: The package's folder, and the checkout it sits in (for an installed wheel: site-packages).
PACKAGE = Path(__file__).resolve().parent
REPO_ROOT = PACKAGE.parent
#: The archived results (:mod:`replication.archive.store`); ``REPLICATION_ARCHIVE`` names another copy (one
#: downloaded to check a build against, or a damaged one in the tests).
ARCHIVE_ROOT = Path(os.environ.get("REPLICATION_ARCHIVE") or REPO_ROOT / "results").resolve()
#: The figure scripts: ``figures/`` of the checkout, which an installed package carries as ``replication.figures``.
FIGURES_DIR = Path(importlib.util.find_spec("replication.figures").submodule_search_locations[0]).resolve()
#: The longest name a build writes inside its folders (``tables/purpose_recognition_sweep.svg.tmp`` and the like),
#: kept free under the file system's limit on a whole path.
LONGEST_INSIDE = 120


def protected() -> list[tuple[Path, str]]:
    """The folders no build may write into, with what they are."""
    return [(ARCHIVE_ROOT, "the archived results"), (REPO_ROOT / "results", "the archived results"),
            (PACKAGE, "the package's source"),
            (FIGURES_DIR, "the figure scripts"), (REPO_ROOT / "figures", "the figure scripts"),
            (REPO_ROOT / "tests", "the tests"), (REPO_ROOT / "docs", "the documentation"),
            (REPO_ROOT / ".git", "the repository's history")]


def _refuse(option: str, value: Path | str, why: str, what: str) -> None:
    raise ValueError(f"{option}={str(value)!r} is not allowed: {why}; {what}")


def check_folder(option: str, value: Path | str, *, folders: Iterable[str] = (), files: Iterable[str] = (),
                 what: str = "choose another folder") -> None:
    """Refuse ``value`` as the folder of ``option`` (``--out``, ``--cache-dir``) unless a build can write there:
    not empty, not protected, no dangling link, names within the file system's limits, writable (probed), and
    ``folders`` / ``files`` inside it, where they exist, of the kind the build writes there."""
    text = str(value)
    if text == "" or text.isspace():
        _refuse(option, value, "an empty name is the current folder", "give a folder name")
    path = Path(value).expanduser()
    limit = _limit(Path("/"), "PC_NAME_MAX", 255)
    long = [part for part in path.absolute().parts if len(os.fsencode(part)) > limit]
    if long:  # before anything looks at the path, which would fail with ENAMETOOLONG
        _refuse(option, value, f"the name {long[0][:40]!r}... is {len(os.fsencode(long[0]))} bytes long, over the "
                               f"file system's limit of {limit}", what)
    try:
        _check_folder(option, value, path, folders, files, what)
    except OSError as error:
        _refuse(option, value, f"it cannot be used ({error.strerror or error})", what)


def _check_folder(option: str, value, path: Path, folders: Iterable[str], files: Iterable[str], what: str) -> None:
    if path.is_symlink() and not path.exists():
        _refuse(option, value, f"it is a symbolic link to {os.readlink(path)!r}, which does not exist",
                "remove the link or choose another folder")
    resolved = path.resolve()
    if resolved == REPO_ROOT.resolve():
        _refuse(option, value, "it is the checkout's root, where a build's figures/ would overwrite the figure "
                               "scripts", what)
    for folder, name in protected():
        folder = folder.resolve()
        if resolved == folder or folder in resolved.parents:
            _refuse(option, value, f"it is inside {folder} ({name}), which builds never write", what)
    existing = resolved
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir():
        _refuse(option, value, f"{existing} is a file, not a folder", what)
    limit = _limit(existing, "PC_NAME_MAX", 255)
    long = [part for part in resolved.parts if len(os.fsencode(part)) > limit]
    if long:
        _refuse(option, value, f"the name {long[0][:40]!r}... is {len(os.fsencode(long[0]))} bytes long, over this "
                               f"file system's limit of {limit}", what)
    total = _limit(existing, "PC_PATH_MAX", 4096)
    if len(os.fsencode(str(resolved))) + LONGEST_INSIDE > total:
        _refuse(option, value, f"the path is {len(os.fsencode(str(resolved)))} bytes long, too long for the files "
                               f"a build writes inside it (this file system allows {total})", what)
    if reason := _unwritable(existing):
        _refuse(option, value, reason, what)
    if resolved.is_dir():
        for name in folders:
            inside = resolved / name
            if inside.exists() and not inside.is_dir():
                _refuse(option, value, f"{inside} is a file where the build writes a folder", "remove it or "
                                                                                               "choose another folder")
        for name in files:
            inside = resolved / name
            if inside.exists() and not inside.is_file():
                _refuse(option, value, f"{inside} is not a file, and the build writes a file there",
                        "remove it or choose another folder")


def _limit(path: Path, name: str, default: int) -> int:
    try:
        return int(os.pathconf(path, name))
    except (OSError, ValueError, AttributeError):
        return default


def _unwritable(existing: Path) -> str | None:
    """Why nothing can be made in the existing folder ``existing``, found by making (and removing) a probe."""
    try:
        probe = tempfile.mkdtemp(prefix=".probe-", dir=existing)
    except OSError as error:
        return f"it cannot be written: making a folder in {existing} failed ({error.strerror or error})"
    shutil.rmtree(probe, ignore_errors=True)
    return None
