"""``skincal``: parse arguments, call ``skincal.pipeline``, print, and set the exit code.

Exit codes: 0 ok, 1 findings or threshold failures (``lint --strict``), 2 user error (one line,
no traceback).
"""

from __future__ import annotations

import functools
import inspect
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Optional

import typer
from rich.console import Console
from rich.table import Table

from skincal.errors import SkincalError

if TYPE_CHECKING:
    from skincal.pipeline.model_jobs import ModelRequest

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    help="Calibrate artificial robot skin: taxel positions, normals and ids.",
)
model_app = typer.Typer(no_args_is_help=True, help="Build and inspect skin models.")
app.add_typer(model_app, name="model")
synth_app = typer.Typer(
    no_args_is_help=True, help="The digital twin: rendered captures with truth."
)
app.add_typer(synth_app, name="synth")
robot_app = typer.Typer(no_args_is_help=True, help="Every skin part of a robot at once.")
app.add_typer(robot_app, name="robot")

console = Console()
err_console = Console(stderr=True)

IniOpt = typer.Option(..., "--ini", help="skinGui .ini layout of the part")
RobotOpt = typer.Option(None, "--robot", help="icub-models robot name (default iCubGazeboV2_7)")
UrdfOpt = typer.Option(None, "--urdf", help="a URDF file instead of --robot")
LinkOpt = typer.Option(None, "--link", help="link whose frame the model is expressed in")
PositionsOpt = typer.Option(None, "--positions", help="a taxel positions file")
MirrorFromOpt = typer.Option(None, "--mirror-from", help="opposite-side link")
MirrorIniOpt = typer.Option(None, "--mirror-ini", help="opposite-side .ini")
PatternOpt = typer.Option(
    r"^(?P<prefix>.+)_skin_(?P<module>\d+)$",
    "--frame-pattern",
    help="regex naming skin module frames (group 'module' = module id)",
)


def _fail(exc: SkincalError) -> None:
    err_console.print(f"[bold red]error:[/] {exc}", highlight=False, soft_wrap=True)
    raise typer.Exit(2)


RepairOpt = typer.Option(
    False,
    "--repair",
    help="URDF frames swapped against the layout: exchange them as the layout places them "
    "(without it the build stops and names them)",
)


# the options every `model` command takes, in their --help order: one ModelRequest
_MODEL_OPTIONS = (
    ("ini", Path, IniOpt),
    ("robot", Optional[str], RobotOpt),
    ("urdf", Optional[Path], UrdfOpt),
    ("link", Optional[str], LinkOpt),
    ("positions", Optional[Path], PositionsOpt),
    ("mirror_from", Optional[str], MirrorFromOpt),
    ("mirror_ini", Optional[Path], MirrorIniOpt),
    ("frame_pattern", str, PatternOpt),
    ("repair", bool, RepairOpt),
)


def _with_model_request(command):
    """``command(request, **own_options)`` as a typer command taking the model options
    (``_MODEL_OPTIONS``) before its own and handing them over as one ``ModelRequest``."""
    keyword = inspect.Parameter.KEYWORD_ONLY
    shared = [
        inspect.Parameter(name, keyword, default=option, annotation=annotation)
        for name, annotation, option in _MODEL_OPTIONS
    ]
    own = [
        p.replace(kind=keyword)
        for name, p in inspect.signature(command).parameters.items()
        if name != "request"
    ]

    @functools.wraps(command)
    def with_request(**options):
        from skincal.pipeline.model_jobs import ModelRequest

        request = ModelRequest(**{name: options.pop(name) for name, _, _ in _MODEL_OPTIONS})
        return command(request, **options)

    # typer reads the signature, and resolves the own options' annotations (text) in the
    # command's module through __wrapped__
    with_request.__signature__ = inspect.Signature(shared + own, return_annotation=None)
    with_request.__annotations__ = {p.name: p.annotation for p in shared + own}
    return with_request


def _print_findings(findings, title: str = "findings") -> None:
    if not findings:
        console.print("no findings")
        return
    table = Table(title=title, show_lines=False)
    for column in ("severity", "check", "triangles", "message"):
        table.add_column(column, overflow="fold")
    colours = {"error": "red", "warning": "yellow", "info": "cyan"}
    for f in findings:
        triangles = ", ".join(map(str, f.triangles[:16])) + (
            " ..." if len(f.triangles) > 16 else ""
        )
        table.add_row(
            f"[{colours[f.severity.value]}]{f.severity.value}[/]", f.check, triangles, f.message
        )
    console.print(table)


@model_app.command("show")
@_with_model_request
def model_show(request: ModelRequest) -> None:
    """Print a summary of a skin model."""
    from skincal.pipeline.model_jobs import build_model

    try:
        model, layout = build_model(request)
    except SkincalError as exc:
        _fail(exc)
    console.print(
        f"part [bold]{model.part}[/] in frame [bold]{model.frame}[/]: "
        f"{len(model.modules)} modules, {model.n_taxels} taxels, "
        f"{int(model.thermal.sum())} thermal pads"
    )
    table = Table(title="modules")
    for column in ("module", "method", "neighbours", "misfit mm", "confidence", "centre mm"):
        table.add_column(column)
    for module, p in sorted(model.placements.items()):
        centre = " ".join(f"{v * 1e3:.1f}" for v in p.T_frame_module[:3, 3])
        table.add_row(
            str(module),
            p.method,
            str(p.n_neighbours),
            f"{p.residual_mm:.2f}",
            f"{p.confidence:.2f}",
            centre,
        )
    console.print(table)
    others = layout.other_sensors
    if others:
        console.print(
            f"{len(others)} sensor(s) of other types kept, not placed: "
            + ", ".join(sorted({s.sensor_type for s in others}))
        )
    _print_findings(model.findings)


@model_app.command("export")
@_with_model_request
def model_export(
    request: ModelRequest,
    out: Path = typer.Option(..., "--out", help="positions file to write (+ .taxels.csv)"),
    rows: Optional[int] = typer.Option(
        None, "--rows", help="rows in the file (default: boards x 192)"
    ),
) -> None:
    """Write the model as a positions file plus its .taxels.csv sidecar."""
    from skincal.pipeline.model_jobs import build_model, export_model

    try:
        model, layout = build_model(request)
        protect = tuple(
            p for p in (request.ini, request.positions, request.mirror_ini) if p is not None
        )
        text_path, side = export_model(model, layout, out, rows, protect=protect)
    except SkincalError as exc:
        _fail(exc)
    warnings = [f for f in model.findings if f.severity.value != "info"]
    console.print(
        f"wrote {text_path} ({model.n_taxels} taxels in {len(model.modules)} modules, "
        f"frame {model.frame}) and {side}"
        + (
            f"; {len(warnings)} finding(s): run `skincal model show` to see them"
            if warnings
            else ""
        )
    )


@model_app.command("plot")
@_with_model_request
def model_plot(
    request: ModelRequest,
    out: Path = typer.Option(..., "--out", help="FILE.png (2D layout + 3D view) or FILE.html"),
) -> None:
    """Plot the layout (module outlines, module and taxel ids) and the 3D model."""
    from skincal.pipeline.model_jobs import build_model, plot_model

    if out.suffix.lower() not in (".png", ".html"):
        _fail(SkincalError("must end in .png or .html", path=out, field="--out"))
    try:
        model, layout = build_model(request)
        plot_model(model, layout, out)
    except SkincalError as exc:
        _fail(exc)
    console.print(f"wrote {out}")


@app.command("lint")
def lint_command(
    ini: Optional[Path] = typer.Option(None, "--ini", help="skinGui .ini layout"),
    positions: Optional[Path] = PositionsOpt,
    robot: Optional[str] = RobotOpt,
    urdf: Optional[Path] = UrdfOpt,
    link: Optional[str] = typer.Option(None, "--link", help="link carrying the URDF skin frames"),
    frame_pattern: str = PatternOpt,
    as_json: bool = typer.Option(False, "--json", help="one JSON document on stdout"),
    strict: bool = typer.Option(False, "--strict", help="exit 1 when any error is found"),
    no_mesh: bool = typer.Option(False, "--no-mesh", help="do not load the link mesh"),
) -> None:
    """Cross-check layouts, positions files and URDF skin frames; report every problem."""
    from skincal.pipeline.model_jobs import lint_files

    try:
        report = lint_files(ini, positions, robot, urdf, link, frame_pattern, not no_mesh)
    except SkincalError as exc:
        _fail(exc)
    if as_json:
        sys.stdout.write(json.dumps(report.to_json(), indent=2) + "\n")
    else:
        _print_findings(report.findings, "lint")
        counts = {
            s: sum(f.severity.value == s for f in report.findings)
            for s in ("error", "warning", "info")
        }
        console.print(
            f"{counts['error']} error(s), {counts['warning']} warning(s), {counts['info']} info"
        )
    if strict and report.errors:
        raise typer.Exit(1)


@robot_app.command("lint")
def robot_lint_command(
    robot: Optional[str] = RobotOpt,
    urdf: Optional[Path] = UrdfOpt,
    files: Optional[Path] = typer.Option(
        None, "--files", help="the robot's skinGui conf folder (default: the iCub reference files)"
    ),
    manager: str = typer.Option(
        "skinManAll.ini", "--manager", help="the skinManager configuration listing the parts"
    ),
    as_json: bool = typer.Option(False, "--json", help="one JSON document on stdout"),
    strict: bool = typer.Option(False, "--strict", help="exit 1 when any error is found"),
    no_mesh: bool = typer.Option(False, "--no-mesh", help="do not load the links' meshes"),
) -> None:
    """Lint every part the skinManager configuration lists: positions file, layout, URDF
    frames; one table for the robot."""
    from skincal.pipeline.robot_jobs import default_files, robot_lint_job

    try:
        parts, overall = robot_lint_job(
            files or default_files(), robot, urdf, manager, use_mesh=not no_mesh
        )
    except SkincalError as exc:
        _fail(exc)
    if as_json:
        document = {
            "findings": [f.to_json() for f in overall.findings],
            "parts": [
                {
                    "part": p.part,
                    "positions": str(p.positions),
                    "layout": None if p.layout is None else str(p.layout),
                    "link": p.link,
                    "error": p.error,
                    "findings": [] if p.report is None else p.report.to_json()["findings"],
                    "seconds": round(p.seconds, 2),
                }
                for p in parts
            ],
        }
        sys.stdout.write(json.dumps(document, indent=2) + "\n")
    else:
        table = Table(title=f"{len(parts)} parts")
        for column in ("part", "layout", "link", "errors", "warnings", "info", "s"):
            table.add_column(column, overflow="fold")
        for p in parts:
            counts = {
                s: sum(f.severity.value == s for f in (p.report.findings if p.report else []))
                for s in ("error", "warning", "info")
            }
            table.add_row(
                p.part,
                p.layout.name if p.layout else "-",
                p.link or "-",
                f"[red]{p.error}[/]" if p.error else str(counts["error"]),
                str(counts["warning"]),
                str(counts["info"]),
                f"{p.seconds:.1f}",
            )
        console.print(table)
        _print_findings(list(overall.findings), str(files or default_files()))
        for p in parts:
            if p.report is not None and p.report.findings:
                _print_findings(p.report.findings, p.part)
    failed = any(p.error for p in parts) or bool(overall.errors)
    if strict and (failed or any(p.report.errors for p in parts if p.report)):
        raise typer.Exit(1)


def _robot_outcomes(outcomes, out: Path) -> None:
    """Print a robot calibration's table; exit 1 when a part failed."""
    table = Table(title=f"{len(outcomes)} parts -> {out}")
    for column in (
        "part",
        "status",
        "taxels",
        "modules",
        "anchor",
        "coverage",
        "abs mm",
        "wrong",
        "s",
    ):
        table.add_column(column, overflow="fold")
    for o in outcomes:
        c = o.comparison or {}
        table.add_row(
            o.name,
            f"[red]failed: {o.error}[/]" if o.error else o.status,
            str(o.numbers.get("taxels", "-")),
            str(o.numbers.get("modules_identified", "-")),
            str(o.numbers.get("anchor", "-")),
            f"{c['coverage']:.1%}" if c else "-",
            f"{c['absolute']['mean_mm']:.2f}"
            if c and c["absolute"]["mean_mm"] is not None
            else "-",
            str(c["wrong_ids"]) if c else "-",
            f"{o.seconds:.1f}",
        )
    console.print(table)
    console.print(f"report: {out / 'report' / 'index.html'}", highlight=False, soft_wrap=True)
    if any(o.status == "failed" for o in outcomes):
        raise typer.Exit(1)


@robot_app.command("calibrate")
def robot_calibrate_command(
    plan: Path = typer.Argument(..., help="PLAN.toml: per part its capture, .ini, link, prior"),
    out: Path = typer.Option(..., "--out", help="the robot's calibration folder"),
    jobs: Optional[int] = typer.Option(None, "--jobs", help="processes (default: one per core)"),
) -> None:
    """Calibrate every part of a plan over processes into one folder: positions/<part>.txt
    with sidecars, report/index.html; parts done before with the same inputs are skipped."""
    from skincal.pipeline.robot_calibrate import robot_calibrate_job

    try:
        _, outcomes = robot_calibrate_job(plan, out, jobs, _say)
    except SkincalError as exc:
        _fail(exc)
    _robot_outcomes(outcomes, out)


@robot_app.command("demo")
def robot_demo_command(
    out: Path = typer.Option(Path("robot-demo-output"), "--out", help="folder for the outputs"),
    part: Optional[list[str]] = typer.Option(None, "--part", help="only these parts (repeat)"),
    views: int = typer.Option(3, "--views", help="views per part"),
    jobs: Optional[int] = typer.Option(None, "--jobs", help="processes (default: one per core)"),
) -> None:
    """The twin's whole robot: every part it draws rendered, calibrated over processes and
    checked against its truth, with the whole-robot report."""
    from skincal.pipeline.robot_demo import run_robot_demo

    try:
        _, outcomes = run_robot_demo(out, part, views, jobs, _say)
    except SkincalError as exc:
        _fail(exc)
    _robot_outcomes(outcomes, out / "calibration")


def _say(text: str) -> None:
    err_console.print(text, highlight=False, soft_wrap=True)


# ``synth capture``'s longer options, declared here so that its signature reads as a list
SynthStyleOpt = typer.Option(
    "default", "--style", help="default, lab, clutter, glare, dim, gloss, mixed"
)
SynthSkinThicknessMmOpt = typer.Option(
    0.6, "--skin-thickness-mm", help="the skin's height above the shell (0: painted on it)"
)
SynthMarkersOpt = typer.Option(
    0, "--markers", help="ArUco markers on the link beside the skin (writes markers.csv)"
)
SynthSkinLookOpt = typer.Option(
    "twin", "--skin-look", help="the skin's look: twin, plain, gold, copper, dark"
)
SynthWideLookOpt = typer.Option(
    False, "--wide-look", help="draw the look widely (any hue, stains, camera quirks)"
)
SynthDepthScaleErrorOpt = typer.Option(
    0.0, "--depth-scale-error", help="depth written (1 + E) times too long"
)
SynthDepthShiftOpt = typer.Option(
    "0,0", "--depth-shift", help="DU,DV: depth misaligned against colour, pixels"
)
SynthFocalErrorOpt = typer.Option(
    0.0, "--focal-error", help="intrinsic.json's focal lengths (1 + E) times the true ones"
)
SynthLensOpt = typer.Option(
    None, "--lens", help="K1,K2,P1,P2,K3: frames through a distorting lens (brown_conrady)"
)
SynthUndeclaredLensOpt = typer.Option(
    False, "--undeclared-lens", help="leave --lens's coefficients out of intrinsic.json"
)
SynthDepthWarpMmOpt = typer.Option(
    0.0, "--depth-warp-mm", help="a smooth depth error field up to this many mm"
)


@synth_app.command("capture")
def synth_capture_command(
    part: str = typer.Option("demo", "--part", help="named part, or a name for a custom one"),
    ini: Optional[Path] = typer.Option(None, "--ini", help="layout of a custom part"),
    positions: Optional[Path] = PositionsOpt,
    model: Optional[str] = typer.Option(None, "--model", help="'urdf': module frames + --ini"),
    robot: Optional[str] = RobotOpt,
    urdf: Optional[Path] = UrdfOpt,
    link: Optional[str] = LinkOpt,
    views: int = typer.Option(3, "--views", help="views on an arc around the part"),
    resolution: str = typer.Option("1280x720", "--resolution", help="1280x720, 848x480, 640x480"),
    seed: int = typer.Option(0, "--seed"),
    style: str = SynthStyleOpt,
    remount_mm: float = typer.Option(0.0, "--remount-mm", help="rms in-plane shift per module"),
    remount_deg: float = typer.Option(0.0, "--remount-deg", help="rms in-plane rotation"),
    missing: int = typer.Option(0, "--missing", help="modules taken off"),
    dead: int = typer.Option(0, "--dead", help="modules mounted but silent"),
    skin_thickness_mm: float = SynthSkinThicknessMmOpt,
    masks: bool = typer.Option(False, "--masks", help="write masks/NNNNNN_taxels.png (id + 1)"),
    poses: bool = typer.Option(False, "--poses", help="write poses.json (known camera poses)"),
    markers: int = SynthMarkersOpt,
    skin_look: str = SynthSkinLookOpt,
    wide_look: bool = SynthWideLookOpt,
    depth_scale_error: float = SynthDepthScaleErrorOpt,
    depth_shift: str = SynthDepthShiftOpt,
    focal_error: float = SynthFocalErrorOpt,
    lens: Optional[str] = SynthLensOpt,
    undeclared_lens: bool = SynthUndeclaredLensOpt,
    depth_warp_mm: float = SynthDepthWarpMmOpt,
    out: Path = typer.Option(..., "--out", help="capture folder to write"),
) -> None:
    """Render a twin capture (capture folder + truth.json)."""
    from skincal.pipeline.progress import bars
    from skincal.pipeline.synth_jobs import (
        RenderSettings,
        SynthCaptureRequest,
        Variant,
        camera_errors_of,
        parse_resolution,
        synth_capture,
    )

    try:
        errors = camera_errors_of(
            depth_scale_error, depth_shift, focal_error, lens, undeclared_lens, depth_warp_mm, seed
        )
        with bars() as progress:
            render = RenderSettings(
                views,
                parse_resolution(resolution),
                seed,
                style,
                Variant(remount_mm, remount_deg, missing, dead, skin_thickness_mm),
                markers,
                skin_look,
                wide_look,
            )
            request = SynthCaptureRequest(
                out, part, ini, positions, link, model, render, masks, poses, errors, robot, urdf
            )
            truth = synth_capture(request, progress)
    except SkincalError as exc:
        _fail(exc)
    seen = [len(f["visible"]) for f in truth["frames"]]
    console.print(
        f"wrote {out}: part {truth['part']} on {truth['link']}, "
        f"{len(truth['taxels'])} taxels, {len(seen)} views ({', '.join(map(str, seen))} "
        "visible taxels)" + (f", {len(truth['markers'])} markers" if markers else "")
    )


@synth_app.command("cutouts")
def synth_cutouts_command(
    out: Path = typer.Option(..., "--out", help="folder for images/, labels.csv, splits.json"),
    parts: str = typer.Option("demo", "--parts", help="comma-separated named parts"),
    scenes: int = typer.Option(4, "--scenes", help="scenes per part"),
    views: int = typer.Option(2, "--views", help="views per scene"),
    resolution: str = typer.Option("848x480", "--resolution"),
    size: int = typer.Option(16, "--size", help="patch side in pixels"),
    seed: int = typer.Option(0, "--seed"),
) -> None:
    """Write a labelled cutout dataset with scene-level train/val splits."""
    from skincal.pipeline.synth_jobs import parse_resolution
    from skincal.pipeline.train_jobs import CutoutScenes, synth_cutouts

    try:
        named = [p.strip() for p in parts.split(",") if p.strip()]
        rendered = CutoutScenes(named, scenes, views, parse_resolution(resolution))
        counts = synth_cutouts(out, rendered, size, seed)
    except SkincalError as exc:
        _fail(exc)
    kinds = ", ".join(f"{k} {v}" for k, v in counts["kinds"].items())
    console.print(
        f"wrote {counts['patches']} patches from {counts['scenes']} scenes to {out} "
        f"({kinds}); validation scenes: {', '.join(counts['splits']['val'])}"
    )


@app.command("detect")
def detect_command(
    inputs: list[Path] = typer.Argument(
        ..., help="capture folders, RealSense recordings (.bag, .db3) and/or image files"
    ),
    weights: Optional[Path] = typer.Option(
        None, "--weights", help="weights file, or shipped: default, any-look (docs/detector.md)"
    ),
    out: Path = typer.Option(..., "--out", help="folder for NNNNNN.csv and NNNNNN.png"),
    method: str = typer.Option(
        "network",
        "--method",
        help="network (trained weights) or geometry (round pads on a lattice, any look)",
    ),
    pad_px: Optional[float] = typer.Option(
        None,
        "--pad-px",
        help="a pad's diameter in pixels (default: from depth; geometry searches without)",
    ),
    ini: Optional[Path] = typer.Option(
        None, "--ini", help="the part's skinGui layout, for its pad pattern"
    ),
    adapt: bool = typer.Option(
        False, "--adapt", help="fine-tune the network on the method's pads, then detect with it"
    ),
) -> None:
    """Detect taxels (and thermal pads) in every frame: CSV u,v,score,kind + overlay PNG."""
    from skincal.pipeline.detect_jobs import detect_job
    from skincal.pipeline.progress import bars

    try:
        with bars() as progress:
            report = detect_job(inputs, out, weights, progress, method, pad_px, ini, adapt)
    except SkincalError as exc:
        _fail(exc)
    taxels = sum(r["taxels"] for r in report)
    console.print(
        f"wrote {out}: {len(report)} frame(s), {taxels} taxels "
        f"({', '.join(str(r['taxels']) for r in report)} per frame)"
    )


# ``train``'s longer options, declared here so that its signature reads as a list
TrainCaptureArg = typer.Argument(
    None, help="--from-calibration: the capture the calibration was made from"
)
TrainFromCalibrationOpt = typer.Option(
    None,
    "--from-calibration",
    help="fine-tune on a finished calibration (RESULT.txt, its .views.json beside it) "
    "projected into CAPTURE's frames",
)
TrainWeightsOpt = typer.Option(
    None, "--weights", help="--from-calibration: weights to start from (default: shipped)"
)
TrainIniOpt = typer.Option(
    None, "--ini", help="--from-calibration: the part's layout, for its pad pattern"
)
TrainCutoutsOpt = typer.Option(None, "--cutouts", help="cutout folder(s); repeat for more")
TrainScheduleOpt = typer.Option(
    "constant", "--schedule", help="learning rate: constant (thesis) or cosine to zero"
)
TrainGateOpt = typer.Option(
    "thesis",
    "--gate",
    help="colour gate stored with the weights: thesis (RGB box), hsv, or any (depth only)",
)
TrainSkinLooksOpt = typer.Option(
    "twin",
    "--skin-looks",
    help="--twin: skin looks the scenes take in turn, drawn widely (twin,plain,gold,...)",
)
TrainMiningGateOpt = typer.Option(
    None, "--mining-gate", help="gate the hard negatives are mined in (default: --gate)"
)
TrainVerifierScenesOpt = typer.Option(
    0,
    "--verifier-scenes",
    help="twin scenes whose candidates train the verifier (0: no verifier)",
)
TrainDenseSeedsOpt = typer.Option(
    1,
    "--dense-seeds",
    help="train the dense pass with this many seeds; keep the one finding most taxels",
)
TrainMineWithoutDepthOpt = typer.Option(
    False,
    "--mine-without-depth",
    help="mine hard negatives over the whole frame, not only inside the depth gate",
)
TrainColourMapsOpt = typer.Option(
    0.0,
    "--colour-maps",
    help="share of training windows recoloured at random (hue, polarity, contrast), 0-1",
    min=0.0,
    max=1.0,
)


@app.command("train")
def train_command(
    capture: Optional[Path] = TrainCaptureArg,
    out: Path = typer.Option(..., "--out", help="weights file to write (.pt)"),
    from_calibration: Optional[Path] = TrainFromCalibrationOpt,
    weights: Optional[Path] = TrainWeightsOpt,
    ini: Optional[Path] = TrainIniOpt,
    cutouts: Optional[list[Path]] = TrainCutoutsOpt,
    twin: bool = typer.Option(False, "--twin", help="render twin cutouts first (seeded)"),
    twin_scenes: int = typer.Option(6, "--twin-scenes", help="twin scenes per training part"),
    network: str = typer.Option("cnn4", "--network", help="mlp, cnn1 ... cnn5"),
    epochs: int = typer.Option(80, "--epochs"),
    batch: int = typer.Option(32, "--batch"),
    lr: float = typer.Option(1e-3, "--lr"),
    optimizer: str = typer.Option("sgd", "--optimizer", help="sgd (thesis) or adam"),
    schedule: str = TrainScheduleOpt,
    bootstrap: int = typer.Option(1, "--bootstrap", help="hard-negative mining rounds"),
    bootstrap_scenes: int = typer.Option(8, "--bootstrap-scenes"),
    bootstrap_epochs: int = typer.Option(5, "--bootstrap-epochs"),
    learn_gate: bool = typer.Option(False, "--learn-gate", help="learn the colour gate"),
    gate: str = TrainGateOpt,
    skin_looks: str = TrainSkinLooksOpt,
    mining_gate: Optional[str] = TrainMiningGateOpt,
    verifier_scenes: int = TrainVerifierScenesOpt,
    verifier_epochs: int = typer.Option(20, "--verifier-epochs"),
    dense_seeds: int = TrainDenseSeedsOpt,
    mine_without_depth: bool = TrainMineWithoutDepthOpt,
    colour_maps: float = TrainColourMapsOpt,
    seed: int = typer.Option(0, "--seed"),
) -> None:
    """Train the taxel classifier from cutout folders (the twin's or labelled photos), or
    fine-tune it on a finished calibration of your own skin (--from-calibration)."""
    if from_calibration is not None or capture is not None:
        _train_from_calibration(capture, from_calibration, out, weights, ini)
        return
    from skincal.pipeline.train_jobs import Recipe, TrainConfig, check_skin_looks

    looks = tuple(name.strip() for name in skin_looks.split(",") if name.strip())
    try:
        check_skin_looks(looks)
        # checked before minutes of rendering
        config = TrainConfig(
            network=network,
            epochs=epochs,
            batch=batch,
            lr=lr,
            optimizer=optimizer,
            seed=seed,
            schedule=schedule,
            colour_maps=colour_maps,
        )
        recipe = Recipe(
            bootstrap_rounds=bootstrap,
            bootstrap_scenes=bootstrap_scenes,
            bootstrap_epochs=bootstrap_epochs,
            learn_gate=learn_gate,
            gate_name=gate,
            mining_gate_name=mining_gate,
            verifier_scenes=verifier_scenes,
            verifier_epochs=verifier_epochs,
            dense_seeds=dense_seeds,
            skin_looks=looks,
            mine_without_depth=mine_without_depth,
        )
        twin_scenes_used = twin_scenes if twin else 0
        summary = _train_on_cutouts(list(cutouts or []), out, config, recipe, twin_scenes_used)
    except SkincalError as exc:
        _fail(exc)
    console.print(
        f"wrote {out}: {network}, validation accuracy {summary['val_accuracy']:.4f} on "
        f"{summary['val']} cutouts; hard negatives and missed taxels per round: "
        f"{[(r['hard_negatives'], r['missed_taxels']) for r in summary['rounds']]}"
    )


def _train_from_calibration(capture, from_calibration, out, weights, ini) -> None:
    """``train --from-calibration RESULT.txt CAPTURE``: the shipped (or ``weights``) network
    fine-tuned on the calibration's taxels projected into the capture's frames."""
    from skincal.pipeline.progress import bars
    from skincal.pipeline.relabel import train_from_calibration

    try:
        if from_calibration is None or capture is None:
            raise SkincalError(
                "--from-calibration RESULT.txt and a CAPTURE go together",
                field="--from-calibration",
            )
        with bars() as progress:
            summary = train_from_calibration(from_calibration, capture, out, weights, ini, progress)
    except SkincalError as exc:
        _fail(exc)
    console.print(
        f"wrote {out}: fine-tuned on {sum(summary['labels_per_frame'])} taxels projected "
        f"into {summary['frames_used']} frame(s) in {summary['seconds']:.0f} s"
    )


def _train_on_cutouts(folders: list[Path], out: Path, config, recipe, twin_scenes: int) -> dict:
    """``train_jobs.train_weights`` on the cutout ``folders`` and, with ``twin_scenes`` > 0,
    on that many twin scenes per training part rendered first (in ``recipe.skin_looks``),
    with one progress bar over every epoch of every round. Returns its summary."""
    import tempfile

    from skincal.pipeline.progress import bars
    from skincal.pipeline.train_jobs import make_twin_cutouts, train_weights

    with tempfile.TemporaryDirectory(prefix="skincal-cutouts-") as scratch:
        if twin_scenes:
            twin = Path(scratch) / "twin"
            counts = make_twin_cutouts(
                twin, config.seed, scenes=twin_scenes, skin_looks=recipe.skin_looks
            )
            console.print(
                f"rendered {counts['patches']} twin cutouts from {counts['scenes']} scenes"
            )
            folders = [*folders, twin]
        if not folders:
            raise SkincalError("give --cutouts DIR and/or --twin", field="--cutouts")
        total = config.epochs + recipe.bootstrap_rounds * recipe.bootstrap_epochs
        total += recipe.verifier_epochs if recipe.verifier_scenes else 0
        with bars() as progress:
            epochs_done = [0]

            def on_epoch(epoch, result):
                epochs_done[0] += 1
                if progress is not None:
                    progress("train", epochs_done[0], total)

            return train_weights(folders, out, config, recipe, on_epoch)


@app.command("label")
def label_command(
    images: list[Path] = typer.Argument(..., help="photos to label"),
    out: Path = typer.Option(..., "--out", help="cutout folder (images/ + labels.csv)"),
    clicks: Optional[Path] = typer.Option(
        None, "--clicks", help="CSV image,u,v,label to apply without a window"
    ),
    size: int = typer.Option(16, "--size"),
) -> None:
    """Click taxels in real photos to make training cutouts (or apply --clicks headless)."""
    from skincal.pipeline.detect_jobs import label_job

    try:
        saved = label_job(images, out, clicks, size)
    except SkincalError as exc:
        _fail(exc)
    console.print(f"saved {saved} cutouts to {out}")


@app.command("capture")
def capture_command(
    out: Path = typer.Option(..., "--out", help="capture folder to write"),
    realsense: bool = typer.Option(False, "--realsense", help="record from a live camera"),
    bag: Optional[Path] = typer.Option(
        None, "--bag", help="a RealSense recording (.bag or .db3) to convert"
    ),
    serial: Optional[str] = typer.Option(None, "--serial", help="camera serial number"),
    resolution: str = typer.Option("1280x720", "--resolution"),
    shots: int = typer.Option(3, "--shots", help="headless: snapshots to take"),
    interval: float = typer.Option(2.0, "--interval", help="headless: seconds between shots"),
    no_preview: bool = typer.Option(
        False, "--no-preview", help="no window: timed snapshots (--shots, --interval)"
    ),
    filters: Optional[str] = typer.Option(
        None,
        "--filters",
        help="depth post-processing: spatial,temporal,holes or none "
        "(default: spatial,temporal live, none for recordings)",
    ),
    every: int = typer.Option(1, "--every", help="recording: keep every k-th frame"),
    sharpest: bool = typer.Option(
        False, "--sharpest", help="recording: keep the sharpest frame of each second"
    ),
    max_frames: Optional[int] = typer.Option(None, "--max-frames"),
) -> None:
    """Record a capture folder from a RealSense camera or recording."""
    from skincal.pipeline.capture_jobs import (
        DepthFilters,
        LiveSettings,
        RecordingSelection,
        capture_job,
    )
    from skincal.pipeline.synth_jobs import parse_resolution

    try:
        default = "spatial,temporal" if realsense else "none"
        chosen = DepthFilters.parse(filters or default)
        capture = capture_job(
            out,
            realsense,
            bag,
            LiveSettings(serial, parse_resolution(resolution), shots, interval, not no_preview),
            chosen,
            RecordingSelection(every, sharpest, max_frames),
        )
    except SkincalError as exc:
        _fail(exc)
    k = capture.intrinsics
    console.print(f"wrote {out}: {len(capture.frames)} frame(s) {k.width}x{k.height}")


# ``calibrate``'s longer options, declared here so that its signature reads as a list
CalibrateCaptureArg = typer.Argument(
    ..., help="capture folder (design.md) or RealSense recording (.bag, .db3)"
)
CalibratePriorOpt = typer.Option(
    None, "--prior", help="'urdf' (URDF module frames) or a positions file"
)
CalibrateAnchorOpt = typer.Option(
    "auto",
    "--anchor",
    help="auto, markers, prior, mesh, poses, origin "
    "(auto: origin if picked > markers > prior > poses.json > mesh)",
)
CalibrateMarkersOpt = typer.Option(
    None, "--markers", help="CSV marker_id,x,y,z (m, link frame) of ArUco markers on the link"
)
CalibratePickOriginOpt = typer.Option(
    False, "--pick-origin", help="last resort: click the module whose frame is the origin"
)
CalibrateOriginModuleOpt = typer.Option(
    None, "--origin-module", help="the origin module's id (--pick-origin without a window)"
)
CalibrateRerunOpt = typer.Option(
    None, "--rerun", help="also log images, depth, detections and taxels to FILE.rrd"
)
CalibrateNoFillOpt = typer.Option(
    False, "--no-fill", help="only measured taxels (no layout fill of unseen pads)"
)
CalibrateSkinThicknessMmOpt = typer.Option(
    None, "--skin-thickness-mm", help="skin above the link's CAD surface (default 0.6)"
)
CalibrateWeightsOpt = typer.Option(
    None, "--weights", help="detector weights file, or shipped: default, any-look"
)
CalibrateMethodOpt = typer.Option(
    "network",
    "--method",
    help="detector: network (trained weights) or geometry (round pads on a lattice)",
)
CalibrateDetectionsOpt = typer.Option(
    None,
    "--detections",
    help="your own 2D detections: DIR/NNNNNN.csv per frame (u,v[,score,kind])",
)
CalibrateAdaptOpt = typer.Option(
    None,
    "--adapt/--no-adapt",
    help="fine-tune the network on the detector's pads, and again on the calibration's "
    "own taxels, and calibrate again (default: the second pass when the first one "
    "misses 5 % of the pads the views show)",
)
CalibrateDepthScaleOpt = typer.Option(
    "auto",
    "--depth-scale",
    help="correct the depth scale by the pads' pitch: auto (when clearly off), pitch "
    "(always), given (never)",
)


@app.command("calibrate")
def calibrate_command(
    capture: Path = CalibrateCaptureArg,
    ini: Path = IniOpt,
    link: str = typer.Option(..., "--link", help="link whose frame the taxels are given in"),
    out: Path = typer.Option(..., "--out", help="positions file to write (.txt)"),
    robot: Optional[str] = RobotOpt,
    urdf: Optional[Path] = UrdfOpt,
    prior: Optional[str] = CalibratePriorOpt,
    anchor: str = CalibrateAnchorOpt,
    markers: Optional[Path] = CalibrateMarkersOpt,
    pick_origin: bool = CalibratePickOriginOpt,
    origin_module: Optional[int] = CalibrateOriginModuleOpt,
    rerun: Optional[Path] = CalibrateRerunOpt,
    report: Optional[Path] = typer.Option(None, "--report", help="folder for figures + numbers"),
    no_fill: bool = CalibrateNoFillOpt,
    skin_thickness_mm: Optional[float] = CalibrateSkinThicknessMmOpt,
    weights: Optional[Path] = CalibrateWeightsOpt,
    method: str = CalibrateMethodOpt,
    detections: Optional[Path] = CalibrateDetectionsOpt,
    adapt: Optional[bool] = CalibrateAdaptOpt,
    depth_scale: str = CalibrateDepthScaleOpt,
) -> None:
    """Calibrate a skin part: taxel positions, normals and ids in the link frame."""
    from skincal.pipeline.calibrate_jobs import CalibrateRequest, calibrate_job
    from skincal.pipeline.progress import bars

    request = CalibrateRequest(
        capture,
        ini,
        link,
        out,
        robot=robot,
        urdf=urdf,
        prior=prior,
        anchor=anchor,
        report=report,
        fill=not no_fill,
        skin_thickness_m=None if skin_thickness_mm is None else skin_thickness_mm * 1e-3,
        weights=weights,
        markers=markers,
        origin_module=origin_module,
        pick_origin=pick_origin,
        rerun=rerun,
        method=method,
        adapt=adapt,
        detections=detections,
        depth_scale=depth_scale,
    )
    try:
        with bars() as progress:
            calibration = calibrate_job(request, progress)
    except SkincalError as exc:
        _fail(exc)
    for line in calibration.findings:
        console.print(f"[yellow]note:[/] {line}", highlight=False, soft_wrap=True)
    console.print(f"wrote {out}: {calibration.summary()}", highlight=False, soft_wrap=True)


@app.command("compare")
def compare_command(
    result: Path = typer.Argument(..., help="calibration (positions file)"),
    reference: Path = typer.Argument(
        ..., help="positions file, CSV taxel_id,x,y,z (metres), or a twin truth.json"
    ),
    ids_from: Optional[Path] = typer.Option(
        None, "--ids-from", help="twin truth.json: compare the taxels its views saw"
    ),
    as_json: bool = typer.Option(False, "--json", help="one JSON document on stdout"),
    report: Optional[Path] = typer.Option(None, "--report", help="folder for figures"),
    max_mean_mm: Optional[float] = typer.Option(
        None, "--max-mean-mm", help="exit 1 when the mean absolute error is above this"
    ),
) -> None:
    """Per-taxel errors of a calibration against a reference (absolute, shape, wrong ids)."""
    from skincal.pipeline.compare_jobs import compare_job

    try:
        comparison, summary = compare_job(result, reference, ids_from, report)
    except SkincalError as exc:
        _fail(exc)
    if as_json:
        summary["per_module"] = comparison.per_module()
        sys.stdout.write(json.dumps(summary) + "\n")
    else:
        table = Table(title=f"{result} vs {reference} (mm)")
        for column in ("error", "mean", "median", "p95", "max"):
            table.add_column(column)
        for key in ("absolute", "shape"):
            values = summary[key]
            table.add_row(
                key,
                *(
                    "-" if values[k] is None else f"{values[k]:.2f}"
                    for k in ("mean_mm", "median_mm", "p95_mm", "max_mm")
                ),
            )
        console.print(table)
        console.print(
            f"compared {summary['compared']} of {summary['reference']} reference taxels "
            f"(coverage {summary['coverage']:.1%}); wrong ids {summary['wrong_ids']} "
            f"({summary['wrong_id_fraction']:.1%}); extra {summary['extra']}",
            highlight=False,
        )
    mean = summary["absolute"]["mean_mm"]
    if max_mean_mm is not None and (mean is None or mean > max_mean_mm):
        raise typer.Exit(1)


@app.command("demo")
def demo_command(
    out: Path = typer.Option(Path("demo-output"), "--out", help="folder for the demo's outputs"),
) -> None:
    """The embedded default: the project's demo part rendered, calibrated and checked."""
    from skincal.pipeline.demo import run_demo

    try:
        summary = run_demo(out)
    except SkincalError as exc:
        _fail(exc)
    for line in summary:
        console.print(line, highlight=False, soft_wrap=True)


def main() -> None:
    try:
        app()
    except OSError as exc:
        # the file system refused a path the readers did not expect to fail on (a name too
        # long, no permission to write --out, a full disk): a user's problem, told in one line
        where = f"{exc.filename}: " if exc.filename else ""
        err_console.print(
            f"[bold red]error:[/] {where}{exc.strerror or exc}", highlight=False, soft_wrap=True
        )
        raise SystemExit(2) from None


if __name__ == "__main__":
    main()
