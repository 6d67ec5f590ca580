"""Where the package's own files are, and the checks that keep a build's output and cache away from them.

A build writes only into its output folder (``--out``) and its cache (``--cache-dir``).  Every folder or file a
command writes or reads by name goes through one resolver (:func:`resolve_path`): ``~`` is expanded (a quoted
``'~/r'`` means the home folder, never a folder named ``~``), the path made absolute and its links resolved, so
every check below sees where the files will really go.  No written path may be, or lie inside, the archive
(``results/``), the package's source (``replication/``, ``figures/``, ``tests/``, ``docs/``, ``.git/``), the
Python installation, or a system folder (:data:`SYSTEM`), nor be the checkout's root, where a build's
``figures/`` would land on the figure scripts.  Each folder is checked before anything is computed: that it can be written (by making and removing a probe folder, which finds
read-only file systems and ``/proc`` as root alike), that no name in it is longer than the file system allows,
and that no file sits where the build needs a folder (or the reverse).  Every refusal is one line naming the
option, the value and what is allowed.
"""

from __future__ import annotations

import importlib.util
import os
import shutil
import sys
import sysconfig
import tempfile
from collections.abc import Iterable
from pathlib import Path


def resolve_path(value: Path | str, links: bool = True) -> Path:
    """The one resolver of every path a command writes or reads by name: ``~`` expanded, made absolute, and (with
    ``links``) its links resolved; a link that leads nowhere resolves to where it points, so the checks refuse it
    first (:func:`check_folder`)."""
    path = Path(os.path.expanduser(os.fspath(value))).absolute()
    return path.resolve() if links else path


#: The package's folder, and the checkout it sits in (for an installed wheel: site-packages).
PACKAGE = Path(__file__).resolve().parent
REPO_ROOT = PACKAGE.parent
#: The archived results (:mod:`replication.archive.store`); ``REPLICATION_ARCHIVE`` names another copy (one
#: downloaded to check a build against, or a damaged one in the tests).
ARCHIVE_ROOT = resolve_path(os.environ.get("REPLICATION_ARCHIVE") or REPO_ROOT / "results")
#: The figure scripts: ``figures/`` of the checkout, which an installed package carries as ``replication.figures``.
FIGURES_DIR = Path(importlib.util.find_spec("replication.figures").submodule_search_locations[0]).resolve()
#: The longest name a build writes inside its folders (``tables/purpose_recognition_sweep.svg.tmp`` and the like),
#: kept free under the file system's limit on a whole path.
LONGEST_INSIDE = 120


#: System folders, which no command writes into (and whose files no command reads as its input): the kernel's, the
#: devices', the configuration's and the operating system's programs and libraries.  Not ``/usr`` or ``/var/lib``
#: whole, where checkouts live (``/usr/src/app``, ``/var/lib/jenkins/workspace``), nor ``/usr/local``.
SYSTEM = ("/proc", "/sys", "/dev", "/etc", "/bin", "/sbin", "/lib", "/lib32", "/lib64", "/boot", "/usr/bin",
          "/usr/sbin", "/usr/lib", "/usr/lib32", "/usr/lib64", "/usr/libexec", "/usr/include", "/usr/share")
#: ... but for these, the shared memory a cache may well be put in.
NOT_SYSTEM = ("/dev/shm",)


def system_folder(path: Path | str) -> Path | None:
    """The system folder (:data:`SYSTEM`) that ``path``, resolved, is or lies inside; None where there is none."""
    resolved = resolve_path(path)
    if any(resolved == Path(f) or Path(f) in resolved.parents for f in NOT_SYSTEM):
        return None
    return next((Path(f) for f in SYSTEM if resolved == Path(f) or Path(f) in resolved.parents), None)


def protected() -> list[tuple[Path, str]]:
    """The folders no command may write into (beyond the archive's own commands), with what they are; and the
    system folders (:func:`system_folder`)."""
    python = {Path(sysconfig.get_path(name)) for name in ("stdlib", "platstdlib", "purelib", "platlib")}
    if sys.prefix != sys.base_prefix:  # a virtual environment: all of it (a system prefix, /usr, holds checkouts)
        python.add(Path(sys.prefix))
    return [*((folder, "the Python installation") for folder in sorted(python)),
            (ARCHIVE_ROOT, "the archived results"), (REPO_ROOT / "results", "the archived results"),
            (PACKAGE, "the package's source"),
            (FIGURES_DIR, "the figure scripts"), (REPO_ROOT / "figures", "the figure scripts"),
            (REPO_ROOT / "tests", "the tests"), (REPO_ROOT / "docs", "the documentation"),
            (REPO_ROOT / ".git", "the repository's history")]


def _refuse(option: str, value: Path | str, why: str, what: str) -> None:
    raise ValueError(f"{option}={str(value)!r} is not allowed: {why}; {what}")


def check_folder(option: str, value: Path | str, *, folders: Iterable[str] = (), files: Iterable[str] = (),
                 what: str = "choose another folder", shown: str | None = None, root_ok: bool = False) -> Path:
    """Refuse ``value`` as the folder of ``option`` (``--out``, ``--cache-dir``) unless a build can write there:
    not empty, not protected, no dangling link, names within the file system's limits, writable (probed), and
    ``folders`` / ``files`` inside it, where they exist, of the kind the build writes there.  Returns the folder
    as :func:`resolve_path` resolves it, where the build must write.  Refusals name ``shown`` (by default the
    value), the option's own text where the folder is that of a file (:func:`check_file`, which passes
    ``root_ok``: a single file may go in the checkout's root, where a build's folders may not)."""
    text, path = str(value), Path(value).expanduser()
    value = value if shown is None else shown
    if text == "" or text.isspace():
        _refuse(option, value, "an empty name is the current folder", "give a folder name")
    limit = _limit(Path("/"), "PC_NAME_MAX", 255)
    long = [part for part in path.absolute().parts if len(os.fsencode(part)) > limit]
    if long:  # before anything looks at the path, which would fail with ENAMETOOLONG
        _refuse(option, value, f"the name {long[0][:40]!r}... is {len(os.fsencode(long[0]))} bytes long, over the "
                               f"file system's limit of {limit}", what)
    try:
        return _check_folder(option, value, path, folders, files, what, root_ok)
    except OSError as error:
        _refuse(option, value, f"it cannot be used ({error.strerror or error})", what)


def check_file(option: str, value: Path | str, *, suffix: str, what: str = "choose another file") -> Path:
    """Refuse ``value`` as the file ``option`` writes (``benchmark --out``) unless it can be written there: a name
    ending in ``suffix``, not a folder, not protected, in a folder that can be written (:func:`check_folder`).
    Returns the file as :func:`resolve_path` resolves it."""
    text = os.fspath(value)
    if text == "" or text.isspace():
        _refuse(option, value, "an empty name is no file", "give a file name")
    if not text.endswith(suffix):
        _refuse(option, value, f"expected a file name ending in {suffix}", what)
    path = Path(os.path.expanduser(text))
    if path.is_symlink():
        _refuse(option, value, f"it is a symbolic link (to {os.readlink(path)!r}); the command writes a file of its "
                               "own", what)
    if path.is_dir():
        _refuse(option, value, "it is a folder", what)
    if path.exists() and not path.is_file():
        _refuse(option, value, "it exists and is not a regular file", what)
    return check_folder(option, path.parent, what=what, shown=text, root_ok=True) / path.name


def _inside(resolved: Path) -> tuple[Path, str] | None:
    """The protected folder (and what it is) that ``resolved`` is, or lies inside; None where there is none."""
    if (system := system_folder(resolved)) is not None:
        return system, "a system folder"
    for folder, name in protected():
        folder = folder.resolve()
        if resolved == folder or folder in resolved.parents:
            return folder, name
    return None


def _check_folder(option: str, value, path: Path, folders: Iterable[str], files: Iterable[str], what: str,
                  root_ok: bool) -> Path:
    if path.is_symlink() and not path.exists():
        _refuse(option, value, f"it is a symbolic link to {os.readlink(path)!r}, which does not exist",
                "remove the link or choose another folder")
    resolved = resolve_path(path)
    if resolved == REPO_ROOT.resolve() and not root_ok:
        _refuse(option, value, "it is the checkout's root, where a build's figures/ would overwrite the figure "
                               "scripts", what)
    if inside := _inside(resolved):
        _refuse(option, value, f"it is inside {inside[0]} ({inside[1]}), which builds never write", what)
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
        for name in (*folders, *files):
            inside = resolved / name
            if inside.is_symlink():
                _refuse(option, value, f"{inside} is a symbolic link (to {os.readlink(inside)!r}), where the build "
                                       f"writes {'a folder' if name in folders else 'a file'} of its own",
                        "remove the link or choose another folder")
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
    return resolved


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
