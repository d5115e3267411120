"""The taxel detector: gates, one dense pass of the classifier over the skin's region, peaks.

``Detections``: ``uv`` (N, 2) float64 pixels (OpenCV convention: pixel centres at integers),
``score`` (N,) in [0, 1], ``kind`` (N,) ``"taxel"`` or ``"thermal"``. Nothing found is an
empty (0, 2) array, not None.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path

import numpy as np

from skincal.detect import glare, lattice
from skincal.detect.filters import (
    RGB_THESIS,
    ColorGate,
    candidate_mask,
    depth_gate,
    depth_range_auto,
)
from skincal.detect.peaks import find_peaks, subpixel, suppress_close, toward_nearest_peak
from skincal.errors import SkincalError
from skincal.validate import check_rgb

WINDOW_CENTRE = 7.5  # a 16 px window with top-left (x, y) is centred at (x + 7.5, y + 7.5)
DEFAULT_NMS_PX = 4.0
# NMS radius as a fraction of the pad pitch in pixels: neighbouring pads seen at 60 degrees
# incidence are half a pitch apart in the image, so the radius must stay well below that
NMS_PITCH_FRACTION = 0.33
# Detections of a kind are kept only with taxel detections around them: kind -> (radius in pad
# pitches, least count of other taxel detections). A thermal pad sits among its module's
# taxels (on training-part frames 94 % of the right thermal detections have 3 within 0.8
# pitches, 21 % of the wrong ones: traces, gaps, clutter). A taxel sits in a sheet of taxels,
# with several within 2 pitches even at a module's corner; the false detections that pass both
# networks on clutter and plain green textures come one or two together (requiring 3 removed
# 40 % of the false detections on training-part frames, and no right one).
NEIGHBOUR_RULES = {"thermal": (0.8, 3), "taxel": (2.0, 3)}
# With a verifier to judge them, a taxel candidate is any 3 x 3 maximum (then no two within
# the NMS radius): at grazing incidence two pads' scores merge into a ridge, and the weaker pad
# is no maximum of the square around the NMS disc although it lies outside the disc.
CANDIDATE_LOCAL_PX = 3
# The verifier's veto is limited: a candidate the dense pass scores at least this high is a
# taxel whatever the verifier says. The verifier rejects some plainly visible pads on brightly
# lit modules under `mixed`, a look it was not trained on; on the tuning frames 0.98 kept one
# more taxel and no false detection, 0.95 two more and four false ones.
SURE_DENSE_SCORE = 0.98
# Step 9, the lattice (``detect.lattice``). A lattice point predicted along two lines, where
# no detection is, is a taxel when the mean of the two networks' scores there reaches this:
# the lattice is evidence a free candidate lacks (on the seven 16-frame benchmark sets: 0.6
# found 9 more taxels, 0.5 40 more for 3 more false detections; 3 lines at 0.5: 21 more)
LATTICE_THRESHOLD = 0.5
# ... and a taxel detection scoring under this that no line through two others predicts lies
# between pads: dropped (on the same sets, after the lattice points above: 0.7 removed 24
# false detections for 10 taxels, 0.75 31 for 18, 0.8 38 for 26; on the tuning frames 0.75
# removed 11 for none)
OFF_LATTICE_SCORE = 0.75
# Step 10, the centre: a taxel detection's place comes from the verifier's offsets (or step 8's
# disc, step 9's lattice); the dense pass's own sub-pixel peak is a second estimate of the same
# centre, with errors of its own. Each taxel detection moves this share of the way to the
# nearest 3 x 3 maximum of the dense pass's taxel map scoring above the floor within the
# radius (on the tuning frames and six 16-frame sets, misses + false detections: 467 without;
# shares 0.2-0.5 from a floor of 0.1-0.5, 433-446; floors of 0.7 and 0.9, 452 and 459)
PEAK_SHARE = 0.3
PEAK_MIN_SCORE = 0.5
PEAK_PITCHES = 0.4
# the steps after the networks' scores, each a ``DetectorSettings`` flag: the neighbour rule,
# the clipped pads, the lattice rules (step 9) and the centring on peaks (step 10)
LATER_RULES = ("neighbour_rule", "clipped_pads", "lattice_rules", "peak_centring")


@dataclass(frozen=True)
class Detections:
    uv: np.ndarray
    score: np.ndarray
    kind: np.ndarray

    def __len__(self) -> int:
        return len(self.uv)

    @classmethod
    def empty(cls) -> Detections:
        return cls(np.zeros((0, 2)), np.zeros(0), np.zeros(0, dtype="<U7"))

    def of_kind(self, kind: str) -> Detections:
        keep = self.kind == kind
        return Detections(self.uv[keep], self.score[keep], self.kind[keep])


class FrameDetections:
    """Detections already made for each frame of a capture (``found`` per colour image of
    ``colors``), served in a detector's call shape: ``detect(color, ...)`` answers for the
    very array of one of those frames."""

    def __init__(self, colors: list, found: list):
        self._colors = list(colors)
        self._found = list(found)

    def detect(self, color, depth=None, fx=None) -> Detections:
        for known, found in zip(self._colors, self._found, strict=True):
            if known is color:
                return found
        raise SkincalError("detections asked for a frame not in the capture")


# The weights shipped in the package, by the name ``--weights`` takes: ``default`` (the twin's
# own look, with a colour gate and a verifier) and ``any-look`` (every look of the twin drawn
# widely and recoloured, no colour gate, a verifier; ``make weights-any-look``)
SHIPPED_WEIGHTS = {"default": "default.pt", "any-look": "any_look.pt"}


def default_weights_path() -> Path:
    return shipped_weights_path("default")


def shipped_weights_path(name: str) -> Path:
    """The file of the shipped weights called ``name`` (``SHIPPED_WEIGHTS``)."""
    if name not in SHIPPED_WEIGHTS:
        raise SkincalError(
            f"no shipped weights called '{name}' ({', '.join(SHIPPED_WEIGHTS)})", field="--weights"
        )
    return Path(str(resources.files("skincal.detect") / "weights" / SHIPPED_WEIGHTS[name]))


def weights_path(path: str | Path | None) -> Path:
    """``path`` as a weights file: None is the default weights; a shipped name
    (``SHIPPED_WEIGHTS``) that is no file here is the shipped file of that name."""
    if path is None or str(path) == "":
        return default_weights_path()
    if str(path) in SHIPPED_WEIGHTS and not Path(path).exists():
        return shipped_weights_path(str(path))
    return Path(path)


def regions(
    mask: np.ndarray, margin: int = 8, min_area: int = 16
) -> list[tuple[int, int, int, int]]:
    """Bounding boxes (x0, y0, x1, y1) of ``mask``'s components, grown by ``margin`` and
    merged where they overlap."""
    import cv2

    count, _, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    h, w = mask.shape
    boxes = []
    for x, y, bw, bh, area in stats[1:count]:
        if area >= min_area:
            boxes.append(
                [
                    max(0, x - margin),
                    max(0, y - margin),
                    min(w, x + bw + margin),
                    min(h, y + bh + margin),
                ]
            )
    merged = True
    while merged and len(boxes) > 1:
        merged = False
        for i in range(len(boxes)):
            for j in range(i + 1, len(boxes)):
                a, b = boxes[i], boxes[j]
                if a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]:
                    boxes[i] = [min(a[0], b[0]), min(a[1], b[1]), max(a[2], b[2]), max(a[3], b[3])]
                    boxes.pop(j)
                    merged = True
                    break
            if merged:
                break
    return [tuple(int(v) for v in b) for b in boxes]


def dense_skin_regions(
    uv,
    kind,
    mask,
    depth,
    pitch_px,
    jump_m: float = 0.01,
    min_taxels: int = 3,
    min_density: float = 0.15,
) -> np.ndarray:
    """(N,) bool: detections in gated regions that look like skin.

    The gated area is cut along depth jumps (a green object behind the part is another
    surface), and a region must hold taxel detections as densely as a skin sheet does (a
    module holds 10 taxels in about 7.6 pitch^2): green clutter and textures hold a few.
    """
    import cv2

    d = depth.astype(np.float32)
    jump = np.zeros(mask.shape, bool)
    for dy, dx in ((0, 1), (1, 0)):
        a, b = d[: d.shape[0] - dy, : d.shape[1] - dx], d[dy:, dx:]
        edge = (a > 0) & (b > 0) & (np.abs(a - b) > jump_m)
        jump[: d.shape[0] - dy, : d.shape[1] - dx] |= edge
    count, labels = cv2.connectedComponents((mask & ~jump).astype(np.uint8), connectivity=4)
    ij = np.clip(np.round(uv).astype(int), 0, [mask.shape[1] - 1, mask.shape[0] - 1])
    region = labels[ij[:, 1], ij[:, 0]]
    areas = np.bincount(labels.ravel(), minlength=count)
    taxels = np.bincount(region[kind == "taxel"], minlength=count)
    density = taxels / np.maximum(areas / pitch_px**2, 1e-9)
    good = (taxels >= min_taxels) & (density >= min_density)
    good[0] = True  # outside every region (detections on a jump pixel): no evidence either way
    return good[region]


def among_taxels(
    uv: np.ndarray,
    kind: np.ndarray,
    pitch_px: float,
    of_kind: str,
    pitches: float | None = None,
    min_taxels: int | None = None,
) -> np.ndarray:
    """(N,) bool: every detection not of ``of_kind``, and those of it with at least
    ``min_taxels`` other taxel detections within ``pitches`` pad pitches (``uv`` (N, 2)
    pixels, ``kind`` (N,); defaults from ``NEIGHBOUR_RULES[of_kind]``)."""
    default_pitches, default_count = NEIGHBOUR_RULES[of_kind]
    pitches = default_pitches if pitches is None else pitches
    min_taxels = default_count if min_taxels is None else min_taxels
    keep = np.ones(len(uv), bool)
    tested = np.flatnonzero(kind == of_kind)
    taxels = uv[kind == "taxel"]
    if not len(tested):
        return keep
    if not len(taxels):
        keep[tested] = min_taxels <= 0
        return keep
    from scipy.spatial import cKDTree

    near = cKDTree(taxels).query_ball_point(uv[tested], pitches * pitch_px, return_length=True)
    itself = 1 if of_kind == "taxel" else 0
    keep[tested] = np.asarray(near) - itself >= min_taxels
    return keep


def _one_kind_per_pad(uv: np.ndarray, score: np.ndarray, kind: np.ndarray, radius: float):
    """(N,) bool: where a taxel peak and a thermal peak of ``uv`` (N, 2) lie within half of
    ``radius`` pixels, only the stronger (``score``) stays: a pad is one kind."""
    keep = np.ones(len(uv), bool)
    taxels = np.flatnonzero(kind == "taxel")
    for i in np.flatnonzero(kind == "thermal"):
        near = taxels[np.linalg.norm(uv[taxels] - uv[i], axis=1) < 0.5 * radius]
        if len(near):
            j = near[np.argmax(score[near])]
            if score[i] > score[j]:
                keep[j] = False
            else:
                keep[i] = False
    return keep


@dataclass(frozen=True)
class DetectorSettings:
    """A ``TaxelDetector``'s thresholds, gates and steps (how they work together: the
    ``TaxelDetector``'s docstring). Scores are probabilities in [0, 1]; a threshold left None
    falls back on ``threshold``."""

    # the least score of a detection (with a verifier: of the mean of the two networks')
    threshold: float = 0.5
    # the colour gate the dense pass is limited to (grown); None: the whole frame
    gate: ColorGate | None = RGB_THESIS
    # with depth, the depth gate too (``filters.depth_gate``: the nearest strong surface)
    use_depth_gate: bool = True
    # with depth, only detections in gated regions as dense in taxels as skin
    # (``dense_skin_regions``)
    region_filter: bool = True
    # with a verifier, the dense pass's least score for a taxel candidate (None: ``threshold``)
    candidate_threshold: float | None = None
    # how many times a verifier that learnt offsets moves a candidate onto its pad's centre
    refine_steps: int = 2
    # a taxel needs other taxel detections around it (``NEIGHBOUR_RULES["taxel"]``)
    neighbour_rule: bool = True
    # pads clipped to white found as bright discs, then washed-out ones from the lattice
    # (``detect.glare``, ``detect.lattice``)
    clipped_pads: bool = True
    # step 9: lattice points taken, weak taxels off the lattice dropped (``_lattice_step``)
    lattice_rules: bool = True
    # step 10, with a verifier: taxels moved ``PEAK_SHARE`` of the way to the dense peak
    peak_centring: bool = True
    # the least score of a taxel candidate past the verifier's reach, which has the dense
    # pass's score alone (None: ``threshold``)
    unverified_threshold: float | None = None
    # a candidate the dense pass scores at least this high is a taxel whatever the verifier
    # says (None: the verifier always has its say)
    sure_threshold: float | None = SURE_DENSE_SCORE
    # the skin's pad pitch in metres, for the pitch in pixels from depth and ``fx`` (None:
    # unknown, ``DEFAULT_NMS_PX``)
    pad_pitch_m: float | None = None

    def scores_alone(self, **changes) -> DetectorSettings:
        """These settings with the rules after the networks' scores off (``LATER_RULES``),
        then ``changes`` (fields of these settings)."""
        return replace(self, **{**dict.fromkeys(LATER_RULES, False), **changes})


class TaxelDetector:
    """A trained network, densified, with its gates and peak settings (``settings``,
    ``DetectorSettings``); optionally a verifier (``detect.verify``) that rescores the dense
    pass's taxel candidates on their neighbourhood.

    Without a verifier a taxel is a peak scoring above ``threshold``. With one, peaks above
    ``candidate_threshold`` (every 3 x 3 maximum, ``CANDIDATE_LOCAL_PX``) are candidates,
    and a taxel is a candidate whose mean of the two scores is above ``threshold`` (a
    candidate too near the border for the verifier keeps its first score and must pass
    ``unverified_threshold``, the dense pass alone's); one the dense pass scores at least
    ``sure_threshold`` is a taxel whatever the verifier says, with the higher of the two
    (``None``: the verifier always has its say). A verifier that learnt offsets
    (``networks.VERIFIER_OUTPUTS``) first moves
    each candidate ``refine_steps`` times to where it says the pad's centre is and scores it
    there; candidates that land on the same pad leave the stronger one. With
    ``neighbour_rule``, a taxel needs other taxel detections around it. With ``clipped_pads``,
    pads a highlight clipped to near white, which the network passes over, are found as
    bright discs among the other pads (``detect.glare``); their score rises from
    ``threshold`` at the least contrast accepted towards 1; then taxels washed out past any
    disc are inferred from the lattice of those found (``detect.lattice``), with the score
    ``threshold``: they are predicted, not seen. With ``lattice_rules``, lattice points along
    two lines that both networks score well enough there are taxels too, weak taxel
    detections off the lattice are dropped, and taxel detections under glare move halfway
    onto the lattice (``_lattice_step``). With ``peak_centring`` and a verifier, every taxel
    detection then moves ``PEAK_SHARE`` of the way to the dense pass's nearest peak
    (``peaks.toward_nearest_peak``). Thermal pads are peaks above
    ``threshold`` with taxel detections around them (``among_taxels``, ``NEIGHBOUR_RULES``).
    """

    def __init__(
        self,
        network,
        name: str = "",
        verifier=None,
        settings: DetectorSettings = DetectorSettings(),
    ):
        from skincal.detect.dense import densify

        self.network = network.eval()
        self.dense = densify(self.network)
        self.name = name
        self.verifier = None if verifier is None else verifier.eval()
        self.settings = settings

    @property
    def threshold(self) -> float:
        """``settings.threshold``: the least score of a detection."""
        return self.settings.threshold

    @property
    def gate(self) -> ColorGate | None:
        """``settings.gate``: the colour gate (None: the whole frame)."""
        return self.settings.gate

    @property
    def pad_pitch_m(self) -> float | None:
        """``settings.pad_pitch_m``: the skin's pad pitch in metres (None: unknown)."""
        return self.settings.pad_pitch_m

    @property
    def candidate_threshold(self) -> float:
        """The dense pass's peak threshold: ``threshold`` itself when there is no verifier."""
        if self.verifier is None or self.settings.candidate_threshold is None:
            return self.threshold
        return self.settings.candidate_threshold

    @property
    def unverified_threshold(self) -> float:
        """The threshold for a taxel candidate too near the border for the verifier's window:
        it has the dense pass's score alone, so it is judged as the dense pass alone is
        (``threshold`` where no other is given)."""
        if self.settings.unverified_threshold is None:
            return self.threshold
        return self.settings.unverified_threshold

    @classmethod
    def load(cls, path: str | Path | None = None, **kwargs) -> TaxelDetector:
        """Weights from ``path`` (default: the ones shipped in the package; a shipped name,
        ``SHIPPED_WEIGHTS``, for the others); local files only.
        ``use_verifier=False`` leaves the verifier out (the dense pass alone, at its own
        threshold); ``verifier`` stands for the file's; other keywords
        (``DetectorSettings``' fields) override the file's settings."""
        from skincal.detect.networks import build_network
        from skincal.detect.weights_file import read_weights

        path = weights_path(path)
        data = read_weights(path)
        network = build_network(data["network"])
        network.load_state_dict(data["state_dict"])
        meta = data.get("meta", {})
        verifier_given = "verifier" in kwargs
        verifier = kwargs.pop("verifier", None)
        if kwargs.pop("use_verifier", True) is False:
            alone = meta.get("threshold_without_verifier", meta.get("threshold", 0.5))
            kwargs.setdefault("threshold", float(alone))
        elif "verifier" in data and not verifier_given:
            verifier = build_network(
                data["verifier"]["network"], data["verifier"].get("outputs", 2)
            )
            verifier.load_state_dict(data["verifier"]["state_dict"])
            kwargs.setdefault("candidate_threshold", float(meta["candidate_threshold"]))
            if "threshold_without_verifier" in meta:
                kwargs.setdefault("unverified_threshold", float(meta["threshold_without_verifier"]))
        gate = meta.get("color_gate")
        if gate is not None and "gate" not in kwargs:
            kwargs["gate"] = ColorGate(gate["space"], tuple(gate["low"]), tuple(gate["high"]))
        if "threshold" in meta and "threshold" not in kwargs:
            kwargs["threshold"] = float(meta["threshold"])
        if "pad_pitch_m" in meta:
            kwargs.setdefault("pad_pitch_m", float(meta["pad_pitch_m"]))
        return cls(network, data["network"], verifier, DetectorSettings(**kwargs))

    def gate_mask(self, color: np.ndarray, depth: np.ndarray | None = None) -> np.ndarray:
        """(H, W) bool: the pixels the dense pass covers (the gates, grown)."""
        if self.gate is None:
            return np.ones(color.shape[:2], bool)
        return candidate_mask(color, depth if self.settings.use_depth_gate else None, self.gate)

    def score_maps(
        self, color: np.ndarray, depth: np.ndarray | None = None, mask: np.ndarray | None = None
    ):
        """Per-pixel scores (2, H, W) (taxel, thermal) for windows centred near each pixel,
        computed only over the gated regions (``mask``, (H, W) bool, when the caller has
        ``gate_mask`` already); and the candidate mask."""
        import torch

        from skincal.detect.dense import dense_logits

        h, w = color.shape[:2]
        mask = self.gate_mask(color, depth) if mask is None else mask
        scores = np.zeros((2, h, w), np.float32)
        for x0, y0, x1, y1 in regions(mask):
            if x1 - x0 < 16 or y1 - y0 < 16:
                continue
            logits = dense_logits(self.dense, color[y0:y1, x0:x1])
            probability = torch.sigmoid(torch.from_numpy(logits)).numpy()
            # window top-left (x, y) -> centre pixel (x + 8, y + 8) on the integer grid;
            # the 0.5 px shift is added back to the sub-pixel centres
            ph, pw = probability.shape[1:]
            scores[:, y0 + 8 : y0 + 8 + ph, x0 + 8 : x0 + 8 + pw] = np.maximum(
                scores[:, y0 + 8 : y0 + 8 + ph, x0 + 8 : x0 + 8 + pw], probability
            )
        return scores, mask

    def skin_pitch_px(
        self, depth: np.ndarray | None, fx: float | None, mask: np.ndarray
    ) -> float | None:
        """The pad pitch in pixels at the skin's distance (the median depth under ``mask``, or
        the middle of the depth's range), None without depth, a focal length or the skin's
        ``pad_pitch_m``."""
        if depth is None or fx is None or self.pad_pitch_m is None:
            return None
        valid = depth[mask & (depth > 0)]
        if valid.size < 10:
            low, high = depth_range_auto(depth)
            z = (low + high) / 2
        else:
            z = float(np.median(valid))
        return float(fx * self.pad_pitch_m / z) if z > 0 else None

    def nms_radius(self, depth: np.ndarray | None, fx: float | None, mask: np.ndarray) -> float:
        """``NMS_PITCH_FRACTION`` of the pad pitch in pixels at the skin's distance."""
        pitch = self.skin_pitch_px(depth, fx, mask)
        if pitch is None:
            return DEFAULT_NMS_PX
        return float(np.clip(NMS_PITCH_FRACTION * pitch, 2.0, 12.0))

    def pitch_px(self, depth: np.ndarray | None, fx: float | None, mask: np.ndarray) -> float:
        """The pad pitch in pixels at the skin's distance (as the NMS radius sees it)."""
        return self.nms_radius(depth, fx, mask) / NMS_PITCH_FRACTION

    def _lattice_step(self, color, taxel_scores, uv, score, kind, pitch):
        """Step 9's two rules with the networks: lattice points along two lines scored by both
        networks there (at least ``LATTICE_THRESHOLD``), then weak taxel detections off the
        lattice dropped (under ``OFF_LATTICE_SCORE``), then the taxels under glare moved halfway
        onto the lattice (``lattice.pulled_onto_lattice``). ``taxel_scores`` (H, W): the dense
        pass's taxel map; the rest as in ``detect``."""
        taxel = kind == "taxel"
        points = lattice.lattice_points(
            uv[taxel], uv, pitch, color.shape[:2], lattice.SCORED_DIRECTIONS
        )
        if len(points) and self.verifier is not None:
            from skincal.detect.verify import verifier_scores

            h, w = taxel_scores.shape
            # the map's (x, y) is pixel (x - 0.5, y - 0.5) (``subpixel`` less 0.5): its 3 x 3
            # maximum there, as a peak would read
            x = np.clip(np.round(points[:, 0] + 0.5).astype(int), 1, w - 2)
            y = np.clip(np.round(points[:, 1] + 0.5).astype(int), 1, h - 2)
            dense = np.max(
                [taxel_scores[y + dy, x + dx] for dy in (-1, 0, 1) for dx in (-1, 0, 1)], axis=0
            )
            # past the border the verifier has no say: such a point needs the dense pass alone
            second = np.nan_to_num(verifier_scores(self.verifier, color, points, pitch))
            combined = (dense + second) / 2
            found = combined >= LATTICE_THRESHOLD
            uv = np.r_[uv, points[found]]
            score = np.r_[score, combined[found]]
            kind = np.r_[kind, np.full(int(found.sum()), "taxel")]
        taxel = np.flatnonzero(kind == "taxel")
        off = ~lattice.on_lattice(uv[taxel], pitch) & (score[taxel] < OFF_LATTICE_SCORE)
        keep = np.ones(len(uv), bool)
        keep[taxel[off]] = False
        uv, score, kind = uv[keep].copy(), score[keep], kind[keep]
        taxel = kind == "taxel"
        uv[taxel] = lattice.pulled_onto_lattice(color, uv[taxel], pitch)
        return uv, score, kind

    def detect(
        self,
        color: np.ndarray,
        depth: np.ndarray | None = None,
        fx: float | None = None,
        pitch_px: float | None = None,
        rescale: bool = True,
    ) -> Detections:
        """Taxels and thermal pads in one colour image (H, W, 3) uint8 RGB, with aligned depth
        (H, W) metres and the focal length ``fx`` (pixels) when given. ``pitch_px``: the pad
        pitch in pixels where it is known otherwise (it then stands for the depth's). With
        ``rescale``, a frame whose pitch is known and outside the span the networks learnt is
        resampled to their pitch and the detections mapped back (``detect.scale``)."""
        from skincal.detect.scale import (
            from_resampled,
            network_scale,
            resampled,
            resampled_depth,
        )

        check_rgb(color, error=SkincalError)
        if depth is not None and np.shape(depth) != color.shape[:2]:
            raise SkincalError(
                f"depth {np.shape(depth)} is not the colour image's {color.shape[:2]}",
                field="depth",
            )
        pitch, gated = pitch_px, None
        if pitch is None and rescale and depth is not None and fx is not None:
            gated = self.gate_mask(color, depth)
            # without a colour gate the mask is the whole frame: the skin's distance is the
            # nearest strong surface's (the depth gate's), not the background's
            near = depth_gate(depth) if self.gate is None else gated
            pitch = self.skin_pitch_px(depth, fx, near)
        scale = network_scale(pitch) if rescale else 1.0
        if scale == 1.0:
            return self._detect_as_seen(color, depth, fx, pitch_px, gated)
        small = np.ascontiguousarray(resampled(color, scale))
        small_depth = None if depth is None else resampled_depth(depth, small.shape[:2])
        found = self._detect_as_seen(
            small, small_depth, None if fx is None else fx * scale, pitch * scale
        )
        return Detections(from_resampled(found.uv, scale), found.score, found.kind)

    def _detect_as_seen(self, color, depth, fx, pitch_px, mask=None) -> Detections:
        """``detect`` on the frame at its own scale (``mask``: its ``gate_mask`` if known)."""
        scores, mask = (
            self.score_maps(color, depth) if mask is None else self.score_maps(color, depth, mask)
        )
        if pitch_px is not None:
            radius = float(np.clip(NMS_PITCH_FRACTION * pitch_px, 2.0, 12.0))
        else:
            radius = self.nms_radius(depth, fx, mask)
        pitch = radius / NMS_PITCH_FRACTION
        found = self._dense_peaks(scores, radius)
        if found is None:
            return Detections.empty()
        uv, score, kind = found
        if self.settings.region_filter and depth is not None:
            keep = dense_skin_regions(uv, kind, mask, depth, pitch)
            uv, score, kind = uv[keep], score[keep], kind[keep]
        keep = _one_kind_per_pad(uv, score, kind, radius)
        uv, score, kind = uv[keep], score[keep], kind[keep]
        uv, score, kind, moved = self._verified(color, uv, score, kind, pitch)
        if moved:
            # candidates moved onto the same pad: the stronger one stays
            taxel = np.flatnonzero(kind == "taxel")
            keep = np.ones(len(uv), bool)
            keep[taxel] = suppress_close(uv[taxel], score[taxel], radius)
            uv, score, kind = uv[keep], score[keep], kind[keep]
        if self.settings.neighbour_rule:
            keep = among_taxels(uv, kind, pitch, "taxel")
            uv, score, kind = uv[keep], score[keep], kind[keep]
        if self.settings.clipped_pads:
            uv, score, kind = self._with_clipped_pads(color, uv, score, kind, pitch)
        if self.settings.lattice_rules:
            uv, score, kind = self._lattice_step(color, scores[0], uv, score, kind, pitch)
        if self.settings.peak_centring and self.verifier is not None:
            # without a verifier the detections are the dense pass's peaks already
            taxel = kind == "taxel"
            # the map's (x, y) is pixel (x - 0.5, y - 0.5), as in ``_lattice_step``
            uv[taxel] = (
                toward_nearest_peak(
                    scores[0], uv[taxel] + 0.5, PEAK_PITCHES * pitch, PEAK_SHARE, PEAK_MIN_SCORE
                )
                - 0.5
            )
        keep = among_taxels(uv, kind, pitch, "thermal")
        return Detections(uv[keep], score[keep], kind[keep])

    def _dense_peaks(self, scores, radius: float):
        """The dense pass's peaks in ``scores`` (2, H, W) (taxels, thermal pads): (uv (N, 2)
        pixels, score (N,), kind (N,)); None where there are none. With a verifier, taxel
        candidates are taken at the lower ``candidate_threshold``."""
        found = []
        for channel, kind in ((0, "taxel"), (1, "thermal")):
            candidates = kind == "taxel" and self.verifier is not None
            peaks = find_peaks(
                scores[channel],
                self.candidate_threshold if kind == "taxel" else self.threshold,
                radius * (1.0 if channel == 0 else 0.6),
                CANDIDATE_LOCAL_PX if candidates else None,
            )
            if not len(peaks):
                continue
            uv = subpixel(scores[channel], peaks) - 0.5
            found.append((uv, scores[channel][peaks[:, 1], peaks[:, 0]], np.full(len(uv), kind)))
        if not found:
            return None
        return tuple(np.concatenate(c) for c in zip(*found, strict=True))

    def _verified(self, color, uv, score, kind, pitch: float):
        """The candidates rescored and centred by the verifier (where there is one), then
        those above threshold: (uv, score, kind, whether any taxel moved). A candidate past
        the verifier's reach has the dense pass's score alone."""
        moved = False
        unverified = np.zeros(len(uv), bool)
        if self.verifier is not None:
            from skincal.detect.verify import refine_candidates

            taxel = kind == "taxel"
            refined, second = refine_candidates(
                self.verifier, color, uv[taxel], pitch, steps=self.settings.refine_steps
            )
            moved = bool(np.any(refined != uv[taxel]))
            uv, score = uv.copy(), score.copy()
            uv[taxel] = refined
            first = score[taxel]
            combined = np.where(np.isnan(second), first, (first + second) / 2)
            if self.settings.sure_threshold is not None:
                combined = np.where(
                    first >= self.settings.sure_threshold, np.maximum(combined, first), combined
                )
            score[taxel] = combined
            unverified[taxel] = np.isnan(second)
        keep = score > np.where(unverified, self.unverified_threshold, self.threshold)
        return uv[keep], score[keep], kind[keep], moved

    def _with_clipped_pads(self, color, uv, score, kind, pitch: float):
        """Step 6: the taxels on clipped pads centred as the discs found are, the pads
        clipped to white found as bright discs among them, then those washed out past any
        disc inferred from the lattice of those found."""
        # the network's detections on clipped pads are centred as step 8's own are
        taxel = kind == "taxel"
        uv[taxel] = glare.centre_on_clipped(color, uv[taxel], pitch)
        found_uv, contrast = glare.clipped_pads(color, uv, uv[taxel], pitch)
        uv = np.r_[uv, found_uv]
        rising = 1.0 - glare.MIN_CONTRAST_DN / contrast
        score = np.r_[score, self.threshold + (1.0 - self.threshold) * rising]
        kind = np.r_[kind, np.full(len(found_uv), "taxel")]
        taxel = kind == "taxel"
        inferred = lattice.washed_out_taxels(color, uv[taxel], uv, pitch)
        uv = np.r_[uv, inferred]
        score = np.r_[score, np.full(len(inferred), self.threshold)]
        kind = np.r_[kind, np.full(len(inferred), "taxel")]
        return uv, score, kind
