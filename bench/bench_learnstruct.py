"""Structure learning benchmark: UW-CSE leave one area out, and the Sorter's instructions.

UW-CSE (the folds of ``bench_uwcse.py``): for each held-out area, learn on the
other four areas (each its own domain, ``advisedBy`` the non-evidence
predicate) by

* ``units``: structure learning from the unit clauses (declarations only);
* ``refine``: structure learning starting from the 66 hand-built rules;
* ``hand``: the hand-built rules with weights learned by pseudo-likelihood
  (``GenerativeLearner``, what ``bench_uwcse.py --methods g`` measures);

then infer ``advisedBy`` on the held-out area with MC-SAT given every other
predicate, and report CLL and AUC-PR per area with the learning seconds, beside
the trivial model (every pair gets the training frequency). The learned clauses
of every fold are written to ``--out`` (a text file).

Sorter (``--sorter``): the optimal instructor's actions (the exact solver of
``domains/solvers/sorter.py``) over 6 episodes, one database per state (the
state as evidence, the instructed ``Goto`` as the true atom; as the thesis, one
MLN per option, here the ``Goto`` one; ``--joint`` learns one MLN for
``Pickup``, ``Drop`` and ``Goto``), background knowledge as hard clauses. Two
choices the thesis leaves open decide which rule the data reward, so by default
all four protocols run and each prints its learned clauses and whether the
colour-match clause of thesis table 4.2, ``!Carrying(a1) v !colorequal(a1,a2)
v !Goto(a2)`` with a negative weight, or an equivalent clause, was found:

* ``--start fixed``: every episode from experiment 1's first start (thesis 4.3's
  training period; colours (0,1,2,1,2,0), robot at O1, so the 6 episodes are
  the same 11 states); ``random``: colours and robot drawn per episode (objects
  may share a colour, so a colour match may name another object);
* ``--examples option``: the Goto MLN learns from the states where a Goto was
  instructed (thesis 4.2.2, "each MLN represents one among the options");
  ``option-block``: the same with ``Goto(ent!)`` declared, a ``!`` block (each
  of those states has exactly one Goto, so the model says which);
  ``all``: from every state, its Goto atoms all false where the instruction
  was ``Pickup`` or ``Drop`` (how ``mlnlite.instruct.sorter.SorterMLN``
  trains its models).

``--goto basket`` learns the thesis's ``Goto(basket)`` MLN alone (only Gotos to a
basket are true atoms, or examples). Every learned model is then checked on
``--held-out`` random-start episodes never trained on: at each of the optimal
instructor's Goto decisions, whether the instructed entity has the model's top
``Goto`` marginal (exact inference).

Usage::

    .venv/bin/python bench/bench_learnstruct.py [--areas ai,...] [--modes units,refine,hand]
        [--time-limit 540] [--penalty 0.001] [--samples 1000] [--out FILE]
    .venv/bin/python bench/bench_learnstruct.py --sorter [--episodes 6] [--seed 0]
        [--start fixed|random] [--examples option|option-block|all] [--goto any|basket]
        [--held-out 20] [--beam-size 5] [--max-literals 4] [--joint]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

import bench_uwcse as uw  # noqa: E402  (the same folds, queries, metrics)


def infer_advisedby(
    model_text: str, area: str, tmp: Path, samples: int, time_limit: float | None = None
) -> tuple[float, float, int]:
    """Ground the learned model on the held-out area; return CLL, AUC-PR and samples drawn.

    MC-SAT draws ``samples`` samples, or fewer when ``time_limit`` seconds pass first.
    """
    from mlnlite.grounding import ground
    from mlnlite.grounding.network import format_atom
    from mlnlite.inference import marginals
    from mlnlite.io import parse_mln, read_db

    learned = parse_mln(model_text, filename="<learned>")
    ev = read_db(tmp / f"{area}.evidence.db", learned)
    net = ground(learned, ev, query=["advisedBy"])
    marg = marginals(net, sampler="mcsat", n_samples=samples, seed=1, time_limit=time_limit)
    prob = {net.atom_name(i).replace(" ", ""): float(p) for i, p in enumerate(marg.probabilities)}
    fq = net.fixed_query
    if fq is not None:
        for j in range(len(fq.value)):
            name = format_atom(
                net.predicate_names, net.constant_names, int(fq.predicate[j]), fq.args[j]
            )
            prob[name.replace(" ", "")] = float(fq.value[j])
    names, y = uw.read_queries(area)
    cll, auc = uw.metrics(np.array([prob.get(n, 0.0) for n in names]), y)
    return cll, auc, int(marg.stats.get("samples", samples))


def run_uwcse(args: argparse.Namespace) -> None:
    """Run every fold and mode; print the table."""
    from mlnlite.io import parse_mln, read_db, read_mln
    from mlnlite.learning.learner import GenerativeLearner
    from mlnlite.learning.structure import StructureLearner

    areas = [a for a in args.areas.split(",") if a]
    modes = [m for m in args.modes.split(",") if m]
    rows: dict[tuple[str, str], dict] = {}
    log = open(args.out, "w", encoding="utf-8") if args.out else None  # noqa: SIM115
    with tempfile.TemporaryDirectory() as td:
        tmp = Path(td)
        uw.write_inputs(tmp)
        rules = read_mln(tmp / "uwcse.mln")
        decl_only = parse_mln((uw.DATA / "ai" / "predicates").read_text(), filename="predicates")
        for area in areas:
            for mode in modes:
                model = decl_only if mode == "units" else rules
                train = [read_db(tmp / f"{a}.train.db", model) for a in uw.AREAS if a != area]
                t0 = time.perf_counter()
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    if mode == "hand":
                        learner = GenerativeLearner(
                            query_predicates=["advisedBy"], multiple_databases=True
                        ).fit(model, train)
                        text = learner.to_mln()
                        added: list[str] = []
                        info = f"{len(learner.clauses_)} clauses"
                    else:
                        learner = StructureLearner(
                            query_predicates=["advisedBy"],
                            multiple_databases=True,
                            start_from_empty=False,
                            penalty=args.penalty,
                            time_limit=args.time_limit,
                            seed=args.seed,
                            verbose=args.verbose,
                        ).fit(model, train)
                        text = learner.to_mln()
                        added = learner.added_
                        info = (
                            f"{len(learner.clauses_)} clauses, {len(added)} added, "
                            f"{learner.n_candidates_} candidates, {learner.stopped_}"
                        )
                learn_s = time.perf_counter() - t0
                t1 = time.perf_counter()
                cll, auc, drawn = infer_advisedby(
                    text, area, tmp, args.samples, args.infer_time_limit
                )
                infer_s = time.perf_counter() - t1
                rows[area, mode] = {
                    "cll": cll, "auc": auc, "learn_s": learn_s, "infer_s": infer_s,
                    "info": info, "added": added, "samples": drawn,
                }  # fmt: skip
                print(
                    f"# {area} {mode}: CLL {cll:.4f} AUC-PR {auc:.4f} learn {learn_s:.0f} s "
                    f"infer {infer_s:.0f} s ({drawn} MC-SAT samples); {info}",
                    file=sys.stderr,
                    flush=True,
                )
                if log and mode != "hand":
                    log.write(f"== {area} {mode}: {info}\n")
                    for c in added:
                        log.write(f"   added: {c}\n")
                    log.write(text + "\n")
                    log.flush()
    if log:
        log.close()
    names = {
        "units": "learnstruct (units)",
        "refine": "learnstruct (refine)",
        "hand": "hand-built + PLL wts",
    }
    hdr = f"{'system':<24}{'area':<10}{'CLL':>8}{'AUC-PR':>8}{'learn s':>9}{'infer s':>9}"
    print(hdr)
    print("-" * len(hdr))
    for mode in modes:
        ok = [rows[a, mode] for a in areas]
        for a, r in zip(areas, ok, strict=True):
            print(f"{names[mode]:<24}{a:<10}{r['cll']:>8.4f}{r['auc']:>8.4f}"
                  f"{r['learn_s']:>9.0f}{r['infer_s']:>9.0f}")  # fmt: skip
        print(f"{names[mode]:<24}{'mean':<10}{np.mean([r['cll'] for r in ok]):>8.4f}"
              f"{np.mean([r['auc'] for r in ok]):>8.4f}"
              f"{np.mean([r['learn_s'] for r in ok]):>9.0f}"
              f"{np.mean([r['infer_s'] for r in ok]):>9.0f}")  # fmt: skip
    triv = {a: uw.baselines(a) for a in areas}
    for a in areas:
        print(f"{'trivial frequency':<24}{a:<10}{triv[a]['trivial_cll']:>8.4f}"
              f"{triv[a]['trivial_auc']:>8.4f}")  # fmt: skip
    print(f"{'trivial frequency':<24}{'mean':<10}"
          f"{np.mean([triv[a]['trivial_cll'] for a in areas]):>8.4f}"
          f"{np.mean([triv[a]['trivial_auc'] for a in areas]):>8.4f}")  # fmt: skip
    if "units" in modes:
        beats = [rows[a, "units"]["cll"] > triv[a]["trivial_cll"] for a in areas]
        print(f"units beats the trivial model's CLL on {sum(beats)}/{len(areas)} areas")
    if "refine" in modes and "hand" in modes:
        r = np.mean([rows[a, "refine"]["auc"] for a in areas])
        h = np.mean([rows[a, "hand"]["auc"] for a in areas])
        print(f"mean AUC-PR: refine {r:.4f} vs hand-built {h:.4f} "
              f"({'beats' if r > h else 'does not beat'} it)")  # fmt: skip


# Background knowledge the thesis gives (4.2.2), as hard clauses.
SORTER_BACKGROUND = """\
isBasket(a) => !isObject(a).
isCarrying => !Pickup.
"""
TARGET = "!Carrying(a1) v !colorequal(a1, a2) v !Goto(a2)"
ACTIONS = ("Pickup", "Drop")


def sorter_databases(
    episodes: int,
    seed: int,
    joint: bool = False,
    start: str = "random",
    examples: str = "all",
    goto: str = "any",
) -> tuple[str, list[str], list]:
    """Return the model text, one ``.db`` text per example state, and the plan lengths.

    Each episode starts from experiment 1's first start (``start="fixed"``) or a
    random one (colours and robot drawn) and follows the exact solver's optimal
    plan; at every state the database holds the state (``SorterEnv.evidence``)
    and the instructed action as a true atom. Without ``joint`` the databases
    are those of the thesis's ``Goto`` MLN (one MLN per option, 4.2.2): the
    state and the ``Goto`` atoms only, from the states where a Goto was
    instructed (``examples="option"``) or from every state, all ``Goto`` atoms
    false where the instruction was ``Pickup`` or ``Drop`` (``"all"``);
    ``"option-block"`` is ``"option"`` with ``Goto`` declared ``Goto(ent!)``
    (every example state has exactly one Goto: the model says which); with
    ``joint``, one MLN for the three actions ``Pickup``, ``Drop``, ``Goto``,
    from every state. ``goto="basket"`` makes it the thesis's ``Goto(basket)``
    MLN: only a ``Goto`` to a basket is a true atom (or an example).
    """
    from domains.solvers.sorter import sorter_optimum
    from domains.sorter import ENTITIES, SorterEnv

    if start not in ("fixed", "random") or examples not in EXAMPLES:
        raise ValueError(f"start: fixed or random; examples: one of {EXAMPLES} ({examples})")
    env = SorterEnv(random_start=start == "random")
    dbs: list[str] = []
    lengths = []
    for ep in range(episodes):
        obs, _ = env.reset(seed=seed + ep)
        plan = sorter_optimum(env, obs).plan
        lengths.append(len(plan))
        for a in plan:
            action = "Pickup" if a == 0 else "Drop" if a == 1 else f"Goto({ENTITIES[a - 2]})"
            lines = env.evidence(obs)
            is_goto = action.startswith("Goto") and (goto == "any" or a >= 5)
            if joint or is_goto:
                lines.append(action)
            if joint or is_goto or examples == "all":
                dbs.append("\n".join(lines))
            obs, _, term, trunc, _ = env.step(a)
            if term or trunc:
                break
    decl = sorter_declarations()
    background = SORTER_BACKGROUND
    if not joint:
        decl = "\n".join(ln for ln in decl.splitlines() if not ln.startswith(ACTIONS))
        background = background.splitlines()[0] + "\n"
        if examples == "option-block":
            decl = decl.replace("Goto(ent)", "Goto(ent!)")
    return decl + "\n" + background, dbs, lengths


def sorter_declarations() -> str:
    """Return the Sorter's declarations (``domains.sorter.SORTER_DECLARATIONS``)."""
    from domains.sorter import SORTER_DECLARATIONS

    return SORTER_DECLARATIONS


def colour_match(text: str, weight: float, model_text: str, mln) -> str:
    """Say whether a learned clause is table 4.2's colour-match clause, or equivalent.

    Exactly: the same clause up to renaming (``colorequal`` is symmetric in every
    state, so its arguments may be swapped) with a negative weight. Equivalent:
    the same with the ``Goto`` literal's sign flipped and a positive weight, which
    differs from it only by a clause over evidence atoms (``1 - C ce (1 - G)`` is
    ``-(1 - C ce G)`` plus ``1 + ... - C ce``), so it gives the same conditional
    distribution of ``Goto`` given the state.
    """
    from mlnlite.io import parse_mln
    from mlnlite.learning.structure.clauses import canonical, from_foclause
    from mlnlite.logic import model_clauses

    def key(t: str):
        model = parse_mln(model_text + f"\n1 {t}\n")
        return canonical(from_foclause(model_clauses(model)[-1], mln))

    swapped = TARGET.replace("colorequal(a1, a2)", "colorequal(a2, a1)")
    targets = {key(TARGET), key(swapped)}
    k = key(text)
    if k in targets and weight < 0:
        return "exact"
    flipped = tuple(type(lit)(lit.pred, not lit.positive, lit.args) if lit.pred == "Goto" else lit
                    for lit in k)  # fmt: skip
    if canonical(flipped) in targets and weight > 0:
        return "equivalent"
    # A specialisation: the target's literals (or the equivalent's) under a renaming
    # of its two variables, plus more literals, with the same sign of weight.
    for t in targets:
        for form, sign in ((k, -1), (flipped, 1)):
            if weight * sign > 0 and _subsumes(t, form):
                return "specialised"
    return ""


def _subsumes(general, specific) -> bool:
    """Whether a renaming of ``general``'s variables maps its literals into ``specific``."""
    import itertools

    g_vars = sorted({v for lit in general for v in lit.variables()})
    s_vars = sorted({v for lit in specific for v in lit.variables()})
    have = set(specific)
    for image in itertools.permutations(s_vars, len(g_vars)):
        theta = dict(zip(g_vars, image, strict=True))
        mapped = {type(lit)(lit.pred, lit.positive, tuple(theta.get(a, a) for a in lit.args))
                  for lit in general}  # fmt: skip
        if mapped <= have:
            return True
    return False


HELD_OUT_SEED = 10_000  # held-out episodes start from random starts with these seeds on


def held_out_gotos(episodes: int) -> list[tuple[list[str], str, bool]]:
    """Return the optimal instructor's Goto decisions of random-start episodes never trained on.

    Each item is (the state's evidence lines, the instructed entity, whether the
    robot carries an object there).
    """
    from domains.solvers.sorter import sorter_optimum
    from domains.sorter import ENTITIES, SorterEnv

    env = SorterEnv(random_start=True)
    out = []
    for ep in range(episodes):
        obs, _ = env.reset(seed=HELD_OUT_SEED + ep)
        for a in sorter_optimum(env, obs).plan:
            if a >= 2:
                out.append((env.evidence(obs), ENTITIES[a - 2], bool(obs[1] > 0)))
            obs, _, term, trunc, _ = env.step(a)
            if term or trunc:
                break
    return out


def goto_agreement(model_text: str, decisions: list) -> tuple[int, int, int, int]:
    """Score held-out Goto decisions by whether their entity has the model's top ``Goto`` marginal.

    Exact inference per state (the ``Goto`` atoms of one state are six). A
    decision scores 1/k when its entity is one of k entities tied for the top
    (a uniform tie break picks it that often), else 0. Returns (score over the
    carrying decisions, their number, score over the others, their number).
    """
    from mlnlite.grounding import ground
    from mlnlite.inference import marginals
    from mlnlite.io import parse_db, parse_mln

    mln = parse_mln(model_text, filename="<learned Goto MLN>")
    counts = [0.0, 0, 0.0, 0]
    for lines, entity, carrying in decisions:
        db = parse_db("\n".join(lines), mln, filename="<held-out state>")
        net = ground(mln, db, query=["Goto"])
        p = marginals(net, sampler="exact").probabilities
        prob = {net.atom_name(i).replace(" ", ""): float(v) for i, v in enumerate(p)}
        top = max(prob.values())
        best = [n for n, v in prob.items() if v >= top - 1e-9]
        k = 0 if carrying else 2
        counts[k + 1] += 1
        counts[k] += (f"Goto({entity})" in best) / len(best)
    return tuple(counts)  # type: ignore[return-value]


EXAMPLES = ("option", "option-block", "all")
PROTOCOLS = tuple((st, ex) for st in ("fixed", "random") for ex in EXAMPLES)


def run_sorter(args: argparse.Namespace) -> int:
    """Learn structure from the optimal instructor's actions under each protocol; print them."""
    protocols = [
        (st, ex)
        for st, ex in PROTOCOLS
        if (args.start in ("", st)) and (args.examples in ("", ex))
        and not (args.joint and ex != "all")  # the joint MLN learns from every state
    ]
    decisions = [] if args.joint else held_out_gotos(args.held_out)
    summary = []
    for start, examples in protocols:
        summary.append((start, examples, *sorter_protocol(args, start, examples, decisions)))
    print(f"\nSummary (beam {args.beam_size}, <= {args.max_literals} literals, "
          f"{args.episodes} episodes, seed {args.seed}):")  # fmt: skip
    if decisions:
        print(f"held-out: the optimal instructor's Goto decisions in {args.held_out} random-start "
              f"episodes (seeds {HELD_OUT_SEED}-{HELD_OUT_SEED + args.held_out - 1}); 'agree' = "
              "the instructed entity has the model's top Goto marginal (exact inference; "
              "1/k when k tie)")
    print(f"{'start':<8}{'examples':<14}{'states':>7}{'seconds':>9}{'agree carrying':>16}"
          f"{'agree other':>13}  colour-match clause")  # fmt: skip
    for start, examples, n_db, secs, agree, found, clause in summary:
        c = f"{agree[0]:.1f}/{agree[1]}" if agree else "-"
        o = f"{agree[2]:.1f}/{agree[3]}" if agree else "-"
        print(f"{start:<8}{examples:<14}{n_db:>7}{secs:>9.1f}{c:>16}{o:>13}  "
              f"{found}{': ' + clause if clause else ''}")  # fmt: skip
    return 0


def sorter_protocol(args: argparse.Namespace, start: str, examples: str, decisions: list) -> tuple:
    """Learn under one protocol; print it; return (states, seconds, agreement, verdict, clause)."""
    from mlnlite.io import parse_db, parse_mln
    from mlnlite.learning.structure import StructureLearner

    model_text, db_texts, lengths = sorter_databases(
        args.episodes, args.seed, args.joint, start, examples, args.goto
    )
    mln = parse_mln(model_text, filename="<sorter>")
    dbs = [parse_db(t, mln, filename=f"<state {i}>") for i, t in enumerate(db_texts)]
    t0 = time.perf_counter()
    learner = StructureLearner(
        query_predicates=["Pickup", "Drop", "Goto"] if args.joint else ["Goto"],
        multiple_databases=True,
        beam_size=args.beam_size,
        max_literals=args.max_literals,
        time_limit=args.time_limit,
        seed=args.seed,
        verbose=args.verbose,
    ).fit(mln, dbs)
    secs = time.perf_counter() - t0
    print(f"\n== start {start}, examples {examples}: "
          f"{'joint action MLN' if args.joint else 'Goto MLN'}, beam {args.beam_size}, "
          f"<= {args.max_literals} literals: {args.episodes} optimal episodes (plan lengths "
          f"{lengths}), {len(dbs)} state databases; learned in {secs:.1f} s, "
          f"{learner.n_candidates_} candidates, {learner.stopped_}")  # fmt: skip
    found, found_clause = "not found", ""
    rank = {"not found": 0, "specialised": 1, "equivalent": 2, "exact": 3}
    words = {
        "exact": "found exactly",
        "equivalent": "found (equivalent given the state)",
        "specialised": "specialised (its literals and more, same sign of weight)",
    }
    marks = {
        "exact": "   <== table 4.2's colour-match clause",
        "equivalent": "   <== equivalent to table 4.2's colour-match clause",
        "specialised": "   <== table 4.2's colour-match clause, specialised",
    }
    for text, w, hard in zip(learner.clauses_, learner.weights_, learner.hard_, strict=True):
        how = "" if hard else colour_match(text, float(w), model_text, mln)
        if how and rank[how] > rank[found]:
            found, found_clause = how, f"{w:.2f} {text}"
        wt = "hard" if hard else f"{w:9.4f}"
        print(f"{wt:>9}  {text}{marks.get(how, '')}")
    print(f"colour-match clause {TARGET} (negative weight) in the final model: "
          f"{words.get(found, found)}")  # fmt: skip
    # Was it the best clause of some beam step (before a refinement replaced it)?
    for e in learner.search_log_:
        if e.get("best") is None:
            continue
        how = colour_match(e["best"], float(e["best_weight"]), model_text, mln)
        if how in ("exact", "equivalent"):
            print(f"best clause of round {e['round']} step {e['step']} ({e['tried']} candidates "
                  f"tried, {e['seconds']:.1f} s): {e['best']} (gain {e['best_gain']:.4g}), "
                  f"{words[how]}")  # fmt: skip
            break
    else:
        print("never the best clause of a beam step")
    agree = goto_agreement(learner.to_mln(), decisions) if decisions else None
    if agree:
        print(f"held-out Goto decisions with the instructed entity on top: carrying "
              f"{agree[0]:.1f}/{agree[1]}, not carrying {agree[2]:.1f}/{agree[3]}")  # fmt: skip
    return len(dbs), secs, agree, words.get(found, found), found_clause


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--areas", default=",".join(uw.AREAS))
    ap.add_argument("--modes", default="units,refine,hand")
    ap.add_argument("--time-limit", type=float, default=540.0, help="seconds of search per run")
    ap.add_argument("--penalty", type=float, default=0.001, help="penalty per literal edit")
    ap.add_argument("--samples", type=int, default=1000, help="MC-SAT samples at inference")
    ap.add_argument("--infer-time-limit", type=float, default=None,
                    help="seconds of MC-SAT per fold (fewer samples if reached)")  # fmt: skip
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="", help="write the learned models here")
    ap.add_argument("--verbose", action="store_true")
    ap.add_argument("--sorter", action="store_true", help="run the Sorter benchmark instead")
    ap.add_argument("--episodes", type=int, default=6)
    ap.add_argument("--beam-size", type=int, default=5, help="Sorter: beam size")
    ap.add_argument("--max-literals", type=int, default=4, help="Sorter: literals per clause")
    ap.add_argument("--joint", action="store_true", help="Sorter: one MLN for all actions")
    ap.add_argument("--goto", choices=("any", "basket"), default="any",
                    help="Sorter: one MLN of all Gotos, or the Goto(basket) MLN")  # fmt: skip
    ap.add_argument("--held-out", type=int, default=20,
                    help="Sorter: random-start episodes to check the models on")  # fmt: skip
    ap.add_argument("--start", choices=("fixed", "random"), default="",
                    help="Sorter: only this start protocol (default: both)")  # fmt: skip
    ap.add_argument("--examples", choices=EXAMPLES, default="",
                    help="Sorter: only this example protocol (default: both)")  # fmt: skip
    args = ap.parse_args()
    if args.sorter:
        return run_sorter(args)
    if not uw.DATA.is_dir():
        print(f"skipped: UW-CSE data not found at {uw.DATA} (needs ../shared/benchdata)")
        return 0
    run_uwcse(args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
