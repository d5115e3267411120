"""``skincal robot demo``: the twin's whole robot rendered, calibrated and checked, as
``skincal demo`` does for one part.

1. The twin renders a capture of every part it draws on the iCub CAD meshes (3 views each,
   1280x720, the ``default`` style), its modules remounted by about 1.5 mm as on a robot
   whose skin is not quite where its files say, into ``DIR/captures/<part>`` with its truth
   (over processes, as the calibration).
2. ``DIR/PLAN.toml`` names per part its capture, ``.ini``, link and prior: the URDF's skin
   frames for the right lower leg and the forearms; the reference positions file, as an older
   calibration, for the torso (its URDF link has no skin frames) and the right foot (the
   URDF's foot frames have three cycles of permuted modules, ``skincal lint``); the layout
   alone for the upper legs and the left lower leg (the link mesh anchors them). Each part is
   checked against its truth.
3. ``skincal robot calibrate DIR/PLAN.toml --out DIR/calibration``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from skincal.pipeline.robot_plan import PartPlan, plan_text
from skincal.synth.twin import Variant


@dataclass(frozen=True)
class DemoPart:
    """A twin part of the robot demo and the prior its plan gives it: ``"urdf"``, ``"file"``
    (the part's reference positions file) or None (the layout alone)."""

    name: str
    prior: str | None


ROBOT_DEMO_PARTS = (
    DemoPart("right_leg_lower", "urdf"),
    DemoPart("left_leg_lower", None),
    DemoPart("right_leg_upper", None),
    DemoPart("left_leg_upper", None),
    DemoPart("right_foot", "file"),
    DemoPart("torso", "file"),
    DemoPart("right_forearm", "urdf"),
    DemoPart("left_forearm", "urdf"),
)
ROBOT_DEMO_SEED = 20_000
ROBOT_DEMO_REMOUNT = Variant(remount_mm=1.5, remount_deg=2.0)


def robot_demo_parts(names: list[str] | None = None) -> tuple[DemoPart, ...]:
    """The demo's parts, or those of ``names`` (in the demo's order)."""
    from skincal.errors import SkincalError

    if not names:
        return ROBOT_DEMO_PARTS
    known = {p.name: p for p in ROBOT_DEMO_PARTS}
    unknown = [n for n in names if n not in known]
    if unknown:
        raise SkincalError(
            f"not a part of the robot demo: {', '.join(unknown)} (parts: {', '.join(known)})",
            field="--part",
        )
    return tuple(p for p in ROBOT_DEMO_PARTS if p.name in names)


def render_part(name: str, capture: Path, views: int, seed: int) -> str:
    """Render one demo part's capture (a worker's job); returns its name."""
    from skincal.pipeline.synth_jobs import RenderSettings, SynthCaptureRequest, synth_capture

    render = RenderSettings(views=views, seed=seed, style="default", variant=ROBOT_DEMO_REMOUNT)
    synth_capture(SynthCaptureRequest(capture, name, render=render))
    return name


def write_demo_plan(
    out: Path,
    parts=ROBOT_DEMO_PARTS,
    views: int = 3,
    seed: int = ROBOT_DEMO_SEED,
    jobs: int | None = None,
    say=None,
) -> Path:
    """Render each part's capture into ``out/captures`` over ``jobs`` processes and write
    ``out/PLAN.toml``."""
    from skincal.errors import SkincalError
    from skincal.fileio import atomic_write_text
    from skincal.model.urdf import find_icub_data
    from skincal.pipeline.processes import in_processes
    from skincal.synth.parts import PARTS

    data = find_icub_data()
    if data is None:
        raise SkincalError(
            "the robot demo needs the iCub reference files: set SKINCAL_ICUB_DATA", field="--out"
        )
    out = Path(out)
    items = [
        (p.name, out / "captures" / p.name, views, seed + index) for index, p in enumerate(parts)
    ]
    if say is not None:
        say(f"rendering {len(items)} part(s), {views} views each")
    for (name, *_), _, error in in_processes(render_part, items, jobs):
        if error is not None:
            raise error
        if say is not None:
            say(f"{name}: rendered")
    plans = []
    for part in parts:
        spec = PARTS[part.name]
        capture = out / "captures" / part.name
        prior = part.prior
        if prior == "file":
            prior = str(data / "positions" / spec.positions)
        plans.append(
            PartPlan(
                part.name,
                capture,
                data / "skinGui" / spec.ini,
                spec.link,
                prior=prior,
                reference=capture / "truth.json",
            )
        )
    plan = out / "PLAN.toml"
    atomic_write_text(plan, plan_text(None, None, plans, out))
    return plan


def run_robot_demo(
    out: str | Path,
    names: list[str] | None = None,
    views: int = 3,
    jobs: int | None = None,
    say=None,
):
    """Render, plan and calibrate the demo robot into ``out``; returns (plan, outcomes)."""
    from skincal.pipeline.robot_calibrate import robot_calibrate_job

    out = Path(out)
    plan = write_demo_plan(out, robot_demo_parts(names), views, jobs=jobs, say=say)
    return robot_calibrate_job(plan, out / "calibration", jobs, say)
