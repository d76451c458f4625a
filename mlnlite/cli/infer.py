"""``mlnlite infer``: Alchemy's inference command line.

    mlnlite infer -i model.mln [-e evidence.db] -r out.result -q Pred,... [-f queries]
        [-ms (MC-SAT, default) | -p (Gibbs) | -m (MAP, true atoms) | -a (MAP, 0/1)]
        [--exact] [--solver rc2|walksat|cpi] [--lazy] [-maxSteps N] [-mwsMaxSteps N]
        [-seed S] [--time-limit SECONDS] [-cw P,...] [-ow P,...] [--break-hard]
        [--lifted auto|on|off|bp] [--network NET.mlnnet [--windows [auto|on|off]]
        [--window-size N]]

``--lifted auto`` (the default) answers liftable models (two logical variables
per formula, unary and binary predicates, unary evidence) exactly without
grounding them (:mod:`mlnlite.inference.lifted`), when no particular solver or
sampler (nor --break-hard) was asked for, and otherwise says in one line why not and
grounds; ``on`` makes that an error, ``off`` always grounds, ``bp`` grounds and
runs approximate lifted belief propagation for marginals.

With ``--solver cpi``, a model whose full grounding the grounder refuses as too
big is solved by cutting planes over lazily ground clauses
(:class:`mlnlite.inference.map.lazy.LazyClauseSource`); ``--lazy`` forces that.

With ``--network``, a network on disk whose global state does not fit
``--max-memory`` (or any with ``--windows``) is solved window by window
(:mod:`mlnlite.inference.disk_windows`): MAP by MaxWalkSAT (``-mwsMaxSteps``
flips in all; never called optimal unless its cost is 0), marginals by Gibbs
sweeps (``-maxSteps`` sweeps after ``-burnIn``, one chain).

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

from mlnlite.cli.common import (
    add_backend_arguments,
    add_grounder_argument,
    add_memory_argument,
    backend_from_args,
    check_backend_arguments,
    check_not_included,
    check_output_path,
    input_files,
    load_evidence,
    load_model,
    split_list,
    warn,
)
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
    mode.add_argument(
        "-ms", action="store_true",
        help="MC-SAT marginals (the default; without -ms, -p or -maxSteps a network of at "
        "most 4,096 worlds is enumerated exactly instead)",
    )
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
        help="samples to record, whatever the time it takes unless --time-limit is given "
        "[default: until every R-hat < 1.01, ESS >= 400 and MCSE <= 0.005, or the time limit]",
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
        help="seconds for all of inference [MAP: 10 + 1 per 4,000 clauses; marginals: 60, "
        "none with -maxSteps]",
    )
    p.add_argument(
        "--max-clauses", type=float, default=None,
        help="refuse a full grounding above this many clauses (MAP then grounds lazily)",
    )
    add_memory_argument(p)  # SIZE: 1G, 500M or bytes, as in every command
    p.add_argument("-cw", default="", metavar="P,Q", help="closed-world predicates")
    p.add_argument("-ow", default="", metavar="P,Q", help="open-world predicates")
    p.add_argument(
        "--network", default=None, metavar="NET.mlnnet",
        help="infer over a network written by `mlnlite ground --out` (memory-mapped; "
        "no -i/-e/-q needed: its query atoms are the network's)",
    )
    p.add_argument(
        "--windows", nargs="?", const="on", choices=("auto", "on", "off"), default="auto",
        help="--network: MaxWalkSAT (MAP) or Gibbs sweeps (marginals) one window of the "
        "network in memory at a time, the atoms outside held fixed [auto: when the "
        "global state does not fit --max-memory; --windows alone: on]",
    )
    p.add_argument(
        "--window-size", type=int, default=None, metavar="N",
        help="--windows: clause occurrences a window may hold [from --max-memory]",
    )
    add_grounder_argument(p)
    add_backend_arguments(p)
    p.add_argument(
        "--break-hard", action="store_true", help="let hard clauses break (fewest first)"
    )
    p.add_argument(
        "--lazy", action="store_true",
        help="MAP by cutting planes over lazily ground clauses (implies --solver cpi); "
        "used automatically with --solver cpi when the full grounding is too big",
    )
    p.add_argument(
        "--separation", choices=("auto", "memory", "duckdb"), default="auto",
        help="where lazy cutting-plane MAP finds the clauses a state violates [auto: "
        "SQL in DuckDB when --grounder is duckdb/auto or the evidence is tables (-e "
        "x.duckdb or a Parquet/CSV folder), else numpy]",
    )
    p.add_argument(
        "--lifted", choices=("auto", "on", "off", "bp"), default="auto",
        help="exact lifted inference for liftable models [auto: when liftable and no "
        "solver/sampler was chosen; on: fail if not liftable; off: ground; bp: lifted "
        "belief propagation (approximate marginals)]",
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


class _LazyBar:
    """A progress bar created at its first update: an exact answer never imports tqdm."""

    def __init__(self, total: int | None, unit: str) -> None:
        self.total, self.unit, self.bar = total, unit, None

    def update(self, n: int = 1) -> None:
        if self.bar is None:
            from tqdm import tqdm

            self.bar = tqdm(
                total=self.total, unit=self.unit, file=sys.stderr, disable=None, leave=False
            )
        self.bar.update(n)

    def __enter__(self) -> _LazyBar:
        return self

    def __exit__(self, *exc: object) -> None:
        if self.bar is not None:
            self.bar.close()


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
        (
            "--window-size", args.window_size, args.window_size is None or args.window_size >= 1,
            "an int in the range [1, inf) (clause occurrences)",
        ),
    ]
    for flag, value, ok, allowed in checks:
        if not ok:
            raise MLNValueError(f"{flag} must be {allowed}. Got {value} instead.")
    if not args.network and not args.i:
        raise MLNValueError("no model: give one with -i, or a ground network with --network")
    if not args.network and (args.windows == "on" or args.window_size is not None):
        flag = "--window-size" if args.window_size is not None else "--windows"
        raise MLNValueError(
            f"{flag} is for a network on disk: windowed inference reads --network NET.mlnnet",
            suggestion="ground first with `mlnlite ground ... --out net.mlnnet`, then "
            "`mlnlite infer --network net.mlnnet --windows ...`")
    if not args.q and not args.f and not args.network:
        raise MLNValueError("no query: give query predicates or atoms with -q, or a file with -f")
    if args.q and not split_list(args.q) and not args.f:
        raise MLNValueError(
            f"-q {args.q!r} names no query predicate or atom",
            suggestion="give predicates as -q Pred,Other or atoms as -q 'Pred(A,B)'",
        )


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
    check_backend_arguments(args)
    check_output_path(args.r, "-r", input_files(args, ("-i", "-e", "-f")))
    from mlnlite.grounding.network import query_values
    from mlnlite.inference import Budget, ChainOptions, WalksatOptions, infer_map, infer_marginals
    t0 = time.perf_counter()
    if args.network:
        mln = db = None
    else:
        mln = load_model(args)
        check_not_included(mln, [("-r", args.r)])
        db = load_evidence(args, mln)  # several -e files are one world's evidence
        warn(mln.warnings + db.warnings)
    queries = _queries(args)
    if not queries and not args.network:
        raise MLNValueError(
            f"no query: -f {args.f} holds no query atom" if args.f else "no query",
            suggestion="give query predicates with -q Pred,... or atoms in the -f file",
        )
    cw, ow = split_list(args.cw), split_list(args.ow)
    if args.lazy and not (args.m or args.a):
        raise MLNValueError("--lazy is for MAP inference: add -m or -a")
    if args.separation != "auto" and not (args.m or args.a):
        raise MLNValueError(f"--separation {args.separation} is for lazy MAP inference: "
                            "add -m or -a (with --lazy)")
    lifted = _lifted_mode(args)
    common = dict(
        closed_world=cw, open_world=ow, seed=args.seed, max_clauses=args.max_clauses,
        max_memory=args.max_memory, on_grounded=_on_grounded, on_note=_say,
        network=args.network, grounder=args.grounder,
        backend=backend_from_args(args), windows=args.windows, window_size=args.window_size,
    )
    if args.m or args.a:
        solver = "enumerate" if args.exact else args.solver
        options = None
        if solver == "walksat":
            options = WalksatOptions(max_flips=args.mwsMaxSteps, tries=args.tries)
        if args.time_limit is not None and not args.lazy:
            # Loading the solvers (numba's cached kernels, HiGHS) is start-up, not work
            # the limit bounds: seconds under load, after grounding, past the deadline.
            from mlnlite.inference.map import warm_up as warm_up_map

            warm_up_map(solver)
        # Without --time-limit the front door fills in its default (scaled to the network).
        budget = Budget(args.time_limit, default_later=args.time_limit is None)
        # The windowed walk (a network on disk, --windows) makes -mwsMaxSteps flips in all.
        walk = WalksatOptions(max_flips=args.mwsMaxSteps, tries=args.tries)
        with budget.catch_sigint(), _LazyBar(args.mwsMaxSteps, "flip") as bar:
            ans = infer_map(
                mln, db, queries, solver=solver, lazy=True if args.lazy else None,
                separation=args.separation,
                options=options, budget=budget, break_hard=args.break_hard,
                report=_report, lifted=lifted, progress=bar.update, walk_options=walk,
                **common,  # type: ignore[arg-type]
            )
        for note in ans.notes:
            _say(note)
        if ans.lifted is not None:
            return _write_lifted(args, ans, t0, "true" if args.m else "all")
        res = ans.result
        if ans.evidence_hard_groundings_broken:
            _say(f"the evidence alone breaks {ans.evidence_hard_groundings_broken:,.0f} hard "
                 "groundings (--break-hard)")
        rows = query_values(ans.atoms, res.state.astype(float))
        interrupted = bool(res.stats.get("interrupted"))
        n = _write(args.r, rows, "true" if args.m else "all",
                   _PARTIAL_MAP if interrupted else
                   _PARTIAL_ROUNDS if res.stats.get("partial") else None)
        status = _map_status(res)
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
        if sampler == "mcsat" and not (args.ms or args.maxSteps or args.numChains):
            sampler = "auto"  # no sampler asked for: a small network is enumerated exactly
        plan = ChainOptions(
            chains=args.numChains or 4, samples=args.maxSteps, burn_in=args.burnIn,
        )
        warm = sampler in ("auto", "mcsat", "gibbs") and args.lifted not in ("bp", "on")
        if args.time_limit is not None and warm:
            from mlnlite.inference.marginal import warm_up  # start-up, as for MAP above

            warm_up("mcsat" if sampler == "auto" else sampler)
        budget = Budget(args.time_limit, default_later=args.time_limit is None)
        with budget.catch_sigint(), _LazyBar(
            args.maxSteps if sampler != "exact" else None, "sample"
        ) as bar:
            ans = infer_marginals(
                mln, db, queries, sampler=sampler, chains=plan, budget=budget,
                progress=bar.update, lifted=lifted, **common,  # type: ignore[arg-type]
            )
        for note in ans.notes:
            _say(note)
        if ans.lifted is not None:
            return _write_lifted(args, ans, t0, "marginal")
        marg = ans.marginals
        rows = query_values(ans.network, marg.probabilities)
        interrupted = bool(marg.stats.get("interrupted"))
        if marg.stats.get("samples") == 0 and lifted != "bp" and not args.exact:
            # No sample: every probability would be a 0 that no chain drew, so none is written.
            why = "Ctrl-C" if interrupted else "the time limit"
            print(f"error: {why} stopped sampling before its first sample (burn-in included): "
                  f"nothing was written to {args.r} (raise --time-limit or lower -burnIn)",
                  file=sys.stderr)
            return 130 if interrupted else 1
        ray_partial = args.backend == "ray" and bool(marg.stats.get("partial"))
        n = _write(args.r, rows, "marginal", _PARTIAL_MARGINALS if interrupted else
                   _PARTIAL_SAMPLING if ray_partial else None)
        sampler = str(marg.stats.get("sampler", sampler))
        _say(_sampling_summary("lifted-bp" if lifted == "bp" else sampler, marg.stats,
                               args.maxSteps))
        t_ground, t_inf = ans.grounding_seconds, ans.inference_seconds
    _say(
        f"wrote {n} atoms to {args.r}{' (partial: interrupted)' if interrupted else ''}; "
        f"grounding {t_ground:.2f} s, inference {t_inf:.2f} s, total "
        f"{time.perf_counter() - t0:.2f} s"
    )
    return 130 if interrupted else 0


# The first line of a result file written after Ctrl-C (a `//` comment; read_result skips it).
_PARTIAL_MAP = "partial: interrupted (Ctrl-C); the best state found so far"
_PARTIAL_MARGINALS = "partial: interrupted (Ctrl-C); marginals from the samples drawn so far"
_PARTIAL_SAMPLING = ("partial: the time limit ended partitioned sampling before every R-hat "
                     "reached its target; marginals from the samples drawn so far")
_PARTIAL_ROUNDS = "partial: the time limit ended the rounds; the best state found so far"


def _write(path: str, rows: list, mode: str, header: str | None = None) -> int:
    """Write ``.result`` text, or a table for ``-r out.parquet`` / ``out.csv``."""
    if Path(path).suffix.lower() in (".parquet", ".csv"):
        from mlnlite.io.tables import write_result_table

        return write_result_table(path, rows, mode)
    from mlnlite.io.result_writer import write_result

    return write_result(path, rows, mode, header=header, flag="-r")


def _map_status(res: Any) -> str:
    """Return the MAP summary's bound and how the search ended ("proved optimal" first)."""
    if "windows" in res.stats:
        st = res.stats
        rounds = f"{st['rounds']} of {st['rounds_planned']} round" + (
            "s" if st['rounds_planned'] != 1 else "")
        windows = f"{st['windows']:,} window{'s' if st['windows'] != 1 else ''}"
        status = (f"{windows}, {rounds}, {st['flips']:,} flips: " + (
            "proved optimal (cost 0)" if res.optimal else
            "not proved optimal (a windowed search gives no lower bound: this is the "
            "cost it found)"))
        if st.get("hard_groundings_broken"):
            status += (f"; it breaks {st['hard_groundings_broken']:,} hard groundings (a "
                       "windowed search does not show that they cannot all hold)")
        if st.get("interrupted"):
            status += "; interrupted (Ctrl-C): the best state so far was written"
        elif st.get("timed_out"):
            status += "; the time limit ended the search"
        return status
    status = f"lower bound {res.lower_bound:,.4f}, " + (
        "proved optimal" if res.optimal else f"gap {res.gap:,.4f}: not proved optimal"
    )
    if res.stats.get("interrupted"):
        status += "; interrupted (Ctrl-C): the best state so far was written"
    elif res.stats.get("timed_out") and not res.optimal:
        status += "; the time limit ended the search"
    if "parts" in res.stats:
        status += (f"; {res.stats['parts']} parts ({res.stats['cut_clauses']} cut clauses), "
                   f"{res.stats['rounds']} rounds on {res.stats['workers']} workers")
    walk = res.stats.get("walksat_skipped")
    if walk and not res.optimal:  # the start state, unsearched: say why
        status += f"; no MaxWalkSAT search: {walk}"
    lp = res.stats.get("lp_skipped")
    if lp and not res.optimal:
        status += f"; {lp}"
    skipped = res.stats.get("exact_skipped")
    if skipped and not res.optimal:
        status += f"; no exact phase: {skipped}"
    return status


def _lifted_mode(args: argparse.Namespace) -> str:
    """``--lifted`` as the front door's ``lifted=``: auto only where nothing else was chosen."""
    mode = args.lifted
    is_map = args.m or args.a
    if mode == "bp" and is_map:
        raise MLNValueError("--lifted bp (lifted belief propagation) is for marginals: drop -m/-a")
    chosen = (args.exact or args.p or args.ms or args.maxSteps or args.lazy or args.break_hard
              or (is_map and args.solver != "auto") or args.backend != "single")
    if mode == "auto" and chosen:
        return "off"
    return mode


def _write_lifted(args: argparse.Namespace, ans: Any, t0: float, mode: str) -> int:
    n = _write(args.r, ans.lifted.rows(), mode)
    st = ans.lifted.stats
    if mode == "marginal":
        _say(f"lifted: exact marginals over {st['effective_cells']} effective cells and "
             f"{st['terms']:,} cell-count vectors, log Z = {st['log_z']:,.6f}")
    else:
        _say(f"MAP (lifted, exact over {st['terms']:,} cell-count vectors): cost "
             f"{st['cost']:,.4f} over every grounding (evidence-decided ones included), "
             "proved optimal")
    _say(f"wrote {n} atoms to {args.r}; lifting {ans.grounding_seconds:.2f} s, inference "
         f"{ans.inference_seconds:.2f} s, total {time.perf_counter() - t0:.2f} s")
    return 0


def _sampling_summary(sampler: str, stats: dict[str, Any], asked: int | None = None) -> str:
    if sampler == "exact":
        if stats.get("small_network"):
            return (f"exact: enumerated all {stats.get('worlds', 0):,.0f} worlds (a network this "
                    "small is answered exactly unless -ms, -p or -maxSteps asks for sampling)")
        return "exact: enumerated every world"
    if sampler == "lifted-bp":
        conv = "converged" if stats.get("converged") else "not converged"
        return (f"lifted BP (approximate): {stats.get('atom_colours')} atom colours, "
                f"{stats.get('clause_colours')} clause colours, {stats.get('iterations')} "
                f"iterations, {conv}")
    if sampler == "windowed gibbs":
        what = {"samples": "the sweeps asked (-maxSteps)" if asked is not None else "done",
                "time limit": "stopped by the time limit", "interrupted":
                "interrupted (Ctrl-C)"}.get(str(stats.get("stop_reason")), "")
        text = (f"windowed Gibbs: {stats.get('samples')} sweeps after a burn-in of "
                f"{stats.get('burn_in')} over {stats.get('windows'):,} window"
                f"{'s' if stats.get('windows') != 1 else ''}, one chain "
                f"(no R-hat: one chain has no between-chain check); {what}")
        if asked is not None and (stats.get("samples") or 0) < asked:
            text += (f"\nwarning: only {stats.get('samples')} of the {asked} sweeps asked were "
                     f"made: {what}")
        return text
    if sampler.startswith("partitioned"):
        state = "partial (stopped before the R-hat target)" if stats.get("partial") else (
            "converged" if stats.get("converged") else "the asked number of samples")
        return (f"{sampler}: {stats.get('samples')} samples per chain over {stats.get('chains')}"
                f" chains, {stats.get('parts')} parts ({stats.get('colours')} colours, "
                f"{stats.get('cut_clauses')} cut clauses), max R-hat "
                f"{stats.get('r_hat_max', float('nan')):.4f}; {state}")
    rh = stats.get("r_hat_max")
    frozen = stats.get("frozen_atoms", 0)
    if not stats.get("samples"):
        figure = "no sample recorded: the burn-in did not finish"
    elif rh is not None:
        figure = f"max R-hat {rh:.4f}"
        if stats.get("ess_min") is not None:
            figure += (f", min ESS {stats['ess_min']:,.0f}, max MCSE "
                       f"{stats['mcse_max']:.4f}")
    elif frozen:
        figure = f"no finite R-hat: the {frozen} atoms that vary are frozen within each chain"
    elif stats.get("varied_atoms"):
        figure = (f"no R-hat: too few samples per chain to compare halves, although "
                  f"{stats['varied_atoms']} probabilities written are strictly between 0 and 1")
    else:
        figure = "no atom's value changed in any chain: every probability written is 0 or 1"
    targets = (f"R-hat below {stats.get('r_hat_target')}, ESS at least "
               f"{stats.get('ess_target', 0):.0f} and MCSE at most {stats.get('mcse_target')}")
    reason = stats.get("stop_reason")
    head = f"{sampler}: {stats.get('samples')} samples over {stats.get('chains')} chains"
    warning = ""
    if reason == "converged":
        text = f"{head}, converged: every atom has {targets} ({figure})"
    elif reason == "samples":
        ok = "precise" if stats.get("precise") else "not at the precision targets"
        text = f"{head} (-maxSteps), {ok} ({targets}; {figure})"
    else:
        what = {"time limit": "stopped by the time limit", "interrupted":
                "interrupted (Ctrl-C)", "max samples": "stopped at the sample cap"}.get(
                    str(reason), str(reason))
        if asked is not None:
            text = f"{head}, {what} before the {asked} samples asked (-maxSteps) ({figure})"
            warning = (f"\nwarning: only {stats.get('samples')} of the {asked} samples asked "
                       f"were drawn: {what}")
        else:
            text = f"{head}, {what} before every atom had {targets} ({figure})"
    text += warning
    if frozen:
        text += (f"\nwarning: {frozen} atoms never changed within a chain but differ between "
                 "chains (frozen chains): their probabilities are not trustworthy")
    failed = stats.get("restart_failures", 0)
    if failed:
        text += (f"\nwarning: {failed} SampleSAT calls found no solution from a random start "
                 "and kept the previous state")
    return text
