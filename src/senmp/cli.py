"""The ``senmp`` command.

Subcommands of other parts of the package live in their own modules, listed in
``EXTENSIONS``; each may define ``register(subparsers)`` (new subcommands, each setting
``func=handler`` on its parser), ``add_run_arguments(parser)`` (options of ``senmp run``) and
``configure_run(args, config) -> config`` (apply those options). Every listed module must
import (a failure is an internal error); optional third-party dependencies are imported only by
the subcommand that needs them, which then says what to install.
"""

from __future__ import annotations

from senmp import interrupts

interrupts.hold_if_command()  # a Ctrl-C from here on is answered by main(): rc 130, one line

import argparse  # noqa: E402
import contextlib  # noqa: E402
import importlib  # noqa: E402
import os  # noqa: E402
import re  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import traceback  # noqa: E402
import warnings  # noqa: E402
from collections.abc import Iterator  # noqa: E402
from pathlib import Path  # noqa: E402
from types import ModuleType  # noqa: E402
from typing import Any  # noqa: E402

from senmp._optional import missing_extra_of  # noqa: E402
from senmp.arguments import at_least, generation_choice, network_choice, positive  # noqa: E402
from senmp.config.schema import listing, quoted  # noqa: E402
from senmp.errors import ConfigError, SenmpError, command_line  # noqa: E402

EXTENSIONS = (
    "senmp.tasks.navigation.cli",
    "senmp.bench.cli",
    "senmp.viz.cli",
    "senmp.commands.analysis",
    "senmp.commands.drive",
    "senmp.commands.replicate",
    "senmp.commands.play",
)
DEBUG_ENV = "SENMP_DEBUG"
EXIT_CODES = f"""\
exit status:
  0    success
  1    internal error (a bug: the traceback is saved to a file, or shown with {DEBUG_ENV}=1;
       please report it)
  2    bad input: files, arguments, configurations, run directories
  130  interrupted by Ctrl-C (SIGINT); the run directory can be resumed
  143  stopped by SIGTERM; the run directory can be resumed
"""


def _extensions() -> list[ModuleType]:
    return [importlib.import_module(name) for name in EXTENSIONS]


# -- commands ---------------------------------------------------------------------------------
def _default_out(config_path: str, seed: int) -> Path:
    import time

    stamp = time.strftime("%Y%m%d-%H%M%S")
    return Path("runs") / f"{Path(config_path).stem}-seed{seed}-{stamp}"


def _execute(run: Any, quiet: bool) -> dict[str, Any]:
    """Run with a progress display; a signal leaves the directory resumable and says so."""
    from senmp.progress import Recorded, make_progress, system_name

    saved = Recorded(run.generation)
    run.hooks.append(saved)
    try:
        if not quiet:  # the bar stops itself when the run ends or is interrupted
            run.hooks.append(make_progress(run.config.epochs, system_name(run.config),
                                           run.generation))
        return run.run()
    except KeyboardInterrupt as exc:
        raise Interrupted(exc, run, saved.generation) from None


class Interrupted(Exception):
    """A signal ended a run: carries what the one-line message needs."""

    def __init__(self, signal: KeyboardInterrupt, run: Any = None, generation: int = 0,
                 text: str | None = None) -> None:
        super().__init__()
        self.signal = signal
        self.run = run
        self.generation = generation
        self.text = text

    def message(self) -> str:
        verb = ("terminated" if isinstance(self.signal, interrupts.Terminated)
                else "interrupted")
        run = self.run
        if self.text is not None:
            return f"senmp: {verb} {self.text}"
        if run is None:
            return f"senmp: {verb} before the run started (nothing was written)"
        where = (f"; resume with: senmp resume {run.directory.path}" if run.directory
                 else "")
        return f"senmp: {verb} after generation {self.generation}{where}"


def _new_run(task_state: Any = None, **kwargs: Any) -> Any:
    """``Run(**kwargs)``, its directory created whole or not at all despite a signal."""
    from senmp.run import Run

    run = None
    try:
        with interrupts.deferred():
            run = Run(quiet=True, **kwargs)  # the command shows its own progress
            if task_state is not None and hasattr(run.task, "continue_from"):
                run.task.continue_from(task_state)
    except KeyboardInterrupt as exc:  # held until the directory was whole: it exists now
        if run is not None:
            run.close()
        raise Interrupted(exc, run, 0) from None
    return run


def cmd_run(args: argparse.Namespace) -> int:
    import numpy as np

    from senmp.config import load_config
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
        from senmp.model.genome import gene_problem
        from senmp.run.records import RunDirectory, load_run

        previous = load_run(args.from_run)
        if len(previous.ensembles) == 0:
            raise SenmpError(f"{args.from_run}: the run has no evaluated generation to start from")
        initial = np.array(previous.ensembles[-1])
        problem = gene_problem(initial)
        if problem is not None:
            raise SenmpError(f"{Path(args.from_run) / 'ensembles.f64'}: generation "
                             f"{len(previous.ensembles)} (the last recorded), {problem}; "
                             f"--from starts only from an ensemble that a search could have "
                             f"made")
        task_state = RunDirectory(args.from_run).read_checkpoint()[2]
    run = _new_run(task_state, config=config, seed=seed, out=out, workers=args.workers,
                   backend=args.backend, initial_population=initial, loggers=args.log)
    summary = _execute(run, args.quiet)
    if not args.quiet:
        from senmp.progress import print_summary, system_name

        print_summary(summary, system_name(run.config), out)
    return 0


def cmd_resume(args: argparse.Namespace) -> int:
    from senmp.progress import print_summary, system_name
    from senmp.run import Run, load_run

    run = None
    try:
        with interrupts.deferred():
            run = Run.resume(args.dir, workers=args.workers, backend=args.backend,
                             loggers=args.log, quiet=True)
    except KeyboardInterrupt as exc:  # held until the resume was set up
        if run is not None:
            run.close()
        raise Interrupted(exc, run, run.generation if run is not None else 0) from None
    if run.finished:
        print(f"senmp: {args.dir} is finished", file=sys.stderr)
        summary = run.summary()
        summary.update(load_run(args.dir).summary)  # checked against the records
    else:
        summary = _execute(run, args.quiet)
    if not args.quiet:
        print_summary(summary, system_name(run.config), Path(args.dir))
    return 0


def cmd_validate(args: argparse.Namespace) -> int:
    from senmp.config import config_to_xml, load_config
    from senmp.config.systems import spec_of
    from senmp.model.network import NetworkSpec

    config = load_config(args.file)
    spec = NetworkSpec.from_config(config.network)
    print(config_to_xml(config), end="")
    edges = int(spec.forward_mask.sum()), int(spec.recurrent_mask.sum())
    print(f"<!-- {args.file}: valid; {spec.n} neurons ({spec.n_sensory} sensory, {spec.n_bias} "
          f"bias, {spec.n_outputs} output), {edges[0]} forward and {edges[1]} recurrent edges "
          f"-->")
    unchecked = spec_of(config).unchecked
    note = unchecked(config.system) if unchecked is not None else None
    if note:
        print(f"<!-- {args.file}: {note} -->")
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    from senmp.config import config_to_xml, load_config, loads_config
    from senmp.run.evaluators import usable_workers
    from senmp.run.sweep import grid, owned_directory, parse_seeds, sweep, write_vary_summary

    config = load_config(args.file)
    for mod in _extensions():
        if hasattr(mod, "configure_run"):
            config = mod.configure_run(args, config)
    if args.epochs is not None:
        config = config.with_epochs(args.epochs)
    seeds = parse_seeds(args.seeds)
    cases = grid(config, args.vary or [])
    for label, case in cases:  # every variant must be a valid configuration before any run
        try:
            loads_config(config_to_xml(case), f"{args.file} with {label}")
        except ConfigError as exc:
            raise SenmpError(f"--vary {label}: {exc.message}") from None
    total = len(seeds) * len(cases)
    workers = usable_workers(args.workers, len(seeds), f"{len(seeds)} seed"
                             f"{'s' if len(seeds) != 1 else ''}, one run each")
    done = {"n": 0}

    def counter(label: str) -> Any:
        def progress(row: dict[str, Any]) -> None:
            done["n"] += 1
            if not args.quiet:
                print(f"[{done['n']}/{total}] {label + ' ' if label else ''}"
                      f"{_sweep_line(row)}", file=sys.stderr)
        return progress

    base = Path(args.out) if args.out else None
    try:
        with owned_directory(base) if base is not None else _nothing():
            if base is not None and args.vary:
                _check_grid_directory(base)
            done_cases = []
            for label, case in cases:
                out = base / label if (base is not None and label) else base
                result = sweep(case, seeds, out, workers=workers, progress=counter(label),
                               loggers=args.log)
                _print_sweep(f"{args.file}{' with ' + label if label else ''}",
                             result["statistics"])
                done_cases.append((label, result["statistics"]))
            if base is not None and args.vary:
                written = write_vary_summary(base, done_cases)
                print(f"results: {', '.join(str(p) for p in written)}")
    except KeyboardInterrupt as exc:
        again = f"; continue it with the same command (--out {base})" if base else ""
        raise Interrupted(exc, text=f"after {done['n']} of {total} runs{again}") from None
    return 0


def _sweep_line(row: dict[str, Any]) -> str:
    how = {"reused": " (finished earlier)", "resumed": " (resumed)"}.get(
        row.get("sweep_run", ""), "")
    solved = (f"solved in generation {row['solved_generation']} "
              f"({row['solved_evaluations']:,} evaluations)" if row["solved"]
              else f"not solved in {row['generations']} generations")
    return f"seed {row['seed']}: {solved}{how}"


def _check_grid_directory(base: Path) -> None:
    """The --out of a --vary sweep holds only variant sweep directories (each with its
    config.xml), so that it is never an unrelated directory."""
    from senmp.errors import RunError
    from senmp.run.lock import LOCK_FILE
    from senmp.run.sweep import VARY_FILES

    for entry in base.iterdir():
        if entry.name in VARY_FILES and entry.is_file():
            continue
        if entry.name != LOCK_FILE and not (entry / "config.xml").is_file():
            raise RunError(f"{base}: the directory is not empty and is not a --vary sweep "
                           f"({entry.name} is not a variant's sweep); choose another --out")


def _nothing() -> Any:
    from contextlib import nullcontext

    return nullcontext()


def _print_sweep(title: str, stats: dict[str, Any]) -> None:
    print(f"{title}: {stats['solved']}/{stats['runs']} runs solved")
    for key, value in stats.items():
        if isinstance(value, dict) and value["n"]:
            print(f"  {key:28s} mean {value['mean']:10.2f}  sd {value['sd']:10.2f}  "
                  f"median {value['median']:10.1f}  (n={value['n']})")
    if stats.get("first_run_wall_seconds", {}).get("n"):
        from senmp.run.sweep import WALL_NOTE

        print(f"  ({WALL_NOTE})")


def cmd_export(args: argparse.Namespace) -> int:
    from senmp.run.export import export

    path, document = export(args.run, args.out, args.generation, args.network)
    where = document.get("provenance") or {}
    if "generation" in where and "network" in where:
        which = (f"generation {where['generation']}, network {where['network']}"
                 f"{' (the champion)' if where.get('champion') else ''}, fitness "
                 f"{where.get('fitness', float('nan')):g}; ")
    else:
        which = ""
    print(f"{path}: {which}{document.get('description', '')}")
    return 0


_positive = positive
_workers = positive
_seed = at_least(0)


def add_log_argument(parser: argparse.ArgumentParser) -> None:
    """``--log KIND:TARGET``, repeatable (:mod:`senmp.run.loggers`)."""
    parser.add_argument("--log", action="append", default=[], metavar="KIND:TARGET",
                        help="log every generation, e.g. tensorboard:DIR or mlflow:URI "
                             "(pip install 'senmp[tensorboard]' / 'senmp[mlflow]'); may be "
                             "repeated")


def build_parser() -> argparse.ArgumentParser:
    from senmp import __version__

    parser = argparse.ArgumentParser(
        prog="senmp", description="Stochastic Evolutionary Neuron Migration Process",
        epilog=EXIT_CODES, formatter_class=argparse.RawDescriptionHelpFormatter)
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
    add_log_argument(p)
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("resume", help="continue an interrupted run")
    p.add_argument("dir", help="run directory")
    p.add_argument("--workers", type=_workers, default=None)
    p.add_argument("--backend", choices=("local", "ray"), default="local")
    p.add_argument("--quiet", action="store_true")
    add_log_argument(p)
    p.set_defaults(func=cmd_resume)

    p = sub.add_parser("sweep", help="many seeded runs of one file, with statistics")
    p.add_argument("file")
    p.add_argument("--seeds", default="1-10",
                   help="e.g. 1-100 or 1,5,9 (default 1-10; each seed once, at most 100,000)")
    p.add_argument("--vary", metavar="ATTR=V1,V2", action="append",
                   help="one sweep per value of a <senmp> or system attribute, e.g. "
                        "configs=12,24,48 (the thesis's Tables 5-8); runs in OUT/ATTR=V/. "
                        "Repeat for the cross product: OUT/ATTR1=V1,ATTR2=V2/")
    p.add_argument("--out", help="directory for seed-S/ runs, runs.csv and sweep.json; an "
                                 "existing sweep there is continued (finished runs reused)")
    p.add_argument("--epochs", type=_positive)
    p.add_argument("--workers", type=_workers, default=None,
                   help="runs at once (default: all cores)")
    p.add_argument("--quiet", action="store_true")
    add_log_argument(p)
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("export", help="one network of a run as a controller file "
                                      "(.json, .npz, .onnx; docs/policy.md)")
    p.add_argument("run", metavar="RUN", help="run directory (or a policy file, written "
                                              "again as --out: .json to .onnx, say)")
    p.add_argument("--generation", type=generation_choice, default="best", metavar="G|best",
                   help="generation, from 1 (default best: the best champion's)")
    p.add_argument("--network", type=network_choice, default="champion", metavar="I|champion",
                   help="network of the ensemble, from 0 (default: the generation's champion)")
    p.add_argument("--out", help="the file, by suffix .json, .npz or .onnx (.onnx needs the "
                                 "onnx extra); default RUN-policy.json here")
    p.set_defaults(func=cmd_export)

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


def _parse(parser: argparse.ArgumentParser, argv: list[str] | None) -> argparse.Namespace:
    """Parse ``argv``; an unknown option is reported with the usage of the (sub)command that
    was given it, e.g. ``usage: senmp run ...`` (exit 2)."""
    args, extra = parser.parse_known_args(argv)
    if extra:
        shown = listing([quoted(a) for a in extra])
        _subcommand_parser(parser, args).error(f"unrecognized arguments: {shown}")
    return args


def _subcommand_parser(parser: argparse.ArgumentParser,
                       args: argparse.Namespace) -> argparse.ArgumentParser:
    """The innermost subcommand's parser that ``args`` went through."""
    while True:
        subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
        name = getattr(args, subs[0].dest, None) if subs else None
        if name is None or name not in subs[0].choices:
            return parser
        parser = subs[0].choices[name]


_ANSI = re.compile(r"\x1b\[[0-9;?]*[A-Za-z]")
WARNING_CHARS = 300
"""Characters of a warning's message shown (one line)."""


@contextlib.contextmanager
def plain_warnings() -> Iterator[None]:
    """Show each distinct warning once, as ``senmp: warning: Category: message`` on stderr.

    Every warning of the command (NumPy's, pycma's, Gymnasium's, Numba's, senmp's own) passes
    through here: one line, no source location or source line, no ANSI colour.
    """
    seen: set[tuple[str, str]] = set()
    previous = warnings.showwarning

    def show(message: Warning | str, category: type[Warning], filename: str, lineno: int,
             file: Any = None, line: str | None = None) -> None:
        text = " ".join(_ANSI.sub("", str(message)).split()).removeprefix("WARN: ")
        if len(text) > WARNING_CHARS:
            text = text[:WARNING_CHARS] + "…"
        key = (category.__name__, text)
        if key in seen:
            return
        seen.add(key)
        try:
            print(f"senmp: warning: {category.__name__}: {text}", file=file or sys.stderr)
        except (OSError, ValueError):  # stderr closed: nothing to show it on
            pass

    warnings.showwarning = show
    try:
        yield
    finally:
        warnings.showwarning = previous


def main(argv: list[str] | None = None) -> int:
    """Run the command; the exit status follows ``EXIT_CODES``."""
    with interrupts.handling(), plain_warnings(), command_line():
        try:
            interrupts.release()
            interrupts.check()  # a Ctrl-C while the command was starting
            args = _parse(build_parser(), argv)
            return int(args.func(args) or 0)
        except Interrupted as exc:
            print(exc.message(), file=sys.stderr)
            return interrupts.exit_code(exc.signal)
        except KeyboardInterrupt as exc:
            print(Interrupted(exc).message(), file=sys.stderr)
            return interrupts.exit_code(exc)
        except SenmpError as exc:
            print(f"senmp: {exc}", file=sys.stderr)
            return exc.exit_code
        except BrokenPipeError:  # pragma: no cover - e.g. piping into head
            return 0
        except Exception as exc:
            missing = missing_extra_of(exc) if isinstance(exc, ImportError) else None
            if missing is not None:  # an optional package that no check of the command covered
                print(f"senmp: {missing}", file=sys.stderr)
                return missing.exit_code
            _internal_error(exc)
            return 1


def _internal_error(exc: BaseException) -> None:
    """One line, and where the traceback is, for a bug report."""
    first = str(exc).splitlines()[0] if str(exc) else ""
    print(f"senmp: internal error: {type(exc).__name__}{': ' + first if first else ''}",
          file=sys.stderr)
    text = "".join(traceback.format_exception(exc))
    if os.environ.get(DEBUG_ENV):
        print(text, file=sys.stderr, end="")
        where = "the traceback above"
    else:
        try:
            fd, path = tempfile.mkstemp(prefix="senmp-traceback-", suffix=".txt")
            with os.fdopen(fd, "w") as fh:
                fh.write(text)
            where = f"the traceback in {path}"
        except OSError:
            where = f"the traceback shown with {DEBUG_ENV}=1"
    print(f"senmp: this is a bug in senmp; please report it with {where}", file=sys.stderr)


def drop_working_directory() -> None:
    """Take the working directory off ``sys.path``, where ``python -m senmp`` puts it first
    (the ``senmp`` script does not): a file there, e.g. a ``Box2D.py`` beside an experiment
    file, must not stand in for a module that senmp or an env imports later."""
    if not sys.flags.safe_path and sys.path and sys.path[0] == os.getcwd():
        del sys.path[0]


if __name__ == "__main__":
    drop_working_directory()
    sys.exit(main())
