"""``mlnlite experiment``: run the shipped experiments and plot their curves.

    mlnlite experiment list
    mlnlite experiment run NAME [--runs N] [--episodes N] [--backend local|ray]
        [--address ADDR] [--workers N] [--out DIR] [--no-plot] [--quiet]
    mlnlite experiment plot DIR [--output FILE]

NAME is any shipped experiment, of every domain (Transporter, Game, Sorter), or
``sorter-interactive`` (a person instructs at a prompt); one registry
(:mod:`mlnlite.instruct.experiments.catalog`) suggests the closest name to a
misspelt one. ``run`` saves each run as it finishes (``DIR/runs``), so running the same
command again resumes an interrupted experiment. Progress goes to stderr; the
summary table and the paths written go to stdout.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from mlnlite.cli.common import positive_int


def register(subparsers: Any) -> None:
    """Add the ``experiment`` parser with its ``list``, ``run`` and ``plot`` subcommands."""
    p = subparsers.add_parser(
        "experiment",
        help="run the thesis experiments (learning curves) and plot them",
        description="Run declarative RL experiments on the thesis domains and plot their curves.",
    )
    sub = p.add_subparsers(dest="experiment_command", metavar="SUBCOMMAND")
    p.set_defaults(run=lambda args: _usage(p))

    ls = sub.add_parser("list", help="list the shipped experiments")
    ls.set_defaults(run=_list)

    r = sub.add_parser("run", help="run an experiment (resumes if --out holds its runs)")
    r.add_argument("name", help="a shipped experiment (see `mlnlite experiment list`)")
    r.add_argument(
        "--runs", type=positive_int, default=None, help="independent runs [the definition's]"
    )
    r.add_argument(
        "--episodes", type=positive_int, default=None, help="episodes per run [the definition's]"
    )
    r.add_argument(
        "--backend", choices=("local", "ray"), default="local", help="where runs execute [local]"
    )
    r.add_argument("--address", default=None, help="Ray cluster address [start a local Ray]")
    r.add_argument("--workers", type=positive_int, default=None, help="local processes [all cores]")
    r.add_argument("--out", default=None, help="output directory [out/NAME]")
    r.add_argument("--no-plot", action="store_true", help="do not write the figures")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.add_argument(
        "--models", choices=("learned", "templates"), default=None,
        help="Sorter: where every learner's MLN clauses come from, structure learning on the "
        "instructions or the hand-written templates [the definition's: learned]",
    )  # fmt: skip
    r.add_argument(
        "--train",
        type=positive_int,
        default=None,
        help="sorter-interactive: episodes to instruct [2]",
    )
    r.set_defaults(run=_run)

    pl = sub.add_parser("plot", help="plot the curves of a finished experiment directory")
    pl.add_argument("dir", help="output directory of `experiment run`")
    pl.add_argument(
        "--output",
        default=None,
        help="PNG of the headline figure [DIR/plot.png]; further figures go beside it "
        "as STEM-NAME.png (the Sorter's FILE-sources.png)",
    )
    pl.set_defaults(run=_plot)


def _usage(p: argparse.ArgumentParser) -> int:
    p.print_help()
    return 1


def _list(args: argparse.Namespace) -> int:
    from mlnlite.instruct.experiments.catalog import describe

    print("\n".join(describe()))
    return 0


def _run(args: argparse.Namespace) -> int:
    from mlnlite.instruct.experiments.catalog import INTERACTIVE, get_experiment, is_sorter_if

    if args.name == INTERACTIVE:
        return _interactive(args)
    from mlnlite.instruct.experiments import plot, report, run_experiment

    exp = get_experiment(args.name).with_overrides(n_runs=args.runs, n_episodes=args.episodes)
    name = exp.name
    if args.models is not None:
        if not is_sorter_if(exp):
            print(f"error: --models is for the Sorter's MLN experiments; {exp.name!r} has no "
                  "MLN models", file=sys.stderr)  # fmt: skip
            return 1
        exp = exp.with_models(args.models)
        name = f"{exp.name}-{args.models}"
    out = Path(args.out) if args.out else Path("out") / name
    t0 = time.perf_counter()
    run_experiment(
        exp,
        out,
        backend=args.backend,
        workers=args.workers,
        address=args.address,
        progress=not args.quiet,
    )
    wall = time.perf_counter() - t0
    sorter = is_sorter_if(exp)
    print(
        f"{exp.name}: {exp.n_runs} runs x {exp.n_episodes} episodes, {args.backend} backend, "
        f"{wall:.1f} s" + (" (MLN learning and queries included)" if sorter else "")
    )
    if sorter:
        print()
    print(report(out))
    if sorter:
        print()
    tsv = sorted(out.glob("clauses*.tsv"))
    extra = f"; learned clauses: {', '.join(str(p) for p in tsv)}" if tsv else ""
    print(f"curves: {out / 'curves.csv'} and {out / 'curves.npz'}{extra}")
    if not args.no_plot:
        _print_plots(plot(out))
    sys.stdout.flush()
    return 0


def _interactive(args: argparse.Namespace) -> int:
    from mlnlite.instruct.sorter.interactive import interactive_session

    interactive_session(
        input_fn=input,
        write=lambda s: print(s, flush=True),
        n_train=args.train if args.train else 2,
        n_episodes=args.episodes or 300,
    )
    return 0


WHAT = {"plot": "the headline figure", "sources": "who chose the options, Fig 4.5"}


def _print_plots(paths: list[Path]) -> None:
    for i, p in enumerate(paths):
        what = WHAT["plot"] if i == 0 else WHAT.get(p.stem.rsplit("-", 1)[-1], "")
        print(f"plot: {p}" + (f" ({what})" if what else ""))


def _plot(args: argparse.Namespace) -> int:
    from mlnlite.instruct.experiments import plot

    _print_plots(plot(args.dir, args.output))
    return 0
