"""The learners' optimisations run with one BLAS thread, and the limit ends with them.

The oracle is threadpoolctl's own report of the loaded BLAS libraries, read inside
scipy's L-BFGS-B (the objective the learners hand it) and again after the fit. The
process is first given two BLAS threads, so a missing limit shows as two.
"""

from __future__ import annotations

import scipy.optimize  # noqa: F401  (loads the BLAS the limit must reach)
from threadpoolctl import threadpool_info, threadpool_limits

import mlnlite.learning.pll as pll_module
from mlnlite.io import parse_db, parse_mln
from mlnlite.learning.learner import GenerativeLearner
from mlnlite.learning.structure import StructureLearner

MLN = "Smokes(person)\nCancer(person)\nSmokes(x) => Cancer(x)\n"
DB = "Smokes(A)\nSmokes(B)\nCancer(A)\n!Cancer(B)\nCancer(C)\n"


def _blas_threads() -> set[int]:
    return {d["num_threads"] for d in threadpool_info() if d["user_api"] == "blas"}


def _seen_in_objective(monkeypatch) -> list[set[int]]:
    """Record the BLAS thread counts every time L-BFGS-B asks for the objective."""
    seen: list[set[int]] = []
    original = pll_module.PseudoLikelihood.value_and_grad

    def recording(self, w):
        seen.append(_blas_threads())
        return original(self, w)

    monkeypatch.setattr(pll_module.PseudoLikelihood, "value_and_grad", recording)
    return seen


def test_generative_learning_runs_with_one_blas_thread(monkeypatch) -> None:
    seen = _seen_in_objective(monkeypatch)
    mln = parse_mln(MLN)
    with threadpool_limits(2, user_api="blas"):
        GenerativeLearner().fit(mln, [parse_db(DB, mln)])
        after = _blas_threads()
    assert seen and all(s == {1} for s in seen)
    assert after == {2}


def test_structure_search_runs_with_one_blas_thread(monkeypatch) -> None:
    seen = _seen_in_objective(monkeypatch)
    mln = parse_mln("Smokes(person)\nCancer(person)\n")
    with threadpool_limits(2, user_api="blas"):
        StructureLearner(query_predicates=["Cancer"]).fit(mln, [parse_db(DB, mln)])
        after = _blas_threads()
    assert seen and all(s == {1} for s in seen)
    assert after == {2}
