"""Command line: ``python -m replication figures|verify|archive [--quick]`` and ``python -m replication benchmark``.

A mistake in the arguments, the configuration or the environment stops the command before anything is computed
or written, with one line naming the parameter, the value and what is allowed, and exit status 2.  SIGINT
(Ctrl-C), SIGTERM and SIGHUP stop it with one line and exit status 130, 143 or 129, its workers gone; every result
finished before is in the cache, whole, and the output folder is as it was (:mod:`replication.engine.signals`).
Nothing waits for ever: a scheduler that does not answer is refused within 20 s, and a batch in which no call
finishes for ``--task-timeout`` seconds, a worker dies or a cluster has no worker left ends with one line and exit
status 3 (:mod:`replication.engine.executors`).  A closed pipe (``verify | head -1``) ends the printing quietly,
and the command still exits with its own status.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import sys
import time
from pathlib import Path

from replication.config import Config
from replication.engine.cache import DEFAULT_DIR, Cache, atomic_write_text, install_one_line_warnings
from replication.engine.executors import (
    MAX_OVERSUBSCRIPTION,
    TASK_TIMEOUT_S,
    ExecutorError,
    available_cores,
    make_executor,
)
from replication.engine.signals import Stopped, handle_signals, ignore_signals, raise_if_stopped, stopped

PROG = "python -m replication"
#: The levels of ``verify --level`` (:mod:`replication.archive.statistical`).
LEVELS = ("auto", "bitwise", "statistical")


class _Parser(argparse.ArgumentParser):
    """argparse, with its errors in one line (no usage text) and exit status 2."""

    def error(self, message: str):
        self.exit(2, f"{PROG}: error: {message}\n")


def _folder(option: str):
    """An argparse type: a folder name, refused at once if empty (``Path("")`` would be the current folder)."""

    def parse(text: str) -> Path:
        if not text.strip():
            raise argparse.ArgumentTypeError(f"{option}={text!r} is not allowed: an empty name is the current "
                                             "folder; give a folder name")
        return Path(text)

    parse.__name__ = "folder"
    return parse


def _scheduler(text: str) -> str:
    """An argparse type: a Dask scheduler address, ``tcp://HOST:PORT`` (or ``tls://``)."""
    if not re.fullmatch(r"(tcp|tls)://[^\s/:]+:\d{1,5}", text):
        raise argparse.ArgumentTypeError(f"--scheduler={text!r} is not allowed: expected a Dask scheduler's "
                                         "address, tcp://HOST:PORT")
    return text


class _Append(argparse.Action):
    """``--only a --only b`` is ``--only a,b`` (argparse would keep the last one only)."""

    def __call__(self, parser, namespace, values, option_string=None):
        before = getattr(namespace, self.dest, None)
        setattr(namespace, self.dest, values if before is None else f"{before},{values}")


def _build_arguments(command: argparse.ArgumentParser, out: bool = True) -> None:
    """The arguments of a build (``figures``, ``verify``, ``archive``)."""
    command.add_argument("--quick", action="store_true", help="a smaller configuration (CI, previews); the report says so")
    if out:
        command.add_argument("--out", type=_folder("--out"), default=Path("reports"),
                             help="output directory (default: reports)")
    command.add_argument("--jobs", type=int, default=None,
                         help=f"local worker processes: at most the cores ({available_cores()} here), or "
                              f"{MAX_OVERSUBSCRIPTION} times as many with --oversubscribe (default: every core)")
    command.add_argument("--oversubscribe", action="store_true", help="allow --jobs above the number of cores")
    command.add_argument("--scheduler", type=_scheduler, default=None, metavar="tcp://HOST:PORT",
                         help="run the batches on this Dask distributed scheduler instead of local processes")
    command.add_argument("--task-timeout", type=float, default=TASK_TIMEOUT_S, metavar="SECONDS",
                         help=f"give up when no call of a batch finishes for this long, on a local pool or a "
                              f"cluster (default: {TASK_TIMEOUT_S:g})")
    command.add_argument("--no-cache", action="store_true", help="recompute every stage and store nothing")
    command.add_argument("--cache-dir", type=_folder("--cache-dir"), default=DEFAULT_DIR,
                         help=f"cache directory (default: {DEFAULT_DIR})")
    command.add_argument("--set", default=[], action="append", type=_setting, metavar="SECTION.FIELD=VALUE",
                         help="change one configuration value (JSON, or a bare word for a string), e.g. "
                              "evaluation.first_seed=10; may be repeated")


def _only_argument(parser: argparse.ArgumentParser, after: str = "") -> None:
    parser.add_argument("--only", default=None, action=_Append,
                        help="comma-separated figure scripts to make (and only the stages they need), e.g. fig3,fig4; "
                             f"may be repeated{after}")


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(prog=PROG, description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    figures = sub.add_parser("figures", help="run the pipeline, regenerate Figs. 3-8 and build reports/index.html")
    _build_arguments(figures)
    _only_argument(figures)
    figures.add_argument("--seed", type=int, default=0, help="base seed (default: 0)")
    verify = sub.add_parser("verify", help="build the full (or --quick) run and compare every table with results/; "
                                           "exit 1 on any difference")
    _build_arguments(verify)
    _only_argument(verify, "; only the tables they write are compared (an archived table the build does not "
                           "write is not a difference)")
    verify.add_argument("--level", choices=LEVELS, default="auto",
                        help="bitwise: every table equal to the archive's to the last bits (or within rounding); "
                             "statistical: every statistic within the archived 95%% intervals (deterministic ones "
                             "within rounding) and no decided claim answer changed; auto (default): bitwise where "
                             "this build and the archive both ran with the arithmetic pins and the same package "
                             "versions, statistical elsewhere")
    archive = sub.add_parser("archive", help="build the full (or --quick) run and replace its archive in results/")
    _build_arguments(archive, out=False)
    convergence = sub.add_parser("convergence", help="the convergence study (decision 12): learned error against "
                                                     "demonstrations, into results/convergence/")
    _build_arguments(convergence, out=False)
    multiverse = sub.add_parser("multiverse", help="every combination of the silent choices at the claimed "
                                                   "placements, as a specification curve, into results/multiverse/")
    _build_arguments(multiverse, out=False)
    multiverse.add_argument("--rejudge", action="store_true",
                            help="judge the archived multiverse again by today's rules from its archived placements, "
                                 "without repeating a run (rewrites multiverse.csv and records the commit)")
    scenes = sub.add_parser("scenes", help="the scene study: the verdict under other object layouts and camera "
                                           "heights, into results/scenes/")
    _build_arguments(scenes, out=False)
    for command in (archive, convergence, multiverse, scenes):
        command.add_argument("--allow-dirty", action="store_true",
                             help="archive from a working tree with uncommitted changes or untracked files (the "
                                  "manifest and results/history.csv then record git_dirty = true)")
    sub.add_parser("architecture", help="rewrite the generated lists of docs/architecture.md (the layers, the tree, "
                                        "the stage graph) from the code")
    sub.add_parser("env", help="print the arithmetic pins as shell exports, for starting Python (or a Dask worker) "
                              "with them: eval \"$(python -m replication env)\"")
    emulate = sub.add_parser("emulate", help="every table-making stage under the choices other CPUs' libraries "
                                             "would make, each in a fresh process; exit 1 where any differs")
    emulate.add_argument("--quick", action="store_true", help="the quick build's stages (minutes per setting)")
    emulate.add_argument("--unpinned", action="store_true", help="with the arithmetic pins off (to see them matter)")
    emulate.add_argument("--jobs", type=int, default=1, help="settings computed at once (default: 1)")
    emulate.add_argument("--combine", action="store_true",
                         help="the settings packed into as few processes as hold them, each one other CPU whose every "
                              "library chooses otherwise at once (faster; without it, one setting a process, which "
                              "names the library a difference comes from)")
    fingerprint = sub.add_parser("fingerprint", help="one digest per table-making stage, computed here from "
                                                     "nothing, as JSON (what emulate compares)")
    fingerprint.add_argument("--quick", action="store_true", help="the quick build's stages")
    fingerprint.add_argument("--out", type=_folder("--out"), required=True, help="the JSON file to write")
    bench = sub.add_parser("benchmark", help="measure learning, rendering and pipeline throughput")
    bench.add_argument("--out", type=_folder("--out"), default=Path("reports/tables/benchmark.json"))
    bench.add_argument("--quick", action="store_true", help="time the quick pipeline instead of the full one")
    return parser


def console() -> None:
    """``python -m replication`` and the ``view-estimation`` script: this process started again with the arithmetic
    pins in its environment where it lacked them (:func:`replication.cpu.restart_pinned`), then :func:`main`."""
    from replication import cpu

    cpu.restart_pinned()
    raise SystemExit(main())


def _architecture_blocks() -> dict:
    """The generated blocks of ``docs/architecture.md``: marker name -> the function that makes it."""
    from replication.layers import layers_markdown, tree_markdown
    from replication.studies import graph_markdown

    return {"layers": layers_markdown, "tree": tree_markdown, "stages": graph_markdown}


def write_architecture(path: Path | None = None) -> str:
    """Rewrite each generated block of ``docs/architecture.md`` (between ``<!-- name:begin -->`` and
    ``<!-- name:end -->``) from the code; returns the path written."""
    from replication.paths import REPO_ROOT

    path = path or REPO_ROOT / "docs" / "architecture.md"
    text = path.read_text()
    for name, make in _architecture_blocks().items():
        text = re.sub(rf"(<!-- {name}:begin -->\n).*?(\n<!-- {name}:end -->)",
                      lambda m, make=make: m.group(1) + make() + m.group(2), text, flags=re.S)
    atomic_write_text(path, text)
    return str(path)


class _QuietPipe:
    """stdout that a closed pipe cannot break (``verify --quick | head -1``): once the reader has gone, what is left
    to print goes nowhere, and the command still ends with its own exit status (the verdict's)."""

    def __init__(self, stream):
        self._stream, self._closed = stream, False

    def write(self, text: str) -> int:
        if not self._closed:
            try:
                self._stream.write(text)
                self._stream.flush()
            except BrokenPipeError:
                self._closed = True
                try:  # Python's own flush at exit would find the pipe closed too
                    os.dup2(os.open(os.devnull, os.O_WRONLY), self._stream.fileno())
                except (OSError, ValueError, AttributeError):
                    pass
        return len(text)

    def flush(self) -> None:
        self.write("")

    def __getattr__(self, name):
        return getattr(self._stream, name)


def main(argv: list[str] | None = None) -> int:
    stdout, sys.stdout = sys.stdout, _QuietPipe(sys.stdout)
    try:
        return _main(argv)
    finally:
        sys.stdout = stdout


def _main(argv: list[str] | None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if args.command == "architecture":
        print(write_architecture())
        return 0
    if args.command == "env":
        from replication import cpu

        print(cpu.shell_exports())
        return 0
    if args.command in ("emulate", "fingerprint"):
        return _emulate(parser, args)
    handle_signals()
    install_one_line_warnings()
    try:
        if args.command == "benchmark":
            from replication.benchmark import main as bench
            from replication.paths import check_file

            try:  # the output file, refused before anything is measured
                out = check_file("--out", args.out, suffix=".json", what="choose another file")
            except ValueError as error:
                parser.error(str(error))
            status = bench(out, quick=args.quick)
        elif args.command == "verify":
            status = _verify(parser, args)
        elif args.command == "archive":
            status = _archive(parser, args)
        elif args.command == "convergence":
            status = _convergence(parser, args)
        elif args.command == "multiverse":
            status = _multiverse(parser, args)
        elif args.command == "scenes":
            status = _scenes(parser, args)
        else:
            status = _figures(parser, args)
        raise_if_stopped()  # a signal that a finaliser swallowed still stops the command
        return status
    except ExecutorError as error:  # a bounded wait ran out: no call finished, a worker died, no worker left
        print(f"{PROG}: {error}", file=sys.stderr)
        return 3
    except KeyboardInterrupt as error:
        ignore_signals()
        stop = error if isinstance(error, Stopped) else (stopped() or Stopped(signal.SIGINT))
        print(f"{PROG}: interrupted by {signal.Signals(stop.signum).name}; every result finished so far is in the "
              "cache and a rerun resumes from it; the output folder holds no partial build", file=sys.stderr)
        return stop.status


def _emulate(parser: argparse.ArgumentParser, args) -> int:
    """``emulate``: the comparison of :mod:`replication.emulate`; ``fingerprint``: one setting's digests."""
    from replication import emulate
    from replication.engine.cache import atomic_write_text

    if args.command == "fingerprint":
        from replication.paths import check_file

        try:  # before minutes of computing
            out = check_file("--out", args.out, suffix=".json")
        except ValueError as error:
            parser.error(str(error))
        atomic_write_text(out, json.dumps(emulate.fingerprint(args.quick), indent=1) + "\n")
        return 0
    comparison = emulate.compare(pinned=not args.unpinned, quick=args.quick, jobs=args.jobs, combine=args.combine)
    for line in comparison.lines():
        print(f"emulate: {line}")
    print(f"emulate: {'identical under every setting' if comparison.identical else 'DIFFERS'} "
          f"({'pins off' if args.unpinned else 'pinned'})")
    return 0 if comparison.identical else 1


def _setting(text: str) -> tuple[str, str, object]:
    """``--set section.field=value``: the value read as JSON, or as a string where it is not JSON."""
    name, equals, value = text.partition("=")
    section, dot, field = name.partition(".")
    if not (equals and dot and section and field):
        raise argparse.ArgumentTypeError(f"{text!r} is not allowed: expected SECTION.FIELD=VALUE, e.g. "
                                         "evaluation.first_seed=10")
    try:
        return section, field, json.loads(value)
    except ValueError:
        return section, field, value


def _setting_text(section: str, field: str, value) -> str:
    """A ``--set`` as the user wrote it (near enough): ``section.field=value``, the value as JSON."""
    try:
        shown = json.dumps(value, allow_nan=True)
    except (TypeError, ValueError):
        shown = repr(value)
    return f"{section}.{field}={shown[:80]}"


def _config(parser: argparse.ArgumentParser, args) -> Config:
    """The run's configuration from the command line (``--quick``, ``--seed``, ``--set``).  A refusal names what
    was wrong whole: ``--seed=...`` for the seed, ``--set section.field=...`` for a setting."""
    import dataclasses
    import typing

    seed = getattr(args, "seed", 0)
    changes: dict = {}
    sections = [name for name, kind in typing.get_type_hints(Config).items() if dataclasses.is_dataclass(kind)]
    for section, field, value in getattr(args, "set", []):
        if section not in sections:
            parser.error(f"--set {_setting_text(section, field, value)} is not allowed: {section!r} is not a section "
                         f"of the configuration; expected one of {', '.join(sections)}"
                         + (" (the base seed is --seed)" if section == "seed" else ""))
        changes.setdefault(section, {})[field] = value
    try:
        config = Config.quick_config(seed=seed) if args.quick else Config(seed=seed)
    except ValueError as error:
        parser.error(f"--{error}")
    try:
        from replication.sim.geometry import check_scene

        config = config.replace(**changes) if changes else config
        check_scene(config)
        return config
    except ValueError as error:
        parser.error(_blamed(str(error), getattr(args, "set", [])))


def _blamed(message: str, settings: list) -> str:
    """A refusal of the configuration, with the ``--set`` that caused it: ``--set <message>`` where the message
    names a field the user set, else the message followed by the settings given (whose effect it is)."""
    named = message.split("=", 1)[0]
    if any(named == f"{section}.{field}" for section, field, _ in settings):
        return f"--set {message}"
    return message + (f" (given --set {', '.join(_setting_text(*s) for s in settings)})" if settings else "")


def _refuse_settings(parser: argparse.ArgumentParser, args, command: str) -> None:
    """The archive holds the default configuration only: a command that writes into ``results/`` refuses ``--set``
    (a changed configuration is built with ``figures`` or ``verify``, which never write there)."""
    settings = getattr(args, "set", [])
    if settings:
        parser.error(f"--set {_setting_text(*settings[0])} is not allowed with {command}: {command} writes into the "
                     "archive (results/), which holds the default configuration only, and every later verify would "
                     "find it not comparable; build a changed configuration with figures or verify --set instead")


def _build(parser: argparse.ArgumentParser, args, out: Path):
    """Run a build from the command line's arguments; returns (config, pipeline, index, seconds, executor)."""
    from replication.build import check_environment, make_pipeline, run
    from replication.sim import GLUnavailableError

    config = _config(parser, args)
    try:
        only = args.only.split(",") if getattr(args, "only", None) is not None else None
        cache = Cache(args.cache_dir, enabled=not args.no_cache)
        pipeline = make_pipeline(config, out, cache, None, only)
        check_environment(pipeline)
        executor = make_executor(args.jobs, args.scheduler, args.oversubscribe, args.task_timeout)
    except (ValueError, GLUnavailableError) as error:
        parser.error(str(error))
    with executor:
        pipeline.executor = executor
        start = time.perf_counter()
        index = run(pipeline)
    return config, pipeline, index, time.perf_counter() - start, executor.description


def _figures(parser: argparse.ArgumentParser, args) -> int:
    _, pipeline, index, seconds, where = _build(parser, args, args.out)
    print(f"report written to {index} in {seconds:.1f} s on {where}")
    _kept(pipeline)
    print(f"verification: {_verification(pipeline).summary()}")
    return 0


def _kept(pipeline) -> None:
    """Say which files under the output folder's tables/ and figures/ the build kept, since no build wrote them."""
    kept = getattr(pipeline.out, "kept", [])
    if kept:
        print(f"kept {len(kept)} file{'s' if len(kept) != 1 else ''} that no build wrote: {', '.join(kept[:5])}"
              + (f" and {len(kept) - 5} more" if len(kept) > 5 else ""))


def _verification(pipeline):
    """The build's tables against the archive, as its report states it (``verification.json``)."""
    from replication.archive.verify import verification_from_json

    return verification_from_json((pipeline.out.out_dir / "verification.json").read_text())


def _verify(parser: argparse.ArgumentParser, args) -> int:
    _, pipeline, index, seconds, where = _build(parser, args, args.out)
    checked = _verification(pipeline)
    level = checked.resolve(args.level)
    for line in checked.lines("both" if level == "statistical" else "bitwise"):
        print(f"verify: {line}")
    why = f" (auto: {checked.why_level()})" if args.level == "auto" else ""
    print(f"verify: level {level}{why}; built in {seconds:.1f} s on {where}; report {index}")
    _kept(pipeline)
    return 0 if checked.level_ok(level) else 1


def _clean_tree(parser: argparse.ArgumentParser, args, what: str) -> None:
    """Refuse to archive from a tree with changes the commit does not hold, unless ``--allow-dirty``."""
    from replication.paths import REPO_ROOT
    from replication.report.provenance import working_tree_changes

    changes = working_tree_changes(REPO_ROOT) or []
    if changes and not args.allow_dirty:
        shown = ", ".join(changes[:3]) + (f" and {len(changes) - 3} more" if len(changes) > 3 else "")
        parser.error(f"{what}: the working tree has {len(changes)} changed or untracked "
                     f"path{'s' if len(changes) != 1 else ''} ({shown}); commit them, or pass --allow-dirty to "
                     "archive anyway (recorded as git_dirty = true)")


def _archive(parser: argparse.ArgumentParser, args) -> int:
    import json
    import tempfile

    from replication import __version__
    from replication.archive.store import write_archive

    _refuse_settings(parser, args, "archive")
    _clean_tree(parser, args, "archive")
    with tempfile.TemporaryDirectory(prefix="archive-build-") as out:
        _, pipeline, _, seconds, where = _build(parser, args, Path(out))
        provenance = json.loads((Path(out) / "provenance.json").read_text())
        if provenance.get("git_dirty"):
            print(f"{PROG}: warning: archiving from a dirty working tree (--allow-dirty); the manifest and "
                  "results/history.csv record git_dirty = true", file=sys.stderr)
        destination = write_archive(Path(out), provenance, __version__)
    print(f"archived {len(list((destination / 'tables').glob('*')))} tables of version {__version__} (config "
          f"{provenance['config_hash']}, commit {str(provenance['git_commit'])[:12]}) in {destination}, built in "
          f"{seconds:.1f} s on {where}")
    return 0


def _study(parser: argparse.ArgumentParser, args, name: str):
    """A study archived apart from the full build (it does not fit the build's time target): its stage's result,
    the build's provenance and wall time, and where it ran."""
    from replication.build import REPO_ROOT, check_cache
    from replication.engine.pipeline import Pipeline
    from replication.report.provenance import collect
    from replication.studies import STAGES

    _refuse_settings(parser, args, name)
    _clean_tree(parser, args, name)
    config = _config(parser, args)
    try:
        cache = Cache(args.cache_dir, enabled=not args.no_cache)
        check_cache(cache, [stage for stage, s in STAGES.items() if s.cached])
        executor = make_executor(args.jobs, args.scheduler, args.oversubscribe, args.task_timeout)
    except ValueError as error:
        parser.error(str(error))
    with executor:
        pipeline = Pipeline(config, STAGES, cache, executor)
        start = time.perf_counter()
        result = pipeline.result(name)
        seconds = time.perf_counter() - start
        provenance = collect(config, pipeline.stats, REPO_ROOT, executor.description)
    return config, result, provenance, seconds, executor.description


def _convergence(parser: argparse.ArgumentParser, args) -> int:
    """The convergence study (decision 12), into ``results/convergence/``."""
    from replication.studies import convergence

    _, table, provenance, seconds, where = _study(parser, args, "convergence")
    directory = convergence.DIRECTORY.parent / ("convergence-quick" if args.quick else "convergence")
    convergence.write(table, provenance, seconds, directory)
    print(f"convergence: {len(table)} rows in {directory}, in {seconds:.1f} s on {where}")
    return 0


def _scenes(parser: argparse.ArgumentParser, args) -> int:
    """The scene study, into ``results/scenes/``."""
    from replication.studies import scenes

    _, tables, provenance, seconds, where = _study(parser, args, "scenes")
    directory = scenes.DIRECTORY.parent / ("scenes-quick" if args.quick else "scenes")
    scenes.write(tables, provenance, seconds, directory)
    print(f"scenes: {len(tables['scenes'])} scenes in {directory}, in {seconds:.1f} s on {where}")
    return 0


def _multiverse(parser: argparse.ArgumentParser, args) -> int:
    """The multiverse of silent choices, into ``results/multiverse/``."""
    from replication.experiments import multiverse
    from replication.experiments.visibility import paper_limits
    from replication.studies import multiverse as archived

    _refuse_settings(parser, args, "multiverse")
    if args.rejudge:
        from replication.paths import REPO_ROOT
        from replication.report.provenance import _git

        directory = archived.DIRECTORY.parent / ("multiverse-quick" if args.quick else "multiverse")
        try:
            archived.rejudge(directory, _git("rev-parse", "HEAD", cwd=REPO_ROOT))
        except ValueError as error:
            parser.error(str(error))
        print(f"multiverse: {directory} judged again by today's rules")
        return 0
    config, table, provenance, seconds, where = _study(parser, args, "multiverse")
    names = [choice.name for choice in multiverse.choices(config)]
    directory = archived.DIRECTORY.parent / ("multiverse-quick" if args.quick else "multiverse")
    archived.write(table, names, provenance, seconds, where, paper_limits(config), directory,
                   multiverse.marked(config, multiverse.specifications(config)))
    specs, seeds = table.specification.nunique(), table.seed.nunique()
    print(f"multiverse: {specs} specifications at {len(table) // (specs * seeds)} placements with {seeds} seeds in "
          f"{directory}, in {seconds:.1f} s on {where}")
    return 0
