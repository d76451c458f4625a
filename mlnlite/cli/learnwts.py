"""``mlnlite learnwts``: Alchemy's weight-learning command line.

    mlnlite learnwts -g|-d -i in.mln -o out.mln -t a.db,b.db -ne Pred,...
        [-dCG|-dNewton|-dVP] [-priorMean M] [-priorStdDev S] [-noPrior]
        [-noAddUnitClauses] [-multipleDatabases] [-dNumIter N] [-gMaxIter N]
        [--time-limit SECONDS]

Progress goes to stderr; the learned model (each original formula as a comment,
its clauses with their learned weights) to ``-o``; a summary line to stderr.
Exit status: 0 learned (converged, or stopped by a limit, as the summary says);
1 bad input, or the optimiser failed (L-BFGS-B's "ABNORMAL"/"ERROR": the last
weights are written, their file says they did not converge); 130 after Ctrl-C.
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from typing import Any

from mlnlite.cli.common import (
    add_backend_arguments,
    add_memory_argument,
    check_backend_arguments,
)
from mlnlite.errors import MLNValueError


def register(subparsers: Any) -> None:
    """Add the ``learnwts`` parser and set its ``run`` function."""
    p = subparsers.add_parser(
        "learnwts",
        help="learn clause weights from training databases",
        description="Learn the weights of an MLN's clauses (Alchemy's learnwts).",
        allow_abbrev=False,
    )
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("-g", action="store_true", help="generative learning (pseudo-likelihood)")
    mode.add_argument("-d", action="store_true", help="discriminative learning (the default)")
    p.add_argument("-i", required=True, metavar="IN.mln", help="input model")
    p.add_argument("-o", required=True, metavar="OUT.mln", help="learned model to write")
    p.add_argument("-t", required=True, metavar="A.db,B.db", help="training databases")
    p.add_argument("-ne", default="", metavar="P,Q", help="non-evidence (query) predicates")
    p.add_argument(
        "-q", default="", metavar="P,Q", help="the same as -ne: -q means query in every command"
    )
    alg = p.add_mutually_exclusive_group()
    alg.add_argument("-dCG", action="store_true", help="scaled conjugate gradient (default)")
    alg.add_argument("-dNewton", action="store_true", help="diagonal Newton")
    alg.add_argument("-dVP", action="store_true", help="voted perceptron")
    p.add_argument("-priorMean", type=float, default=0.0, help="prior mean [0]")
    p.add_argument(
        "-priorStdDev", type=float, default=None, help="prior stddev [100 for -g, 2 for -d]"
    )
    p.add_argument("-noPrior", action="store_true", help="no Gaussian prior")
    p.add_argument("-noAddUnitClauses", action="store_true", help="do not add unit clauses")
    p.add_argument("-multipleDatabases", action="store_true", help="each .db is a separate domain")
    p.add_argument("-dNumIter", type=int, default=100, help="discriminative iterations [100]")
    p.add_argument("-gMaxIter", type=int, default=10000, help="L-BFGS-B iterations [10000]")
    p.add_argument("-gConvThresh", type=float, default=1e-5, help="L-BFGS-B tolerance [1e-5]")
    p.add_argument(
        "-gNoEqualPredWt", action="store_true", help="do not weight predicates equally in PLL"
    )
    p.add_argument("--learn-hard", action="store_true", help="learn weights of hard formulas")
    p.add_argument(
        "--counts",
        choices=("auto", "exact", "mcsat", "gibbs"),
        default="auto",
        help="expected counts for -d: exact, MC-SAT, Gibbs, or exact when small [auto]",
    )
    p.add_argument("--samples", type=int, default=100, help="MC-SAT samples per iteration [100]")
    p.add_argument("-seed", type=int, default=0, help="random seed [0]")
    p.add_argument(
        "--time-limit",
        type=float,
        default=None,
        help="seconds for the whole of learning (grounding included); on reaching it the "
        "best weights so far are written",
    )
    add_memory_argument(p)
    add_backend_arguments(p)
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(run=run)


def _split(text: str) -> list[str]:
    return [s.strip() for s in text.split(",") if s.strip()]


def _check_flags(args: argparse.Namespace) -> None:
    """Refuse numbers the optimisers cannot use, before any file is read."""
    from mlnlite.cli.common import finite, refuse_bad_flags

    std = args.priorStdDev
    refuse_bad_flags([
        ("-priorMean", args.priorMean, finite(args.priorMean), "a finite number"),
        ("-priorStdDev", std, std is None or (finite(std) and std > 0),
         "a finite number in the range (0, inf)"),
        ("-gConvThresh", args.gConvThresh, finite(args.gConvThresh) and args.gConvThresh >= 0,
         "a finite number in the range [0, inf)"),
        ("-gMaxIter", args.gMaxIter, args.gMaxIter >= 1, "an int in the range [1, inf)"),
        ("-dNumIter", args.dNumIter, args.dNumIter >= 1, "an int in the range [1, inf)"),
        ("--samples", args.samples, args.samples >= 1, "an int in the range [1, inf)"),
        ("--time-limit", args.time_limit,
         args.time_limit is None or (args.time_limit > 0 and args.time_limit == args.time_limit),
         "a number of seconds in the range (0, inf)"),
    ])  # fmt: skip
    if args.ne and not _split(args.ne):
        raise MLNValueError(f"-ne {args.ne!r} names no predicate")
    if args.q and not _split(args.q):
        raise MLNValueError(f"-q {args.q!r} names no predicate")


def _optimiser_failed(message: str) -> bool:
    """Say whether L-BFGS-B's message is a failure, not a stop (scipy: "ABNORMAL", "ERROR")."""
    return message.startswith(("ABNORMAL", "ERROR"))


def run(args: argparse.Namespace) -> int:
    """Run ``learnwts``; return the exit status."""
    from mlnlite.cli.common import check_not_included, check_output_path, input_files
    from mlnlite.io import read_dbs, read_mln
    from mlnlite.learning.learner import DiscriminativeLearner, GenerativeLearner

    _check_flags(args)
    check_backend_arguments(args)
    check_output_path(args.o, "-o", input_files(args, ("-i", "-t")))
    started = time.perf_counter()
    mln = read_mln(args.i)
    check_not_included(mln, [("-o", args.o)])
    dbs = [db for path in _split(args.t) for db in read_dbs(path, mln)]
    ne = _split(args.ne)
    if args.q:
        if ne and set(ne) != set(_split(args.q)):
            raise MLNValueError("-q and -ne name different predicates; give one of them")
        ne = _split(args.q)
    common = dict(
        query_predicates=ne,
        prior_mean=args.priorMean,
        prior_stddev=args.priorStdDev,
        no_prior=args.noPrior,
        # The limit bounds the whole command: reading the data counts too.
        time_limit=None if args.time_limit is None else max(
            args.time_limit - (time.perf_counter() - started), 1e-3),
        add_unit_clauses=not args.noAddUnitClauses,
        multiple_databases=args.multipleDatabases,
        learn_hard=args.learn_hard,
        verbose=not args.quiet,
        max_memory=args.max_memory,
    )
    learner: GenerativeLearner | DiscriminativeLearner
    if args.g and args.backend == "ray":
        from mlnlite.distributed.learning import DistributedGenerativeLearner

        learner = DistributedGenerativeLearner(
            backend="ray", address=args.address, workers=args.workers,
            max_iter=args.gMaxIter, conv_thresh=args.gConvThresh,
            equal_predicate_weight=not args.gNoEqualPredWt, **common,
        )
    elif args.g:
        learner = GenerativeLearner(
            max_iter=args.gMaxIter,
            conv_thresh=args.gConvThresh,
            equal_predicate_weight=not args.gNoEqualPredWt,
            **common,
        )
    else:
        if not ne:
            raise MLNValueError(
                "discriminative learning (-d) needs the non-evidence predicates: -ne Pred,..."
            )
        method = "newton" if args.dNewton else "vp" if args.dVP else "cg"
        # With --backend ray each training database's expected counts come from a worker.
        disc: Any = DiscriminativeLearner
        extra: dict[str, Any] = {}
        if args.backend == "ray":
            from mlnlite.distributed.discriminative import DistributedDiscriminativeLearner

            disc = DistributedDiscriminativeLearner
            extra = dict(backend="ray", address=args.address, workers=args.workers)
        learner = disc(
            **extra,
            method=method,
            max_iter=args.dNumIter,
            counts=args.counts,
            n_samples=args.samples,
            seed=args.seed,
            **common,
        )
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        learner.fit(mln, dbs)
    for w in caught:
        print(f"warning: {w.message}", file=sys.stderr)
    if learner.n_iter_ == 0 and not learner.converged_:
        # Stopped before any progress: the starting weights are not learned weights.
        what = "interrupted (Ctrl-C)" if learner.interrupted_ else learner.message_
        print(f"error: learning stopped before its first iteration ({what}): no weights "
              f"were learned, so {args.o} was not written (raise --time-limit)",
              file=sys.stderr)
        return 130 if learner.interrupted_ else 1
    learner.write(args.o, "-o")
    kind = "generative (pseudo-likelihood)" if args.g else f"discriminative ({learner.method})"
    n_learned = int(learner.training_.learnable.sum())
    wrote = f"wrote {args.o}"
    if not learner.converged_:
        wrote = f"stopped early: wrote the best weights so far to {args.o}"
    print(
        f"learnwts: {kind}; {len(learner.clauses_)} clauses, {n_learned} "
        f"learned, {learner.n_iter_} iterations, {time.perf_counter() - t0:.2f} s; "
        f"{learner.message_}; {wrote}",
        file=sys.stderr,
    )
    if learner.interrupted_:
        return 130
    if _optimiser_failed(str(learner.message_)):
        # Not a success: the line search or the optimiser's own checks failed. The
        # weights are kept (their file says "stopped before converging"), the status is 1.
        print(
            f"error: the optimiser failed ({learner.message_}); {args.o} holds its last "
            "weights, not converged (check the training data for contradictions, or try -d)",
            file=sys.stderr,
        )
        return 1
    return 0
