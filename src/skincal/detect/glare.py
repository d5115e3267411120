"""Taxels whose pads a highlight clips: bright discs of a pad's size on saturated skin.

Under a strong highlight the pads (gold, glossier than the soldermask around them) saturate
first. The network learnt pads that show their colour, and the colour gate keeps skin-green
pixels, so both pass over a pad clipped to near white; yet such a pad still stands out as a
disc a little brighter than the pale soldermask around it, in the channel that clips last
(the least of R, G, B). A Laplacian of Gaussian at the pad's scale finds those discs; only
where the image is saturated, only where the disc reads near white in every channel (one
that still shows its colour is the network's to judge), and only among other pads, one of
them the network's: a clipped pad sits in a lattice of pads, a highlight on the shell or on
clutter does not.

Written here rather than taken from OpenCV's ``SimpleBlobDetector`` or scikit-image's
``blob_log`` because the scale is known (the pad pitch at the skin's distance) and the
decision needs the saturation share and the other pads around each blob.
"""

from __future__ import annotations

import numpy as np

from skincal.detect.peaks import find_peaks
from skincal.validate import check_rgb

# a pad's radius in pad pitches (Triangle_10pad: radius 2.2, pitch 6.43 GUI units)
PAD_RADIUS_PITCHES = 2.2 / 6.43
# a pixel is saturated when a channel reaches this: noise and JPEG after the clipping leave
# clipped pixels anywhere from about 235 to 255 (254 found 9 fewer pads on the tuning frames)
SATURATED_DN = 245
# a clipped pad: at least this share of the pad-sized square around it saturated (0.2-0.3
# found the same pads on the tuning frames, 0.5 found 8 fewer, once the core rule holds)
MIN_SATURATED_SHARE = 0.3
# the disc's contrast (the LoG response, scale-normalised, in 8-bit DN) over its surroundings;
# with MIN_CONTEXT_PADS chosen on the tuning frames (12 glare-style, 16 training-style frames
# of the training parts): 15 DN or 2 pads found a few more and twice the false detections
MIN_CONTRAST_DN = 20.0
# the smaller curvature of the smoothed image over the larger, at a peak: a lone disc 1, a pad
# seen at 60 degrees (an ellipse of axes 1 : 0.5) about 0.66, a bright bar 0 (the shell's
# strip between two modules, under a highlight, is about a pad wide); clipped pads among
# clipped neighbours measure less (median 0.36 on the glare-style tuning frames), so the
# floor is low: on both tuning sets 0.15 kept every pad found and dropped 4 of the 5 false
# ones (0.2 lost 6 right ones)
MIN_ROUNDNESS = 0.15
# a pad has other pads (taxel detections, or clipped pads found here) around it
CONTEXT_PITCHES = 1.5
MIN_CONTEXT_PADS = 3
# no detection of the network's within this many pitches: that pad is already found
CLEAR_PITCHES = 0.5
# a clipped pad is near white: the least channel's mean over its core (half its radius) at
# least this. A disc that still shows its colour is the network's to judge; on the tuning
# frames the discs step 8 found wrongly read 111-164 there, the right ones 216-245
MIN_CORE_LEAST_DN = 200.0
# ... and a taxel detection of the network's lies within this many pitches: clipped discs
# vouching only for each other were a white object's texture (7 in one fresh frame)
ANCHOR_PITCHES = 2.0
# a network detection on a clipped pad (its core near white) is moved onto the pad's
# brightness centroid, at most this far: the network places it 3-6 px off such a pad, which
# then counts as missed and the detection as false (on the tuning frames one move of up to
# 0.25-0.4 pitches found 2 more taxels for 2 fewer false detections; 2 or 3 moves less)
CENTRE_MAX_PITCHES = 0.4


def clipped_pads(
    color: np.ndarray,
    detected_uv: np.ndarray,
    taxel_uv: np.ndarray,
    pitch_px: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Clipped pads in ``color`` (H, W, 3) uint8 that the network did not find.

    ``detected_uv`` (M, 2) pixels: every detection already made (taxels and thermal pads),
    none of which is found again; ``taxel_uv`` (T, 2): the taxel detections, which count as
    pads around a candidate (one of them within ``ANCHOR_PITCHES``); ``pitch_px``: the pad
    pitch in pixels at the skin's distance.

    Returns ``uv`` (N, 2) float64 pixels (OpenCV convention) and ``contrast`` (N,) float64,
    the disc's LoG response in 8-bit DN (at least ``MIN_CONTRAST_DN``). Nothing found (no
    saturated pixel, no taxel detection, no pad-like disc): arrays of shape (0, 2) and (0,).
    """
    import cv2
    from scipy.spatial import cKDTree

    nothing = np.zeros((0, 2)), np.zeros(0)
    check_rgb(color)
    if pitch_px <= 0:
        raise ValueError(f"pitch_px must be positive, got {pitch_px}")
    least_full, brightest = least_and_brightest(color)
    saturated = brightest >= SATURATED_DN
    # no taxel found at all: no skin in view, or none the network can read to vouch for it
    if not saturated.any() or not len(taxel_uv):
        return nothing
    radius = PAD_RADIUS_PITCHES * pitch_px
    sigma = radius / np.sqrt(2.0)  # the LoG responds most to a disc of radius sigma * sqrt(2)
    # only the box around the saturated pixels, grown by a pitch and the filter's reach
    ys, xs = np.nonzero(saturated)
    margin = int(np.ceil(pitch_px + 4 * sigma))
    h, w = saturated.shape
    x0, y0 = max(0, xs.min() - margin), max(0, ys.min() - margin)
    x1, y1 = min(w, xs.max() + margin + 1), min(h, ys.max() + margin + 1)
    least = least_full[y0:y1, x0:x1].astype(np.float32)
    smooth = cv2.GaussianBlur(least, (0, 0), sigma)
    response = -(sigma**2) * cv2.Laplacian(smooth, cv2.CV_32F)
    share = pad_square_share(saturated[y0:y1, x0:x1], radius)
    response[share < MIN_SATURATED_SHARE] = 0
    ys, xs = np.nonzero(response > MIN_CONTRAST_DN)
    if not len(xs):
        return nothing
    # the peaks' search, confined to the bright discs' box (it is most of the cost)
    reach = int(np.ceil(0.5 * pitch_px)) + 3
    bx0, by0 = max(0, xs.min() - reach), max(0, ys.min() - reach)
    response = response[by0 : ys.max() + reach + 1, bx0 : xs.max() + reach + 1]
    peaks = find_peaks(response, MIN_CONTRAST_DN, 0.5 * pitch_px)
    contrast = response[peaks[:, 1], peaks[:, 0]].astype(float)
    # the disc's own brightness places it better than the LoG's peak, which its clipped
    # neighbours pull (on the glare-style tuning frames: median 0.42 px off, against 0.87 px)
    uv = disc_centroid(least, vertex(response, peaks) + [bx0, by0], radius) + [x0, y0]
    round_ = roundness(smooth, peaks + [bx0, by0]) >= MIN_ROUNDNESS
    uv, contrast = uv[round_], contrast[round_]
    white = core_mean(least, uv - [x0, y0], 0.5 * radius) >= MIN_CORE_LEAST_DN
    uv, contrast = uv[white], contrast[white]
    detected_uv = np.asarray(detected_uv, float).reshape(-1, 2)
    if len(detected_uv):
        gap, _ = cKDTree(detected_uv).query(uv)
        new = gap > CLEAR_PITCHES * pitch_px
        uv, contrast = uv[new], contrast[new]
    if not len(uv):
        return nothing
    taxel_uv = np.asarray(taxel_uv, float).reshape(-1, 2)
    pads = np.r_[taxel_uv, uv]
    around = cKDTree(pads).query_ball_point(uv, CONTEXT_PITCHES * pitch_px, return_length=True)
    anchored = cKDTree(taxel_uv).query(uv)[0] <= ANCHOR_PITCHES * pitch_px
    keep = (np.asarray(around) - 1 >= MIN_CONTEXT_PADS) & anchored
    return uv[keep], contrast[keep]


def centre_on_clipped(color: np.ndarray, uv: np.ndarray, pitch_px: float) -> np.ndarray:
    """Detections ``uv`` (N, 2) pixels of ``color`` (H, W, 3) uint8, those on a clipped pad
    (the least channel's mean over the pad's core at least ``MIN_CORE_LEAST_DN``) moved to the
    centroid of its brightness (``disc_centroid``, the centre step 8 gives its own pads), at
    most ``CENTRE_MAX_PITCHES`` pad pitches; (N, 2) float64, the others unchanged."""

    uv = np.array(uv, float).reshape(-1, 2)
    if not len(uv):
        return uv
    least = least_and_brightest(color)[0].astype(np.float32)
    radius = PAD_RADIUS_PITCHES * pitch_px
    clipped = core_mean(least, uv, 0.5 * radius) >= MIN_CORE_LEAST_DN
    if not clipped.any():
        return uv
    step = disc_centroid(least, uv[clipped], radius) - uv[clipped]
    length = np.linalg.norm(step, axis=1, keepdims=True)
    limit = CENTRE_MAX_PITCHES * pitch_px
    uv[clipped] += step * np.minimum(1.0, limit / np.maximum(length, 1e-9))
    return uv


def least_and_brightest(color: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(H, W) uint8 each: the least and the greatest of the three channels of ``color``
    (H, W, 3) uint8, per pixel (OpenCV's per-pixel min and max: numpy's are slow)."""
    import cv2

    channels = cv2.split(np.ascontiguousarray(color))
    least = cv2.min(cv2.min(channels[0], channels[1]), channels[2])
    brightest = cv2.max(cv2.max(channels[0], channels[1]), channels[2])
    return least, brightest


def pad_square_share(mask: np.ndarray, radius: float) -> np.ndarray:
    """(H, W) float32: the share of ``mask`` (H, W) bool set in the pad-sized square (side
    ``2 radius`` px, odd) around each pixel."""
    import cv2

    side = int(2 * radius) | 1
    return cv2.blur(mask.astype(np.float32), (side, side))


def roundness(smooth: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(N,) the smaller over the larger principal curvature of ``smooth`` (H, W) float32 at
    integer ``points`` (N, 2) (x, y), where both curve the same way (a blob); 0 elsewhere (a
    ridge, a saddle). The curvatures are OpenCV's 3 x 3 Sobel second derivatives, taken at the
    points only (edges mirrored as ``cv2.Sobel`` does, BORDER_REFLECT_101)."""
    h, w = smooth.shape

    def around(index, size):  # (N, 3) the index and its two neighbours, mirrored at the edges
        near = index[:, None] + np.array([-1, 0, 1])
        near = np.abs(near)
        return np.where(near > size - 1, 2 * (size - 1) - near, near)

    rows, cols = around(points[:, 1], h), around(points[:, 0], w)
    patch = smooth[rows[:, :, None], cols[:, None, :]].astype(np.float32)  # (N, 3, 3) [y, x]
    second, smoothing, first = (
        np.array([1, -2, 1], np.float32),
        np.array([1, 2, 1], np.float32),
        np.array([-1, 0, 1], np.float32),
    )
    dxx = np.einsum("nij,i,j->n", patch, smoothing, second)
    dyy = np.einsum("nij,i,j->n", patch, second, smoothing)
    dxy = np.einsum("nij,i,j->n", patch, first, first)
    half_trace = (dxx + dyy) / 2
    spread = np.sqrt(((dxx - dyy) / 2) ** 2 + dxy**2)
    small, large = np.abs(half_trace) - spread, np.abs(half_trace) + spread
    return np.where(small > 0, small / np.maximum(large, 1e-12), 0.0)


def vertex(response: np.ndarray, peaks: np.ndarray) -> np.ndarray:
    """(N, 2) sub-pixel (x, y) of integer ``peaks`` (N, 2) of ``response`` (H, W): the vertex of
    a parabola through each peak and its two neighbours, along x and along y (where
    ``disc_centroid`` starts)."""
    h, w = response.shape
    x = np.clip(peaks[:, 0], 1, w - 2)
    y = np.clip(peaks[:, 1], 1, h - 2)
    centre = response[y, x]
    out = peaks.astype(float)
    for axis, (before, after) in enumerate(
        ((response[y, x - 1], response[y, x + 1]), (response[y - 1, x], response[y + 1, x]))
    ):
        curvature = before - 2 * centre + after
        step = np.where(
            curvature < 0, 0.5 * (before - after) / np.where(curvature < 0, curvature, -1), 0
        )
        out[:, axis] += np.clip(step, -0.5, 0.5)
    return out


def disc_centroid(least: np.ndarray, uv: np.ndarray, radius: float) -> np.ndarray:
    """(N, 2) centroids of the brightness above the surroundings' median within ``radius``
    + 1 px of each of ``uv`` (N, 2) pixels in ``least`` (H, W) float32."""
    out = np.array(uv, float)
    h, w = least.shape
    reach = int(np.ceil(radius)) + 2
    for k, (u, v) in enumerate(out.copy()):
        x, y = int(round(u)), int(round(v))
        xa, xb, ya, yb = (
            max(0, x - reach),
            min(w, x + reach + 1),
            max(0, y - reach),
            min(h, y + reach + 1),
        )
        patch = least[ya:yb, xa:xb]
        yy, xx = np.mgrid[ya:yb, xa:xb]
        inside = (xx - u) ** 2 + (yy - v) ** 2 <= (radius + 1) ** 2
        if inside.all() or not inside.any():
            continue
        weight = np.clip(patch - np.median(patch[~inside]), 0, None) * inside
        if weight.sum() > 0:
            out[k] = ((weight * xx).sum() / weight.sum(), (weight * yy).sum() / weight.sum())
    return out


def core_mean(image: np.ndarray, uv: np.ndarray, radius: float) -> np.ndarray:
    """(N,) the mean of ``image`` (H, W) within ``radius`` px (at least 1, so that the nearest
    pixel counts) of each of ``uv`` (N, 2) pixels inside the image, pixel centres at
    integers."""
    h, w = image.shape
    uv = np.asarray(uv, float).reshape(-1, 2)
    radius = max(radius, 1.0)
    reach = int(np.ceil(radius))
    offsets = np.arange(-reach, reach + 1)
    # every point's square of pixels at once: (N, side, side)
    xx = np.round(uv[:, 0]).astype(int)[:, None, None] + offsets[None, None, :]
    yy = np.round(uv[:, 1]).astype(int)[:, None, None] + offsets[None, :, None]
    near = (xx - uv[:, 0, None, None]) ** 2 + (yy - uv[:, 1, None, None]) ** 2 <= radius**2
    near &= (xx >= 0) & (xx < w) & (yy >= 0) & (yy < h)
    values = image[np.clip(yy, 0, h - 1), np.clip(xx, 0, w - 1)]
    return (values * near).sum(axis=(1, 2)) / near.sum(axis=(1, 2))
