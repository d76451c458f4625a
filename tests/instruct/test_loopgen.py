"""The one loop specialised per set of hooks: generated source, numba's cache, the fallback."""

import os
import subprocess
import sys
import textwrap

import numba
import numpy as np

from domains.transporter import TransporterEnv
from mlnlite.instruct import SMDPQLearner
from mlnlite.instruct import _loopgen as lg
from mlnlite.instruct import _qkernels as qk
from mlnlite.instruct.control import (
    Q_LEARNER,
    CompiledControl,
    FollowInstructions,
    KernelController,
    ask_noop,
    observe_noop,
)


def _hooks(ctl: CompiledControl) -> qk.LoopHooks:
    k = TransporterEnv().kernels
    return qk.LoopHooks(k.reset, k.step, ctl.ask, ctl.decide, ctl.observe, ctl.start, ctl.end,
                        ctl.row, ctl.next_row, qk.no_instruct)  # fmt: skip


def test_generated_source_names_the_hooks_and_is_the_loops_body():
    text = lg.source(_hooks(FollowInstructions().compiled()))
    assert "from domains.transporter import step_kernel as step_k" in text
    assert "from mlnlite.instruct.control import _decide_follow as decide_k" in text
    assert "@numba.njit(cache=True)\ndef run(cs, ins, env, tab, proj, cfg" in text
    # The body is run_controlled's (copied by ast, not written twice).
    assert "update(q, n, mean, var, row, a, reward, g, nxt, term, cfg.alpha, cfg.beta)" in text


def test_fingerprint_follows_a_hooks_file(tmp_path, monkeypatch):
    mod = tmp_path / "lg_probe_mod.py"
    mod.write_text("import numba\n\n@numba.njit\ndef f(x):\n    return x\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    import lg_probe_mod  # noqa: F401

    before = lg._fingerprint({"lg_probe_mod"})
    mod.write_text("import numba\n\n@numba.njit\ndef f(x):\n    return x + 1\n")
    lg._FILES.pop(str(mod), None)
    assert lg._fingerprint({"lg_probe_mod"}) != before


def test_a_hook_without_an_import_name_runs_the_uncached_loop_with_the_same_results():
    @numba.njit
    def local_decide(cs, obs, key, row, q, n, mean, var, instr, ds_s, ds_o, ds_n, ep, k, eps, rng):
        a = qk.explore(q, eps, rng)
        return (a, 3) if a >= 0 else (qk.greedy(q, row, rng), Q_LEARNER)

    class Local(KernelController):
        def compiled(self):
            return CompiledControl(ask_noop, local_decide, observe_noop, (np.zeros(1),))

    assert lg.specialised(_hooks(Local().compiled())) is None
    a = SMDPQLearner(seed=4).fit(TransporterEnv(), 200, controller=Local())
    b = SMDPQLearner(seed=4).fit(TransporterEnv(), 200)  # FollowInstructions, cached loop
    assert lg.specialised(_hooks(FollowInstructions().compiled())) is not None
    for key in ("steps", "return", "src_q", "src_explore"):
        assert (a.history_[key] == b.history_[key]).all(), key


def test_a_second_process_loads_the_loop_from_numbas_cache(tmp_path):
    child = textwrap.dedent(
        """
        from domains.transporter import TransporterEnv
        from mlnlite.instruct import SMDPQLearner
        from mlnlite.instruct import _loopgen as lg
        SMDPQLearner(seed=0).fit(TransporterEnv(), 3)
        (loop,) = [f for f in lg._LOOPS.values() if f is not None]
        print(sum(loop.stats.cache_hits.values()), sum(loop.stats.cache_misses.values()))
        """
    )
    env = dict(os.environ, XDG_CACHE_HOME=str(tmp_path))
    env.pop("NUMBA_CACHE_DIR", None)
    runs = []
    for _ in range(2):
        res = subprocess.run([sys.executable, "-c", child], env=env, capture_output=True,
                             text=True, check=True, timeout=600)  # fmt: skip
        runs.append(tuple(int(v) for v in res.stdout.split()[-2:]))
    assert runs[0] == (0, 1), "the first process compiles the loop"
    assert runs[1] == (1, 0), "the second loads it"
    assert list((tmp_path / "mlnlite" / "loops").glob("mlnlite_loop_*.py"))


@numba.njit
def _every_third_frozen(cs, obs, ep):
    return ep % 3 == 2


class _EveryThirdEvaluated(KernelController):
    """FollowInstructions whose every third episode is an evaluation."""

    def compiled(self):
        follow = FollowInstructions().compiled()
        return CompiledControl(ask_noop, follow.decide, observe_noop, follow.state,
                               _every_third_frozen)  # fmt: skip


def test_evaluation_episodes_are_greedy_and_learn_nothing_in_both_loops():
    fits = [
        SMDPQLearner(seed=2).fit(
            TransporterEnv(), 45, controller=_EveryThirdEvaluated(), compiled=compiled
        )  # fmt: skip
        for compiled in (True, False)
    ]
    a, b = fits
    for key in ("steps", "return", "src_q", "src_explore"):
        np.testing.assert_array_equal(a.history_[key], b.history_[key], err_msg=key)
    np.testing.assert_array_equal(a.q_[: a.n_states_], b.q_[: b.n_states_])
    frozen = np.arange(45) % 3 == 2
    assert (a.history_["src_explore"][frozen] == 0).all()
    assert a.history_["src_explore"][~frozen].sum() > 0
    assert a.counts_.sum() == a.history_["steps"][~frozen].sum(), "no update when frozen"


def test_fingerprint_follows_callees_in_other_files_at_any_depth(tmp_path, monkeypatch):
    # hook -> mid (a numba function imported by name) -> leaf (a module imported as such):
    # numba's cache=True sees neither callee's file; the fingerprint must see both.
    (tmp_path / "lg_probe_leaf.py").write_text(
        "import numba\n\n@numba.njit\ndef leaf(x):\n    return x\n"
    )
    (tmp_path / "lg_probe_mid.py").write_text(
        "import numba\nimport lg_probe_leaf\n\n@numba.njit\ndef mid(x):\n"
        "    return lg_probe_leaf.leaf(x) + 1\n"
    )
    (tmp_path / "lg_probe_hook.py").write_text(
        "import numba\nfrom lg_probe_mid import mid\n\n@numba.njit\ndef hook(x):\n"
        "    return mid(x) * 2\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    import lg_probe_hook

    assert lg_probe_hook.hook(1) == 4
    before = lg._fingerprint({"lg_probe_hook"})
    leaf = tmp_path / "lg_probe_leaf.py"
    leaf.write_text("import numba\n\n@numba.njit\ndef leaf(x):\n    return x + 10\n")
    lg._FILES.pop(str(leaf), None)
    assert lg._fingerprint({"lg_probe_hook"}) != before  # the edited leaf, two files away
    mid = tmp_path / "lg_probe_mid.py"
    text = mid.read_text()
    mid.write_text(text + "\n")
    lg._FILES.pop(str(mid), None)
    after_mid = lg._fingerprint({"lg_probe_hook"})
    assert after_mid != before
    # An installed library's files are not followed (numba's own modules).
    assert not any("site-packages" in f for f in lg._FILES)


def test_a_callee_edit_two_files_away_rebuilds_the_cached_loop(tmp_path):
    # A temp copy of a controller hook whose callee lives in another file: after the
    # callee is edited, the generated loop's text (its fingerprint) changes, so the
    # module file is rewritten and a fresh process compiles it again instead of
    # loading the stale machine code from numba's cache.
    pkg = tmp_path / "src"
    pkg.mkdir()
    (pkg / "lg_copy_leaf.py").write_text(
        "import numba\n\n@numba.njit\ndef bonus(a):\n    return a\n"
    )
    (pkg / "lg_copy_hook.py").write_text(
        textwrap.dedent(
            """
            import numba
            import lg_copy_leaf
            from mlnlite.instruct import _qkernels as qk
            from mlnlite.instruct.control import Q_LEARNER

            @numba.njit
            def decide(cs, obs, key, row, q, n, mean, var, instr, ds_s, ds_o, ds_n, ep, k, eps,
                       rng):
                a = qk.explore(q, eps, rng)
                if a >= 0:
                    return lg_copy_leaf.bonus(a), 3
                return lg_copy_leaf.bonus(qk.greedy(q, row, rng)), Q_LEARNER
            """
        )
    )
    child = textwrap.dedent(
        """
        import numpy as np
        from domains.transporter import TransporterEnv
        from mlnlite.instruct import SMDPQLearner
        from mlnlite.instruct import _loopgen as lg
        from mlnlite.instruct.control import CompiledControl, KernelController, ask_noop
        from mlnlite.instruct.control import observe_noop
        from lg_copy_hook import decide

        class Copy(KernelController):
            def compiled(self):
                return CompiledControl(ask_noop, decide, observe_noop, (np.zeros(1),))

        run = SMDPQLearner(seed=0).fit(TransporterEnv(), 3, controller=Copy())
        (loop,) = [f for f in lg._LOOPS.values() if f is not None]
        print(sum(loop.stats.cache_hits.values()), sum(loop.stats.cache_misses.values()))
        """
    )
    env = dict(
        os.environ,
        NUMBA_CACHE_DIR=str(tmp_path / "cache"),
        PYTHONPATH=os.pathsep.join([str(pkg), *sys.path]),
    )

    def run() -> tuple[int, int]:
        out = subprocess.run([sys.executable, "-c", child], env=env, check=True,
                             capture_output=True, text=True, timeout=900)  # fmt: skip
        hits, misses = out.stdout.split()[-2:]
        return int(hits), int(misses)

    assert run() == (0, 1), "the first process compiles the loop"
    assert run() == (1, 0), "the second loads it from numba's cache"
    (pkg / "lg_copy_leaf.py").write_text(
        "import numba\n\n@numba.njit\ndef bonus(a):\n    return a * 1\n"
    )
    assert run() == (0, 1), "the edited callee rebuilds the loop"
