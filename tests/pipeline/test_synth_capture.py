"""``synth capture``'s job: a capture folder the readers read, with truth.json and masks."""

import json

from skincal.capture.folder import read_capture
from skincal.pipeline.synth_jobs import synth_capture


def test_capture_folder_and_truth_json(tmp_path):
    out = tmp_path / "capture"
    truth = synth_capture(out, "demo", views=2, resolution=(320, 240), seed=4, masks=True)
    capture = read_capture(out)
    assert len(capture.frames) == 2 and capture.frames[0].color.shape == (240, 320, 3)
    on_disk = json.loads((out / "truth.json").read_text())
    assert on_disk["link"] == truth["link"] == "demo_link"
    assert set(on_disk["taxels"][0]) >= {"id", "module", "p_link", "n_link"}
    assert set(on_disk["frames"][0]) >= {"T_link_cam", "visible"}
    assert (out / "masks" / "000000_taxels.png").exists()
    assert not (out / "poses.json").exists()
