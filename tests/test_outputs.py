"""modular_pkm.io.outputs: inputs checked before opening, outputs written all together or not at all."""
import errno
import os
import threading

import pytest

from modular_pkm.io.inputs import check_input, read_bytes, read_text, same_file
from modular_pkm.io.outputs import OutputSet, joined, write_atomic
from modular_pkm.support.errors import OutputError, UserError


def listing(folder):
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


def test_commit_writes_all_and_leaves_no_temp(tmp_path):
    with OutputSet() as out:
        out.write_text(tmp_path / "a.txt", "A")
        out.write_bytes(tmp_path / "b.bin", b"\x00B")
        assert listing(tmp_path) and not (tmp_path / "a.txt").exists()      # only temps so far
        assert all(n.startswith(".") and n.endswith(".tmp") for n in listing(tmp_path))
    assert listing(tmp_path) == ["a.txt", "b.bin"]
    assert (tmp_path / "b.bin").read_bytes() == b"\x00B"


def test_exception_removes_everything_new(tmp_path):
    (tmp_path / "old.txt").write_text("old")
    with pytest.raises(RuntimeError):
        with OutputSet() as out:
            out.write_text(tmp_path / "old.txt", "new")
            out.declare(tmp_path / "sub" / "deep" / "x.txt", make_folders=True)
            out.write_text(tmp_path / "sub" / "deep" / "x.txt", "x")
            assert (tmp_path / "sub" / "deep").is_dir()
            raise RuntimeError("the work failed")
    assert listing(tmp_path) == ["old.txt"] and (tmp_path / "old.txt").read_text() == "old"


def test_mode_of_replaced_file_is_kept(tmp_path):
    p = tmp_path / "x.sh"
    p.write_text("old")
    os.chmod(p, 0o751)
    write_atomic(p, "new")
    assert p.read_text() == "new" and p.stat().st_mode & 0o777 == 0o751


def test_write_atomic_text_bytes_and_a_failed_write(tmp_path, monkeypatch):
    """Text is written as UTF-8, bytes as they are; a failure before the rename leaves the
    old file and no temp file behind, with a one-line FILE: problem message."""
    from modular_pkm.io import outputs

    path = tmp_path / "f.txt"
    write_atomic(path, "hello \u00b5\n")
    assert path.read_bytes() == "hello \u00b5\n".encode()
    write_atomic(path, b"bytes too")
    assert path.read_bytes() == b"bytes too"

    def boom(fd):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(outputs.os, "fsync", boom)
    with pytest.raises(OutputError, match="f.txt: cannot write: No space left on device"):
        write_atomic(path, "new content")
    assert path.read_bytes() == b"bytes too"
    assert listing(tmp_path) == ["f.txt"]


@pytest.mark.parametrize("how", ["same path", "dot path", "symlink", "hard link"])
def test_output_that_is_an_input_is_refused(tmp_path, how):
    src = tmp_path / "in.csv"
    src.write_text("data")
    dst = {"same path": src, "dot path": tmp_path / "." / "in.csv", "symlink": tmp_path / "link.csv",
           "hard link": tmp_path / "hard.csv"}[how]
    if how == "symlink":
        os.symlink(src, dst)
    if how == "hard link":
        os.link(src, dst)
    with pytest.raises(OutputError, match="would overwrite"):
        OutputSet(inputs=[src]).declare(dst)
    out = OutputSet()
    out.declare(dst)
    with pytest.raises(OutputError, match="would overwrite"):     # inputs declared later count too
        out.add_inputs(src)
    assert src.read_text() == "data"


def test_two_outputs_on_one_file_are_refused(tmp_path):
    (tmp_path / "x").mkdir()
    out = OutputSet()
    out.declare(tmp_path / "a.json")
    with pytest.raises(OutputError, match="is also the output"):
        out.declare(tmp_path / "x" / ".." / "a.json", distinct=True)
    with pytest.raises(OutputError, match="is also the output"):
        out.declare(tmp_path / "a.json", distinct=True)
    out.declare(tmp_path / "a.json")     # the same output confirmed again (an API layer) is fine
    out.write_text(tmp_path / "x" / ".." / "a.json", "1")      # ... however it is spelt
    out.write_text(tmp_path / "a.json", "2")
    out.commit()
    assert (tmp_path / "a.json").read_text() == "2" and sorted(os.listdir(tmp_path)) == ["a.json", "x"]


def test_bad_output_places(tmp_path):
    os.mkfifo(tmp_path / "fifo")
    (tmp_path / "d").mkdir()
    (tmp_path / "file").write_text("")
    os.symlink("loop2", tmp_path / "loop1")
    os.symlink("loop1", tmp_path / "loop2")
    cases = {tmp_path / "d": "is a folder", tmp_path / "fifo": "not a regular file",
             "/dev/null": "not a regular file", "/dev/null/x.csv": "Not a directory",
             tmp_path / "file" / "x": "Not a directory", tmp_path / "nope" / "x": "does not exist",
             tmp_path / "loop1": "symlink loop", tmp_path / ".": "is a folder"}
    for path, problem in cases.items():
        with pytest.raises(OutputError, match=problem):
            OutputSet().declare(path)
    assert sorted(os.listdir(tmp_path)) == ["d", "fifo", "file", "loop1", "loop2"]


def test_read_only_folder(tmp_path, monkeypatch):
    real = os.access
    monkeypatch.setattr(os, "access", lambda p, m, **k: False if str(p) == str(tmp_path) else real(p, m, **k))
    with pytest.raises(OutputError, match="read-only"):
        OutputSet().declare(tmp_path / "x.csv")


def test_disk_full_on_second_file_leaves_nothing(tmp_path, monkeypatch):
    real, calls = os.fsync, []

    def fsync(fd):
        calls.append(fd)
        if len(calls) == 2:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(fd)

    monkeypatch.setattr(os, "fsync", fsync)
    with pytest.raises(OutputError, match="b.txt: cannot write: No space left on device"):
        with OutputSet() as out:
            out.write_text(tmp_path / "a.txt", "A")
            out.write_text(tmp_path / "b.txt", "B")
    assert listing(tmp_path) == []


def test_failed_rename_puts_earlier_files_back(tmp_path, monkeypatch):
    (tmp_path / "a.txt").write_text("old a")
    real, n = os.replace, []

    def replace(src, dst):
        n.append(dst)
        if str(dst).endswith("b.txt"):
            raise OSError(errno.EACCES, os.strerror(errno.EACCES))
        return real(src, dst)

    monkeypatch.setattr(os, "replace", replace)
    with pytest.raises(OutputError, match="b.txt: cannot write: Permission denied"):
        with OutputSet() as out:
            out.write_text(tmp_path / "a.txt", "new a")
            out.write_text(tmp_path / "b.txt", "new b")
            out.write_text(tmp_path / "c.txt", "new c")
    assert listing(tmp_path) == ["a.txt"] and (tmp_path / "a.txt").read_text() == "old a"


def test_planted_symlink_is_replaced_not_followed(tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    (tmp_path / "out").mkdir()
    os.symlink(victim, tmp_path / "out" / "report.json")
    write_atomic(tmp_path / "out" / "report.json", "{}")
    assert victim.read_text() == "precious"
    assert not (tmp_path / "out" / "report.json").is_symlink()
    assert (tmp_path / "out" / "report.json").read_text() == "{}"


def test_concurrent_sets_never_mix(tmp_path):
    """Two writers of the same pair of files: afterwards both files come from one writer."""
    def writer(tag):
        for _ in range(40):
            with OutputSet() as out:
                out.write_text(tmp_path / "robot.urdf", tag)
                out.write_text(tmp_path / "robot.yaml", tag)

    threads = [threading.Thread(target=writer, args=(t,)) for t in "AB"]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert (tmp_path / "robot.urdf").read_text() == (tmp_path / "robot.yaml").read_text()
    assert listing(tmp_path) == ["robot.urdf", "robot.yaml"]


def test_joined_commits_only_at_the_outer_level(tmp_path):
    with OutputSet() as outer:
        with joined(outer) as o:
            o.write_text(tmp_path / "a", "a")
        assert not (tmp_path / "a").exists()
    assert (tmp_path / "a").read_text() == "a"
    with joined(None) as o:
        o.write_text(tmp_path / "b", "b")
    assert (tmp_path / "b").read_text() == "b"


def test_inputs_are_checked_before_opening(tmp_path):
    os.mkfifo(tmp_path / "fifo")
    os.symlink("l2", tmp_path / "l1")
    os.symlink("l1", tmp_path / "l2")
    (tmp_path / "bin").write_bytes(b"\x89PNG\x00\x01")
    (tmp_path / "latin").write_bytes("h\xe9".encode("latin-1"))
    for path, problem in {tmp_path / "fifo": "not a regular file", tmp_path / "l1": "symlink loop",
                          tmp_path: "is a folder", tmp_path / "none": "file not found"}.items():
        with pytest.raises(UserError, match=problem):
            check_input(path)
        with pytest.raises(UserError, match=problem):
            read_bytes(path)                     # would block forever on the FIFO if opened plainly
    with pytest.raises(UserError, match="binary file"):
        read_text(tmp_path / "bin")
    with pytest.raises(UserError, match="not UTF-8"):
        read_text(tmp_path / "latin")
    with pytest.raises(UserError, match="larger than 3 bytes"):
        read_bytes(tmp_path / "bin", limit=3)
    assert check_input(tmp_path / "none", missing_ok=True) == tmp_path / "none"


def test_same_file():
    assert same_file("/tmp", "/tmp/.") and not same_file("/tmp/a-file-that-is-not", "/tmp/another")


def test_declare_can_refuse_links_and_files_we_did_not_write(tmp_path):
    """generate's rules: a symlink is refused (not replaced), and an existing file only replaced
    if it carries our mark in its first 600 characters; declaring again with these rules checks."""
    mark = "generated by modular-pkm"
    (tmp_path / "ours.txt").write_text(f"# {mark}\nold")
    (tmp_path / "theirs.txt").write_text("hand-made")
    (tmp_path / "late.txt").write_text("x" * 600 + mark)
    os.symlink(tmp_path / "ours.txt", tmp_path / "link.txt")
    with OutputSet() as out:
        for name, rules, problem in [("theirs.txt", {"only_ours": True}, "exists and was not written by modular-pkm"),
                                     ("late.txt", {"only_ours": True}, "exists and was not written by modular-pkm"),
                                     ("link.txt", {"refuse_links": True}, "exists and is not a regular file")]:
            with pytest.raises(OutputError, match=f"{name}: {problem}"):
                out.declare(tmp_path / name, **rules)
        out.declare(tmp_path / "theirs.txt")              # no rules: fine ...
        with pytest.raises(OutputError, match="theirs.txt: exists and was not written"):
            out.declare(tmp_path / "theirs.txt", only_ours=True)    # ... until they are asked for
        out.declare(tmp_path / "ours.txt", tmp_path / "new.txt", only_ours=True, refuse_links=True)
        out.write_text(tmp_path / "ours.txt", f"# {mark}\nnew")
        out.write_text(tmp_path / "new.txt", f"# {mark}\nfresh")
    assert (tmp_path / "ours.txt").read_text() == f"# {mark}\nnew" and (tmp_path / "new.txt").exists()
    assert listing(tmp_path) == ["late.txt", "link.txt", "new.txt", "ours.txt", "theirs.txt"]
