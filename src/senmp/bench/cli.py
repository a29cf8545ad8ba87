"""``senmp bench double-pole``: seeded benchmark runs of the double pole presets."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from senmp.arguments import at_least, positive
from senmp.config.schema import comma_items, quoted
from senmp.errors import SenmpError


def register(subparsers: argparse._SubParsersAction) -> None:
    from senmp.bench.double_pole import PRESETS, add_output_arguments, runs_count
    from senmp.bench.peer import add_peer_arguments, local_peers

    bench = subparsers.add_parser("bench", help="benchmarks (seeded repeated runs)")
    sub = bench.add_subparsers(dest="benchmark", required=True, metavar="BENCHMARK")
    p = sub.add_parser(
        "double-pole", help="double pole balancing: SENMP and peers on the same physics",
        description="K seeded runs of a double pole preset, SENMP and optionally neat-python "
                    "and CMA-ES on the same physics, protocol and evaluation counting. Presets: "
                    + "; ".join(f"{k}: {v.description}" for k, v in PRESETS.items()),
    )
    p.add_argument("--preset", default="dpv",
                   help="preset name, a comma list, or 'all' (default: dpv)")
    p.add_argument("--runs", type=runs_count, default=10, help="SENMP runs (default 10)")
    p.add_argument("--seed0", type=at_least(0), default=1, help="first seed (default 1)")
    p.add_argument("--workers", type=positive, default=1,
                   help="evaluation processes per SENMP run (default 1)")
    p.add_argument("--epochs", type=positive, help="maximum generations (default: the file's)")
    p.add_argument("--peers", default="",
                   help="comma list of registered peers (here: "
                        f"{', '.join(p.name for p in local_peers('double-pole'))}; default none)")
    p.add_argument("--peer-runs", type=runs_count, default=10, help="runs per peer (default 10)")
    p.add_argument("--peer-max-evaluations", type=positive, default=100_000,
                   help="evaluation budget of a peer run (default 100000)")
    add_peer_arguments(p, "double-pole")
    p.add_argument("--examples", type=Path, help="directory of the thesis files")
    add_output_arguments(p, Path("bench/results/double-pole"), "preset")
    p.set_defaults(func=cmd_double_pole)
    from senmp.bench.ablation import add_parser as add_ablation
    from senmp.bench.gymnasium import add_parser as add_gymnasium

    add_gymnasium(sub, positive)
    add_ablation(sub, positive)


def cmd_double_pole(args: argparse.Namespace) -> int:
    from senmp.bench.double_pole import (
        PRESETS,
        ResultWriter,
        format_table,
        missing_extra,
        plural,
        results_line,
        run_benchmark,
    )
    from senmp.bench.peer import PeerOptions, chosen_peers, peer_values

    names = list(PRESETS) if args.preset == "all" else comma_items(args.preset, "--preset")
    unknown = [n for n in names if n not in PRESETS]
    if unknown:
        raise SenmpError(f"unknown preset {quoted(unknown[0])} (known: {', '.join(PRESETS)}, all)")
    peers = comma_items(args.peers, "--peers") if args.peers else []
    options = PeerOptions(runs=args.peer_runs, max_evaluations=args.peer_max_evaluations,
                          values=peer_values(args, chosen_peers(peers, "double-pole"),
                                             "double-pole"))

    def report(r):  # type: ignore[no-untyped-def]
        if not args.quiet:
            state = "solved" if r.solved else "unsolved"
            if r.error:
                state = f"stopped by an error ({r.error})"
            print(f"{r.preset} {r.method} seed {r.seed}: {state}, "
                  f"{plural(r.evaluations, 'evaluation')}, {plural(r.generations, 'generation')}, "
                  f"{r.wall_seconds:.2f} s", flush=True)

    try:
        for name in names:
            out = None if args.no_save else args.out / name
            summary = run_benchmark(
                PRESETS[name], runs=args.runs, seed0=args.seed0, workers=args.workers,
                peers=peers, peer_options=options, epochs=args.epochs, examples=args.examples,
                out=out, report=report)
            print(format_table(summary))
            if out is not None:
                print(results_line(out, ResultWriter.FILES))
            print()
    except ModuleNotFoundError as exc:
        if exc.name in ("neat", "cma"):
            raise SenmpError(missing_extra(exc)) from None
        raise
    return 0


if __name__ == "__main__":  # pragma: no cover
    from senmp.cli import main

    sys.exit(main(["bench", *sys.argv[1:]]))
