"""Dense evaluation: a window classifier run over a whole image in one pass.

``densify`` rewrites a network of unpadded convolutions, max-pools, ReLUs, a flatten and
linear layers into a fully convolutional one: a pool of stride s becomes a stride-1 pool and
every later layer is dilated by s (the a-trous trick), the first linear layer becomes a
convolution whose kernel covers the remaining window, later linear layers 1x1 convolutions.
Output pixel (y, x) is then exactly the classifier's output for the window whose top-left
pixel is (y, x), i.e. centred at (x + 7.5, y + 7.5). ``sliding_window`` is the reference: the
original network on one window at a time (the thesis's way), or in batches.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from skincal.detect.networks import WINDOW, Normalise


class DilatedMaxPool(nn.Module):
    """Stride-1 max-pool of a k x k kernel with dilation d, as elementwise maxima of the
    k * k shifted views, written into one output (torch's dilated max_pool2d is several times
    slower on the CPU, and a new full-size tensor per step costs more than the maxima)."""

    def __init__(self, kernel: int, dilation: int):
        super().__init__()
        self.kernel = kernel
        self.dilation = dilation

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        reach = (self.kernel - 1) * self.dilation
        h, w = x.shape[-2] - reach, x.shape[-1] - reach
        views = [
            x[
                ...,
                i * self.dilation : i * self.dilation + h,
                j * self.dilation : j * self.dilation + w,
            ]
            for i in range(self.kernel)
            for j in range(self.kernel)
        ]
        if len(views) == 1:
            return views[0]
        out = torch.maximum(views[0], views[1])
        for view in views[2:]:
            torch.maximum(out, view, out=out)
        return out


def densify(network: nn.Sequential, window: int = WINDOW) -> nn.Sequential:
    """A fully convolutional copy of ``network`` (weights shared by value, not trained)."""
    layers: list[nn.Module] = []
    dilation = 1
    size = window  # spatial size of the feature map of one window
    channels = 3
    flattened = False
    for layer in network:
        if isinstance(layer, nn.ReLU):
            # in place: the dense pass runs under no_grad, and a full-image copy per layer costs
            layers.append(nn.ReLU(inplace=True))
        elif isinstance(layer, Normalise):
            layers.append(layer.__class__())
        elif isinstance(layer, nn.Conv2d):
            if layer.padding not in ((0, 0), 0) or layer.stride not in ((1, 1), 1):
                raise ValueError("densify needs unpadded stride-1 convolutions")
            conv = nn.Conv2d(
                layer.in_channels, layer.out_channels, layer.kernel_size, dilation=dilation
            )
            conv.weight.data.copy_(layer.weight.data)
            conv.bias.data.copy_(layer.bias.data)
            layers.append(conv)
            size = size - (layer.kernel_size[0] - 1)
            channels = layer.out_channels
        elif isinstance(layer, nn.MaxPool2d):
            k = layer.kernel_size if isinstance(layer.kernel_size, int) else layer.kernel_size[0]
            s = layer.stride if isinstance(layer.stride, int) else layer.stride[0]
            layers.append(DilatedMaxPool(k, dilation))
            dilation *= s
            size = (size - k) // s + 1
        elif isinstance(layer, nn.Flatten):
            flattened = True
        elif isinstance(layer, nn.Linear):
            if not flattened:
                raise ValueError("a linear layer must follow a flatten")
            if size > 0 and layer.in_features == channels * size * size:
                conv = nn.Conv2d(channels, layer.out_features, size, dilation=dilation)
                conv.weight.data.copy_(
                    layer.weight.data.view(layer.out_features, channels, size, size)
                )
                size = 1
            else:
                conv = nn.Conv2d(layer.in_features, layer.out_features, 1)
                conv.weight.data.copy_(
                    layer.weight.data.view(layer.out_features, layer.in_features, 1, 1)
                )
            conv.bias.data.copy_(layer.bias.data)
            layers.append(conv)
            channels = layer.out_features
        else:
            raise ValueError(f"densify does not know layer {layer.__class__.__name__}")
    # channels last (NHWC): oneDNN's convolutions over a whole image run about twice as fast
    # in this layout on the CPU as in NCHW, with the same outputs up to float rounding
    return nn.Sequential(*layers).eval().to(memory_format=torch.channels_last)


def image_tensor(image: np.ndarray, channels_last: bool = False) -> torch.Tensor:
    """(H, W, 3) uint8 RGB -> (1, 3, H, W) float32; ``channels_last`` keeps the image's own
    pixel-major layout (what ``densify``'s network is fastest on), otherwise NCHW."""
    if channels_last:
        return torch.from_numpy(np.ascontiguousarray(image)).permute(2, 0, 1)[None].float()
    return torch.from_numpy(np.ascontiguousarray(image.transpose(2, 0, 1))).float()[None]


# the dense pass runs over bands of rows whose widest feature map stays under this many
# bytes: glibc's malloc serves every block over 32 MB by a fresh mmap, and faulting its pages
# in cost 35-50 % of the pass on 2 cores; bands re-use heap memory and stay nearer the caches
BAND_BYTES = 24_000_000


@torch.no_grad()
def dense_logits(
    dense: nn.Sequential, image: np.ndarray, window: int = WINDOW, band_bytes: int = BAND_BYTES
) -> np.ndarray:
    """(C, H - 15, W - 15) float32 logits; entry (c, y, x) belongs to the window centred at
    (x + 7.5, y + 7.5). Computed in bands of rows (``band_bytes``), each with the window's
    15 rows of overlap, so the result is the same as one pass over the whole image. (A network
    that ignores its window's last rows, as pooling with floor does, yields more positions;
    those past the image edge are cut.)"""
    h, w = image.shape[:2]
    convs = [layer for layer in dense if isinstance(layer, nn.Conv2d)]
    widest = max(max(c.out_channels for c in convs), 3)
    rows = max(window, int(band_bytes / (4 * widest * w)) - (window - 1))
    out = np.empty(
        (convs[-1].out_channels, max(0, h - window + 1), max(0, w - window + 1)), np.float32
    )
    for y in range(0, h - window + 1, rows):
        band = image[y : y + rows + window - 1]
        logits = dense(image_tensor(band, channels_last=True))[0]
        out[:, y : y + band.shape[0] - window + 1] = logits[
            :, : band.shape[0] - window + 1, : w - window + 1
        ].numpy()
    return out


@torch.no_grad()
def sliding_window(
    network: nn.Sequential,
    image: np.ndarray,
    positions: np.ndarray,
    batch: int = 1,
    window: int = WINDOW,
) -> np.ndarray:
    """Reference: ``network`` on each window whose top-left is ``positions`` (N, 2) (x, y),
    ``batch`` windows at a time (1 = the thesis's one-by-one); returns (N, C) logits.
    Batches run channels last, as the dense pass does (1.6x faster batched on 2 cores; one
    window at a time, the same speed either way)."""
    import copy

    network = copy.deepcopy(network).eval().to(memory_format=torch.channels_last)
    tensor = image_tensor(image)[0]
    out = []
    for start in range(0, len(positions), batch):
        chunk = positions[start : start + batch]
        windows = torch.stack([tensor[:, y : y + window, x : x + window] for x, y in chunk])
        out.append(network(windows.contiguous(memory_format=torch.channels_last)).numpy())
    return np.concatenate(out) if out else np.zeros((0, 2), np.float32)
