"""RealSense paths without hardware: twin frames written as a recording through the SDK's
software device and recorder, read back through the code users run."""

import numpy as np
import pytest
from typer.testing import CliRunner

from skincal.capture.folder import read_capture
from skincal.capture.realsense import DepthFilters, read_recording, write_recording
from skincal.cli.app import app
from skincal.errors import CaptureError
from skincal.synth.parts import load_part
from skincal.synth.twin import RenderSettings, render_capture

pytest.importorskip("pyrealsense2")
runner = CliRunner()


@pytest.fixture(scope="module")
def twin():
    capture, _, _ = render_capture(
        load_part("demo"), RenderSettings(3, (640, 480), seed=3, style="lab")
    )
    return capture


@pytest.fixture(scope="module")
def recording(twin, tmp_path_factory):
    return write_recording(twin, tmp_path_factory.mktemp("rec") / "twin.db3")


# The SDK's pipeline playback now and then (about one read in ten in this suite, never when
# reproduced alone) loses one frameset of these 3-frame recordings; the tests check that what
# comes back is exact and in order, and that at most one frame is missing.


def same_frame(a, b) -> bool:
    return np.array_equal(a.color, b.color) and (
        np.abs(np.round(a.depth * 1000) / 1000 - b.depth).max() < 1e-6
    )


def test_recording_round_trip_is_exact(twin, recording):
    back = read_recording(recording)
    assert len(back.frames) >= 2
    assert back.intrinsics.width == 640 and np.isclose(back.intrinsics.fx, twin.intrinsics.fx)
    order = [next(k for k, t in enumerate(twin.frames) if same_frame(t, b)) for b in back.frames]
    assert order == sorted(set(order))


def test_depth_filters_run_on_playback(twin, recording):
    filtered = read_recording(recording, filters=DepthFilters(spatial=True, temporal=True))
    assert len(filtered.frames) >= 2  # the temporal filter may swallow the first frameset
    matched = []
    for frame in filtered.frames:
        errors = []
        for truth in twin.frames:
            both = (frame.depth > 0) & (truth.depth > 0) & (truth.depth < 0.6)
            errors.append(np.median(np.abs(frame.depth[both] - truth.depth[both])))
        # each filtered frame is still one of the frames (the others differ by centimetres);
        # the spatial filter shifts these software-device recordings by about 4 mm (they lack
        # a real camera's stereo metadata), so only that it runs cleanly is tested here
        assert min(errors) < 0.01
        matched.append(int(np.argmin(errors)))
    assert matched == sorted(set(matched))


def test_frame_selection_every_kth_and_sharpest(recording):
    assert 1 <= len(read_recording(recording, every=2).frames) <= 2
    # one frame per second: the sharpest of each second is each frame
    assert len(read_recording(recording, sharpest_per_second=True).frames) >= 2


def test_capture_command_converts_a_recording(twin, recording, tmp_path):
    out = tmp_path / "capture"
    result = runner.invoke(app, ["capture", "--bag", str(recording), "--out", str(out)])
    assert result.exit_code == 0, result.output
    capture = read_capture(out)
    assert len(capture.frames) >= 2
    assert any(np.array_equal(capture.frames[1].color, t.color) for t in twin.frames)


def test_detect_reads_a_recording_like_a_capture(recording, tmp_path):
    result = runner.invoke(app, ["detect", str(recording), "--out", str(tmp_path / "d")])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "d" / "000001.csv").exists()


def test_camera_unplugged_and_bad_files_say_what_to_do(tmp_path):
    result = runner.invoke(
        app, ["capture", "--realsense", "--no-preview", "--out", str(tmp_path / "c")]
    )
    assert result.exit_code == 2 and "no RealSense camera found" in result.output
    bad = tmp_path / "broken.bag"
    bad.write_bytes(b"not a recording")
    with pytest.raises(CaptureError, match="not a RealSense recording"):
        read_recording(bad)
    with pytest.raises(CaptureError, match="unknown depth filter"):
        DepthFilters.parse("median")
    result = runner.invoke(app, ["capture", "--out", str(tmp_path / "c")])
    assert result.exit_code == 2 and "--realsense or --bag" in result.output
