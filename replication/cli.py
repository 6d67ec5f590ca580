"""Command line: ``python -m replication figures [--quick]`` and ``python -m replication benchmark``."""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

from replication.cache import Cache
from replication.config import Config


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m replication", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    figures = sub.add_parser("figures", help="run the pipeline, regenerate Figs. 3-8 and build reports/index.html")
    figures.add_argument("--quick", action="store_true", help="a smaller configuration (CI, previews); the report says so")
    figures.add_argument("--out", type=Path, default=Path("reports"), help="output directory (default: reports)")
    figures.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="parallel processes (default: all cores)")
    figures.add_argument("--only", default="", help="comma-separated figure scripts to run, e.g. fig3,fig4")
    figures.add_argument("--no-cache", action="store_true", help="recompute every stage")
    figures.add_argument("--cache-dir", type=Path, default=None, help="cache directory (default: .cache)")
    figures.add_argument("--seed", type=int, default=0, help="base seed (default: 0)")
    bench = sub.add_parser("benchmark", help="measure render, kinematic and learning throughput")
    bench.add_argument("--out", type=Path, default=Path("reports/tables/benchmark.json"))
    return parser


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if args.command == "benchmark":
        from replication.benchmark import main as bench

        return bench(args.out)
    if args.jobs < 1:
        raise SystemExit(f"--jobs={args.jobs} is not allowed: expected an integer >= 1")
    from replication.report import build

    config = Config.quick_config(seed=args.seed) if args.quick else Config(seed=args.seed)
    cache = Cache(args.cache_dir or Cache().directory, enabled=not args.no_cache)
    only = [name.strip() for name in args.only.split(",") if name.strip()]
    start = time.perf_counter()
    index = build(config, out_dir=args.out, cache=cache, jobs=args.jobs, only=only)
    print(f"report written to {index} in {time.perf_counter() - start:.1f} s")
    return 0
