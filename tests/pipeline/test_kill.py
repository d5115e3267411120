"""``skincal calibrate`` SIGKILLed at random moments: its outputs are the old ones or the new
ones, complete and consistent, never a mix; the next run leaves no temporary files."""

import random
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

from typer.testing import CliRunner

from shared_inputs import calibrate_demo_args, lab_demo_capture
from skincal.cli.app import app
from skincal.fileio import recover

OUTPUTS = ("demo.txt", "demo.taxels.csv", "demo.views.json", "report/modules.csv")
KILLS = 6


def calibrate_args(capture: Path, out: Path) -> list[str]:
    return calibrate_demo_args(capture, out / "demo.txt", out / "report", "--no-adapt")


def outputs_of(folder: Path) -> dict[str, bytes]:
    return {name: (folder / name).read_bytes() for name in OUTPUTS}


def test_calibrate_killed_at_random_leaves_old_or_new_outputs(tmp_path):
    runner = CliRunner()
    captures = {}
    references = {}
    for name, seed in (("old", 33), ("new", 34)):
        captures[name] = tmp_path / f"capture_{name}"
        lab_demo_capture(captures[name], seed, views=2)
        done = runner.invoke(app, calibrate_args(captures[name], tmp_path / f"ref_{name}"))
        assert done.exit_code == 0, done.output
        references[name] = outputs_of(tmp_path / f"ref_{name}")
    assert references["old"]["demo.txt"] != references["new"]["demo.txt"]
    out = tmp_path / "out"
    shutil.copytree(tmp_path / "ref_old", out)
    command = [sys.executable, "-c", "from skincal.cli.app import main; main()"]
    rng = random.Random(5)
    state, states = "old", []
    for kill in range(KILLS):
        other = "new" if state == "old" else "old"
        job = subprocess.Popen(
            command + calibrate_args(captures[other], out),
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        if kill % 2:
            time.sleep(rng.uniform(0.5, 6.0))  # anywhere: imports, work or writes
        else:  # in the writes: once the first temporary file is there, within 0.4 s
            while job.poll() is None and not any(out.rglob(".*.tmp")):
                time.sleep(0.002)
            time.sleep(rng.uniform(0.0, 0.4))
        job.send_signal(signal.SIGKILL)
        job.wait()
        for folder in (out, out / "report", out / "report" / "views"):
            recover(folder)  # what the next run does in the folders it writes to
        found = outputs_of(out)
        matches = [name for name, files in references.items() if files == found]
        assert matches, "outputs of different runs side by side, or a file cut short"
        state = matches[0]
        states.append(state)
    done = runner.invoke(app, calibrate_args(captures["new"], out))
    assert done.exit_code == 0, done.output
    assert outputs_of(out) == references["new"]
    assert sorted(p.name for p in out.rglob(".*")) == []  # no litter after the next run
    print("states after each kill:", states)
