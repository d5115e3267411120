"""The thesis's classifier family for 16x16x3 cutouts: MLP and CNN1-CNN5.

Binary outputs trained with BCE-with-logits, ReLU activations. Every network here has two
output logits, one per class (taxel, thermal pad), each a binary decision, so that thermal pads
are told apart from taxels in the same pass. Convolutions are unpadded and poolings are plain
max-pools, which is what lets ``dense.densify`` evaluate a network at every window position of
an image in one pass, exactly as the window-by-window classifier would.
"""

from __future__ import annotations

import torch
from torch import nn

WINDOW = 16
CLASSES = ("taxel", "thermal")
# a verifier (``detect.verify``) has two more outputs: the offset (u, v) from its window's
# centre to the nearest pad's centre, in pad pitches times ``OFFSET_SCALE``
VERIFIER_OUTPUTS = 4
OFFSET_SCALE = 5.0


class Normalise(nn.Module):
    """uint8-range RGB to roughly unit range; part of the network so weights carry it."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return (x - 127.5) / 64.0


def _fc(sizes: list[int]) -> list[nn.Module]:
    layers: list[nn.Module] = []
    for i, (a, b) in enumerate(zip(sizes, sizes[1:], strict=False)):
        layers.append(nn.Linear(a, b))
        if i < len(sizes) - 2:
            layers.append(nn.ReLU())
    return layers


# in ``_network``'s convolutions: a 2 x 2 max-pool
POOL = "pool"


def _network(convolutions: tuple, sizes: list[int], outputs: int) -> nn.Sequential:
    """``Normalise``, then ``convolutions`` in order (``(in channels, out channels, kernel)``:
    an unpadded convolution and a ReLU; ``POOL``: a 2 x 2 max-pool), flattened, then fully
    connected layers of ``sizes`` (the first: the flattened features) and ``outputs``."""
    layers: list[nn.Module] = [Normalise()]
    for layer in convolutions:
        layers += [nn.MaxPool2d(2)] if layer == POOL else [nn.Conv2d(*layer), nn.ReLU()]
    return nn.Sequential(*layers, nn.Flatten(), *_fc([*sizes, outputs]))


def mlp(outputs: int = len(CLASSES)) -> nn.Sequential:
    """3 fully connected layers."""
    return _network((), [3 * WINDOW * WINDOW, 128, 64], outputs)


def cnn1(outputs: int = len(CLASSES)) -> nn.Sequential:
    """1 convolution + 3 fully connected layers."""
    return _network(((3, 8, 5), POOL), [8 * 6 * 6, 64, 32], outputs)


def cnn2(outputs: int = len(CLASSES)) -> nn.Sequential:
    """LeNet-like: 2 convolutions with pooling, then fully connected layers."""
    return _network(((3, 6, 5), POOL, (6, 16, 5), POOL), [16 * 1 * 1, 32, 16], outputs)


def cnn3(outputs: int = len(CLASSES)) -> nn.Sequential:
    """2 convolutions, other kernels and channels than CNN2."""
    return _network(((3, 16, 3), POOL, (16, 32, 3), POOL), [32 * 2 * 2, 64, 32], outputs)


def cnn4(outputs: int = len(CLASSES)) -> nn.Sequential:
    """3 convolutions + 3 fully connected layers."""
    convolutions = ((3, 16, 3), (16, 32, 3), POOL, (32, 32, 3), POOL)
    return _network(convolutions, [32 * 2 * 2, 64, 32], outputs)


def cnn5(outputs: int = len(CLASSES)) -> nn.Sequential:
    """4 convolutions + 3 fully connected layers."""
    convolutions = ((3, 16, 3), (16, 16, 3), POOL, (16, 32, 3), (32, 32, 3))
    return _network(convolutions, [32 * 2 * 2, 64, 32], outputs)


NETWORKS = {"mlp": mlp, "cnn1": cnn1, "cnn2": cnn2, "cnn3": cnn3, "cnn4": cnn4, "cnn5": cnn5}


def build_network(name: str, outputs: int = len(CLASSES)) -> nn.Sequential:
    """``name``'s network with ``outputs`` logits (2: taxel, thermal; ``VERIFIER_OUTPUTS``
    adds the offset to the pad's centre)."""
    from skincal.errors import SkincalError

    if name not in NETWORKS:
        raise SkincalError(
            f"unknown network '{name}'; networks: {', '.join(NETWORKS)}", field="--network"
        )
    return NETWORKS[name](outputs)


def count_parameters(network: nn.Module) -> int:
    return sum(p.numel() for p in network.parameters())
