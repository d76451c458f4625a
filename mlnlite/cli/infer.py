"""``mlnlite infer``: Alchemy's inference command line.

    mlnlite infer -i model.mln [-e evidence.db] -r out.result -q Pred,... [-f queries]
        [-ms (MC-SAT, default) | -p (Gibbs) | -m (MAP, true atoms) | -a (MAP, 0/1)]
        [--exact] [--solver rc2|walksat|cpi] [--lazy] [-maxSteps N] [-mwsMaxSteps N]
        [-seed S] [--time-limit SECONDS] [-cw P,...] [-ow P,...] [--break-hard]

With ``--solver cpi``, a model whose full grounding the grounder refuses as too
big is solved by cutting planes over lazily ground clauses
(:class:`mlnlite.inference.map.lazy.LazyClauseSource`); ``--lazy`` forces that.

The result file is Alchemy's ``.result`` format (see
:mod:`mlnlite.io.result_writer`); MAP cost, lower bound and gap, and a summary
line, go to stderr, with progress bars while it runs.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from mlnlite.cli.common import check_output_path, load_evidence, load_model, split_list, warn
from mlnlite.errors import MLNFileError, MLNValueError


def register(subparsers: Any) -> None:
    """Add the ``infer`` parser and set its ``run`` function."""
    p = subparsers.add_parser(
        "infer",
        help="MAP states or marginal probabilities of query atoms",
        description="Infer query atoms given evidence (Alchemy's infer).",
        allow_abbrev=False,
    )
    p.add_argument("-i", default=None, metavar="MODEL.mln",
                   help="input model (required unless --network is given)")
    p.add_argument("-e", default="", metavar="A.db,B.db", help="evidence databases")
    p.add_argument("-r", required=True, metavar="OUT.result", help="result file to write")
    p.add_argument("-q", default="", metavar="P,Q(x,A)", help="query predicates or atoms")
    p.add_argument("-f", default=None, metavar="FILE", help="file of query atoms")
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("-ms", action="store_true", help="MC-SAT marginals (the default)")
    mode.add_argument("-p", action="store_true", help="Gibbs sampling marginals")
    mode.add_argument("-m", action="store_true", help="MAP: write the true query atoms")
    mode.add_argument("-a", action="store_true", help="MAP: write every query atom as 0/1")
    p.add_argument("--exact", action="store_true", help="exact enumeration (small networks)")
    p.add_argument(
        "--solver", choices=("auto", "mip", "rc2", "walksat", "cpi"), default="auto",
        help="MAP solver [auto: MaxWalkSAT, then the exact MIP within the time budget]",
    )
    p.add_argument(
        "-maxSteps", type=int, default=None,
        help="samples to record [default: until every R-hat < 1.05 or the time limit]",
    )
    p.add_argument("-burnIn", type=int, default=100, help="burn-in steps per chain [100]")
    p.add_argument("-numChains", type=int, default=None, help="chains [4]")
    p.add_argument(
        "-mwsMaxSteps", type=int, default=1_000_000, help="MaxWalkSAT flips per try [1000000]"
    )
    p.add_argument("-tries", type=int, default=1, help="MaxWalkSAT tries [1]")
    p.add_argument("-seed", type=int, default=0, help="random seed [0]")
    p.add_argument(
        "--time-limit", type=float, default=None,
        help="seconds for all of inference [MAP: 10 + 1 per 4,000 clauses; marginals: 60]",
    )
    p.add_argument(
        "--max-clauses", type=float, default=None,
        help="refuse a full grounding above this many clauses (MAP then grounds lazily)",
    )
    p.add_argument(
        "--max-memory", type=float, default=None, metavar="BYTES",
        help="the grounder's memory bound, where it has one",
    )
    p.add_argument("-cw", default="", metavar="P,Q", help="closed-world predicates")
    p.add_argument("-ow", default="", metavar="P,Q", help="open-world predicates")
    p.add_argument(
        "--network", default=None, metavar="NET.mlnnet",
        help="infer over a network written by `mlnlite ground --out` (memory-mapped; "
        "no -i/-e/-q needed: its query atoms are the network's)",
    )
    p.add_argument(
        "--grounder", choices=("memory", "duckdb", "auto"), default="memory",
        help="where the joins run [memory; auto: DuckDB when the estimate exceeds the "
        "memory budget]",
    )
    p.add_argument(
        "--break-hard", action="store_true", help="let hard clauses break (fewest first)"
    )
    p.add_argument(
        "--lazy", action="store_true",
        help="MAP by cutting planes over lazily ground clauses (implies --solver cpi); "
        "used automatically with --solver cpi when the full grounding is too big",
    )
    p.set_defaults(run=run)


def _queries(args: argparse.Namespace) -> list[str]:
    queries = split_list(args.q)
    if args.f:
        path = Path(args.f)
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as err:
            raise MLNFileError(f"cannot read query file {path}: {err.strerror}") from err
        for line in text.splitlines():
            line = line.split("//")[0].strip()
            queries.extend(split_list(line))
    return queries


def _bar(total: int | None, unit: str) -> Any:
    from tqdm import tqdm

    return tqdm(total=total, unit=unit, file=sys.stderr, disable=None, leave=False)


def _check_flags(args: argparse.Namespace) -> None:
    """Refuse out-of-range numeric flags before any reading or grounding."""
    checks = [
        (
            "-maxSteps", args.maxSteps, args.maxSteps is None or args.maxSteps >= 1,
            "an int in the range [1, inf)",
        ),
        (
            "--max-clauses", args.max_clauses,
            args.max_clauses is None or args.max_clauses >= 1, "a number in the range [1, inf)",
        ),
        (
            "--max-memory", args.max_memory,
            args.max_memory is None or args.max_memory > 0, "a number in the range (0, inf)",
        ),
        ("-burnIn", args.burnIn, args.burnIn >= 0, "an int in the range [0, inf)"),
        ("-mwsMaxSteps", args.mwsMaxSteps, args.mwsMaxSteps >= 1, "an int in the range [1, inf)"),
        ("-tries", args.tries, args.tries >= 1, "an int in the range [1, inf)"),
        (
            "-numChains", args.numChains, args.numChains is None or args.numChains >= 1,
            "an int in the range [1, inf)",
        ),
        (
            "--time-limit", args.time_limit, args.time_limit is None or args.time_limit > 0,
            "a number of seconds in the range (0, inf)",
        ),
    ]
    for flag, value, ok, allowed in checks:
        if not ok:
            raise MLNValueError(f"{flag} must be {allowed}. Got {value} instead.")
    if not args.network and not args.i:
        raise MLNValueError("no model: give one with -i, or a ground network with --network")
    if not args.q and not args.f and not args.network:
        raise MLNValueError("no query: give query predicates or atoms with -q, or a file with -f")


def _say(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def _report(progress: Any) -> None:
    bound = "" if progress.lower_bound != progress.lower_bound else (
        f", bound {progress.lower_bound:,.4f}")
    broken = progress.hard_broken
    hard = f", hard groundings broken {broken:,.0f}" if broken == broken and broken else ""
    what = "best" if "(" in progress.phase else "best cost"
    _say(f"[{progress.seconds:7.2f} s] {progress.phase}: {what} {progress.cost:,.4f}{bound}{hard}")


def _on_grounded(net: Any, lazy: bool) -> None:
    if lazy:
        _say(f"lazy: {net.n_atoms} atoms, clauses ground per round")
    else:
        _say(f"grounded {net.n_atoms} atoms, {net.n_clauses} clauses ({net.n_hard} hard)")


def run(args: argparse.Namespace) -> int:
    """Read, ground, infer and write; return the exit status (130 when interrupted)."""
    _check_flags(args)
    check_output_path(args.r, "-r")
    from mlnlite.grounding.network import query_values
    from mlnlite.inference import Budget, ChainOptions, WalksatOptions, infer_map, infer_marginals
    from mlnlite.io.result_writer import write_result

    t0 = time.perf_counter()
    if args.network:
        mln = db = None
    else:
        mln = load_model(args)
        db = load_evidence(args, mln)  # several -e files are one world's evidence
        warn(mln.warnings + db.warnings)
    queries = _queries(args)
    cw, ow = split_list(args.cw), split_list(args.ow)
    if args.lazy and not (args.m or args.a):
        raise MLNValueError("--lazy is for MAP inference: add -m or -a")
    common = dict(
        closed_world=cw, open_world=ow, seed=args.seed, max_clauses=args.max_clauses,
        max_memory=args.max_memory, on_grounded=_on_grounded,
        network=args.network, grounder=args.grounder,
    )
    if args.m or args.a:
        solver = "enumerate" if args.exact else args.solver
        options = None
        if solver == "walksat":
            options = WalksatOptions(max_flips=args.mwsMaxSteps, tries=args.tries)
        # Without --time-limit the front door fills in its default (scaled to the network).
        budget = Budget(args.time_limit, default_later=args.time_limit is None)
        with budget.catch_sigint():
            ans = infer_map(
                mln, db, queries, solver=solver, lazy=True if args.lazy else None,
                options=options, budget=budget, break_hard=args.break_hard,
                report=_report, **common,  # type: ignore[arg-type]
            )
        for note in ans.notes:
            _say(note)
        res = ans.result
        if ans.evidence_hard_groundings_broken:
            _say(f"the evidence alone breaks {ans.evidence_hard_groundings_broken:,.0f} hard "
                 "groundings (--break-hard)")
        rows = query_values(ans.atoms, res.state.astype(float))
        n = _write(args.r, rows, "true" if args.m else "all", write_result)
        interrupted = bool(res.stats.get("interrupted"))
        status = f"lower bound {res.lower_bound:,.4f}, " + (
            "proved optimal" if res.optimal else f"gap {res.gap:,.4f}: not proved optimal"
        )
        if interrupted:
            status += "; interrupted (Ctrl-C): the best state so far was written"
        elif res.stats.get("timed_out"):
            status += "; the time limit ended the search"
        where = ""
        if ans.lazy:
            where = " over the lazily ground rows (groundings of each formula apart)"
        _say(f"MAP ({res.stats.get('solver')}): cost {res.cost:,.4f}{where} (weight of the "
             f"soft clauses the state loses), {status}")
        broken = res.stats.get("hard_groundings_broken", 0)
        if broken or args.break_hard:
            lb = res.stats.get("hard_lower_bound")
            proof = f" (proved minimum {lb:,.0f})" if lb is not None else ""
            _say(f"hard groundings broken: {broken:,}{proof}")
        t_ground, t_inf = ans.grounding_seconds, ans.inference_seconds
    else:
        sampler = "exact" if args.exact else ("gibbs" if args.p else "mcsat")
        plan = ChainOptions(
            chains=args.numChains or 4, samples=args.maxSteps, burn_in=args.burnIn,
        )
        budget = Budget(args.time_limit, default_later=args.time_limit is None)
        with budget.catch_sigint(), _bar(
            args.maxSteps if sampler != "exact" else None, "sample"
        ) as bar:
            ans = infer_marginals(
                mln, db, queries, sampler=sampler, chains=plan, budget=budget,
                progress=bar.update, **common,  # type: ignore[arg-type]
            )
        marg = ans.marginals
        rows = query_values(ans.network, marg.probabilities)
        n = _write(args.r, rows, "marginal", write_result)
        interrupted = bool(marg.stats.get("interrupted"))
        _say(_sampling_summary(sampler, marg.stats))
        t_ground, t_inf = ans.grounding_seconds, ans.inference_seconds
    _say(
        f"wrote {n} atoms to {args.r}{' (partial: interrupted)' if interrupted else ''}; "
        f"grounding {t_ground:.2f} s, inference {t_inf:.2f} s, total "
        f"{time.perf_counter() - t0:.2f} s"
    )
    return 130 if interrupted else 0


def _write(path: str, rows: list, mode: str, write_result: Any) -> int:
    """Write ``.result`` text, or a table for ``-r out.parquet`` / ``out.csv``."""
    if Path(path).suffix.lower() in (".parquet", ".csv"):
        from mlnlite.io.tables import write_result_table

        return write_result_table(path, rows, mode)
    return write_result(path, rows, mode)


def _sampling_summary(sampler: str, stats: dict[str, Any]) -> str:
    if sampler == "exact":
        return "exact: enumerated every world"
    rh = stats.get("r_hat_max")
    if not stats.get("samples"):
        figure = "no sample recorded: the burn-in did not finish, every probability written is 0"
    elif rh is not None:
        figure = f"max R-hat {rh:.3f}"
    else:
        figure = "no atom varied in any chain"
    reason = stats.get("stop_reason")
    head = f"{sampler}: {stats.get('samples')} samples over {stats.get('chains')} chains"
    if reason == "converged":
        text = f"{head}, converged: every R-hat below {stats.get('r_hat_target')} ({figure})"
    elif reason == "samples":
        ok = "converged" if stats.get("converged") else "not converged"
        text = f"{head} (-maxSteps), {ok} ({figure})"
    else:
        what = {"time limit": "stopped by the time limit", "interrupted":
                "interrupted (Ctrl-C)", "max samples": "stopped at the sample cap"}.get(
                    str(reason), str(reason))
        text = f"{head}, {what} before every R-hat was below {stats.get('r_hat_target')} ({figure})"
    frozen = stats.get("frozen_atoms", 0)
    if frozen:
        text += (f"\nwarning: {frozen} atoms never changed within a chain but differ between "
                 "chains (frozen chains): their probabilities are not trustworthy")
    failed = stats.get("restart_failures", 0)
    if failed:
        text += (f"\nwarning: {failed} SampleSAT calls found no solution from a random start "
                 "and kept the previous state")
    return text
