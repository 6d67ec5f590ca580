"""Command line: ``python -m replication figures [--quick]`` and ``python -m replication benchmark``.

A mistake in the arguments, the configuration or the environment stops the command before anything is computed
or written, with one line naming the parameter, the value and what is allowed, and exit status 2.  Ctrl-C stops
it with one line and exit status 130; every result finished before is in the cache, whole.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from replication.cache import DEFAULT_DIR, Cache
from replication.config import Config
from replication.executors import MAX_OVERSUBSCRIPTION, available_cores, make_executor

PROG = "python -m replication"


class _Parser(argparse.ArgumentParser):
    """argparse, with its errors in one line (no usage text) and exit status 2."""

    def error(self, message: str):
        self.exit(2, f"{PROG}: error: {message}\n")


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(prog=PROG, description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    figures = sub.add_parser("figures", help="run the pipeline, regenerate Figs. 3-8 and build reports/index.html")
    figures.add_argument("--quick", action="store_true", help="a smaller configuration (CI, previews); the report says so")
    figures.add_argument("--out", type=Path, default=Path("reports"), help="output directory (default: reports)")
    figures.add_argument("--jobs", type=int, default=None,
                         help=f"local worker processes: at most the cores ({available_cores()} here), or "
                              f"{MAX_OVERSUBSCRIPTION} times as many with --oversubscribe (default: every core)")
    figures.add_argument("--oversubscribe", action="store_true", help="allow --jobs above the number of cores")
    figures.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                         help="run the batches on this Dask distributed scheduler instead of local processes")
    figures.add_argument("--only", default=None,
                         help="comma-separated figure scripts to make (and only the stages they need), e.g. fig3,fig4")
    figures.add_argument("--no-cache", action="store_true", help="recompute every stage and store nothing")
    figures.add_argument("--cache-dir", type=Path, default=DEFAULT_DIR, help=f"cache directory (default: {DEFAULT_DIR})")
    figures.add_argument("--seed", type=int, default=0, help="base seed (default: 0)")
    bench = sub.add_parser("benchmark", help="measure learning, rendering and pipeline throughput")
    bench.add_argument("--out", type=Path, default=Path("reports/tables/benchmark.json"))
    bench.add_argument("--quick", action="store_true", help="time the quick pipeline instead of the full one")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    try:
        if args.command == "benchmark":
            from replication.benchmark import main as bench

            return bench(args.out, quick=args.quick)
        return _figures(parser, args)
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted; every result finished so far is in the cache, and a rerun resumes from it",
              file=sys.stderr)
        return 130


def _figures(parser: argparse.ArgumentParser, args) -> int:
    from replication.build import check_environment, make_pipeline
    from replication.sim import GLUnavailableError

    try:
        config = Config.quick_config(seed=args.seed) if args.quick else Config(seed=args.seed)
        only = args.only.split(",") if args.only is not None else None
        cache = Cache(args.cache_dir, enabled=not args.no_cache)
        executor = make_executor(args.jobs, args.scheduler, args.oversubscribe)
    except ValueError as error:
        parser.error(str(error))
    with executor:
        try:
            pipeline = make_pipeline(config, args.out, cache, executor, only)
            check_environment(pipeline)
        except (ValueError, GLUnavailableError) as error:
            parser.error(str(error))
        start = time.perf_counter()
        index = pipeline.result("report")
    print(f"report written to {index} in {time.perf_counter() - start:.1f} s on {executor.description}")
    return 0
