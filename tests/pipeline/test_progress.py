"""Progress: bars only for a person at a terminal; jobs report their stages."""

from skincal.pipeline import progress as progress_module
from skincal.pipeline.synth_jobs import RenderSettings, SynthCaptureRequest, synth_capture


def test_quiet_in_ci_and_when_piped(monkeypatch):
    monkeypatch.setenv("CI", "1")
    with progress_module.bars() as progress:
        assert progress is None
    progress_module.report(None, "nothing", 0, 1)  # no bar, no error


def test_jobs_report_their_stages(tmp_path):
    seen = []
    render = RenderSettings(views=2, resolution=(640, 480))
    synth_capture(
        SynthCaptureRequest(tmp_path / "c", "demo", render=render), lambda *a: seen.append(a)
    )
    assert [a[0] for a in seen] == ["render views", "render views"]
    assert seen[-1][1:] == (1, 2)
