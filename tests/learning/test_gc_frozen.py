"""The structure search runs with the process' older objects frozen, and gives them back.

The oracle is the collector's own count of frozen objects (``gc.get_freeze_count``)
read inside the search and after it, for a process that froze nothing, one that
froze objects itself, one with the collector disabled, and a search that raises.
"""

from __future__ import annotations

import gc

import pytest

import mlnlite.learning.structure.learner as learner_module
from mlnlite.io import parse_db, parse_mln
from mlnlite.learning._gc import gc_frozen
from mlnlite.learning.structure import StructureLearner

DB = "Smokes(A)\nSmokes(B)\nCancer(A)\n!Cancer(B)\nCancer(C)\n"


@pytest.fixture(autouse=True)
def _collector_as_found():
    enabled, frozen = gc.isenabled(), gc.get_freeze_count()
    gc.unfreeze()
    gc.enable()
    yield
    gc.unfreeze()
    if frozen:
        gc.freeze()
    (gc.enable if enabled else gc.disable)()


def test_the_search_runs_frozen_and_unfreezes_after(monkeypatch):
    seen = []
    original = learner_module.beam_search

    def recording(*args, **kwargs):
        seen.append(gc.get_freeze_count())
        return original(*args, **kwargs)

    monkeypatch.setattr(learner_module, "beam_search", recording)
    mln = parse_mln("Smokes(person)\nCancer(person)\n")
    StructureLearner(query_predicates=["Cancer"]).fit(mln, [parse_db(DB, mln)])
    assert seen and seen[0] > 0  # the objects existing when it started
    assert gc.get_freeze_count() == 0


def test_a_process_that_froze_objects_keeps_them_frozen():
    gc.freeze()
    before = gc.get_freeze_count()
    with gc_frozen():
        assert gc.get_freeze_count() == before  # nothing added, nothing taken
    assert gc.get_freeze_count() == before


def test_a_disabled_collector_is_left_alone():
    gc.disable()
    with gc_frozen():
        assert gc.get_freeze_count() == 0
    assert not gc.isenabled()


def test_an_error_in_the_block_unfreezes():
    with pytest.raises(RuntimeError), gc_frozen():
        assert gc.get_freeze_count() > 0
        raise RuntimeError("inside")
    assert gc.get_freeze_count() == 0
