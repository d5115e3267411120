"""``skincal detect`` on a capture folder: a CSV and an overlay per frame; a missing input is a
user error."""

from typer.testing import CliRunner

from skincal.cli.app import app
from skincal.pipeline.synth_jobs import RenderSettings, SynthCaptureRequest, synth_capture


def test_detect_command_writes_csv_and_overlays(tmp_path):
    render = RenderSettings(views=2, resolution=(1280, 720), seed=5)
    synth_capture(SynthCaptureRequest(tmp_path / "cap", "demo", render=render))
    result = CliRunner().invoke(
        app, ["detect", str(tmp_path / "cap"), "--out", str(tmp_path / "det")]
    )
    assert result.exit_code == 0, result.stdout
    rows = (tmp_path / "det" / "000000.csv").read_text().splitlines()
    assert rows[0] == "u,v,score,kind" and len(rows) > 10
    assert (tmp_path / "det" / "000001.png").exists()
    result = CliRunner().invoke(
        app, ["detect", str(tmp_path / "nothing"), "--out", str(tmp_path / "d2")]
    )
    assert result.exit_code == 2
