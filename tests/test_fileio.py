"""Atomic writes, writes published together, and the cleanup after a killed writer."""

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from skincal.errors import SkincalError
from skincal.fileio import (
    atomic_write_text,
    published_together,
    recover,
    staged_folder,
    temporary_path,
)


def leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.rglob(".*"))


def test_an_exception_inside_the_block_publishes_nothing(tmp_path):
    atomic_write_text(tmp_path / "a.txt", "old a")
    atomic_write_text(tmp_path / "b.txt", "old b")
    with pytest.raises(RuntimeError), published_together(tmp_path):
        atomic_write_text(tmp_path / "a.txt", "new a")
        assert (tmp_path / "a.txt").read_text() == "old a"  # nothing renamed before the end
        atomic_write_text(tmp_path / "b.txt", "new b")
        raise RuntimeError("the job failed half-way")
    assert (tmp_path / "a.txt").read_text() == "old a"
    assert (tmp_path / "b.txt").read_text() == "old b"
    assert leftovers(tmp_path) == []


def test_a_failed_block_leaves_no_folder_it_created(tmp_path):
    (tmp_path / "kept").mkdir()
    with pytest.raises(RuntimeError), published_together(tmp_path / "out"):
        atomic_write_text(tmp_path / "out" / "deep" / "a.txt", "a")
        atomic_write_text(tmp_path / "kept" / "b.txt", "b")
        raise RuntimeError("failed")
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["kept"]


def test_the_block_publishes_every_file_at_its_end(tmp_path):
    with published_together(tmp_path):
        atomic_write_text(tmp_path / "a.txt", "first")
        atomic_write_text(tmp_path / "sub" / "b.txt", "b")
        atomic_write_text(tmp_path / "a.txt", "second")  # the last write wins
        with published_together(tmp_path):  # a nested block joins the outer one
            atomic_write_text(tmp_path / "c.txt", "c")
        assert not (tmp_path / "c.txt").exists()
    assert (tmp_path / "a.txt").read_text() == "second"
    assert (tmp_path / "sub" / "b.txt").read_text() == "b"
    assert (tmp_path / "c.txt").read_text() == "c"
    assert leftovers(tmp_path) == []


def test_an_input_is_never_overwritten(tmp_path):
    source = tmp_path / "in.txt"
    source.write_text("input")
    with pytest.raises(SkincalError, match="refusing to overwrite"):
        atomic_write_text(source, "output", protect=(source,))
    assert source.read_text() == "input"


def dead_pid() -> int:
    """The pid of a process that has exited (and been reaped)."""
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    return child.pid


def test_recover_finishes_a_journal_and_removes_orphans(tmp_path):
    pid = dead_pid()
    (tmp_path / "a.txt").write_text("old a")
    (tmp_path / "b.txt").write_text("old b")
    # a writer killed after its journal and one of its two renames
    (tmp_path / f".b.txt.{pid}-0000000b.tmp").write_text("new b")
    (tmp_path / "a.txt").write_text("new a")
    renames = [[str(tmp_path / f".b.txt.{pid}-0000000b.tmp"), str(tmp_path / "b.txt")]]
    renames.append([str(tmp_path / f".a.txt.{pid}-0000000a.tmp"), str(tmp_path / "a.txt")])
    journal = tmp_path / f".skincal-publish.{pid}-00000001.journal"
    journal.write_text(json.dumps({"renames": renames}))
    # another killed before its journal: its files are orphans
    (tmp_path / f".c.txt.{pid}-0000000c.tmp").write_text("half")
    # a live writer's file is left alone
    live = tmp_path / f".d.txt.{os.getpid()}-0000000d.tmp"
    live.write_text("in progress")
    recover(tmp_path)
    assert (tmp_path / "a.txt").read_text() == "new a"
    assert (tmp_path / "b.txt").read_text() == "new b"
    assert not (tmp_path / "c.txt").exists()
    assert leftovers(tmp_path) == [live.name]


def test_staged_folder_replaces_the_old_one_whole(tmp_path):
    out = tmp_path / "capture"
    with staged_folder(out) as folder:
        (folder / "one.txt").write_text("1")
    with pytest.raises(RuntimeError), staged_folder(out) as folder:
        (folder / "two.txt").write_text("2")
        raise RuntimeError("failed")
    assert sorted(p.name for p in out.iterdir()) == ["one.txt"]
    with staged_folder(out) as folder:
        (folder / "two.txt").write_text("2")
    assert sorted(p.name for p in out.iterdir()) == ["two.txt"]
    assert leftovers(tmp_path) == []


def test_recover_brings_back_a_folder_killed_mid_swap(tmp_path):
    pid = dead_pid()
    old = tmp_path / f".capture.{pid}-00000001.old"
    old.mkdir()
    (old / "one.txt").write_text("1")
    (tmp_path / f".capture.{pid}-00000001.tmp").mkdir()
    recover(tmp_path)
    assert (tmp_path / "capture" / "one.txt").read_text() == "1"
    assert leftovers(tmp_path) == []


WRITER = """
import sys
from pathlib import Path
from skincal.fileio import atomic_write_text, published_together
folder = Path(sys.argv[1])
run = int((folder / "a.txt").read_text().split()[0]) if (folder / "a.txt").exists() else 0
while True:
    run += 1
    payload = (str(run) + "\\n") * 300_000  # about 2 MB a file: the kill lands mid-write
    with published_together(folder):
        for name in ("a.txt", "b.txt", "report/c.txt"):
            atomic_write_text(folder / name, payload)
"""


def test_a_writer_killed_at_random_leaves_old_or_new_files_never_a_mix(tmp_path):
    rng = random.Random(7)
    runs_seen = set()
    for _ in range(12):
        writer = subprocess.Popen([sys.executable, "-c", WRITER, str(tmp_path)])
        time.sleep(rng.uniform(0.3, 1.0))
        writer.send_signal(signal.SIGKILL)
        writer.wait()
        recover(tmp_path)  # what the next run does first in the folders it writes to
        recover(tmp_path / "report")
        names = ("a.txt", "b.txt", "report/c.txt")
        if not (tmp_path / "a.txt").exists():
            assert not any((tmp_path / n).exists() for n in names)
            continue
        texts = [(tmp_path / n).read_text() for n in names]
        assert texts[0] == texts[1] == texts[2], "files of different runs side by side"
        assert texts[0].count("\n") == 300_000, "a file cut short"
        runs_seen.add(int(texts[0].split()[0]))
        assert leftovers(tmp_path) == []
    assert len(runs_seen) >= 3  # the kills landed at different points of many runs


def test_temporary_paths_name_their_writer(tmp_path):
    path = temporary_path(tmp_path / "x.rrd")
    assert path.parent == tmp_path
    assert path.name.startswith(".x.rrd.") and f".{os.getpid()}-" in path.name
