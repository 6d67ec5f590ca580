"""Where a build writes: figures and tables under the output folder, each written atomically, and what the report
shows of them (:class:`Output`, :class:`Artifact`).

Drawing a figure (its legibility check, then saving it) is most of a figure's time.  A build whose calls run in
other processes draws its figures aside too (:attr:`Output.draw_aside`): each figure is pickled and drawn in one
spawned process, under this process's matplotlib settings, while the build goes on to its next stage, and
:meth:`Output.drawn` collects them before the report.  The files are the same either way; a figure that cannot be
pickled, or loaded there, is drawn here.
"""

from __future__ import annotations

import gzip
import io
import json
import multiprocessing
import os
import pickle
import re
import secrets
import shutil
from collections import defaultdict
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from replication.config import Config, config_hash
from replication.engine.cache import atomic_write_bytes, atomic_write_text
from replication.engine.legibility import check_figure, check_width
from replication.engine.signals import deferred_signals, raise_if_stopped
from replication.paths import check_folder, resolve_path


def _drawn_vertices(path) -> np.ndarray | slice:
    """A path's vertices that are drawn: not the placeholder of a CLOSEPOLY or STOP code."""
    from matplotlib.path import Path as MplPath

    if path.codes is None:
        return slice(None)
    return ~np.isin(path.codes, (MplPath.CLOSEPOLY, MplPath.STOP))


def _drawn(artist, axis: str) -> np.ndarray:
    """The data coordinates an artist draws along ``axis`` ("x" or "y") of its axes."""
    column = "xy".index(axis)
    if hasattr(artist, "get_xydata"):  # a line
        return np.asarray(artist.get_xydata(), float).reshape(-1, 2)[:, column]
    from matplotlib.collections import PathCollection

    points = [np.asarray(path.vertices, float).reshape(-1, 2)[:, column][_drawn_vertices(path)]
              for path in artist.get_paths()]
    if isinstance(artist, PathCollection):  # a scatter: its paths are the marker, its offsets the data
        return np.asarray(artist.get_offsets(), float).reshape(-1, 2)[:, column]
    return np.concatenate(points) if points else np.empty(0)


def svg_size(data: bytes) -> tuple[float, float]:
    """A matplotlib SVG's width and height [pt], from its root element."""
    head = data[:2000].decode("utf-8", "replace")
    match = re.search(r'<svg[^>]*\bwidth="([0-9.]+)pt"[^>]*\bheight="([0-9.]+)pt"', head)
    if not match:
        raise ValueError("not a matplotlib SVG: no width and height in pt")
    return float(match.group(1)), float(match.group(2))


def check_log_axes(figure, name: str) -> None:
    """Refuse a figure whose data on a log axis is zero, negative or not finite: matplotlib drops such points
    silently, and the lines to them become false vertical strokes. Lines across the axes (``axhline``,
    ``axvline``) are checked on their data axis only."""
    for ax in figure.axes:
        for axis in ("x", "y"):
            if getattr(ax, f"get_{axis}scale")() != "log":
                continue
            # an artist blended with axes coordinates along this axis (axvline on a log y, say) is not data here
            across = ax.get_xaxis_transform() if axis == "y" else ax.get_yaxis_transform()
            for artist in [*ax.lines, *ax.collections]:
                if artist.get_transform() == across:
                    continue
                values = _drawn(artist, axis)
                bad = ~np.isfinite(values) | (values <= 0)
                if bad.any():
                    label = artist.get_label()
                    raise ValueError(
                        f"figure {name!r}: {int(bad.sum())} of {values.size} values of {label!r} on the log {axis} "
                        f"axis of the panel {ax.get_title()!r} are zero, negative or not finite (first: "
                        f"{values[bad][0]!r}); draw them on a floor or leave them out")


@dataclass
class Artifact:
    """A figure or table this build made, held in memory for the report, with the script that made it."""

    kind: str
    name: str
    path: Path
    section: str
    caption: str
    script: str
    data: Any = None  # the figure's bytes, or the table
    show: bool = True
    tables: tuple[str, ...] = ()  # a figure's: the tables it draws from
    archived: bool = False  # a table copied from a study archived apart, not recomputed by this build
    values: dict = field(default_factory=dict)  # what the caption's template may name beyond the configuration
    alt: str = ""  # a figure's: what it shows, in a sentence with its headline number (a template, as the caption)
    seeds: str = ""  # a figure's: which seeds (demonstration sets) made it
    perception: str = ""  # a figure's: which perception made it


#: What a build owns in its output folder: each build replaces these with its own, so a folder never holds two
#: builds' results.  Files a build did not write (a README at the top, a user's notes in ``figures/``, the
#: benchmark's ``tables/benchmark.json``) are kept where they are: :data:`RECORD` lists what the last build wrote.
OWNED_FOLDERS = ("tables", "figures")
OWNED_FILES = ("index.html", "provenance.json", "verification.json")
#: The list of the files (relative paths) the last build wrote into :data:`OWNED_FOLDERS`.
RECORD = ".build-files.json"
#: A build writes into a staging folder inside its output folder, named so, and swaps it into place at the end.
STAGING = ".staging-"


class Output:
    """Where a build writes: figures and tables under ``out_dir``, and what the report shows of them.

    ``out_dir`` is a staging folder inside the output folder (``final_dir``) until :meth:`publish` swaps what the
    build wrote into place: an interrupted or failed build leaves the output folder as it was, and a finished one
    replaces the last build's tables, figures and report with its own (:data:`OWNED_FOLDERS`,
    :data:`OWNED_FILES`) and keeps every file no build wrote (:attr:`kept` names them)."""

    def __init__(self, out_dir: Path | str, config: Config):
        self._given = out_dir  # as the user wrote it, for the messages
        self.final_dir = resolve_path(out_dir, links=False)
        self._token = f"{os.getpid()}-{secrets.token_hex(4)}"
        self.published = False
        self.kept: list[str] = []  # files under the owned folders that no build wrote, kept by publish
        self.config_hash = config_hash(config)
        self.perception = config.perception.mode
        self.artifacts: list[Artifact] = []
        self.texts: dict[str, list[str]] = defaultdict(list)
        self.files: dict[str, list[Path]] = defaultdict(list)  # by section: data files beyond the tables
        #: draw figures in a process of their own while the build goes on (a build whose calls run elsewhere sets it)
        self.draw_aside = False
        self._drawer: ProcessPoolExecutor | None = None
        self._drawing: list[tuple[Artifact, Any, dict, Future]] = []  # artifact, figure, metadata, drawing aside

    @property
    def _staging(self) -> Path:
        return self.final_dir / f"{STAGING}{self._token}"

    @property
    def out_dir(self) -> Path:
        """Where the build writes now: the staging folder, or once published the output folder."""
        return self.final_dir if self.published else self._staging

    def check_writable(self) -> None:
        """Fail now, before anything is computed, if the outputs could not be written (:func:`check_folder`); from
        then on the build writes where the folder's links lead."""
        self.final_dir = check_folder("--out", self._given, folders=OWNED_FOLDERS, files=OWNED_FILES,
                                      what="choose another output directory")

    def publish(self) -> Path:
        """Swap what this build wrote into the output folder (signals held off meanwhile), and return it.  The last
        build's files go (those its :data:`RECORD` lists; a folder without one, from a build of version 0.8 or
        before, counts every table and figure there as that build's); every other file is kept."""
        if self.published:
            return self.final_dir
        _remove_stale(self.final_dir)
        if self._staging.exists():
            backup = self.final_dir / f".old-{self._token}"
            written = {f"{f}/{p.name}" for f in OWNED_FOLDERS if (self._staging / f).is_dir()
                       for p in (self._staging / f).iterdir()}
            atomic_write_text(self._staging / RECORD, json.dumps(sorted(written), indent=1) + "\n")
            before = _record(self.final_dir)
            with deferred_signals():
                backup.mkdir()
                for name in (*OWNED_FOLDERS, *OWNED_FILES, RECORD):
                    if (self.final_dir / name).exists() or (self.final_dir / name).is_symlink():
                        os.replace(self.final_dir / name, backup / name)
                for entry in self._staging.iterdir():
                    os.replace(entry, self.final_dir / entry.name)
                self.kept = _keep_foreign(backup, self.final_dir, written, before)
                self.published = True
            shutil.rmtree(backup, ignore_errors=True)
            shutil.rmtree(self._staging, ignore_errors=True)
        self.published = True
        for artifact in self.artifacts:
            artifact.path = self._moved(artifact.path)
        self.files = defaultdict(list, {k: [self._moved(p) for p in v] for k, v in self.files.items()})
        return self.final_dir

    def discard(self) -> None:
        """Remove the staging folder of a build that did not finish (the output folder stays as it was), and end
        the figures' process (at once where a figure is still drawn there: the build failed or was stopped)."""
        self._close_drawer()
        if not self.published:
            shutil.rmtree(self._staging, ignore_errors=True)

    def _close_drawer(self) -> None:
        drawer, self._drawer, drawing, self._drawing = self._drawer, None, self._drawing, []
        if drawer is None:
            return
        if any(not future.done() for *_, future in drawing):
            for process in list((drawer._processes or {}).values()):  # it ignores SIGINT, SIGTERM and SIGHUP
                process.kill()
        drawer.shutdown(wait=True, cancel_futures=True)

    def _moved(self, path: Path) -> Path:
        try:
            return self.final_dir / path.relative_to(self._staging)
        except ValueError:
            return path

    def figure(self, figure, name: str, *, section: str, caption: str, script: str, tables: tuple[str, ...],
               seeds: str, perception: str | None = None, fmt: str = "svg", values: dict | None = None,
               alt: str = "") -> Artifact:
        """Save a figure, with the tables it draws from, the seeds and perception that made it (the run's by
        default), for the line under it in the report.  ``caption`` is a template (Jinja) of what is drawn,
        rendered with the configuration (``config``) and ``values``; ``alt`` is one too (what the figure shows,
        with its headline number).  A figure that would draw a zero, a negative or a non-finite value on a log
        axis is refused (:func:`check_log_axes`)."""
        check_log_axes(figure, name)
        metadata = ({"Date": None, "Description": f"config {self.config_hash}"} if fmt == "svg"
                    else {"Description": f"config {self.config_hash}"})
        artifact = self._add(Artifact("figure", name, self.out_dir / "figures" / f"{name}.{fmt}", section, caption,
                                      script, None, tables=tables, seeds=seeds,
                                      perception=perception or self.perception, values=values or {}, alt=alt))
        pickled = _pickled(figure) if self.draw_aside else None
        if pickled is None:
            self._write_figure(artifact, saved_figure(figure, name, fmt, metadata))
        else:
            future = self._drawer_pool().submit(_draw_pickled, pickled, name, fmt, metadata, _settings())
            self._drawing.append((artifact, figure, metadata, future))
        return artifact

    def drawn(self) -> None:
        """Wait for the figures drawn aside and write them, each as :func:`saved_figure` refuses or saves it (the
        first refusal raised here, naming its figure); a figure the other process could not load is drawn here."""
        drawing, self._drawing = self._drawing, []
        try:
            pending = {future for *_, future in drawing}
            while pending:  # a signal stops the wait, as it stops a batch
                raise_if_stopped()
                _, pending = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
            for artifact, figure, metadata, future in drawing:
                data = future.result()
                if data is None:
                    data = saved_figure(figure, artifact.name, artifact.path.suffix[1:], metadata)
                self._write_figure(artifact, data)
        except BaseException:  # a refusal, or a stop: the build ends; discard() ends a drawing still running at once
            self._drawing = [entry for entry in drawing if not entry[3].done()]
            raise

    def _drawer_pool(self) -> ProcessPoolExecutor:
        if self._drawer is None:
            self._drawer = ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn"),
                                               initializer=_start_drawer, initargs=(os.getpid(),))
        return self._drawer

    def _write_figure(self, artifact: Artifact, data: bytes) -> None:
        atomic_write_bytes(artifact.path, data)
        artifact.data = data

    def table(self, table: pd.DataFrame, name: str, *, section: str, caption: str, script: str,
              show: bool = True, compressed: bool = False, archived: bool = False) -> Artifact:
        """Save a table as CSV, or with ``compressed`` as gzipped CSV (``.csv.gz``, without a timestamp, so the
        same table gives the same bytes) for the per-episode tables that would be several MB; ``archived``: a
        table of a study archived apart, which this build copies and does not recompute (verification says so)."""
        text = table.to_csv(index=False)
        path = self.out_dir / "tables" / f"{name}.csv{'.gz' if compressed else ''}"
        if compressed:
            atomic_write_bytes(path, gzip.compress(text.encode(), mtime=0))
        else:
            atomic_write_text(path, text)
        return self._add(Artifact("table", name, path, section, caption, script, table, show, archived=archived))

    def json(self, data: Any, name: str, *, section: str) -> Path:
        """Write ``tables/<name>.json``, linked from ``section`` with its tables."""
        path = self.out_dir / "tables" / f"{name}.json"
        atomic_write_text(path, json.dumps(data, indent=2, sort_keys=True, default=_jsonable))
        self.files[section].append(path)
        return path

    def text(self, section: str, html: str) -> None:
        """A paragraph of the report's section, computed from this build's results."""
        self.texts[section].append(html)

    def _add(self, artifact: Artifact) -> Artifact:
        self.artifacts.append(artifact)
        return artifact


def saved_figure(figure, name: str, fmt: str, metadata: dict) -> bytes:
    """A figure checked (:func:`check_figure`: refused with every broken rule named) and saved as ``fmt``, tightly
    cropped at 130 dpi; an SVG wider than the report's column is refused too."""
    check_figure(figure, name)
    buffer = io.BytesIO()
    figure.savefig(buffer, format=fmt, bbox_inches="tight", dpi=130, metadata=metadata)
    if fmt == "svg":
        check_width(svg_size(buffer.getvalue())[0] / 72, name)
    return buffer.getvalue()


#: The figures' process runs at this niceness, so that it yields a core to the build's calls and draws on the cores
#: they leave idle (a batch's last calls, the summaries computed here).
DRAWER_NICENESS = 19


def _start_drawer(parent: int) -> None:
    """The figures' process: it dies with the build (:func:`~replication.engine.executors._die_with_parent`) and
    yields the CPU to every other process (:data:`DRAWER_NICENESS`)."""
    from replication.engine.executors import _die_with_parent

    _die_with_parent(parent)
    os.nice(DRAWER_NICENESS)


def _pickled(figure) -> bytes | None:
    """The figure as bytes for the figures' process, or None where it cannot be pickled (a lambda in an artist)."""
    try:
        return pickle.dumps(figure, protocol=pickle.HIGHEST_PROTOCOL)
    except (pickle.PicklingError, AttributeError, TypeError):
        return None


def _settings() -> dict:
    """This process's matplotlib settings (the figures' style sets some), for the figures' process."""
    import matplotlib

    return {key: value for key, value in matplotlib.rcParams.items() if key != "backend"}


def _draw_pickled(data: bytes, name: str, fmt: str, metadata: dict, settings: dict) -> bytes | None:
    """:func:`saved_figure` of a pickled figure, in the figures' process, under the build's matplotlib settings;
    None where the figure cannot be loaded here (an artist of a class this process cannot import)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with matplotlib.rc_context(settings):
        try:
            figure = pickle.loads(data)
        except Exception:  # noqa: BLE001  any failure to load means: draw it in the build's process
            return None
        try:
            return saved_figure(figure, name, fmt, metadata)
        finally:
            plt.close(figure)


def _jsonable(value: Any) -> Any:
    if hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"cannot serialise {type(value).__name__}")


def _record(folder: Path) -> set[str] | None:
    """What the last build in ``folder`` wrote into its owned folders (:data:`RECORD`): nothing where no build
    wrote there (no ``provenance.json``), None where a build did without recording it (version 0.8 or before)."""
    try:
        names = json.loads((folder / RECORD).read_text())
    except (OSError, ValueError):
        return None if (folder / "provenance.json").exists() else set()
    return {n for n in names if isinstance(n, str)} if isinstance(names, list) else None


def _keep_foreign(backup: Path, folder: Path, written: set[str], before: set[str] | None) -> list[str]:
    """Move back from ``backup`` into ``folder`` every file of the owned folders that no build wrote: not written
    now (``written``), nor by the last build (``before``; without its record, every table and figure there)."""
    kept = []
    for owned in OWNED_FOLDERS:
        if not (backup / owned).is_dir() or (backup / owned).is_symlink():
            continue
        for entry in sorted((backup / owned).iterdir()):
            name = f"{owned}/{entry.name}"
            last = name in before if before is not None else entry.name.endswith(_BUILT_SUFFIXES)
            if name in written or last:
                continue
            (folder / owned).mkdir(exist_ok=True)
            os.replace(entry, folder / owned / entry.name)
            kept.append(name)
    return kept


#: What a build of version 0.8 or before wrote into its owned folders (for a folder without :data:`RECORD`).
_BUILT_SUFFIXES = (".csv", ".csv.gz", ".json", ".svg", ".png")


def _remove_stale(folder: Path) -> None:
    """Staging and backup folders left in ``folder`` by builds whose process is gone (killed with SIGKILL, say).
    A backup is first emptied back into place: an owned name the output folder lacks goes back (the swap was
    undone half way), and the files no build wrote go back beside the new build's (:func:`_keep_foreign`)."""
    for path in folder.glob(".*-*-*"):
        kind, _, rest = path.name[1:].partition("-")
        pid = rest.split("-", 1)[0]
        if f".{kind}-" in (STAGING, ".old-") and pid.isdigit() and path.is_dir() and not _alive(int(pid)):
            if kind == "old":
                for name in (*OWNED_FOLDERS, *OWNED_FILES, RECORD):
                    if os.path.lexists(path / name) and not os.path.lexists(folder / name):
                        os.replace(path / name, folder / name)
                _keep_foreign(path, folder, _record(folder) or set(), _record(path))
            shutil.rmtree(path, ignore_errors=True)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True
