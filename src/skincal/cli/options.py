"""The options of ``skincal``'s commands, declared once: an option is a type alias (its type
and its typer declaration), and a long command's options are one frozen dataclass.

``taking(Options)`` turns ``command(options, **own)`` into the typer command whose options are
the dataclass's fields (in field order, before the command's own), so that the command reads
one object however many options it has. Defaults are the fields' defaults, stated once.
"""

from __future__ import annotations

import dataclasses
import functools
import inspect
import typing
from pathlib import Path
from typing import Annotated, Optional

import typer

# the options several commands share
Robot = Annotated[
    Optional[str], typer.Option("--robot", help="icub-models robot name (default iCubGazeboV2_7)")
]
Urdf = Annotated[Optional[Path], typer.Option("--urdf", help="a URDF file instead of --robot")]
Positions = Annotated[Optional[Path], typer.Option("--positions", help="a taxel positions file")]
FramePattern = Annotated[
    str,
    typer.Option(
        "--frame-pattern", help="regex naming skin module frames (group 'module' = module id)"
    ),
]
FRAME_PATTERN = r"^(?P<prefix>.+)_skin_(?P<module>\d+)$"
PartIni = Annotated[Path, typer.Option("--ini", help="skinGui .ini layout of the part")]
AsJson = Annotated[bool, typer.Option("--json", help="one JSON document on stdout")]
Strict = Annotated[bool, typer.Option("--strict", help="exit 1 when any error is found")]
Seed = Annotated[int, typer.Option("--seed")]
Resolution = Annotated[str, typer.Option("--resolution")]


def taking(options_type: type):
    """Decorator: ``command(options, **own)`` as a typer command taking ``options_type``'s
    fields as its first options and handing them over as one ``options_type``."""
    keyword = inspect.Parameter.KEYWORD_ONLY
    hints = typing.get_type_hints(options_type, include_extras=True)
    names = [f.name for f in dataclasses.fields(options_type)]
    shared = [
        inspect.Parameter(
            f.name,
            keyword,
            annotation=hints[f.name],
            default=inspect.Parameter.empty if f.default is dataclasses.MISSING else f.default,
        )
        for f in dataclasses.fields(options_type)
    ]

    def decorate(command):
        own = [
            p.replace(kind=keyword)
            for p in list(inspect.signature(command).parameters.values())[1:]
        ]

        @functools.wraps(command)
        def with_options(**values):
            options = options_type(**{name: values.pop(name) for name in names})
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

    ini: PartIni
    robot: Robot = None
    urdf: Urdf = None
    link: Annotated[
        Optional[str], typer.Option("--link", help="link whose frame the model is expressed in")
    ] = None
    positions: Positions = None
    mirror_from: Annotated[
        Optional[str], typer.Option("--mirror-from", help="opposite-side link")
    ] = None
    mirror_ini: Annotated[
        Optional[Path], typer.Option("--mirror-ini", help="opposite-side .ini")
    ] = None
    frame_pattern: FramePattern = FRAME_PATTERN
    repair: Annotated[
        bool,
        typer.Option(
            "--repair",
            help="URDF frames swapped against the layout: exchange them as the layout places "
            "them (without it the build stops and names them)",
        ),
    ] = False

    def request(self):
        """The pipeline's ``ModelRequest`` of these options."""
        from skincal.pipeline.model_jobs import ModelRequest

        return ModelRequest(**dataclasses.asdict(self))


@dataclasses.dataclass(frozen=True, kw_only=True)
class LintOptions:
    """``skincal lint``: any combination of layout, positions file and URDF frames."""

    ini: Annotated[Optional[Path], typer.Option("--ini", help="skinGui .ini layout")] = None
    positions: Positions = None
    robot: Robot = None
    urdf: Urdf = None
    link: Annotated[
        Optional[str], typer.Option("--link", help="link carrying the URDF skin frames")
    ] = None
    frame_pattern: FramePattern = FRAME_PATTERN
    as_json: AsJson = False
    strict: Strict = False
    no_mesh: Annotated[bool, typer.Option("--no-mesh", help="do not load the link mesh")] = False


@dataclasses.dataclass(frozen=True, kw_only=True)
class SynthCaptureOptions:
    """``skincal synth capture``: the part, its mounting, the render and the camera's errors."""

    part: Annotated[str, typer.Option("--part", help="named part, or a name for a custom one")] = (
        "demo"
    )
    ini: Annotated[Optional[Path], typer.Option("--ini", help="layout of a custom part")] = None
    positions: Positions = None
    model: Annotated[
        Optional[str], typer.Option("--model", help="'urdf': module frames + --ini")
    ] = None
    robot: Robot = None
    urdf: Urdf = None
    link: Annotated[
        Optional[str], typer.Option("--link", help="link whose frame the model is expressed in")
    ] = None
    views: Annotated[int, typer.Option("--views", help="views on an arc around the part")] = 3
    resolution: Annotated[str, typer.Option("--resolution", help="1280x720, 848x480, 640x480")] = (
        "1280x720"
    )
    seed: Seed = 0
    style: Annotated[
        str, typer.Option("--style", help="default, lab, clutter, glare, dim, gloss, mixed")
    ] = "default"
    remount_mm: Annotated[
        float, typer.Option("--remount-mm", help="rms in-plane shift per module")
    ] = 0.0
    remount_deg: Annotated[float, typer.Option("--remount-deg", help="rms in-plane rotation")] = 0.0
    missing: Annotated[int, typer.Option("--missing", help="modules taken off")] = 0
    dead: Annotated[int, typer.Option("--dead", help="modules mounted but silent")] = 0
    skin_thickness_mm: Annotated[
        float,
        typer.Option(
            "--skin-thickness-mm", help="the skin's height above the shell (0: painted on it)"
        ),
    ] = 0.6
    masks: Annotated[
        bool, typer.Option("--masks", help="write masks/NNNNNN_taxels.png (id + 1)")
    ] = False
    poses: Annotated[
        bool, typer.Option("--poses", help="write poses.json (known camera poses)")
    ] = False
    markers: Annotated[
        int,
        typer.Option(
            "--markers", help="ArUco markers on the link beside the skin (writes markers.csv)"
        ),
    ] = 0
    skin_look: Annotated[
        str, typer.Option("--skin-look", help="the skin's look: twin, plain, gold, copper, dark")
    ] = "twin"
    wide_look: Annotated[
        bool,
        typer.Option("--wide-look", help="draw the look widely (any hue, stains, camera quirks)"),
    ] = False
    depth_scale_error: Annotated[
        float, typer.Option("--depth-scale-error", help="depth written (1 + E) times too long")
    ] = 0.0
    depth_shift: Annotated[
        str,
        typer.Option("--depth-shift", help="DU,DV: depth misaligned against colour, pixels"),
    ] = "0,0"
    focal_error: Annotated[
        float,
        typer.Option(
            "--focal-error", help="intrinsic.json's focal lengths (1 + E) times the true ones"
        ),
    ] = 0.0
    lens: Annotated[
        Optional[str],
        typer.Option(
            "--lens", help="K1,K2,P1,P2,K3: frames through a distorting lens (brown_conrady)"
        ),
    ] = None
    undeclared_lens: Annotated[
        bool,
        typer.Option("--undeclared-lens", help="leave --lens's coefficients out of intrinsic.json"),
    ] = False
    depth_warp_mm: Annotated[
        float,
        typer.Option("--depth-warp-mm", help="a smooth depth error field up to this many mm"),
    ] = 0.0
    out: Annotated[Path, typer.Option("--out", help="capture folder to write")]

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

    capture: Annotated[
        Optional[Path],
        typer.Argument(help="--from-calibration: the capture the calibration was made from"),
    ] = None
    out: Annotated[Path, typer.Option("--out", help="weights file to write (.pt)")]
    from_calibration: Annotated[
        Optional[Path],
        typer.Option(
            "--from-calibration",
            help="fine-tune on a finished calibration (RESULT.txt, its .views.json beside it) "
            "projected into CAPTURE's frames",
        ),
    ] = None
    weights: Annotated[
        Optional[Path],
        typer.Option(
            "--weights", help="--from-calibration: weights to start from (default: shipped)"
        ),
    ] = None
    ini: Annotated[
        Optional[Path],
        typer.Option("--ini", help="--from-calibration: the part's layout, for its pad pattern"),
    ] = None
    cutouts: Annotated[
        Optional[list[Path]], typer.Option("--cutouts", help="cutout folder(s); repeat for more")
    ] = None
    twin: Annotated[bool, typer.Option("--twin", help="render twin cutouts first (seeded)")] = False
    twin_scenes: Annotated[
        int, typer.Option("--twin-scenes", help="twin scenes per training part")
    ] = 6
    network: Annotated[str, typer.Option("--network", help="mlp, cnn1 ... cnn5")] = "cnn4"
    epochs: Annotated[int, typer.Option("--epochs")] = 80
    batch: Annotated[int, typer.Option("--batch")] = 32
    lr: Annotated[float, typer.Option("--lr")] = 1e-3
    optimizer: Annotated[str, typer.Option("--optimizer", help="sgd (thesis) or adam")] = "sgd"
    schedule: Annotated[
        str,
        typer.Option("--schedule", help="learning rate: constant (thesis) or cosine to zero"),
    ] = "constant"
    bootstrap: Annotated[int, typer.Option("--bootstrap", help="hard-negative mining rounds")] = 1
    bootstrap_scenes: Annotated[int, typer.Option("--bootstrap-scenes")] = 8
    bootstrap_epochs: Annotated[int, typer.Option("--bootstrap-epochs")] = 5
    learn_gate: Annotated[bool, typer.Option("--learn-gate", help="learn the colour gate")] = False
    gate: Annotated[
        str,
        typer.Option(
            "--gate",
            help="colour gate stored with the weights: thesis (RGB box), hsv, or any (depth only)",
        ),
    ] = "thesis"
    skin_looks: Annotated[
        str,
        typer.Option(
            "--skin-looks",
            help="--twin: skin looks the scenes take in turn, drawn widely (twin,plain,gold,...)",
        ),
    ] = "twin"
    mining_gate: Annotated[
        Optional[str],
        typer.Option(
            "--mining-gate", help="gate the hard negatives are mined in (default: --gate)"
        ),
    ] = None
    verifier_scenes: Annotated[
        int,
        typer.Option(
            "--verifier-scenes",
            help="twin scenes whose candidates train the verifier (0: no verifier)",
        ),
    ] = 0
    verifier_epochs: Annotated[int, typer.Option("--verifier-epochs")] = 20
    dense_seeds: Annotated[
        int,
        typer.Option(
            "--dense-seeds",
            help="train the dense pass with this many seeds; keep the one finding most taxels",
        ),
    ] = 1
    mine_without_depth: Annotated[
        bool,
        typer.Option(
            "--mine-without-depth",
            help="mine hard negatives over the whole frame, not only inside the depth gate",
        ),
    ] = False
    colour_maps: Annotated[
        float,
        typer.Option(
            "--colour-maps",
            help="share of training windows recoloured at random (hue, polarity, contrast), 0-1",
            min=0.0,
            max=1.0,
        ),
    ] = 0.0
    seed: Seed = 0

    @property
    def looks(self) -> tuple[str, ...]:
        """``--skin-looks`` as names."""
        return tuple(name.strip() for name in self.skin_looks.split(",") if name.strip())

    def config_and_recipe(self):
        """The pipeline's ``(TrainConfig, Recipe)`` of these options, the looks checked."""
        from skincal.pipeline.train_jobs import Recipe, TrainConfig, check_skin_looks

        check_skin_looks(self.looks)
        config = TrainConfig(
            network=self.network,
            epochs=self.epochs,
            batch=self.batch,
            lr=self.lr,
            optimizer=self.optimizer,
            seed=self.seed,
            schedule=self.schedule,
            colour_maps=self.colour_maps,
        )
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

    out: Annotated[Path, typer.Option("--out", help="capture folder to write")]
    realsense: Annotated[bool, typer.Option("--realsense", help="record from a live camera")] = (
        False
    )
    bag: Annotated[
        Optional[Path],
        typer.Option("--bag", help="a RealSense recording (.bag or .db3) to convert"),
    ] = None
    serial: Annotated[Optional[str], typer.Option("--serial", help="camera serial number")] = None
    resolution: Resolution = "1280x720"
    shots: Annotated[int, typer.Option("--shots", help="headless: snapshots to take")] = 3
    interval: Annotated[
        float, typer.Option("--interval", help="headless: seconds between shots")
    ] = 2.0
    no_preview: Annotated[
        bool,
        typer.Option("--no-preview", help="no window: timed snapshots (--shots, --interval)"),
    ] = False
    filters: Annotated[
        Optional[str],
        typer.Option(
            "--filters",
            help="depth post-processing: spatial,temporal,holes or none "
            "(default: spatial,temporal live, none for recordings)",
        ),
    ] = None
    every: Annotated[int, typer.Option("--every", help="recording: keep every k-th frame")] = 1
    sharpest: Annotated[
        bool,
        typer.Option("--sharpest", help="recording: keep the sharpest frame of each second"),
    ] = False
    max_frames: Annotated[Optional[int], typer.Option("--max-frames")] = None


@dataclasses.dataclass(frozen=True, kw_only=True)
class CalibrateOptions:
    """``skincal calibrate``: the capture, the part, the detector, the prior and the anchor."""

    capture: Annotated[
        Path, typer.Argument(help="capture folder (design.md) or RealSense recording (.bag, .db3)")
    ]
    ini: PartIni
    link: Annotated[str, typer.Option("--link", help="link whose frame the taxels are given in")]
    out: Annotated[Path, typer.Option("--out", help="positions file to write (.txt)")]
    robot: Robot = None
    urdf: Urdf = None
    prior: Annotated[
        Optional[str],
        typer.Option("--prior", help="'urdf' (URDF module frames) or a positions file"),
    ] = None
    anchor: Annotated[
        str,
        typer.Option(
            "--anchor",
            help="auto, markers, prior, mesh, poses, origin "
            "(auto: origin if picked > markers > prior > poses.json > mesh)",
        ),
    ] = "auto"
    markers: Annotated[
        Optional[Path],
        typer.Option(
            "--markers",
            help="CSV marker_id,x,y,z (m, link frame) of ArUco markers on the link",
        ),
    ] = None
    pick_origin: Annotated[
        bool,
        typer.Option(
            "--pick-origin", help="last resort: click the module whose frame is the origin"
        ),
    ] = False
    origin_module: Annotated[
        Optional[int],
        typer.Option(
            "--origin-module", help="the origin module's id (--pick-origin without a window)"
        ),
    ] = None
    rerun: Annotated[
        Optional[Path],
        typer.Option("--rerun", help="also log images, depth, detections and taxels to FILE.rrd"),
    ] = None
    report: Annotated[
        Optional[Path], typer.Option("--report", help="folder for figures + numbers")
    ] = None
    no_fill: Annotated[
        bool,
        typer.Option("--no-fill", help="only measured taxels (no layout fill of unseen pads)"),
    ] = False
    skin_thickness_mm: Annotated[
        Optional[float],
        typer.Option("--skin-thickness-mm", help="skin above the link's CAD surface (default 0.6)"),
    ] = None
    weights: Annotated[
        Optional[Path],
        typer.Option("--weights", help="detector weights file, or shipped: default, any-look"),
    ] = None
    method: Annotated[
        str,
        typer.Option(
            "--method",
            help="detector: network (trained weights) or geometry (round pads on a lattice)",
        ),
    ] = "network"
    detections: Annotated[
        Optional[Path],
        typer.Option(
            "--detections",
            help="your own 2D detections: DIR/NNNNNN.csv per frame (u,v[,score,kind])",
        ),
    ] = None
    adapt: Annotated[
        Optional[bool],
        typer.Option(
            "--adapt/--no-adapt",
            help="fine-tune the network on the detector's pads, and again on the calibration's "
            "own taxels, and calibrate again (default: the second pass when the first one "
            "misses 5 % of the pads the views show)",
        ),
    ] = None
    depth_scale: Annotated[
        str,
        typer.Option(
            "--depth-scale",
            help="correct the depth scale by the pads' pitch: auto (when clearly off), pitch "
            "(always), given (never)",
        ),
    ] = "auto"

    def request(self):
        """The pipeline's ``CalibrateRequest`` of these options (lengths in metres)."""
        from skincal.pipeline.calibrate_jobs import CalibrateRequest

        given = dataclasses.asdict(self)
        fill = not given.pop("no_fill")
        thickness_mm = given.pop("skin_thickness_mm")
        thickness_m = None if thickness_mm is None else thickness_mm * 1e-3
        return CalibrateRequest(**given, fill=fill, skin_thickness_m=thickness_m)
