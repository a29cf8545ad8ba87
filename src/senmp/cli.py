"""The ``senmp`` command.

Subcommands of other parts of the package live in their own modules, listed in
``EXTENSIONS``; each may define ``register(subparsers)`` (new subcommands, each setting
``func=handler`` on its parser), ``add_run_arguments(parser)`` (options of ``senmp run``) and
``configure_run(args, config) -> config`` (apply those options). A module that is absent or
whose optional dependencies are missing is skipped.
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

from senmp.errors import ConfigError, SenmpError

EXTENSIONS = (
    "senmp.tasks.double_pole.cli",
    "senmp.tasks.navigation.cli",
    "senmp.bench.cli",
    "senmp.viz.cli",
)


def _extensions() -> list[ModuleType]:
    mods = []
    for name in EXTENSIONS:
        try:
            mods.append(importlib.import_module(name))
        except ModuleNotFoundError as exc:
            missing = exc.name or ""
            absent = name == missing or name.startswith(missing + ".")
            optional = missing.split(".")[0] != "senmp"
            if not (absent or optional):
                raise
    return mods


# -- progress ---------------------------------------------------------------------------------
class Progress:
    """Live display of a run: generation, best/mean fitness, diameter, evaluations (Rich)."""

    def __init__(self, total: int, title: str) -> None:
        from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeElapsedColumn
        from rich.progress import Progress as RichProgress

        self.bar = RichProgress(
            TextColumn("[bold]{task.description}"), BarColumn(bar_width=20), MofNCompleteColumn(),
            TextColumn("{task.fields[stats]}"), TimeElapsedColumn(), transient=False,
        )
        self.task_id = self.bar.add_task(title, total=total, stats="")
        self.bar.start()

    def after_generation(self, run: Any, result: Any) -> None:
        r = result.row
        stats = (f"best {r['best_fitness']:.4g}  mean {r['mean_fitness']:.4g}  "
                 f"diameter {r['mean_diameter']:.3g}  evaluations {result.evaluations:,}")
        if result.solution_index is not None:
            stats += "  [green]solved"
        self.bar.update(self.task_id, completed=result.generation, stats=stats)

    def end_of_run(self, run: Any, summary: dict[str, Any]) -> None:
        self.bar.update(self.task_id, total=summary["generations"],
                        completed=summary["generations"])
        self.bar.stop()

    def stop(self) -> None:
        self.bar.stop()


def _print_summary(summary: dict[str, Any], out: Path | None) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(show_header=False, box=None, pad_edge=False)
    keys = ("system", "seed", "generations", "evaluations", "solved", "solved_generation",
            "solved_evaluations", "best_fitness", "wall_seconds")
    for k in keys:
        v = summary.get(k)
        table.add_row(k.replace("_", " "), f"{v:.6g}" if isinstance(v, float) else str(v))
    for name, g in (summary.get("milestones") or {}).items():
        table.add_row(f"first {name.replace('_', ' ')}", str(g))
    if out is not None:
        table.add_row("run directory", str(out))
    Console().print(table)


# -- commands ---------------------------------------------------------------------------------
def _default_out(config_path: str, seed: int) -> Path:
    import time

    stamp = time.strftime("%Y%m%d-%H%M%S")
    return Path("runs") / f"{Path(config_path).stem}-seed{seed}-{stamp}"


def _execute(run: Any, epochs: int | None, quiet: bool, title: str) -> dict[str, Any]:
    progress = None
    if not quiet:
        progress = Progress(epochs or run.config.epochs, title)
        progress.bar.update(progress.task_id, completed=run.generation)
        run.hooks.append(progress)
    try:
        return run.run(epochs)
    except KeyboardInterrupt:
        if progress is not None:
            progress.stop()
        where = f"; resume with: senmp resume {run.directory.path}" if run.directory else ""
        print(f"senmp: interrupted after generation {run.generation}{where}", file=sys.stderr)
        raise SystemExit(130) from None


def cmd_run(args: argparse.Namespace) -> int:
    import numpy as np

    from senmp.config import load_config
    from senmp.run import Run
    from senmp.run.loop import fresh_seed

    config = load_config(args.file)
    for mod in _extensions():
        if hasattr(mod, "configure_run"):
            config = mod.configure_run(args, config)
    if args.epochs is not None:
        config = config.with_epochs(args.epochs)
    seed = args.seed if args.seed is not None else config.senmp.seed
    seed = fresh_seed() if seed is None else seed
    out = Path(args.out) if args.out else _default_out(args.file, seed)
    initial = None
    task_state = None
    if args.from_run:
        from senmp.run.records import RunDirectory, load_run

        previous = load_run(args.from_run)
        if len(previous.ensembles) == 0:
            raise SenmpError(f"{args.from_run}: the run has no evaluated generation to start from")
        initial = np.array(previous.ensembles[-1])
        task_state = RunDirectory(args.from_run).read_checkpoint()[2]
    run = Run(config, seed=seed, out=out, workers=args.workers, backend=args.backend,
              initial_population=initial)
    if task_state is not None and hasattr(run.task, "continue_from"):
        run.task.continue_from(task_state)
    summary = _execute(run, None, args.quiet, Path(args.file).stem)
    if not args.quiet:
        _print_summary(summary, out)
    return 0


def cmd_resume(args: argparse.Namespace) -> int:
    from senmp.run import Run

    run = Run.resume(args.dir, workers=args.workers, backend=args.backend)
    if run.finished:
        print(f"senmp: {args.dir} is finished", file=sys.stderr)
        summary = run.summary()
        summary.update(json.loads((Path(args.dir) / "summary.json").read_text())
                       if (Path(args.dir) / "summary.json").exists() else {})
    else:
        summary = _execute(run, None, args.quiet, Path(args.dir).name)
    if not args.quiet:
        _print_summary(summary, Path(args.dir))
    return 0


def cmd_validate(args: argparse.Namespace) -> int:
    from senmp.config import config_to_xml, load_config
    from senmp.model.network import NetworkSpec

    config = load_config(args.file)
    spec = NetworkSpec.from_config(config.network)
    print(config_to_xml(config), end="")
    edges = int(spec.forward_mask.sum()), int(spec.recurrent_mask.sum())
    print(f"<!-- {args.file}: valid; {spec.n} neurons ({spec.n_sensory} sensory, {spec.n_bias} "
          f"bias, {spec.n_outputs} output), {edges[0]} forward and {edges[1]} recurrent edges "
          f"-->")
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    from senmp.config import load_config
    from senmp.run.evaluators import default_workers
    from senmp.run.sweep import parse_seeds, sweep

    config = load_config(args.file)
    for mod in _extensions():
        if hasattr(mod, "configure_run"):
            config = mod.configure_run(args, config)
    from senmp.config import config_to_xml, loads_config
    from senmp.run.sweep import variants

    seeds = parse_seeds(args.seeds)
    cases = variants(config, args.vary) if args.vary else [("", config)]
    for label, case in cases:  # every variant must be a valid configuration before any run
        try:
            loads_config(config_to_xml(case), f"{args.file} with {label}")
        except ConfigError as exc:
            raise SenmpError(f"--vary {label}: {exc.message}") from None
    done = {"n": 0}

    def progress(row: dict[str, Any]) -> None:
        done["n"] += 1
        if not args.quiet:
            print(f"[{done['n']}/{len(seeds)}] seed {row['seed']}: solved={row['solved']} "
                  f"generation={row['solved_generation']} "
                  f"evaluations={row['solved_evaluations']}", file=sys.stderr)

    for label, case in cases:
        out = Path(args.out) / label if (args.out and label) else args.out
        result = sweep(case, seeds, out, workers=args.workers or default_workers(),
                       epochs=args.epochs, progress=progress)
        stats = result["statistics"]
        title = f"{args.file}{' with ' + label if label else ''}"
        print(f"{title}: {stats['solved']}/{stats['runs']} runs solved")
        for key, value in stats.items():
            if isinstance(value, dict) and value["n"]:
                print(f"  {key:28s} mean {value['mean']:10.2f}  sd {value['sd']:10.2f}  "
                      f"median {value['median']:10.1f}  (n={value['n']})")
    return 0


def _at_least(low: int) -> Any:
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"'{text}' is not an integer") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"{value} is too small (at least {low})")
        return value

    return parse


_positive = _at_least(1)
_workers = _positive
_seed = _at_least(0)


def build_parser() -> argparse.ArgumentParser:
    from senmp import __version__

    parser = argparse.ArgumentParser(
        prog="senmp", description="Stochastic Evolutionary Neuron Migration Process")
    parser.add_argument("--version", action="version", version=f"senmp {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("run", help="run an experiment file")
    p.add_argument("file", help="experiment XML (thesis Appendix A format)")
    p.add_argument("--seed", type=_seed, help="seed (default: the file's, else fresh entropy)")
    p.add_argument("--out", help="run directory (default: runs/<file>-seed<S>-<time>)")
    p.add_argument("--epochs", type=_positive, help="maximum generations (overrides the file)")
    p.add_argument("--workers", type=_workers, default=None,
                   help="evaluation processes (default: all cores where the task gains)")
    p.add_argument("--backend", choices=("local", "ray"), default="local",
                   help="evaluation processes on this machine, or on a Ray cluster "
                        "(RAY_ADDRESS; pip install 'senmp[ray]')")
    p.add_argument("--from", dest="from_run", metavar="RUN_DIR",
                   help="start from the last ensemble (and system state) of an earlier run")
    p.add_argument("--quiet", action="store_true", help="no progress display or summary")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("resume", help="continue an interrupted run")
    p.add_argument("dir", help="run directory")
    p.add_argument("--workers", type=_workers, default=None)
    p.add_argument("--backend", choices=("local", "ray"), default="local")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_resume)

    p = sub.add_parser("sweep", help="many seeded runs of one file, with statistics")
    p.add_argument("file")
    p.add_argument("--seeds", default="1-10", help="e.g. 1-100 or 1,5,9 (default 1-10)")
    p.add_argument("--vary", metavar="ATTR=V1,V2",
                   help="one sweep per value of a <senmp> or system attribute, e.g. "
                        "configs=12,24,48 (the thesis's Tables 5-8); runs in OUT/ATTR=V/")
    p.add_argument("--out", help="directory for seed-S/ runs, runs.csv and sweep.json")
    p.add_argument("--epochs", type=_positive)
    p.add_argument("--workers", type=_workers, default=None,
                   help="runs at once (default: all cores)")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("validate", help="check a file and print its resolved configuration")
    p.add_argument("file")
    p.set_defaults(func=cmd_validate)

    for mod in _extensions():
        if hasattr(mod, "register"):
            mod.register(sub)
        if hasattr(mod, "add_run_arguments"):
            for name in ("run", "sweep"):
                mod.add_run_arguments(sub.choices[name])
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except ConfigError as exc:
        print(exc, file=sys.stderr)
        return exc.exit_code
    except SenmpError as exc:
        print(f"senmp: {exc}", file=sys.stderr)
        return exc.exit_code
    except BrokenPipeError:  # pragma: no cover - e.g. piping into head
        return 0


if __name__ == "__main__":
    sys.exit(main())
