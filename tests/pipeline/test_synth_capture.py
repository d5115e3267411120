"""``synth capture``'s job: a capture folder the readers read, with truth.json and masks."""

import json

import cv2
import numpy as np

from skincal.capture.folder import read_capture
from skincal.pipeline.synth_jobs import RenderSettings, SynthCaptureRequest, synth_capture


def test_capture_folder_and_truth_json(tmp_path):
    out = tmp_path / "capture"
    render = RenderSettings(views=2, resolution=(320, 240), seed=4)
    truth = synth_capture(SynthCaptureRequest(out, "demo", render=render, masks=True))
    capture = read_capture(out)
    assert len(capture.frames) == 2 and capture.frames[0].color.shape == (240, 320, 3)
    on_disk = json.loads((out / "truth.json").read_text())
    assert on_disk["link"] == truth["link"] == "demo_link"
    assert set(on_disk["taxels"][0]) >= {"id", "module", "p_link", "n_link"}
    assert set(on_disk["frames"][0]) >= {"T_link_cam", "visible"}
    # the mask names each pixel's taxel (id + 1): the taxels it shows are the truth's, and
    # the pixel of a taxel seen at 60 degrees or less (the benchmarks' "seen") carries its id
    mask = cv2.imread(str(out / "masks" / "000000_taxels.png"), cv2.IMREAD_UNCHANGED)
    assert mask.shape == (240, 320) and mask.dtype == np.uint16
    shown = set(np.unique(mask[mask > 0]).astype(int) - 1)
    assert shown <= {t["id"] for t in truth["taxels"]}
    visible = [v for v in truth["frames"][0]["visible"] if v["incidence_deg"] <= 60]
    own = [mask[int(round(v["v"])), int(round(v["u"]))] == v["id"] + 1 for v in visible]
    assert len(visible) > 40 and np.mean(own) >= 0.9
    assert not (out / "poses.json").exists()
