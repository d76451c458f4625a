"""``mlnlite learnstruct``: Alchemy's structure-learning command line.

    mlnlite learnstruct -i in.mln -o out.mln -t a.db[,b.db] [-ne P,...]
        [-penalty 0.01] [-beamSize 5] [-maxVars 6] [-maxNumPredicates 4]
        [-minWt 0.01] [-startFromEmptyMLN] [-multipleDatabases]
        [--time-limit SECONDS] [-seed N]

Progress (clauses tried, best gain, score, seconds) goes to stderr; Ctrl-C or the
time limit stops the search and writes the best model found so far. The learned
model (declarations, then the clauses with their weights; hard clauses kept) is
written to ``-o``; ``mlnlite infer`` and ``mlnlite learnwts`` read it back.
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

from mlnlite.cli.common import split_list


def register(subparsers: Any) -> None:
    """Add the ``learnstruct`` parser and set its ``run`` function."""
    p = subparsers.add_parser(
        "learnstruct",
        help="learn clauses and weights from training databases",
        description="Learn an MLN's structure by beam search (Alchemy's learnstruct; "
        "Kok and Domingos 2005).",
        allow_abbrev=False,
    )
    p.add_argument("-i", required=True, metavar="IN.mln", help="declarations (and clauses)")
    p.add_argument("-o", required=True, metavar="OUT.mln", help="learned model to write")
    p.add_argument("-t", required=True, metavar="A.db,B.db", help="training databases")
    p.add_argument("-ne", default="", metavar="P,Q", help="non-evidence predicates [all]")
    p.add_argument(
        "-penalty", type=float, default=0.01, help="score penalty per literal edit [0.01]"
    )
    p.add_argument("-beamSize", type=int, default=5, help="beam size [5]")
    p.add_argument("-maxVars", type=int, default=6, help="most variables per clause [6]")
    p.add_argument("-maxNumPredicates", type=int, default=4, help="most literals per clause [4]")
    p.add_argument("-minWt", type=float, default=0.01, help="smallest kept |weight| [0.01]")
    p.add_argument(
        "-startFromEmptyMLN",
        action="store_true",
        help="start from unit clauses; the input's clauses only seed the first beam",
    )
    p.add_argument("-multipleDatabases", action="store_true", help="each .db is its own domain")
    p.add_argument(
        "-bestGainUnchangedLimit", type=int, default=2, help="beam steps without gain [2]"
    )
    p.add_argument("-numClausesReEval", type=int, default=10, help="candidates re-scored [10]")
    p.add_argument("-priorStdDev", type=float, default=100.0, help="prior stddev [100]")
    p.add_argument("-noPrior", action="store_true", help="no Gaussian prior")
    p.add_argument("-noSampleClauses", action="store_true", help="never sample expansions")
    p.add_argument("-fractAtoms", type=float, default=1.0, help="fraction of atoms [1.0]")
    p.add_argument(
        "-maxCandidateRows",
        type=int,
        default=4_000_000,
        help="skip a candidate whose grounding needs a larger binding table [4000000]",
    )
    p.add_argument(
        "-noLookahead",
        action="store_true",
        help="no linked-pair candidates (a !R(x,y) literal and one that uses y, added at once)",
    )
    p.add_argument("--max-rounds", type=int, default=None, help="most clauses to add [no limit]")
    p.add_argument("--time-limit", type=float, default=None, help="seconds of search [no limit]")
    p.add_argument("-seed", type=int, default=0, help="random seed [0]")
    p.add_argument(
        "-q", default="", metavar="P,Q", help="the same as -ne: -q means query in every command"
    )
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.set_defaults(run=run)


def _check_flags(args: argparse.Namespace) -> None:
    """Refuse numbers the search cannot use, before any file is read."""
    from mlnlite.cli.common import finite, refuse_bad_flags

    def at_least(v: int | None, lo: int) -> bool:
        return v is None or v >= lo

    tl = args.time_limit
    refuse_bad_flags([
        ("-penalty", args.penalty, finite(args.penalty) and args.penalty >= 0,
         "a finite number in the range [0, inf)"),
        ("-minWt", args.minWt, finite(args.minWt) and args.minWt >= 0,
         "a finite number in the range [0, inf)"),
        ("-priorStdDev", args.priorStdDev, finite(args.priorStdDev) and args.priorStdDev > 0,
         "a finite number in the range (0, inf)"),
        ("-fractAtoms", args.fractAtoms, finite(args.fractAtoms) and 0 < args.fractAtoms <= 1,
         "a number in the range (0, 1]"),
        ("-beamSize", args.beamSize, at_least(args.beamSize, 1), "an int in the range [1, inf)"),
        ("-maxVars", args.maxVars, at_least(args.maxVars, 1), "an int in the range [1, inf)"),
        ("-maxNumPredicates", args.maxNumPredicates, at_least(args.maxNumPredicates, 1),
         "an int in the range [1, inf)"),
        ("-maxCandidateRows", args.maxCandidateRows, at_least(args.maxCandidateRows, 1),
         "an int in the range [1, inf)"),
        ("--max-rounds", args.max_rounds, at_least(args.max_rounds, 0),
         "an int in the range [0, inf)"),
        ("--time-limit", tl, tl is None or (tl > 0 and tl == tl),
         "a number of seconds in the range (0, inf)"),
    ])  # fmt: skip


def run(args: argparse.Namespace) -> int:
    """Run ``learnstruct``; return the exit status."""
    from mlnlite.cli.common import check_not_included, check_output_path, input_files
    from mlnlite.errors import MLNValueError
    from mlnlite.io import read_dbs, read_mln
    from mlnlite.learning.structure import StructureLearner

    _check_flags(args)
    check_output_path(args.o, "-o", input_files(args, ("-i", "-t")))
    ne = split_list(args.ne)
    if args.q:
        if ne and set(ne) != set(split_list(args.q)):
            raise MLNValueError("-q and -ne name different predicates; give one of them")
        ne = split_list(args.q)
    mln = read_mln(*split_list(args.i))
    check_not_included(mln, [("-o", args.o)])
    dbs = [db for path in split_list(args.t) for db in read_dbs(path, mln)]
    learner = StructureLearner(
        query_predicates=ne,
        beam_size=args.beamSize,
        max_vars=args.maxVars,
        max_literals=args.maxNumPredicates,
        penalty=args.penalty,
        min_weight=args.minWt,
        start_from_empty=args.startFromEmptyMLN,
        multiple_databases=args.multipleDatabases,
        best_gain_unchanged_limit=args.bestGainUnchangedLimit,
        num_reeval=args.numClausesReEval,
        prior_stddev=args.priorStdDev,
        no_prior=args.noPrior,
        sample_clauses=not args.noSampleClauses,
        fract_atoms=args.fractAtoms,
        lookahead=not args.noLookahead,
        max_candidate_rows=args.maxCandidateRows,
        max_rounds=args.max_rounds,
        time_limit=args.time_limit,
        seed=args.seed,
        verbose=not args.quiet,
    )
    t0 = time.perf_counter()
    learner.fit(mln, dbs)
    learner.write(args.o, "-o")
    print(
        f"learnstruct: {len(learner.added_)} clauses added, {len(learner.clauses_)} in the "
        f"model; {learner.n_candidates_} candidates scored in {time.perf_counter() - t0:.2f} s; "
        f"{learner.stopped_}; wrote {args.o}",
        file=sys.stderr,
    )
    for w in learner.sampled_clauses_[:3]:
        print(f"note: counts of '{w}' were estimated by sampling", file=sys.stderr)
    # 130 after Ctrl-C, as the other commands: the file written is the partial model.
    return 130 if learner.interrupted_ else 0
