"""Ground one model with pracmln 1.2.4 and print its counts and timings as JSON.

Runs inside the throw-away pracmln venv (``bench/peers/setup_pracmln.sh``), one
model per process, so the peak RSS it reports is this run's::

    /tmp/pracmln-venv/bin/python bench/peers/pracmln_ground.py MODEL.mln EVIDENCE.db QUERY

Grounding is what pracmln's MAP/MC-SAT inference does before it samples:
``MLN.materialize(db)`` (expand templates, merge domains), ``MLN.ground(db)``
(the MRF with every ground atom of every predicate, evidence set), the
closed-world assumption on every predicate but the query (as Alchemy's
``infer`` does), then every ground formula ``FastConjunctionGrounding``
yields with ``simplify=True`` (groundings whose truth evidence decides are
pruned). Its counts are not merged across formulas.
"""

import json
import resource
import sys
import time


def main() -> None:
    """Read, ground and count; one JSON line on stdout (``error`` when pracmln fails)."""
    model, evidence, query = sys.argv[1], sys.argv[2], sys.argv[3]
    out = {}
    try:
        t0 = time.perf_counter()
        from pracmln import MLN, Database
        from pracmln.mln.grounding.fastconj import FastConjunctionGrounding

        mln = MLN(mlnfile=model, grammar="StandardGrammar", logic="FirstOrderLogic")
        db = Database.load(mln, evidence)[0]
        t1 = time.perf_counter()
        out["read_s"] = t1 - t0
        mat = mln.materialize(db)
        mrf = mat.ground(db)
        cw = [p.name for p in mrf.predicates if p.name != query]
        mrf.apply_cw(*cw)
        t2 = time.perf_counter()
        out["atoms_s"] = t2 - t1
        out["atoms"] = len(mrf.gndatoms)
        out["unknown_atoms"] = sum(1 for v in mrf.evidence if v is None)
        grounder = FastConjunctionGrounding(
            mrf, simplify=True, unsatfailure=False, formulas=list(mrf.formulas), cache=0
        )
        n = n_hard = 0
        for gf in grounder.itergroundings():
            n += 1
            if gf.weight == float("inf") or getattr(mrf.formulas[gf.idx], "ishard", False):
                n_hard += 1
        t3 = time.perf_counter()
        out.update(ground_s=t3 - t2, formulas=n, hard=n_hard, total_s=t3 - t1)
    except Exception as exc:  # report pracmln's own failure, whatever it is
        text = str(exc).strip()
        out["error"] = f"{type(exc).__name__}: {text.splitlines()[0][:160] if text else ''}"
    ru = resource.getrusage(resource.RUSAGE_SELF)
    out["cpu_s"] = ru.ru_utime + ru.ru_stime  # CPU of the whole run (machine is shared)
    out["rss_mb"] = ru.ru_maxrss / 1024
    print(json.dumps(out), flush=True)


if __name__ == "__main__":
    main()
