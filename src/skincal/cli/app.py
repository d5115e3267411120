"""``skincal``: parse arguments, call ``skincal.pipeline``, print, and set the exit code.

Exit codes: 0 ok, 1 findings or threshold failures (``lint --strict``), 2 user error (one line,
no traceback).
"""

from __future__ import annotations

import functools
import json
import sys
from pathlib import Path
from typing import Optional

import typer
from rich.console import Console
from rich.table import Table

from skincal.cli.options import (
    JSON_HELP,
    ROBOT_HELP,
    STRICT_HELP,
    URDF_HELP,
    CalibrateOptions,
    CaptureOptions,
    LintOptions,
    ModelOptions,
    SynthCaptureOptions,
    TrainOptions,
    taking,
)
from skincal.errors import SkincalError

console = Console()
err_console = Console(stderr=True)


class _Commands(typer.Typer):
    """A typer app whose every command ends a ``SkincalError`` as the user's error: one line
    on stderr, exit code 2, no traceback (the one place the CLI applies the error policy)."""

    def command(self, *args, **kwargs):
        register = super().command(*args, **kwargs)

        def decorate(command):
            @functools.wraps(command)
            def told(*a, **kw):
                try:
                    return command(*a, **kw)
                except SkincalError as exc:
                    err_console.print(f"[bold red]error:[/] {exc}", highlight=False, soft_wrap=True)
                    raise typer.Exit(2) from None

            register(told)
            return command

        return decorate


app = _Commands(
    add_completion=False,
    no_args_is_help=True,
    help="Calibrate artificial robot skin: taxel positions, normals and ids.",
)
model_app = _Commands(no_args_is_help=True, help="Build and inspect skin models.")
app.add_typer(model_app, name="model")
synth_app = _Commands(no_args_is_help=True, help="The digital twin: rendered captures with truth.")
app.add_typer(synth_app, name="synth")
robot_app = _Commands(no_args_is_help=True, help="Every skin part of a robot at once.")
app.add_typer(robot_app, name="robot")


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
@taking(ModelOptions)
def model_show(options: ModelOptions) -> None:
    """Print a summary of a skin model."""
    from skincal.pipeline.model_jobs import build_model

    model, layout = build_model(options.request())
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
@taking(ModelOptions)
def model_export(
    options: ModelOptions,
    out: Path = typer.Option(..., "--out", help="positions file to write (+ .taxels.csv)"),
    rows: Optional[int] = typer.Option(
        None, "--rows", help="rows in the file (default: boards x 192)"
    ),
) -> None:
    """Write the model as a positions file plus its .taxels.csv sidecar."""
    from skincal.pipeline.model_jobs import build_model, export_model

    model, layout = build_model(options.request())
    protect = tuple(
        p for p in (options.ini, options.positions, options.mirror_ini) if p is not None
    )
    text_path, side = export_model(model, layout, out, rows, protect=protect)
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
@taking(ModelOptions)
def model_plot(
    options: ModelOptions,
    out: Path = typer.Option(..., "--out", help="FILE.png (2D layout + 3D view) or FILE.html"),
) -> None:
    """Plot the layout (module outlines, module and taxel ids) and the 3D model."""
    from skincal.pipeline.model_jobs import build_model, plot_model

    if out.suffix.lower() not in (".png", ".html"):
        raise SkincalError("must end in .png or .html", path=out, field="--out")
    model, layout = build_model(options.request())
    plot_model(model, layout, out)
    console.print(f"wrote {out}")


@app.command("lint")
@taking(LintOptions)
def lint_command(options: LintOptions) -> None:
    """Cross-check layouts, positions files and URDF skin frames; report every problem."""
    from skincal.pipeline.model_jobs import lint_files

    o = options
    report = lint_files(o.ini, o.positions, o.robot, o.urdf, o.link, o.frame_pattern, not o.no_mesh)
    if options.as_json:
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
    if options.strict and report.errors:
        raise typer.Exit(1)


@robot_app.command("lint")
def robot_lint_command(
    robot: Optional[str] = typer.Option(None, "--robot", help=ROBOT_HELP),
    urdf: Optional[Path] = typer.Option(None, "--urdf", help=URDF_HELP),
    files: Optional[Path] = typer.Option(
        None, "--files", help="the robot's skinGui conf folder (default: the iCub reference files)"
    ),
    manager: str = typer.Option(
        "skinManAll.ini", "--manager", help="the skinManager configuration listing the parts"
    ),
    as_json: bool = typer.Option(False, "--json", help=JSON_HELP),
    strict: bool = typer.Option(False, "--strict", help=STRICT_HELP),
    no_mesh: bool = typer.Option(False, "--no-mesh", help="do not load the links' meshes"),
) -> None:
    """Lint every part the skinManager configuration lists: positions file, layout, URDF
    frames; one table for the robot."""
    from skincal.pipeline.robot_jobs import default_files, robot_lint_job

    parts, overall = robot_lint_job(
        files or default_files(), robot, urdf, manager, use_mesh=not no_mesh
    )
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

    _, outcomes = robot_calibrate_job(plan, out, jobs, _say)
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

    _, outcomes = run_robot_demo(out, part, views, jobs, _say)
    _robot_outcomes(outcomes, out / "calibration")


def _say(text: str) -> None:
    err_console.print(text, highlight=False, soft_wrap=True)


@synth_app.command("capture")
@taking(SynthCaptureOptions)
def synth_capture_command(options: SynthCaptureOptions) -> None:
    """Render a twin capture (capture folder + truth.json)."""
    from skincal.pipeline.progress import bars
    from skincal.pipeline.synth_jobs import synth_capture

    with bars() as progress:
        truth = synth_capture(options.request(), progress)
    seen = [len(f["visible"]) for f in truth["frames"]]
    console.print(
        f"wrote {options.out}: part {truth['part']} on {truth['link']}, "
        f"{len(truth['taxels'])} taxels, {len(seen)} views ({', '.join(map(str, seen))} "
        "visible taxels)" + (f", {len(truth['markers'])} markers" if options.markers else "")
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

    named = [p.strip() for p in parts.split(",") if p.strip()]
    rendered = CutoutScenes(named, scenes, views, parse_resolution(resolution))
    counts = synth_cutouts(out, rendered, size, seed)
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

    with bars() as progress:
        report = detect_job(inputs, out, weights, progress, method, pad_px, ini, adapt)
    taxels = sum(r["taxels"] for r in report)
    console.print(
        f"wrote {out}: {len(report)} frame(s), {taxels} taxels "
        f"({', '.join(str(r['taxels']) for r in report)} per frame)"
    )


@app.command("train")
@taking(TrainOptions)
def train_command(options: TrainOptions) -> None:
    """Train the taxel classifier from cutout folders (the twin's or labelled photos), or
    fine-tune it on a finished calibration of your own skin (--from-calibration)."""
    o = options
    if o.from_calibration is not None or o.capture is not None:
        _train_from_calibration(o.capture, o.from_calibration, o.out, o.weights, o.ini)
        return
    # checked before minutes of rendering
    config, recipe = o.config_and_recipe()
    twin_scenes = o.twin_scenes if o.twin else 0
    summary = _train_on_cutouts(list(o.cutouts or []), o.out, config, recipe, twin_scenes)
    console.print(
        f"wrote {o.out}: {o.network}, validation accuracy {summary['val_accuracy']:.4f} on "
        f"{summary['val']} cutouts; hard negatives and missed taxels per round: "
        f"{[(r['hard_negatives'], r['missed_taxels']) for r in summary['rounds']]}"
    )


def _train_from_calibration(capture, from_calibration, out, weights, ini) -> None:
    """``train --from-calibration RESULT.txt CAPTURE``: the shipped (or ``weights``) network
    fine-tuned on the calibration's taxels projected into the capture's frames."""
    from skincal.pipeline.progress import bars
    from skincal.pipeline.relabel import train_from_calibration

    if from_calibration is None or capture is None:
        raise SkincalError(
            "--from-calibration RESULT.txt and a CAPTURE go together",
            field="--from-calibration",
        )
    with bars() as progress:
        summary = train_from_calibration(from_calibration, capture, out, weights, ini, progress)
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

    saved = label_job(images, out, clicks, size)
    console.print(f"saved {saved} cutouts to {out}")


@app.command("capture")
@taking(CaptureOptions)
def capture_command(options: CaptureOptions) -> None:
    """Record a capture folder from a RealSense camera or recording."""
    from skincal.pipeline.capture_jobs import (
        DepthFilters,
        LiveSettings,
        RecordingSelection,
        capture_job,
    )
    from skincal.pipeline.synth_jobs import parse_resolution

    o = options
    default = "spatial,temporal" if o.realsense else "none"
    chosen = DepthFilters.parse(o.filters or default)
    resolution = parse_resolution(o.resolution)
    live = LiveSettings(o.serial, resolution, o.shots, o.interval, not o.no_preview)
    selection = RecordingSelection(o.every, o.sharpest, o.max_frames)
    capture = capture_job(o.out, o.realsense, o.bag, live, chosen, selection)
    k = capture.intrinsics
    console.print(f"wrote {o.out}: {len(capture.frames)} frame(s) {k.width}x{k.height}")


@app.command("calibrate")
@taking(CalibrateOptions)
def calibrate_command(options: CalibrateOptions) -> None:
    """Calibrate a skin part: taxel positions, normals and ids in the link frame."""
    from skincal.pipeline.calibrate_jobs import calibrate_job
    from skincal.pipeline.progress import bars

    request = options.request()
    with bars() as progress:
        calibration = calibrate_job(request, progress)
    for line in calibration.findings:
        console.print(f"[yellow]note:[/] {line}", highlight=False, soft_wrap=True)
    console.print(f"wrote {options.out}: {calibration.summary()}", highlight=False, soft_wrap=True)


@app.command("compare")
def compare_command(
    result: Path = typer.Argument(..., help="calibration (positions file)"),
    reference: Path = typer.Argument(
        ..., help="positions file, CSV taxel_id,x,y,z (metres), or a twin truth.json"
    ),
    ids_from: Optional[Path] = typer.Option(
        None, "--ids-from", help="twin truth.json: compare the taxels its views saw"
    ),
    as_json: bool = typer.Option(False, "--json", help=JSON_HELP),
    report: Optional[Path] = typer.Option(None, "--report", help="folder for figures"),
    max_mean_mm: Optional[float] = typer.Option(
        None, "--max-mean-mm", help="exit 1 when the mean absolute error is above this"
    ),
) -> None:
    """Per-taxel errors of a calibration against a reference (absolute, shape, wrong ids)."""
    from skincal.pipeline.compare_jobs import compare_job

    comparison, summary = compare_job(result, reference, ids_from, report)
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

    summary = run_demo(out)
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
