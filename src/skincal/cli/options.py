"""The options of ``skincal``'s long commands, declared once: one frozen dataclass per command,
one field per option (its type, its default, its help), in ``--help`` order.

A field is made by ``option`` or ``argument``; the option's flag is the field's name with
dashes (``skin_thickness_mm``: ``--skin-thickness-mm``) unless ``flag`` says otherwise.
``taking(Options)`` turns ``command(options, **own)`` into the typer command with those
options (before the command's own), so that the command reads one object however many
options it has.
"""

from __future__ import annotations

import dataclasses
import functools
import inspect
import typing
from pathlib import Path
from typing import Optional

import typer

# the help of options several commands take
ROBOT_HELP = "icub-models robot name (default iCubGazeboV2_7)"
URDF_HELP = "a URDF file instead of --robot"
POSITIONS_HELP = "a taxel positions file"
FRAME_PATTERN_HELP = "regex naming skin module frames (group 'module' = module id)"
JSON_HELP = "one JSON document on stdout"
STRICT_HELP = "exit 1 when any error is found"
FRAME_PATTERN = r"^(?P<prefix>.+)_skin_(?P<module>\d+)$"


def _cli_field(default, cli: dict):
    """A dataclass field carrying its command-line declaration ``cli`` (``default`` ``...``:
    required, no default)."""
    if default is ...:
        return dataclasses.field(metadata={"cli": cli})
    return dataclasses.field(default=default, metadata={"cli": cli})


def option(default=..., *, help: str | None = None, flag: str | None = None, **click):
    """A dataclass field that is a command-line option: ``default`` (``...``: required),
    ``help``, ``flag`` (default: the field's name with dashes) and typer's other settings
    (``min``, ``max``)."""
    return _cli_field(default, {"kind": "option", "help": help, "flag": flag, "click": click})


def argument(default=..., *, help: str | None = None):
    """A dataclass field that is a positional argument (``default`` ``...``: required)."""
    return _cli_field(default, {"kind": "argument", "help": help})


def _typer_parameter(field: dataclasses.Field, annotation) -> inspect.Parameter:
    """The keyword parameter typer reads for ``field`` (made by ``option`` or ``argument``)."""
    cli = field.metadata["cli"]
    default = ... if field.default is dataclasses.MISSING else field.default
    if cli["kind"] == "argument":
        info = typer.Argument(default, help=cli["help"])
    else:
        flag = cli["flag"] or "--" + field.name.replace("_", "-")
        info = typer.Option(default, flag, help=cli["help"], **cli["click"])
    return inspect.Parameter(
        field.name, inspect.Parameter.KEYWORD_ONLY, default=info, annotation=annotation
    )


def taking(options_type: type):
    """Decorator: ``command(options, **own)`` as a typer command taking ``options_type``'s
    fields as its first options and handing them over as one ``options_type``."""
    hints = typing.get_type_hints(options_type)
    fields = dataclasses.fields(options_type)
    shared = [_typer_parameter(f, hints[f.name]) for f in fields]

    def decorate(command):
        own = [
            p.replace(kind=inspect.Parameter.KEYWORD_ONLY)
            for p in list(inspect.signature(command).parameters.values())[1:]
        ]

        @functools.wraps(command)
        def with_options(**values):
            options = options_type(**{f.name: values.pop(f.name) for f in fields})
            return command(options, **values)

        # typer reads the signature, and resolves the own options' annotations (text) in the
        # command's module through __wrapped__
        with_options.__signature__ = inspect.Signature(shared + own, return_annotation=None)
        with_options.__annotations__ = {p.name: p.annotation for p in shared + own}
        return with_options

    return decorate


@dataclasses.dataclass(frozen=True, kw_only=True)
class ModelOptions:
    """``skincal model ...``: where the part's model comes from."""

    ini: Path = option(help="skinGui .ini layout of the part")
    robot: Optional[str] = option(None, help=ROBOT_HELP)
    urdf: Optional[Path] = option(None, help=URDF_HELP)
    link: Optional[str] = option(None, help="link whose frame the model is expressed in")
    positions: Optional[Path] = option(None, help=POSITIONS_HELP)
    mirror_from: Optional[str] = option(None, help="opposite-side link")
    mirror_ini: Optional[Path] = option(None, help="opposite-side .ini")
    frame_pattern: str = option(FRAME_PATTERN, help=FRAME_PATTERN_HELP)
    repair: bool = option(
        False,
        help="URDF frames swapped against the layout: exchange them as the layout places them "
        "(without it the build stops and names them)",
    )

    def request(self):
        """The pipeline's ``ModelRequest`` of these options."""
        from skincal.pipeline.model_jobs import ModelRequest

        return ModelRequest(**dataclasses.asdict(self))


@dataclasses.dataclass(frozen=True, kw_only=True)
class LintOptions:
    """``skincal lint``: any combination of layout, positions file and URDF frames."""

    ini: Optional[Path] = option(None, help="skinGui .ini layout")
    positions: Optional[Path] = option(None, help=POSITIONS_HELP)
    robot: Optional[str] = option(None, help=ROBOT_HELP)
    urdf: Optional[Path] = option(None, help=URDF_HELP)
    link: Optional[str] = option(None, help="link carrying the URDF skin frames")
    frame_pattern: str = option(FRAME_PATTERN, help=FRAME_PATTERN_HELP)
    as_json: bool = option(False, help=JSON_HELP, flag="--json")
    strict: bool = option(False, help=STRICT_HELP)
    no_mesh: bool = option(False, help="do not load the link mesh")


@dataclasses.dataclass(frozen=True, kw_only=True)
class SynthCaptureOptions:
    """``skincal synth capture``: the part, its mounting, the render and the camera's errors."""

    part: str = option("demo", help="named part, or a name for a custom one")
    ini: Optional[Path] = option(None, help="layout of a custom part")
    positions: Optional[Path] = option(None, help=POSITIONS_HELP)
    model: Optional[str] = option(None, help="'urdf': module frames + --ini")
    robot: Optional[str] = option(None, help=ROBOT_HELP)
    urdf: Optional[Path] = option(None, help=URDF_HELP)
    link: Optional[str] = option(None, help="link whose frame the model is expressed in")
    views: int = option(3, help="views on an arc around the part")
    resolution: str = option("1280x720", help="1280x720, 848x480, 640x480")
    seed: int = option(0)
    style: str = option("default", help="default, lab, clutter, glare, dim, gloss, mixed")
    remount_mm: float = option(0.0, help="rms in-plane shift per module")
    remount_deg: float = option(0.0, help="rms in-plane rotation")
    missing: int = option(0, help="modules taken off")
    dead: int = option(0, help="modules mounted but silent")
    skin_thickness_mm: float = option(
        0.6, help="the skin's height above the shell (0: painted on it)"
    )
    masks: bool = option(False, help="write masks/NNNNNN_taxels.png (id + 1)")
    poses: bool = option(False, help="write poses.json (known camera poses)")
    markers: int = option(0, help="ArUco markers on the link beside the skin (writes markers.csv)")
    skin_look: str = option("twin", help="the skin's look: twin, plain, gold, copper, dark")
    wide_look: bool = option(False, help="draw the look widely (any hue, stains, camera quirks)")
    depth_scale_error: float = option(0.0, help="depth written (1 + E) times too long")
    depth_shift: str = option("0,0", help="DU,DV: depth misaligned against colour, pixels")
    focal_error: float = option(
        0.0, help="intrinsic.json's focal lengths (1 + E) times the true ones"
    )
    lens: Optional[str] = option(
        None, help="K1,K2,P1,P2,K3: frames through a distorting lens (brown_conrady)"
    )
    undeclared_lens: bool = option(False, help="leave --lens's coefficients out of intrinsic.json")
    depth_warp_mm: float = option(0.0, help="a smooth depth error field up to this many mm")
    out: Path = option(help="capture folder to write")

    def request(self):
        """The pipeline's ``SynthCaptureRequest`` of these options (the camera's errors
        checked, as ``synth_jobs.camera_errors_of`` does)."""
        from skincal.pipeline.synth_jobs import (
            RenderSettings,
            SynthCaptureRequest,
            Variant,
            camera_errors_of,
            parse_resolution,
        )

        errors = camera_errors_of(
            self.depth_scale_error,
            self.depth_shift,
            self.focal_error,
            self.lens,
            self.undeclared_lens,
            self.depth_warp_mm,
            self.seed,
        )
        variant = Variant(
            self.remount_mm, self.remount_deg, self.missing, self.dead, self.skin_thickness_mm
        )
        render = RenderSettings(
            self.views,
            parse_resolution(self.resolution),
            self.seed,
            self.style,
            variant,
            self.markers,
            self.skin_look,
            self.wide_look,
        )
        return SynthCaptureRequest(
            self.out,
            self.part,
            self.ini,
            self.positions,
            self.link,
            self.model,
            render,
            self.masks,
            self.poses,
            errors,
            self.robot,
            self.urdf,
        )


@dataclasses.dataclass(frozen=True, kw_only=True)
class TrainOptions:
    """``skincal train``: the cutouts and the recipe, or a calibration to fine-tune on."""

    capture: Optional[Path] = argument(
        None, help="--from-calibration: the capture the calibration was made from"
    )
    out: Path = option(help="weights file to write (.pt)")
    from_calibration: Optional[Path] = option(
        None,
        help="fine-tune on a finished calibration (RESULT.txt, its .views.json beside it) "
        "projected into CAPTURE's frames",
    )
    weights: Optional[Path] = option(
        None, help="--from-calibration: weights to start from (default: shipped)"
    )
    ini: Optional[Path] = option(
        None, help="--from-calibration: the part's layout, for its pad pattern"
    )
    cutouts: Optional[list[Path]] = option(None, help="cutout folder(s); repeat for more")
    twin: bool = option(False, help="render twin cutouts first (seeded)")
    twin_scenes: int = option(6, help="twin scenes per training part")
    network: str = option("cnn4", help="mlp, cnn1 ... cnn5")
    epochs: int = option(80)
    batch: int = option(32)
    lr: float = option(0.001)
    optimizer: str = option("sgd", help="sgd (thesis) or adam")
    schedule: str = option("constant", help="learning rate: constant (thesis) or cosine to zero")
    bootstrap: int = option(1, help="hard-negative mining rounds")
    bootstrap_scenes: int = option(8)
    bootstrap_epochs: int = option(5)
    learn_gate: bool = option(False, help="learn the colour gate")
    gate: str = option(
        "thesis",
        help="colour gate stored with the weights: thesis (RGB box), hsv, or any (depth only)",
    )
    skin_looks: str = option(
        "twin",
        help="--twin: skin looks the scenes take in turn, drawn widely (twin,plain,gold,...)",
    )
    mining_gate: Optional[str] = option(
        None, help="gate the hard negatives are mined in (default: --gate)"
    )
    verifier_scenes: int = option(
        0, help="twin scenes whose candidates train the verifier (0: no verifier)"
    )
    verifier_epochs: int = option(20)
    dense_seeds: int = option(
        1, help="train the dense pass with this many seeds; keep the one finding most taxels"
    )
    mine_without_depth: bool = option(
        False, help="mine hard negatives over the whole frame, not only inside the depth gate"
    )
    colour_maps: float = option(
        0.0,
        help="share of training windows recoloured at random (hue, polarity, contrast), 0-1",
        min=0.0,
        max=1.0,
    )
    seed: int = option(0)

    @property
    def looks(self) -> tuple[str, ...]:
        """``--skin-looks`` as names."""
        return tuple(name.strip() for name in self.skin_looks.split(",") if name.strip())

    def config_and_recipe(self):
        """The pipeline's ``(TrainConfig, Recipe)`` of these options, the looks checked."""
        from skincal.pipeline.train_jobs import Recipe, TrainConfig, check_skin_looks

        check_skin_looks(self.looks)
        # the config's fields are named as the options are
        named = ("network", "epochs", "batch", "lr", "optimizer", "seed", "schedule", "colour_maps")
        config = TrainConfig(**{name: getattr(self, name) for name in named})
        recipe = Recipe(
            bootstrap_rounds=self.bootstrap,
            bootstrap_scenes=self.bootstrap_scenes,
            bootstrap_epochs=self.bootstrap_epochs,
            learn_gate=self.learn_gate,
            gate_name=self.gate,
            mining_gate_name=self.mining_gate,
            verifier_scenes=self.verifier_scenes,
            verifier_epochs=self.verifier_epochs,
            dense_seeds=self.dense_seeds,
            skin_looks=self.looks,
            mine_without_depth=self.mine_without_depth,
        )
        return config, recipe


@dataclasses.dataclass(frozen=True, kw_only=True)
class CaptureOptions:
    """``skincal capture``: a live camera or a recording, and what to keep of it."""

    out: Path = option(help="capture folder to write")
    realsense: bool = option(False, help="record from a live camera")
    bag: Optional[Path] = option(None, help="a RealSense recording (.bag or .db3) to convert")
    serial: Optional[str] = option(None, help="camera serial number")
    resolution: str = option("1280x720")
    shots: int = option(3, help="headless: snapshots to take")
    interval: float = option(2.0, help="headless: seconds between shots")
    no_preview: bool = option(False, help="no window: timed snapshots (--shots, --interval)")
    filters: Optional[str] = option(
        None,
        help="depth post-processing: spatial,temporal,holes or none (default: spatial,temporal "
        "live, none for recordings)",
    )
    every: int = option(1, help="recording: keep every k-th frame")
    sharpest: bool = option(False, help="recording: keep the sharpest frame of each second")
    max_frames: Optional[int] = option(None)


@dataclasses.dataclass(frozen=True, kw_only=True)
class CalibrateOptions:
    """``skincal calibrate``: the capture, the part, the detector, the prior and the anchor."""

    capture: Path = argument(help="capture folder (design.md) or RealSense recording (.bag, .db3)")
    ini: Path = option(help="skinGui .ini layout of the part")
    link: str = option(help="link whose frame the taxels are given in")
    out: Path = option(help="positions file to write (.txt)")
    robot: Optional[str] = option(None, help=ROBOT_HELP)
    urdf: Optional[Path] = option(None, help=URDF_HELP)
    prior: Optional[str] = option(None, help="'urdf' (URDF module frames) or a positions file")
    anchor: str = option(
        "auto",
        help="auto, markers, prior, mesh, poses, origin (auto: origin if picked > markers > prior "
        "> poses.json > mesh)",
    )
    markers: Optional[Path] = option(
        None, help="CSV marker_id,x,y,z (m, link frame) of ArUco markers on the link"
    )
    pick_origin: bool = option(
        False, help="last resort: click the module whose frame is the origin"
    )
    origin_module: Optional[int] = option(
        None, help="the origin module's id (--pick-origin without a window)"
    )
    rerun: Optional[Path] = option(
        None, help="also log images, depth, detections and taxels to FILE.rrd"
    )
    report: Optional[Path] = option(None, help="folder for figures + numbers")
    no_fill: bool = option(False, help="only measured taxels (no layout fill of unseen pads)")
    skin_thickness_mm: Optional[float] = option(
        None, help="skin above the link's CAD surface (default 0.6)"
    )
    weights: Optional[Path] = option(
        None, help="detector weights file, or shipped: default, any-look"
    )
    method: str = option(
        "network", help="detector: network (trained weights) or geometry (round pads on a lattice)"
    )
    detections: Optional[Path] = option(
        None, help="your own 2D detections: DIR/NNNNNN.csv per frame (u,v[,score,kind])"
    )
    adapt: Optional[bool] = option(
        None,
        help="fine-tune the network on the detector's pads, and again on the calibration's own "
        "taxels, and calibrate again (default: the second pass when the first one misses 5 % "
        "of the pads the views show)",
        flag="--adapt/--no-adapt",
    )
    depth_scale: str = option(
        "auto",
        help="correct the depth scale by the pads' pitch: auto (when clearly off), pitch (always),"
        " given (never)",
    )

    def request(self):
        """The pipeline's ``CalibrateRequest`` of these options (lengths in metres)."""
        from skincal.pipeline.calibrate_jobs import CalibrateRequest

        given = dataclasses.asdict(self)
        fill = not given.pop("no_fill")
        thickness_mm = given.pop("skin_thickness_mm")
        thickness_m = None if thickness_mm is None else thickness_mm * 1e-3
        return CalibrateRequest(**given, fill=fill, skin_thickness_m=thickness_m)
