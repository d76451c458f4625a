"""Issue 25 items 7, 11, 15, 16: output files are written whole, never over an input.

Every writer (``infer -r``, ``learnwts -o``, ``learnstruct -o``, ``ground
--wcnf/--cnf``) goes through :func:`mlnlite.io.atomic.atomic_output`: a
failed or interrupted write keeps the earlier file and leaves no temporary file;
``/dev/full`` gives one located error and exit status 1; an output path naming
an input is refused before any work; Ctrl-C results say ``partial`` inside.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from mlnlite.cli import main
from mlnlite.errors import MLNFileError
from mlnlite.io.atomic import atomic_output, write_text_atomic
from mlnlite.io.result_writer import read_result, write_result

MODEL = "person = {Anna, Bob}\nSmokes(person)\nCancer(person)\n1.5 Smokes(x) => Cancer(x)\n"
DB = "Smokes(Anna)\nCancer(Anna)\n"
HAVE_DEV_FULL = os.path.exists("/dev/full")


@pytest.fixture
def files(tmp_path):
    m, e = tmp_path / "m.mln", tmp_path / "e.db"
    m.write_text(MODEL)
    e.write_text(DB)
    return m, e


def _commands(m: Path, e: Path, out: str) -> dict[str, list[str]]:
    return {
        "infer": ["infer", "-i", str(m), "-e", str(e), "-q", "Cancer", "-r", out, "-maxSteps",
                  "50"],
        "infer-map": ["infer", "-i", str(m), "-e", str(e), "-q", "Cancer", "-r", out, "-a"],
        "learnwts": ["learnwts", "-g", "-i", str(m), "-t", str(e), "-o", out, "--quiet"],
        "learnstruct": ["learnstruct", "-i", str(m), "-t", str(e), "-o", out, "--quiet",
                        "--max-rounds", "1"],
        "ground-wcnf": ["ground", "-i", str(m), "-e", str(e), "--wcnf", out],
        "ground-cnf": ["ground", "-i", str(m), "-e", str(e), "--cnf", out],
    }  # fmt: skip


COMMANDS = ["infer", "infer-map", "learnwts", "learnstruct", "ground-wcnf", "ground-cnf"]


# ------------------------------------------------------------------ item 7
@pytest.mark.skipif(not HAVE_DEV_FULL, reason="no /dev/full on this system")
@pytest.mark.parametrize("command", COMMANDS)
def test_a_full_disk_is_one_located_error(files, capsys, command):
    m, e = files
    assert main(_commands(m, e, "/dev/full")[command]) == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err and "Errno" not in err
    errors = [line for line in err.splitlines() if line.startswith("error:")]
    assert len(errors) == 1
    assert "/dev/full: cannot write: No space left on device" in errors[0]
    assert os.path.exists("/dev/full") and not os.path.isfile("/dev/full")  # not renamed over


# ------------------------------------------------------------------ item 11
@pytest.mark.parametrize("command", COMMANDS)
@pytest.mark.parametrize("which", ["model", "evidence", "model-by-other-spelling", "hard-link"])
def test_an_output_naming_an_input_is_refused_before_work(files, tmp_path, capsys, command,
                                                          which):  # fmt: skip
    m, e = files
    if which == "model":
        target = str(m)
    elif which == "evidence":
        target = str(e)
    elif which == "model-by-other-spelling":
        sub = tmp_path / "sub"
        sub.mkdir()
        target = str(sub / ".." / "m.mln")
    else:
        target = str(tmp_path / "link.mln")
        os.link(m, target)
    before = (m.read_text(), e.read_text())
    assert main(_commands(m, e, target)[command]) == 1
    err = capsys.readouterr().err
    assert "is the input file given to" in err and "Traceback" not in err
    assert "wrote" not in err and "grounded" not in err  # refused before any work
    assert (m.read_text(), e.read_text()) == before


def test_infer_refuses_a_result_over_its_query_file(files, tmp_path, capsys):
    m, e = files
    q = tmp_path / "q.txt"
    q.write_text("Cancer\n")
    assert main(["infer", "-i", str(m), "-e", str(e), "-f", str(q), "-r", str(q)]) == 1
    assert "given to -f" in capsys.readouterr().err
    assert q.read_text() == "Cancer\n"


def test_ground_refuses_one_file_for_wcnf_and_cnf(files, tmp_path, capsys):
    m, e = files
    out = str(tmp_path / "net.out")
    assert main(["ground", "-i", str(m), "-e", str(e), "--wcnf", out, "--cnf", out]) == 1
    assert "given to --wcnf" in capsys.readouterr().err


# ------------------------------------------------------------------ item 15
class _HalfThenInterrupt:
    """A temporary-file stream that writes half of the first chunk, then gets Ctrl-C."""

    def __init__(self, real):
        self.real = real

    def write(self, text):
        self.real.write(text[: max(1, len(text) // 2)])
        self.real.flush()  # the half is on disk, as after a kill mid-write
        raise KeyboardInterrupt

    def __getattr__(self, name):
        return getattr(self.real, name)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return self.real.__exit__(*exc)


@pytest.mark.parametrize("command", COMMANDS)
def test_every_writer_replaces_the_file_whole(files, tmp_path, capsys, command, monkeypatch):
    """A write interrupted half-way keeps the earlier result and leaves no temporary file."""
    import mlnlite.io.atomic as atomic

    m, e = files
    out = tmp_path / "out.txt"
    assert main(_commands(m, e, str(out))[command]) == 0
    good = out.read_text()
    assert good
    real_open = atomic._open_temporary
    opened = []

    def half_then_interrupt(tmp):
        opened.append(tmp)
        return _HalfThenInterrupt(real_open(tmp))

    monkeypatch.setattr(atomic, "_open_temporary", half_then_interrupt)
    assert main(_commands(m, e, str(out))[command]) == 130  # Ctrl-C inside the writer
    assert opened and Path(opened[0]).parent == out.parent  # the temporary file was beside it
    assert out.read_text() == good
    assert sorted(p.name for p in tmp_path.iterdir()) == ["e.db", "m.mln", "out.txt"]


def test_a_full_disk_keeps_the_earlier_result(files, tmp_path, capsys, monkeypatch):
    import errno

    import mlnlite.io.atomic as atomic

    m, e = files
    out = tmp_path / "out.result"
    out.write_text("Cancer(Anna) 0.5000\n")

    class Full:
        def __init__(self, real):
            self.real = real

        def write(self, text):
            raise OSError(errno.ENOSPC, "No space left on device")

        def __getattr__(self, name):
            return getattr(self.real, name)

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            return self.real.__exit__(*exc)

    real_open = atomic._open_temporary
    monkeypatch.setattr(atomic, "_open_temporary", lambda tmp: Full(real_open(tmp)))
    assert main(_commands(m, e, str(out))["infer"]) == 1
    err = capsys.readouterr().err
    assert "cannot write: No space left on device" in err and "is kept" in err
    assert out.read_text() == "Cancer(Anna) 0.5000\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["e.db", "m.mln", "out.result"]


def test_atomic_output_keeps_the_old_file_when_the_block_raises(tmp_path):
    out = tmp_path / "r.result"
    out.write_text("old\n")
    with pytest.raises(RuntimeError), atomic_output(out) as fh:
        fh.write("new, half")
        raise RuntimeError("mid-write")
    assert out.read_text() == "old\n"
    assert [p.name for p in tmp_path.iterdir()] == ["r.result"]


def test_atomic_output_keeps_permissions_and_follows_links(tmp_path):
    real = tmp_path / "real.mln"
    real.write_text("old\n")
    os.chmod(real, 0o640)
    link = tmp_path / "link.mln"
    link.symlink_to(real)
    write_text_atomic(link, "new\n")
    assert link.is_symlink() and real.read_text() == "new\n"
    assert (real.stat().st_mode & 0o777) == 0o640
    fresh = tmp_path / "fresh.txt"
    write_text_atomic(fresh, "x")
    umask = os.umask(0)
    os.umask(umask)
    assert (fresh.stat().st_mode & 0o777) == 0o666 & ~umask


def test_atomic_output_to_a_missing_folder_is_a_file_error(tmp_path):
    with pytest.raises(MLNFileError, match="-r .*: cannot write"):
        write_text_atomic(tmp_path / "no" / "r.result", "x", "-r")


# ------------------------------------------------------------------ item 16
def test_a_partial_result_says_so_inside_and_reads_back(tmp_path):
    out = tmp_path / "r.result"
    rows = [("Cancer(Anna)", 0.25), ("Cancer(Bob)", 1.0)]
    assert write_result(out, rows, "marginal", header="partial: interrupted (Ctrl-C)") == 2
    assert out.read_text().splitlines()[0] == "// partial: interrupted (Ctrl-C)"
    got, comments = read_result(out)
    assert got == rows and comments == ["partial: interrupted (Ctrl-C)"]
    write_result(out, rows, "true")
    assert out.read_text() == "Cancer(Bob)\n"  # a complete result has no comment (Alchemy's)
    assert read_result(out) == ([("Cancer(Bob)", 1.0)], [])


def test_learnstruct_ctrl_c_exits_130_and_marks_the_file_partial(files, tmp_path, capsys,
                                                                 monkeypatch):  # fmt: skip
    from mlnlite.learning.structure.learner import StructureLearner

    def interrupt(self, info):
        raise KeyboardInterrupt

    monkeypatch.setattr(StructureLearner, "_record", interrupt)
    m, e = files
    out = tmp_path / "out.mln"
    assert main(["learnstruct", "-i", str(m), "-t", str(e), "-o", str(out)]) == 130
    text = out.read_text()
    assert text.splitlines()[0].startswith("// partial: interrupted (Ctrl-C)")
    assert "interrupted" in capsys.readouterr().err
    # The partial model reads back and infers.
    res = tmp_path / "r.result"
    assert main(["infer", "-i", str(out), "-e", str(e), "-q", "Cancer", "-r", str(res),
                 "--exact"]) == 0  # fmt: skip


def test_learnwts_ctrl_c_marks_the_file_partial(files, tmp_path, capsys, monkeypatch):
    import mlnlite.learning.learner as learner

    real = learner.minimize

    def interrupt_after_one_iteration(*args, callback=None, **kwargs):
        # Ctrl-C after an accepted iterate: there are learned weights to keep (with none,
        # learnwts writes nothing: tests/cli/test_learnwts.py).
        def stop(intermediate_result):  # the name scipy passes the iterate by
            callback(intermediate_result)
            raise KeyboardInterrupt

        return real(*args, callback=stop, **kwargs)

    monkeypatch.setattr(learner, "minimize", interrupt_after_one_iteration)
    m, e = files
    out = tmp_path / "out.mln"
    assert main(["learnwts", "-g", "-i", str(m), "-t", str(e), "-o", str(out), "--quiet"]) == 130
    assert out.read_text().splitlines()[0].startswith("// partial: interrupted (Ctrl-C)")
    assert main(["check", "-i", str(out)]) == 0


@pytest.mark.parametrize("command", ["infer", "learnwts", "learnstruct", "ground-wcnf"])
def test_an_output_naming_an_included_file_is_refused(tmp_path, capsys, command):
    (tmp_path / "decls.mln").write_text("person = {Anna, Bob}\nSmokes(person)\nCancer(person)\n")
    m, e = tmp_path / "m.mln", tmp_path / "e.db"
    m.write_text('#include "decls.mln"\n1.5 Smokes(x) => Cancer(x)\n')
    e.write_text(DB)
    target = str(tmp_path / "decls.mln")
    before = (tmp_path / "decls.mln").read_text()
    assert main(_commands(m, e, target)[command]) == 1
    assert "is a file the model includes" in capsys.readouterr().err
    assert (tmp_path / "decls.mln").read_text() == before
