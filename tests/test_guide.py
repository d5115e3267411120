"""Every command of docs/guide.md, run in order on the twin (the camera replaced by a rendered
capture and by a recording written through the RealSense SDK)."""

import csv
import json
import re
import shlex
from pathlib import Path

import cv2
from typer.testing import CliRunner

from skincal.cli.app import app

GUIDE = Path(__file__).resolve().parents[1] / "docs" / "guide.md"
runner = CliRunner()


def guide_commands() -> list[str]:
    commands, inside = [], False
    for line in GUIDE.read_text().splitlines():
        if line.startswith("```"):
            inside = line.strip() == "```console" and not inside
            continue
        if inside and line.strip():
            commands.append(line.strip())
    return commands


def prepare(command: str, work: Path) -> None:
    """Files a user would bring: a recording, photos with clicks, motion-capture taxels."""
    if "work/recording.db3" in command and not (work / "recording.db3").exists():
        from skincal.capture.realsense import write_recording
        from skincal.synth.parts import load_part
        from skincal.synth.twin import RenderSettings, render_capture

        capture, _, _ = render_capture(
            load_part("demo"), RenderSettings(2, (640, 480), seed=4, style="lab")
        )
        write_recording(capture, work / "recording.db3")
    if "work/photos/" in command and not (work / "photos").exists():
        (work / "photos").mkdir()
        first = sorted((work / "capture" / "color").iterdir())[0]  # .png or .jpg
        image = cv2.imread(str(first))
        cv2.imwrite(str(work / "photos" / "photo_000.png"), image)
        truth = json.loads((work / "capture" / "truth.json").read_text())
        seen = truth["frames"][0]["visible"][:20]
        with (work / "clicks.csv").open("w", newline="") as handle:
            writer = csv.writer(handle)
            writer.writerow(["image", "u", "v", "label"])
            for v in seen:
                writer.writerow(["photo_000.png", v["u"], v["v"], "1"])
                writer.writerow(["photo_000.png", v["u"] + 3.5, v["v"] + 3.5, "0"])
    if "work/mocap.csv" in command and not (work / "mocap.csv").exists():
        truth = json.loads((work / "capture" / "truth.json").read_text())
        with (work / "mocap.csv").open("w", newline="") as handle:
            writer = csv.writer(handle)
            writer.writerow(["taxel_id", "x", "y", "z"])
            for t in truth["taxels"][::3]:
                writer.writerow([t["id"], *t["p_link"]])


def expected(command: str) -> tuple[int, str]:
    """Exit code and a fragment of the output the command must give here (no camera, no
    display)."""
    if "--realsense" in command:
        return 2, "no RealSense camera found"
    if command.startswith("skincal label") and "--clicks" not in command:
        return 2, "display"
    return 0, ""


def test_every_guide_command_runs(icub_data, tmp_path, monkeypatch):
    commands = guide_commands()
    assert len(commands) >= 20
    monkeypatch.chdir(tmp_path)
    work = tmp_path / "work"
    work.mkdir()
    ran = 0
    for command in commands:
        if command == "make demo":
            continue  # the demo is `skincal demo`, tested with the CLI; make is CI's job
        assert command.startswith("skincal "), command
        prepare(command, work)
        args = shlex.split(command.replace("$ICUB", str(icub_data)))[1:]
        result = runner.invoke(app, args, catch_exceptions=False)
        code, fragment = expected(command)
        assert result.exit_code == code, f"{command}\n{result.output}"
        assert fragment in result.output, f"{command}\n{result.output}"
        ran += 1
    assert ran == len(commands) - 1
    # what the guide says the run shows
    # the report and the sidecar carry the calibration's own taxels
    from skincal.pipeline.compare_jobs import read_taxels

    ids = {int(t) for t in read_taxels(work / "right_leg_lower.txt").ids}
    page = (work / "report" / "report.html").read_text()
    assert {int(t) for t in re.findall(r"taxel (\d+) \(module", page)} == ids
    sidecar = (work / "right_leg_lower.taxels.csv").read_text().splitlines()
    assert {int(line.split(",")[0]) for line in sidecar[1:]} >= ids
    assert (work / "my_weights.pt").exists()
    # and the calibrations it makes are right (twin truth over the taxels seen)
    for result, capture in (
        ("right_leg_lower.txt", "capture"),  # prior + mesh
        ("left_leg_upper.txt", "upper"),  # layout only, link mesh anchor
        ("right_leg_upper.txt", "marked"),  # markers anchor
    ):
        truth = work / capture / "truth.json"
        compared = runner.invoke(
            app, ["compare", str(work / result), str(truth), "--ids-from", str(truth), "--json"]
        )
        summary = json.loads(compared.stdout)
        assert summary["absolute"]["mean_mm"] < 1.0, (result, summary)
        assert summary["wrong_id_fraction"] <= 0.01 and summary["coverage"] >= 0.95, result
