"""Pads found from geometry alone: round pads of any look, alike, on a lattice.

A look-free first stage. The networks learnt what pads look like on the twin; a user's skin
may look like none of it (gold flexible triangles with outlined pads, copper discs on green,
a dielectric over the pads). What every look shares is geometry, and that the pads of one
capture look like one another. The image is read at one pad radius in pixels
(``WORKING_RADIUS_PX``, resampled to it), and at each searched pad radius:

1. ``PadEdges.votes``: every edge, thinned to its crest, votes for the points one radius away
   along its gradient, on both sides; a round pad's outline, filled or outlined, lighter or
   darker, gives its centre the votes of its whole circumference;
2. ``profile_likeness``: the candidates' radial profiles (rings of brightness around them)
   are compared with one another, and those like the capture's typical pad are kept;
3. ``lattice_triangles``: a pad has neighbours one pitch away that close triangles with it
   (the pitch measured between the candidates, checked against the pattern's); a weaker
   candidate at a triangle's centre is the gap between three pads (``at_triangle_centres``).

Where the pattern carries its module's layout, the modules are then completed
(``detect.module_fit``): the layout placed over the pads found predicts the faint ones.

The radius comes from the caller (a user's hint, or depth and focal length); in a plain photo
a range is searched and the radius whose pads cover the most area wins. With depth, the
caller also says how obliquely each pixel's skin is seen (``detect.foreshortening``): the
votes, the rings and the lattice's distances are then those of the ellipses the pads
project to. Nothing here knows a
colour or a robot: the caller passes the part's ``PadPattern`` (from ``skincal.model``).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from skincal.detect.foreshortening import (
    centre_offsets,
    ellipse_points,
    perimeter_share,
    shape_at,
)
from skincal.errors import SkincalError
from skincal.validate import check_rgb

# Pad radii searched in a photo without depth or a hint, in pixels (the shared photos of real
# skin span about 3 to 22 px; the twin's 1280x720 frames about 3 to 9)
PHOTO_RADIUS_RANGE_PX = (2.0, 24.0)
# Steps between searched radii: 2^(1/6), so a radius is never more than 6 % from one searched
RADIUS_STEP = 2 ** (1 / 6)
# Neighbours of a pad on the lattice lie one pitch away; foreshortening at 60 degrees shortens
# that to half a pitch, a tilted skin stretches it a little
NEIGHBOUR_PITCHES = (0.5, 1.6)
# A lattice triangle's sides, seen obliquely on a curved part, differ: at most by this ratio
# (the palm's pads in the shared photo: 54-80 px between neighbours)
TRIANGLE_SIDE_RATIO = 1.6
# A pad's radius varies by look (+-25 % of the pattern's), and a blob's scale follows what is
# drawn (an outlined pad answers at a smaller scale than a filled one): the pitch measured
# between the blobs may be this far from the pattern's pitch for the blob's radius
PITCH_TOLERANCE = 1.6
# Searching a photo for the pad size, a size whose pitch (measured between its pads) is this
# far from the pattern's, in log units, counts e^-0.5 as much (``_search_score``)
RADIUS_SPREAD = 0.2
# Skin is sheets of modules of 10 pads: pads come in linked groups of at least this many
# (``in_large_clusters``); clutter passing the other tests comes a few blobs together
MIN_CLUSTER = 6
# A candidate's outline votes (``PadEdges.votes``: the share of its circumference) from this
# floor; those from ``STRONG_VOTES`` set what a pad looks like and the pitch. Chosen at the
# working scale, with ``VOTE_SPREAD``, on the three building photos, each also shrunk to
# 11-14 px pads, and on two twin frames per look (seeds 3100000-3100001): mean F1 0.91 on
# the photos and 0.63 on the twin's frames (0.2 / 0.3: 0.91 and 0.64, at 55-86 % precision
# on the twin's; 0.3 / 0.4: 0.91 and 0.61)
MIN_VOTES = 0.25
STRONG_VOTES = 0.35
# The geometry reads an image at this pad radius in pixels: one whose pads are smaller or
# larger (by the user's hint or the depth) is resampled to it first, and its pads mapped
# back. The edges, the votes and the rings are measured in pixels: read at its own scale,
# upperarm_lateral shrunk from 10 to 5.5 px radius kept 21 % of its pads found, 91 % before
# shrinking; enlarged to 12 px it keeps 87 % (benchmarks/real_photos.py, shrunk photos)
WORKING_RADIUS_PX = 12.0
# ... but enlarged at most this much (a 1280x720 frame stays under 10 megapixels)
MAX_ENLARGEMENT = 3.0
# A vote lands within this share of the radius of a pad's centre (an oblique pad is an
# ellipse, its edges' votes spread along its long axis; 0.15 lost 2-7 % of the copper pads
# of a twin capture at 848x480)
VOTE_SPREAD = 0.2
# The edges that vote are found after this smoothing, in the image's pixels and in the
# capture's (``PadEdges``)
EDGE_BLUR_PX = 0.8
# ... a faint candidate (votes under ``STRONG_VOTES``) is a pad only in this many lattice
# triangles or more (a pad inside a module is in 6, on its edge in 2-3, at its corner in 1),
# a clear one in any: faint blobs in the gaps around a module close a triangle or two
WEAK_TRIANGLES = 3
# A candidate this close to the centre of a lattice triangle (in pitches; the centre lies
# 0.58 pitches from each corner) and weaker than its three corners is the gap between them
CENTRE_PITCHES = 0.2
# A radial profile varying by less than this (rms, in gray 0-1) is flat: 3 DN of sensor noise
# averaged over a ring of 24 samples leaves about 0.6 DN
PROFILE_FLOOR = 2.0 / 255
# Two pads of one capture have radial profiles this alike or more (``radial_profiles``)
TWIN_CORRELATION = 0.9
# ... and a candidate is a pad when its profile is this alike to the typical pad's
MIN_LIKENESS = 0.8
# the lattice pads a capture needs before they, not the strong blobs, define its typical pad
MIN_LATTICE_PADS = 5
# A pad's colour lies within this many robust deviations of the median pad colour of the
# capture (``of_pads_colour``); the deviation is at least the floor (chromaticity units):
# the light across one capture shifts a pad's chromaticity (the palm photo's pads in a
# finger's shade: 0.07 in r), where clutter that passes the geometry differs by 0.15 or more
# (a metal bracket beside gold skin, red shell, copper-coloured parts off the board)
COLOUR_SPREAD = 4.0
COLOUR_FLOOR = 0.02


@dataclass(frozen=True)
class PadPattern:
    """A skin part's pads, as the detector needs them: ``pitch_m`` the distance between
    neighbouring pad centres (metres), ``radius_m`` a taxel pad's radius (metres), and
    ``module_pads`` (K, 2) float64 the taxel centres of one module in pitches (any origin and
    turn), or None: where given, modules are completed (``detect.module_fit``);
    ``module_thermal`` (T, 2) its thermal pads in the same frame and ``thermal_radius_m``
    their radius (metres), or None: where given, the thermal pads are looked for where the
    modules placed put them (``module_fit.thermal_pads``); ``module_outline`` (V, 2) float64
    the module board's outline in the same frame, or None: where given, the pads of placed
    modules are centred on the rays that stay on their board (``detect.edge_centring``)."""

    pitch_m: float
    radius_m: float
    module_pads: np.ndarray | None = field(default=None, compare=False)
    module_thermal: np.ndarray | None = field(default=None, compare=False)
    thermal_radius_m: float | None = None
    module_outline: np.ndarray | None = field(default=None, compare=False)

    def __post_init__(self):
        if not (np.isfinite(self.pitch_m) and self.pitch_m > 0):
            raise SkincalError(f"pitch must be positive, got {self.pitch_m}", field="pitch_m")
        if not (np.isfinite(self.radius_m) and 0 < self.radius_m < self.pitch_m):
            raise SkincalError(
                f"radius must be in (0, pitch), got {self.radius_m}", field="radius_m"
            )
        if self.module_pads is not None:
            pads = np.asarray(self.module_pads, float)
            if pads.ndim != 2 or pads.shape[1] != 2 or len(pads) < 3 or not np.isfinite(pads).all():
                raise SkincalError(
                    f"module pads must be (K >= 3, 2) finite, got shape {pads.shape}",
                    field="module_pads",
                )
            object.__setattr__(self, "module_pads", pads)
        if self.module_outline is not None:
            outline = np.asarray(self.module_outline, float)
            if outline.ndim != 2 or outline.shape[1] != 2 or len(outline) < 3:
                raise SkincalError(
                    f"module outline must be (V >= 3, 2), got shape {outline.shape}",
                    field="module_outline",
                )
            object.__setattr__(self, "module_outline", outline)

    @property
    def radius_pitches(self) -> float:
        return self.radius_m / self.pitch_m


@dataclass(frozen=True)
class PadCandidates:
    """Pads (or candidates) found at one scale: ``uv`` (N, 2) float64 pixels, ``votes``
    (N,) the share of their outline voting for them (``radial_votes``), ``likeness`` (N,)
    how much each looks like the capture's typical pad (``profile_likeness``),
    ``triangles`` (N,) how many lattice triangles each closes, ``radius_px`` the pad radius
    searched, ``pitch_px`` the pitch measured between them (0 where none was)."""

    uv: np.ndarray
    votes: np.ndarray
    likeness: np.ndarray
    triangles: np.ndarray
    radius_px: float
    pitch_px: float

    def __len__(self) -> int:
        return len(self.uv)

    @classmethod
    def empty(cls, radius_px: float = 0.0) -> PadCandidates:
        none = np.zeros(0)
        return cls(np.zeros((0, 2)), none, none, np.zeros(0, int), radius_px, 0.0)

    def select(self, keep: np.ndarray) -> PadCandidates:
        return replace(
            self,
            uv=self.uv[keep],
            votes=self.votes[keep],
            likeness=self.likeness[keep],
            triangles=self.triangles[keep],
        )

    def in_capture(self, scale: float) -> PadCandidates:
        """These pads, found in an image resized by ``scale``, in the capture's pixels."""
        if scale == 1.0:
            return self
        from skincal.detect.scale import from_resampled

        return replace(
            self,
            uv=from_resampled(self.uv, scale),
            radius_px=self.radius_px / scale,
            pitch_px=self.pitch_px / scale,
        )

    @property
    def on_lattice(self) -> np.ndarray:
        """(N,) bool: in a lattice triangle, or in ``WEAK_TRIANGLES`` if its votes are weak
        (under ``STRONG_VOTES``: a faint blob needs more of the lattice around it)."""
        return self.triangles >= np.where(self.votes >= STRONG_VOTES, 1, WEAK_TRIANGLES)


def searched_radii(low_px: float, high_px: float) -> np.ndarray:
    """(K,) pad radii in pixels from ``low_px`` to ``high_px``, ``RADIUS_STEP`` apart."""
    if not (0 < low_px <= high_px):
        raise SkincalError(f"bad pad radius range {low_px}-{high_px} px", field="radius_px")
    count = int(np.floor(np.log(high_px / low_px) / np.log(RADIUS_STEP))) + 1
    return low_px * RADIUS_STEP ** np.arange(count)


def _rings(uv: np.ndarray, radii: np.ndarray, angles: np.ndarray, squash=None):
    """(N, R, A) columns and rows of the rings of ``radii`` (R,) pixels sampled at
    ``angles`` (A,) around each point ``uv`` (N, 2): circles, or where ``squash`` (N, 3)
    gives each point's Q (``detect.foreshortening``) the ellipses circles on the skin
    project to."""
    if squash is None:
        u = uv[:, 0, None, None] + radii[None, :, None] * np.cos(angles)[None, None, :]
        v = uv[:, 1, None, None] + radii[None, :, None] * np.sin(angles)[None, None, :]
        return u, v
    unit = np.stack(
        [
            (radii[:, None] * np.cos(angles)[None]).ravel(),
            (radii[:, None] * np.sin(angles)[None]).ravel(),
        ],
        axis=1,
    )
    step = ellipse_points(np.asarray(squash, float), unit).reshape(
        len(uv), len(radii), len(angles), 2
    )
    return uv[:, 0, None, None] + step[..., 0], uv[:, 1, None, None] + step[..., 1]


def radial_profiles(
    gray: np.ndarray, uv: np.ndarray, radius_px: float, squash: np.ndarray | None = None
) -> np.ndarray:
    """(N, 12) float64: the mean of ``gray`` (H, W) float32 over rings from 0 to 1.15 pad radii
    around each point ``uv`` (N, 2) pixels (ellipses where ``squash`` (N, 3) says how each
    is foreshortened, ``detect.foreshortening``), less its mean and scaled to unit length: a
    description of what a pad looks like that turning it does not change (rows of zeros for
    flat spots, whose rings vary by less than ``PROFILE_FLOOR``)."""
    from scipy.ndimage import map_coordinates

    if not len(uv):
        return np.zeros((0, 12))
    radii = np.linspace(0.0, 1.15 * radius_px, 12)
    angles = np.linspace(0.0, 2 * np.pi, 24, endpoint=False)
    u, v = _rings(uv, radii, angles, squash)
    samples = map_coordinates(gray, [v.ravel(), u.ravel()], order=1, mode="nearest")
    profile = samples.reshape(u.shape).mean(axis=2)
    profile -= profile.mean(axis=1, keepdims=True)
    norm = np.linalg.norm(profile, axis=1, keepdims=True)
    # a profile that varies less than sensor noise averaged over a ring does is flat: scaled
    # to unit length it would be noise, alike to anything by chance
    flat = norm < PROFILE_FLOOR * np.sqrt(profile.shape[1])
    return np.where(flat, 0.0, profile / np.maximum(norm, 1e-9))


def centred_on_rings(
    gray: np.ndarray, uv: np.ndarray, radius_px: float, steps: int = 2, squash=None
) -> np.ndarray:
    """(N, 2) float64: each point of ``uv`` (N, 2) pixels moved to where the rings of
    ``gray`` (H, W) float32 around it, out to 1.15 pad radii, are most even (the least
    variance around each ring): the centre of a pad's rings, filled or outlined. Searched on
    a 5 x 5 grid of shifts, up to a third of a radius, then on a grid a fifth as wide."""
    from scipy.ndimage import map_coordinates

    uv = np.asarray(uv, float).reshape(-1, 2).copy()
    if not len(uv):
        return uv
    radii = np.linspace(0.25 * radius_px, 1.15 * radius_px, 10)
    angles = np.linspace(0.0, 2 * np.pi, 24, endpoint=False)
    if squash is None:
        ring_u = (radii[:, None] * np.cos(angles)[None]).ravel()[None, None, :]
        ring_v = (radii[:, None] * np.sin(angles)[None]).ravel()[None, None, :]
    else:
        ring_u, ring_v = (r.reshape(len(uv), 1, -1) for r in _rings(0 * uv, radii, angles, squash))
    span = radius_px / 3
    for _ in range(steps):
        shifts = np.linspace(-span, span, 5)
        du, dv = (a.ravel() for a in np.meshgrid(shifts, shifts))
        u = uv[:, 0, None, None] + du[None, :, None] + ring_u
        v = uv[:, 1, None, None] + dv[None, :, None] + ring_v
        samples = map_coordinates(gray, [v.ravel(), u.ravel()], order=1, mode="nearest")
        samples = samples.reshape(len(uv), len(du), len(radii), len(angles))
        uneven = samples.var(axis=3).mean(axis=2)  # (N, shifts)
        best = np.argmin(uneven, axis=1)
        uv += np.c_[du[best], dv[best]]
        span /= 5
    return uv


def pad_rgb(
    color: np.ndarray, uv: np.ndarray, radius_px: float, squash: np.ndarray | None = None
) -> np.ndarray:
    """(N, 3) float64, 0-255: the mean colour of ``color`` (H, W, 3) uint8 inside 0.8 pad
    radii of each point ``uv`` (N, 2) pixels (ellipses where ``squash`` (N, 3) gives each
    one's foreshortening)."""
    from scipy.ndimage import map_coordinates

    if not len(uv):
        return np.zeros((0, 3))
    radii = np.linspace(0.0, 0.8 * radius_px, 4)
    angles = np.linspace(0.0, 2 * np.pi, 12, endpoint=False)
    u, v = (a.ravel() for a in _rings(uv, radii, angles, squash))
    rgb = np.stack(
        [
            map_coordinates(color[:, :, c].astype(np.float32), [v, u], order=1, mode="nearest")
            for c in range(3)
        ],
        axis=-1,
    ).reshape(len(uv), -1, 3)
    return rgb.mean(axis=1).astype(np.float64)


def pad_chroma(
    color: np.ndarray, uv: np.ndarray, radius_px: float, squash: np.ndarray | None = None
) -> np.ndarray:
    """(N, 3) float64: the mean chromaticity (r, g, b over their sum) of ``pad_rgb``: a
    pad's colour, whatever the light's strength."""
    return chromaticity(pad_rgb(color, uv, radius_px, squash))


def chromaticity(rgb: np.ndarray) -> np.ndarray:
    """(N, 3) float64: ``rgb`` (N, 3) 0-255 over its sum (each channel plus one, so black is
    grey)."""
    rgb = np.asarray(rgb, float) + 1.0
    return rgb / rgb.sum(axis=1, keepdims=True)


def _weighted_median(values: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """(C,): the weighted median of each column of ``values`` (M, C) (``weights`` (M,) >= 0,
    some positive)."""
    order = np.argsort(values, axis=0)
    cumulative = np.cumsum(weights[order], axis=0)
    rows = np.argmax(cumulative >= 0.5 * cumulative[-1], axis=0)
    columns = np.arange(values.shape[1])
    return values[order[rows, columns], columns]


def colour_centre_and_spread(
    reference: np.ndarray, weights: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """(3,), (3,): the median of ``reference`` (M, 3) chromaticities and their robust
    deviation (1.4826 times the median absolute deviation, at least ``COLOUR_FLOOR``);
    weighted medians where ``weights`` (M,) >= 0 gives each row's weight (none positive:
    equal weights)."""
    if weights is None or not np.any(np.asarray(weights) > 0):
        weights = np.ones(len(reference))
    weights = np.asarray(weights, float)
    centre = _weighted_median(reference, weights)
    deviation = _weighted_median(np.abs(reference - centre), weights)
    return centre, np.maximum(1.4826 * deviation, COLOUR_FLOOR)


def colour_like_reference(
    chroma: np.ndarray, reference: np.ndarray, weights: np.ndarray | None = None
) -> np.ndarray:
    """(N,) bool: the rows of ``chroma`` (N, 3) within ``COLOUR_SPREAD`` robust deviations of
    the median of ``reference`` (M, 3) in every channel (``colour_centre_and_spread``, with
    the reference's ``weights`` (M,) if given)."""
    if not len(reference):
        return np.ones(len(chroma), bool)
    centre, spread = colour_centre_and_spread(reference, weights)
    return np.all(np.abs(chroma - centre) <= COLOUR_SPREAD * spread, axis=1)


def colour_like_highlit(
    chroma: np.ndarray, reference: np.ndarray, weights: np.ndarray | None = None
) -> np.ndarray:
    """(N,) bool: the rows of ``chroma`` (N, 3) that are the median of ``reference`` (M, 3)
    under a highlight: on the segment from it to the light's chromaticity (grey: a camera
    balances its white), within ``COLOUR_SPREAD`` robust deviations in every channel
    (``colour_like_reference``; ``weights`` as there). Light reflected off a pad's surface
    adds the light's colour to the pad's own (the dichromatic model), so a pad in a
    highlight keeps its place but not its colour: on the twin's copper frames (seeds
    3100000) 4.7 % of the visible pads lay there, 0.74 of the way from the pads' colour to
    grey."""
    if not len(reference) or not len(chroma):
        return np.zeros(len(chroma), bool)
    centre, spread = colour_centre_and_spread(reference, weights)
    towards_light = np.full(3, 1.0 / 3.0) - centre
    length2 = float(towards_light @ towards_light)
    if length2 < 1e-12:
        return colour_like_reference(chroma, reference, weights)
    share = np.clip((chroma - centre) @ towards_light / length2, 0.0, 1.0)
    off = chroma - (centre + share[:, None] * towards_light)
    return np.all(np.abs(off) <= COLOUR_SPREAD * spread, axis=1)


def of_pads_colour(
    color: np.ndarray,
    uv: np.ndarray,
    radius_px: float,
    pitch_px: float,
    reference_uv: np.ndarray | None = None,
    squash: np.ndarray | None = None,
    reference_weights: np.ndarray | None = None,
) -> np.ndarray:
    """(N,) bool: which points ``uv`` (N, 2) pixels of ``color`` (H, W, 3) have the colour of
    the capture's pads, those at ``reference_uv`` (default ``uv`` itself, most of which are
    pads; ``reference_weights`` (M,) how much each counts, default alike), in the light
    (``colour_like_reference``) or in a highlight (``colour_like_highlit``). A highlight
    adds light to a pad and takes none: each channel of a highlit pad (``pad_rgb``) is at
    least that of its nearest pad of the plain colour (a grey bolt among copper pads is less
    red than they are); and it lights a patch of skin, not one pad or a lone object: a
    highlit pad needs another a pitch away (``NEIGHBOUR_PITCHES``), and a chain of such
    steps through highlit pads to a pad of the plain colour (a pale box beside the skin,
    grey and mottled, is between copper and grey too, but no plain pad lies on it).
    Without ``reference_uv``, each point must also have the colour of the points about it
    (``colour_like_pads_about``). ``squash`` (N, 3): how each point of ``uv`` is
    foreshortened, if known."""
    from scipy.spatial import cKDTree

    rgb = pad_rgb(color, uv, radius_px, squash)
    chroma = chromaticity(rgb)
    if reference_uv is None:
        if len(uv) < 5:
            return np.ones(len(uv), bool)
        reference_uv, reference_rgb, reference = uv, rgb, chroma
        alike_about = colour_like_pads_about(chroma, uv, pitch_px)
    else:
        reference_rgb = pad_rgb(color, reference_uv, radius_px)
        reference = chromaticity(reference_rgb)
        alike_about = np.ones(len(uv), bool)
    plain = colour_like_reference(chroma, reference, reference_weights)
    highlit = colour_like_highlit(chroma, reference, reference_weights) & ~plain
    of_plain = colour_like_reference(reference, reference, reference_weights)
    if highlit.any() and of_plain.any():
        nearest = cKDTree(reference_uv[of_plain]).query(uv[highlit])[1]
        highlit[highlit] = np.all(rgb[highlit] >= reference_rgb[of_plain][nearest], axis=1)
    if highlit.sum() >= 2:
        gap = cKDTree(uv[highlit]).query(uv[highlit], k=2)[0][:, 1]
        highlit[highlit] = gap <= NEIGHBOUR_PITCHES[1] * pitch_px
    else:
        highlit[:] = False
    if highlit.any():
        highlit[highlit] = _linked_to(uv[highlit], reference_uv[of_plain], pitch_px)
    return (plain | highlit) & alike_about


def linked_groups(uv: np.ndarray, pitch_px: float) -> np.ndarray:
    """(N,) int: a label per point of ``uv`` (N, 2) pixels, the same for points joined by a
    chain of steps of at most ``NEIGHBOUR_PITCHES[1]`` pitches of ``pitch_px``."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    pairs = cKDTree(uv).query_pairs(NEIGHBOUR_PITCHES[1] * pitch_px, output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), (len(uv), len(uv)))
    return connected_components(graph, directed=False)[1]


def _linked_to(uv: np.ndarray, anchors: np.ndarray, pitch_px: float) -> np.ndarray:
    """(N,) bool: the points ``uv`` (N, 2) pixels joined to one of ``anchors`` (M, 2) by a
    chain of steps of at most ``NEIGHBOUR_PITCHES[1]`` pitches through ``uv``'s points
    (``linked_groups``)."""
    if not len(anchors) or not len(uv):
        return np.zeros(len(uv), bool)
    labels = linked_groups(np.vstack([uv, anchors]), pitch_px)
    return np.isin(labels[: len(uv)], labels[len(uv) :])


def colour_like_pads_about(chroma: np.ndarray, uv: np.ndarray, pitch_px: float) -> np.ndarray:
    """(N,) bool: the points ``uv`` (N, 2) pixels whose colour ``chroma`` (N, 3) is that of
    the points about them (within ``NEIGHBOUR_PITCHES[1]`` pitches): within
    ``COLOUR_SPREAD`` deviations of their median, the deviation the larger of theirs and of
    all points' from their own neighbours' (at least ``COLOUR_FLOOR``). The pads of one
    module share a batch's colour and the light, where the capture's pads together may
    spread wide (modules of several batches, shade, highlights): a blob of shell or metal
    beside them passes the capture's wide test, not this one. A point with no neighbour
    passes."""
    from scipy.spatial import cKDTree

    keep = np.ones(len(uv), bool)
    if len(uv) < 5 or pitch_px <= 0:
        return keep
    local = chroma.copy()
    spread_about = np.zeros_like(chroma)
    around = cKDTree(uv).query_ball_point(uv, NEIGHBOUR_PITCHES[1] * pitch_px)
    for i, near in enumerate(around):
        near = [j for j in near if j != i]
        if near:
            local[i] = np.median(chroma[near], axis=0)
            spread_about[i] = 1.4826 * np.median(np.abs(chroma[near] - local[i]), axis=0)
    off = chroma - local
    spread = 1.4826 * np.median(np.abs(off - np.median(off, axis=0)), axis=0)
    spread = np.maximum(np.maximum(spread, COLOUR_FLOOR), spread_about)
    return np.all(np.abs(off) <= COLOUR_SPREAD * spread, axis=1)


def profile_likeness(profiles: np.ndarray, reference: np.ndarray | None = None) -> np.ndarray:
    """(N,) in [-1, 1]: how much each of ``profiles`` (N, K) unit rows (``radial_profiles``)
    looks like the capture's typical pad. Pads on a skin look alike, clutter does not: the
    typical pad is the mean of the tenth of the ``reference`` rows ((N,) bool; default all)
    with the most near twins among them (correlation ``TWIN_CORRELATION`` or more), and each
    row's likeness is its correlation with that mean."""
    if not len(profiles):
        return np.zeros(0)
    pool = profiles if reference is None or not np.any(reference) else profiles[reference]
    twins = (pool @ pool.T >= TWIN_CORRELATION).sum(axis=1)
    typical = pool[np.argsort(-twins, kind="stable")[: max(5, len(pool) // 10)]].mean(0)
    norm = np.linalg.norm(typical)
    return profiles @ (typical / norm) if norm > 1e-9 else np.zeros(len(profiles))


def lattice_triangles(uv: np.ndarray, pitch_px: float) -> np.ndarray:
    """(N,) int: for each point of ``uv`` (N, 2) pixels, how many triangles of mutual
    neighbours (``triangle_corners``) it is a corner of."""
    corners = triangle_corners(uv, pitch_px)
    return np.bincount(corners.ravel(), minlength=len(uv)).astype(int)


def rectified_lengths(uv: np.ndarray, pairs: np.ndarray, squash=None) -> np.ndarray:
    """(P,) float64: the distance between the points of each of ``pairs`` (P, 2) int of
    ``uv`` (N, 2) pixels, as it would be on skin facing the camera: where ``squash`` (N, 3)
    gives each point's foreshortening Q (``detect.foreshortening``), ``sqrt(d^T Q^-1 d)``
    with Q the pair's mean, so a lattice seen obliquely keeps its pitch."""
    step = uv[pairs[:, 1]] - uv[pairs[:, 0]]
    if squash is None:
        return np.linalg.norm(step, axis=1)
    a, b, d = ((squash[pairs[:, 0]] + squash[pairs[:, 1]]) / 2).T
    det = np.maximum(a * d - b * b, 1e-12)
    x, y = step[:, 0], step[:, 1]
    return np.sqrt(np.maximum((d * x * x - 2 * b * x * y + a * y * y) / det, 0.0))


def triangle_corners(uv: np.ndarray, pitch_px: float, squash=None) -> np.ndarray:
    """(T, 3) int: the triangles of mutual neighbours among ``uv`` (N, 2) pixels (sides
    ``NEIGHBOUR_PITCHES`` of ``pitch_px``, longest at most ``TRIANGLE_SIDE_RATIO`` times the
    shortest; lengths ``rectified_lengths`` where ``squash`` (N, 3) is given), as rows of
    the points' indices."""
    none = np.zeros((0, 3), int)
    if len(uv) < 3:
        return none
    from scipy.spatial import cKDTree

    low, high = NEIGHBOUR_PITCHES[0] * pitch_px, NEIGHBOUR_PITCHES[1] * pitch_px
    tree = cKDTree(uv)
    # foreshortening only shortens: every pair within reach on the skin is within it here
    pairs = tree.query_pairs(high, output_type="ndarray")
    if not len(pairs):
        return none
    length = rectified_lengths(uv, pairs, squash)
    pairs, length = pairs[length <= high], length[length <= high]
    pairs, length = pairs[length >= low], length[length >= low]
    neighbours: list[dict[int, float]] = [{} for _ in range(len(uv))]
    for (i, j), d in zip(pairs, length, strict=True):
        neighbours[i][j] = d
        neighbours[j][i] = d
    corners = []
    for i in range(len(uv)):
        near = [j for j in neighbours[i] if j > i]
        for a in range(len(near)):
            j = near[a]
            for k in near[a + 1 :]:
                side = neighbours[j].get(k)
                if side is None:
                    continue
                sides = (neighbours[i][j], neighbours[i][k], side)
                if max(sides) <= TRIANGLE_SIDE_RATIO * min(sides):
                    corners.append((i, j, k))
    return np.array(corners, int).reshape(-1, 3)


def at_triangle_centres(
    uv: np.ndarray, votes: np.ndarray, corners: np.ndarray, pitch_px: float
) -> np.ndarray:
    """(N,) bool: the points of ``uv`` (N, 2) pixels within ``CENTRE_PITCHES`` of
    ``pitch_px`` of the centre of a lattice triangle ``corners`` (T, 3) whose three corners
    all have more ``votes`` (N,). No pad of a lattice lies at a triangle's centre, but the
    gap between three outlined pads is bounded by three arcs about a pad's radius away: it
    votes for itself and looks like a pad's rings."""
    out = np.zeros(len(uv), bool)
    if not len(corners) or not len(uv):
        return out
    from scipy.spatial import cKDTree

    centres = uv[corners].mean(axis=1)
    weakest = votes[corners].min(axis=1)
    for t, near in enumerate(cKDTree(uv).query_ball_point(centres, CENTRE_PITCHES * pitch_px)):
        for i in near:
            if votes[i] < weakest[t]:
                out[i] = True
    return out


def measured_pitch(uv: np.ndarray, expected_px: float, squash=None) -> float:
    """The median of the distances from each point of ``uv`` (N, 2) pixels to its nearest
    other point (``rectified_lengths`` where ``squash`` (N, 3) is given, among its 6
    nearest in the image) that lie within ``PITCH_TOLERANCE`` of ``expected_px``; 0 where
    fewer than 3 do."""
    from scipy.spatial import cKDTree

    if len(uv) < 2:
        return 0.0
    if squash is None:
        distance = cKDTree(uv).query(uv, k=2)[0][:, 1]
    else:
        k = min(7, len(uv))
        index = cKDTree(uv).query(uv, k=k)[1][:, 1:]
        pairs = np.c_[np.repeat(np.arange(len(uv)), k - 1), index.ravel()]
        distance = rectified_lengths(uv, pairs, squash).reshape(len(uv), k - 1).min(axis=1)
    fits = (distance >= expected_px / PITCH_TOLERANCE) & (distance <= expected_px * PITCH_TOLERANCE)
    return float(np.median(distance[fits])) if fits.sum() >= 3 else 0.0


class PadEdges:
    """The edges of one gray image (H, W) float32 that vote for pad centres, found once for
    every radius searched (``votes``).

    Each edge is thinned to its crest (Canny's non-maximum suppression along the gradient),
    so a round outline gives its centre one vote per pixel of circumference whatever the
    pad's size or the image's sharpness: ``votes`` is the share of the circumference, about
    1 for a filled disc's edge and 2 for an outlined pad's ring. The edges are found twice,
    after a smoothing of ``EDGE_BLUR_PX`` of the image's pixels (an outlined pad's ring is a
    line a pixel or two wide) and of ``EDGE_BLUR_PX`` of the capture's own pixels
    (``native_px``: image pixels per capture pixel, above 1 where the image was enlarged,
    ``find_pads``: the capture's sensor noise is a pixel wide there), and each point keeps
    the larger of the two votes."""

    def __init__(self, gray: np.ndarray, native_px: float = 1.0, squash: np.ndarray | None = None):
        self.shape = gray.shape
        # (H, W, 3) Q of ``detect.foreshortening`` where the skin is seen obliquely: an edge
        # votes for the centre of the ellipse a pad there projects to, not of a circle
        self.squash = squash
        blurs = sorted({EDGE_BLUR_PX, round(EDGE_BLUR_PX * max(native_px, 1.0), 3)})
        self._edges = [self._with_steps(*_crest_edges(gray, blur)) for blur in blurs]
        self._perimeter = None if squash is None else perimeter_share(squash)

    def _with_steps(self, xs, ys, nx, ny):
        """An edge set with each edge's step to its pad's centre per pixel of radius."""
        if self.squash is None:
            return xs, ys, nx, ny
        steps = centre_offsets(self.squash[ys, xs].astype(np.float64), np.c_[nx, ny])
        return xs, ys, steps[:, 0], steps[:, 1]

    def at(self, uv: np.ndarray) -> np.ndarray | None:
        """(N, 3) the squash Q at each of ``uv`` (N, 2) pixels; None where pads are circles."""
        return None if self.squash is None else shape_at(self.squash, uv)

    def votes(self, radius_px: float) -> np.ndarray:
        """(H, W) float32: the share of a circle of ``radius_px`` around each pixel whose
        edges point at it, on either side (a radial symmetry transform in its orientation
        form)."""
        import cv2

        h, w = self.shape
        # a vote lands within a pixel or two of the centre: spread it, then count per circle
        spread = max(0.7, VOTE_SPREAD * radius_px)
        best = np.zeros(self.shape, np.float32)
        for xs, ys, nx, ny in self._edges:
            counts = np.zeros(h * w, np.float64)
            for sign in (1.0, -1.0):
                u = np.round(xs + sign * radius_px * nx).astype(np.int64)
                v = np.round(ys + sign * radius_px * ny).astype(np.int64)
                inside = (u >= 0) & (u < w) & (v >= 0) & (v < h)
                counts += np.bincount(v[inside] * w + u[inside], minlength=h * w)
            votes = cv2.GaussianBlur(counts.reshape(h, w).astype(np.float32), (0, 0), spread)
            np.maximum(best, votes * (2 * np.pi * spread**2 / (2 * np.pi * radius_px)), out=best)
        if self._perimeter is not None:
            best /= self._perimeter
        return best


def _crest_edges(gray: np.ndarray, blur_px: float):
    """The edge pixels of ``gray`` (H, W) float32 smoothed by ``blur_px``: their columns,
    rows and unit gradient (x, y), above the noise and at the crest of their edge."""
    import cv2

    smooth = cv2.GaussianBlur(gray, (0, 0), blur_px)
    gx = cv2.Sobel(smooth, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(smooth, cv2.CV_32F, 0, 1, ksize=3)
    magnitude = np.hypot(gx, gy)
    # every edge above the noise votes once, however strong: a faint ring counts as much as
    # a shell's bright border
    strong = magnitude > max(4.0 / 255, 2.0 * float(np.median(magnitude)))
    ys, xs = np.nonzero(strong)
    # the crest: no smaller than its neighbours along the gradient (to the nearest of the
    # 8 directions); the image's border pixels are never a crest
    h, w = gray.shape
    inner = (xs > 0) & (xs < w - 1) & (ys > 0) & (ys < h - 1)
    xs, ys = xs[inner], ys[inner]
    ex, ey = gx[ys, xs], gy[ys, xs]
    norm = magnitude[ys, xs]
    step_x = np.where(np.abs(ex) > 0.3827 * norm, np.sign(ex), 0).astype(np.int64)
    step_y = np.where(np.abs(ey) > 0.3827 * norm, np.sign(ey), 0).astype(np.int64)
    crest = (norm >= magnitude[ys + step_y, xs + step_x]) & (
        norm > magnitude[ys - step_y, xs - step_x]
    )
    xs, ys, norm = xs[crest], ys[crest], norm[crest]
    return xs, ys, ex[crest] / norm, ey[crest] / norm


def radial_votes(gray: np.ndarray, radius_px: float, native_px: float = 1.0) -> np.ndarray:
    """(H, W) float32: the share of a circle of ``radius_px`` around each pixel of ``gray``
    (H, W) float32 whose edges point at it (``PadEdges.votes``). A pad's outline gives its
    centre votes whatever the pad's colour, polarity or fill: a filled disc's edge once, an
    outlined pad's thin ring twice."""
    return PadEdges(gray, native_px).votes(radius_px)


def candidates_at(
    gray: np.ndarray,
    radius_px: float,
    pattern: PadPattern,
    min_votes: float = MIN_VOTES,
    mask: np.ndarray | None = None,
    edges: PadEdges | None = None,
) -> PadCandidates:
    """Round blobs of ``radius_px`` in ``gray`` (H, W) float32 (``radial_votes`` at least
    ``min_votes``) that look like the capture's typical pad (``profile_likeness`` at least
    ``MIN_LIKENESS``), and their lattice triangles at the pitch measured between them;
    ``mask`` (H, W) bool confines the search; ``edges`` are ``gray``'s (default: found here).

    The typical pad is learnt twice: first from the candidates with strong votes, then from
    those of them on the lattice. On a photo where vias, screws and print outnumber the pads,
    the strong blobs' commonest look can be a via's; the blobs on a lattice of the pattern's
    pitch are the skin's own pads."""
    from skincal.detect.peaks import local_maxima, subpixel

    edges = edges or PadEdges(gray)
    votes = edges.votes(radius_px)
    if mask is not None:
        votes = np.where(mask, votes, 0.0).astype(np.float32)
    size = max(3, int(2 * round(radius_px) + 1))
    peaks = local_maxima(votes, min_votes, size)
    if not len(peaks):
        return PadCandidates.empty(radius_px)
    uv = subpixel(votes, peaks, half=1)
    share = votes[peaks[:, 1], peaks[:, 0]].astype(float)
    squash = edges.at(uv)
    profiles = radial_profiles(gray, uv, radius_px, squash)
    strong = share >= STRONG_VOTES
    found, rows = _alike_on_lattice(
        uv, share, profile_likeness(profiles, strong), radius_px, pattern, squash
    )
    pads = found.on_lattice
    if pads.sum() >= MIN_LATTICE_PADS:
        typical = profiles[rows[pads]].mean(axis=0)
        norm = np.linalg.norm(typical)
        if norm > 1e-9:
            alike = profiles @ (typical / norm)
            found, _ = _alike_on_lattice(uv, share, alike, radius_px, pattern, squash)
    return found


def _alike_on_lattice(
    uv: np.ndarray,
    share: np.ndarray,
    alike: np.ndarray,
    radius_px: float,
    pattern: PadPattern,
    squash: np.ndarray | None = None,
) -> tuple[PadCandidates, np.ndarray]:
    """The candidates ``uv`` (N, 2) alike at ``MIN_LIKENESS`` or more, with their lattice
    triangles at the pitch measured between the strong ones (all of them where fewer than 3
    are strong; distances as on skin facing the camera where ``squash`` (N, 3) gives each
    one's foreshortening), and (M,) which of the N each is."""
    rows = np.flatnonzero(alike >= MIN_LIKENESS)
    uv, share, alike = uv[rows], share[rows], alike[rows]
    squash = None if squash is None else squash[rows]
    strong = share >= STRONG_VOTES
    enough = strong.sum() >= 3
    pitch = measured_pitch(
        uv[strong] if enough else uv,
        radius_px / pattern.radius_pitches,
        None if squash is None else squash[strong] if enough else squash,
    )
    if not pitch:
        return PadCandidates(uv, share, alike, np.zeros(len(uv), int), radius_px, pitch), rows
    corners = triangle_corners(uv, pitch, squash)
    centre = at_triangle_centres(uv, share, corners, pitch)
    if centre.any():
        rows, uv, share, alike = rows[~centre], uv[~centre], share[~centre], alike[~centre]
        squash = None if squash is None else squash[~centre]
        corners = triangle_corners(uv, pitch, squash)
    triangles = np.bincount(corners.ravel(), minlength=len(uv)).astype(int)
    return PadCandidates(uv, share, alike, triangles, radius_px, pitch), rows


def in_large_clusters(
    uv: np.ndarray, pitch_px: float, min_pads: int = MIN_CLUSTER, counted: np.ndarray | None = None
) -> np.ndarray:
    """(N,) bool: points of ``uv`` (N, 2) pixels in groups of at least ``min_pads`` linked by
    steps of at most ``NEIGHBOUR_PITCHES[1]`` pitches: skin is sheets of modules of 10
    pads; blobs on clutter that pass the other tests come a few together. Only the points
    ``counted`` (N,) bool (default all) count towards ``min_pads``; the others link."""
    keep = np.zeros(len(uv), bool)
    if len(uv) < min_pads or pitch_px <= 0:
        return keep
    labels = linked_groups(uv, pitch_px)
    weights = None if counted is None else np.asarray(counted, float)
    return np.bincount(labels, weights)[labels] >= min_pads


def find_pads(
    color: np.ndarray,
    pattern: PadPattern,
    radius_px: float | tuple[float, float] | None = None,
    mask: np.ndarray | None = None,
    radius_map: np.ndarray | None = None,
    squash: np.ndarray | None = None,
) -> PadCandidates:
    """Pads in one colour image (H, W, 3) uint8 RGB, from geometry alone.

    ``radius_map`` (H, W) float: the pad radius in pixels expected at each pixel (from depth
    and the focal length; 0 off the skin). Each searched radius then looks only where the
    map is within ``RADIUS_STEP`` squared of it, and the pads of every radius are kept
    (``radius_px`` of the result: their median). Without a map, ``radius_px`` is the pad
    radius in pixels (a number, searched within 20 % of it), a (low, high) range, or None
    for ``PHOTO_RADIUS_RANGE_PX``; the searched radius whose pads on the lattice cover the
    most area (their count times the pitch squared: small blobs are many) wins, and its pads
    on the lattice are returned. ``mask`` (H, W) bool confines the search. ``squash`` (H, W,
    3), with a radius map: how a round pad is foreshortened at each pixel
    (``detect.foreshortening``), pads then looked for as the ellipses they project to.
    Nothing found: empty arrays of the right shape.
    """
    check_rgb(color, error=SkincalError)
    gray = _gray(color)
    if radius_map is None and radius_px is not None and np.ndim(radius_px) == 0:
        # a size given: searched within a step or two of it, every radius's pads kept
        radius_map = np.full(gray.shape, float(radius_px), np.float32)
    if radius_map is not None:
        if radius_map.shape != gray.shape:
            raise SkincalError(
                f"radius map {radius_map.shape} is not the image's {gray.shape}",
                field="radius_map",
            )
        return _pads_at_working_scale(color, pattern, radius_map, mask, squash)
    if radius_px is None:
        low, high = PHOTO_RADIUS_RANGE_PX
    else:
        low, high = (float(v) for v in radius_px)
    # each size read at the working scale as a size given is, the modules completed once
    # the size is chosen; a size given looks a step or two either side of it
    pads_only = replace(pattern, module_pads=None)
    best, best_radius = PadCandidates.empty(), None
    for radius in searched_radii(low, high)[1::3]:
        found = find_pads(color, pads_only, float(radius), mask)
        if _search_score(found, pattern) > _search_score(best, pattern):
            best, best_radius = found, float(radius)
    if best_radius is None or pattern.module_pads is None:
        return best
    return find_pads(color, pattern, best_radius, mask)


def _gray(color: np.ndarray) -> np.ndarray:
    import cv2

    return cv2.cvtColor(np.ascontiguousarray(color), cv2.COLOR_RGB2GRAY).astype(np.float32) / 255


def _pads_at_working_scale(color, pattern, radius_map, mask, squash=None) -> PadCandidates:
    """``find_pads`` with the radius known at every pixel (``radius_map``), the image
    resampled so that its median pad radius is ``WORKING_RADIUS_PX``; the pads in the
    capture's pixels."""
    from skincal.detect.scale import resampled, resampled_depth

    valid = np.isfinite(radius_map) & (radius_map > 0)
    if mask is not None:
        valid &= mask
    if not valid.any():
        return PadCandidates.empty()
    scale = min(WORKING_RADIUS_PX / float(np.median(radius_map[valid])), MAX_ENLARGEMENT)
    if abs(scale - 1.0) < 0.05:
        scale = 1.0
    # only the part of the image where pads are looked for, and a pitch about it
    margin = int(np.ceil(2 * np.max(radius_map[valid]) / pattern.radius_pitches))
    rows, cols = np.nonzero(valid)
    top, left = max(rows.min() - margin, 0), max(cols.min() - margin, 0)
    window = np.s_[top : rows.max() + margin + 1, left : cols.max() + margin + 1]
    color_w = resampled(color[window], scale)
    shape = color_w.shape[:2]
    radius_w = np.where(valid, radius_map, 0.0)[window].astype(np.float32)
    radius_w = resampled_depth(radius_w, shape) * scale
    gray_w = _gray(color_w)
    squash_w = None if squash is None else resampled_depth(squash[window], shape)
    edges = PadEdges(gray_w, native_px=scale, squash=squash_w)
    found, radii = _pads_by_depth(gray_w, pattern, radius_w, edges)
    found = _finished(color_w, gray_w, found, radii, pattern, edges).in_capture(scale)
    return replace(found, uv=found.uv + np.array([left, top], float))


def _search_score(found: PadCandidates, pattern: PadPattern) -> float:
    """The area the pads cover (their count times the pitch squared: small blobs are many),
    weighed by how well the pitch measured between them fits the pattern's for their radius
    (a log-normal weight, ``RADIUS_SPREAD`` wide: pads are drawn up to 25 % off the pattern's
    radius). Where the pattern has its module's layout, only the pads on modules placed over
    them count (``module_fit.pads_in_modules``): a few large blobs of clutter cover as much
    area as the skin's pads, but not in modules."""
    if not len(found) or found.pitch_px <= 0:
        return 0.0
    expected = found.radius_px / pattern.radius_pitches
    fit = np.exp(-0.5 * (np.log(found.pitch_px / expected) / RADIUS_SPREAD) ** 2)
    count = len(found)
    if pattern.module_pads is not None:
        from skincal.detect.module_fit import pads_in_modules

        count = int(pads_in_modules(found.uv, found.pitch_px, pattern.module_pads).sum())
    return float(count) * found.pitch_px**2 * fit


def lattice_irregularity(uv: np.ndarray, pitch_px: float) -> float:
    """How far the points ``uv`` (N, 2) pixels are from a lattice: the median, over every pad
    and every two of its neighbours (0.6-1.4 ``pitch_px`` away) on opposite sides of it, of
    the pad's distance from their midpoint, in pixels; inf with fewer than 10 such triples.
    A lattice seen in perspective stays centrally symmetric about each pad to first order,
    so this is the pads' own centring noise, with no truth needed."""
    from scipy.spatial import cKDTree

    if len(uv) < 7 or pitch_px <= 0:
        return float("inf")
    distance, index = cKDTree(uv).query(uv, k=7)
    vectors = uv[index[:, 1:]] - uv[:, None]  # (N, 6, 2)
    near = (distance[:, 1:] > 0.6 * pitch_px) & (distance[:, 1:] < 1.4 * pitch_px)
    gap = np.linalg.norm(vectors[:, :, None] + vectors[:, None], axis=-1) / 2  # (N, 6, 6)
    opposite = near[:, :, None] & near[:, None] & (gap < 0.15 * pitch_px)
    opposite &= np.triu(np.ones((6, 6), bool), 1)[None]
    return float(np.median(gap[opposite])) if opposite.sum() >= 10 else float("inf")


def better_centred(
    gray: np.ndarray, found: PadCandidates, radii: np.ndarray, squash: np.ndarray | None = None
) -> np.ndarray:
    """(N, 2) float64: the centres of ``found``'s pads in ``gray`` (H, W) float32 (``radii``
    (N,) the radius each was found at), as their votes' peaks or centred on their rings
    (``centred_on_rings``), whichever puts this capture's pads on the more regular lattice
    (``lattice_irregularity``). Neither is right everywhere: on skin seen at 45-60 degrees
    the votes' peaks of copper pads lay 0.8 px from the truth and the rings' centres 0.3 px
    (the demo part at 848x480); on the twin's 1280x720 frames and the building photos the
    rings put more pads over 3 px off (a neighbour's outline or a module's edge enters
    them), the peaks fewer. ``squash`` (N, 3): how each pad is foreshortened, if known
    (``detect.foreshortening``)."""
    ringed = found.uv.copy()
    for radius in np.unique(radii):
        at = radii == radius
        ringed[at] = centred_on_rings(
            gray, found.uv[at], radius, squash=None if squash is None else squash[at]
        )
    at_peaks = lattice_irregularity(found.uv, found.pitch_px)
    return ringed if lattice_irregularity(ringed, found.pitch_px) < at_peaks else found.uv


def _finished(color, gray, found: PadCandidates, radii, pattern: PadPattern, edges=None):
    """``found`` centred (``better_centred``; ``radii`` (N,) the radius each was found at),
    then only those of the capture's own pad colour; their modules completed where
    ``pattern`` gives the module's layout (``detect.module_fit``, with ``gray``'s
    ``edges``); then only the pads in large linked groups, centred on their outlines
    (``centred_on_outlines``)."""
    if not len(found):
        return found
    squash = edges.at(found.uv) if edges is not None else None
    found = replace(found, uv=better_centred(gray, found, radii, squash))
    squash = edges.at(found.uv) if edges is not None else None
    radius = float(np.median(radii))
    # the capture's pad colour is that of the pads its modules explain best: where clutter
    # of another colour passes the geometry as often as the skin, the plain median of all
    # lies between the two
    weights = None
    if pattern.module_pads is not None:
        from skincal.detect.module_fit import module_support

        weights = module_support(found.uv, found.pitch_px, pattern.module_pads)
    found = found.select(
        of_pads_colour(
            color, found.uv, radius, found.pitch_px, squash=squash, reference_weights=weights
        )
    )
    if pattern.module_pads is None:
        kept = found.select(in_large_clusters(found.uv, found.pitch_px))
        return centred_on_outlines(gray, kept, radius, pattern, edges)
    # below the cluster test: a module of which geometry found 3-5 pads is not a large group
    # until its other pads are found
    from skincal.detect.module_fit import completed_modules

    completed = completed_modules(color, found, pattern.module_pads, edges)
    # a group needs as many pads found as without completion: pads added to a few blobs of
    # clutter that fit the layout make no group
    was_found = np.arange(len(completed)) < len(found)
    kept = completed.select(in_large_clusters(completed.uv, found.pitch_px, counted=was_found))
    return centred_on_outlines(gray, kept, radius, pattern, edges)


def centred_on_outlines(
    gray: np.ndarray, found: PadCandidates, radius_px: float, pattern: PadPattern, edges=None
) -> PadCandidates:
    """``found`` (pads of ``gray`` (H, W) float32, of about ``radius_px``) where ``pattern``
    has the module's layout and board outline: the pads of the modules placed over them
    (``module_fit.module_places``) centred on their outlines along the rays that stay on
    their board (``edge_centring``); the other pads as they were. All rays, the shell's
    included, would move a drawn module's outer pads by up to 2 % of their distance from
    its centre."""
    from skincal.detect.edge_centring import centred_on_edges, rays_on_board
    from skincal.detect.module_fit import module_places

    if not len(found) or pattern.module_pads is None or pattern.module_outline is None:
        return found
    pads, turn, modules = module_places(found.uv, found.pitch_px, pattern.module_pads)
    on_board = rays_on_board(
        pads, turn, radius_px / found.pitch_px, pattern.module_pads, pattern.module_outline
    )
    squash = edges.at(found.uv) if edges is not None else None
    moved = centred_on_edges(gray, found.uv, radius_px, on_board, squash, modules)
    return replace(found, uv=moved)


def _pads_by_depth(gray, pattern, radius_map, edges) -> tuple[PadCandidates, np.ndarray]:
    """``find_pads``'s pads on the lattice with the expected radius known at every pixel
    (0 where none is looked for), and the radius (N,) each was found at."""
    valid = radius_map > 0
    if valid.sum() < 16:
        return PadCandidates.empty(), np.zeros(0)
    low, high = np.percentile(radius_map[valid], [0.5, 99.5])
    band = RADIUS_STEP**2
    parts = []
    for radius in searched_radii(max(low / RADIUS_STEP, 1.0), max(high * RADIUS_STEP, 1.0)):
        near = valid & (radius_map > radius / band) & (radius_map < radius * band)
        found = candidates_at(gray, radius, pattern, mask=near, edges=edges)
        parts.append(found.select(found.on_lattice))
    uv = np.concatenate([p.uv for p in parts])
    if not len(uv):
        return PadCandidates.empty(), np.zeros(0)
    radii = np.concatenate([np.full(len(p.uv), p.radius_px) for p in parts])
    pitches = np.concatenate([np.full(len(p.uv), p.pitch_px) for p in parts])
    likeness = np.concatenate([p.likeness for p in parts])
    # neighbouring radii find the same pad: the one it is most alike at stays
    keep = _apart_on_skin(uv, likeness, 0.5 * float(np.median(pitches)), edges.at(uv))
    found = PadCandidates(
        uv[keep],
        np.concatenate([p.votes for p in parts])[keep],
        likeness[keep],
        np.concatenate([p.triangles for p in parts])[keep],
        float(np.median(radii[keep])),
        float(np.median(pitches[keep])),
    )
    return found, radii[keep]


def _apart_on_skin(uv: np.ndarray, score: np.ndarray, radius_px: float, squash=None) -> np.ndarray:
    """(N,) bool: the points of ``uv`` (N, 2) pixels no stronger kept point (by ``score``
    (N,)) lies within ``radius_px`` of, distances as on skin facing the camera where
    ``squash`` (N, 3) gives each point's foreshortening (``rectified_lengths``): seen
    obliquely, two neighbouring pads are closer in the image than half a pitch."""
    from scipy.spatial import cKDTree

    from skincal.detect.peaks import suppress_close

    if squash is None or not len(uv):
        return suppress_close(uv, score, radius_px)
    keep = np.zeros(len(uv), bool)
    beaten = np.zeros(len(uv), bool)
    tree = cKDTree(uv)
    for i in np.argsort(-np.asarray(score), kind="stable"):
        if beaten[i]:
            continue
        keep[i] = True
        near = np.array([j for j in tree.query_ball_point(uv[i], radius_px) if j != i], int)
        if len(near):
            pairs = np.c_[np.full(len(near), i), near]
            beaten[near[rectified_lengths(uv, pairs, squash) < radius_px]] = True
    return keep
