"""Training the classifiers on cutouts, with validation curves and a confusion matrix."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch
from torch import nn

from skincal.detect.dataset import Cutouts
from skincal.detect.networks import CLASSES, OFFSET_SCALE, build_network


@dataclass
class TrainConfig:
    """Defaults are the thesis's: SGD, lr 1e-3, 80 epochs, batch 32."""

    network: str = "cnn4"
    epochs: int = 80
    batch: int = 32
    lr: float = 1e-3
    optimizer: str = "sgd"
    momentum: float = 0.0
    weight_decay: float = 0.0
    seed: int = 0
    augment: bool = True
    # lighting the training scenes do not span: exposure, white balance, contrast, noise and
    # specular highlights (used for the verifier; off, only a gain of 0.8-1.2 is drawn)
    photometric: bool = False
    glare_probability: float = 0.15
    # the share of windows whose colours are remapped at random (``colour_maps``): each
    # channel's contrast about the window's mean permuted, sign-flipped and rescaled, the mean
    # moved anywhere, so the network learns pads by shape and contrast, not by hue or polarity
    colour_maps: float = 0.0
    thermal_weight: float = 0.5
    # "constant" (thesis) or "cosine": the rate falls to zero over the run, so the network
    # kept is not wherever the last noisy step of a constant rate left it
    schedule: str = "constant"
    # 2 logits (taxel, thermal), or networks.VERIFIER_OUTPUTS: also the offset to the pad's
    # centre, learnt where the cutouts carry one (smooth L1, with this weight)
    outputs: int = len(CLASSES)
    offset_weight: float = 1.0

    def __post_init__(self):
        from skincal.errors import SkincalError

        if self.optimizer not in ("sgd", "adam"):
            raise SkincalError(
                f"unknown optimizer '{self.optimizer}' (sgd or adam)", field="--optimizer"
            )
        if self.schedule not in ("constant", "cosine"):
            raise SkincalError(
                f"unknown schedule '{self.schedule}' (constant or cosine)", field="--schedule"
            )


@dataclass
class TrainResult:
    network: nn.Module
    config: TrainConfig
    train_loss: list[float] = field(default_factory=list)
    val_loss: list[float] = field(default_factory=list)
    val_accuracy: list[float] = field(default_factory=list)
    confusion: np.ndarray | None = None  # [[tn, fp], [fn, tp]] for the taxel output


def _tensors(cutouts: Cutouts):
    """(images (N, 3, h, w), labels (N, 4): taxel, thermal, offset u, v in pitches or NaN)."""
    x = torch.from_numpy(cutouts.images.transpose(0, 3, 1, 2).copy()).float()
    y = torch.from_numpy(np.c_[cutouts.taxel, cutouts.thermal, cutouts.offsets()]).float()
    return x, y


def _turn(
    x: torch.Tensor, y: torch.Tensor, generator: torch.Generator
) -> tuple[torch.Tensor, torch.Tensor]:
    """A batch (B, 3, h, w) and its labels (B, 4) turned by a random quarter turn and maybe
    flipped: pads are discs, so the classes stay; the offsets turn with the image."""
    k = int(torch.randint(4, (1,), generator=generator))
    x = torch.rot90(x, k, dims=(2, 3))
    du, dv = y[:, 2], y[:, 3]
    for _ in range(k):  # rot90 takes the pixel at offset (du, dv) to (dv, -du)
        du, dv = dv, -du
    if torch.rand(1, generator=generator) < 0.5:
        x = torch.flip(x, dims=(3,))
        du = -du
    return x, torch.cat([y[:, :2], du[:, None], dv[:, None]], dim=1)


def colour_maps(x: torch.Tensor, generator: torch.Generator, share: float) -> torch.Tensor:
    """A batch (B, 3, h, w) in 0-255 with a random ``share`` of its windows recoloured: each
    window's contrast about its own mean, ``c = x - mean``, mapped by a random matrix (a
    channel permutation, a polarity for the whole window flipped half the time and for each
    channel 15 % of the time, gains from 0.4 to 2.5, a random part of grey mixed in) and put
    back on a mean of any colour. Skin looks differ by exactly such maps (board hue, lighter or
    darker pads, white balance), so the network is taught to read the shape of the contrast."""
    n = x.shape[0]
    chosen = torch.rand(n, generator=generator) < share
    m = int(chosen.sum())
    if m == 0:
        return x
    xs = x[chosen]
    mean = xs.mean(dim=(2, 3), keepdim=True)
    order = torch.argsort(torch.rand((m, 3), generator=generator), dim=1)
    permutation = torch.zeros((m, 3, 3)).scatter_(2, order[:, :, None], 1.0)
    polarity = torch.where(torch.rand((m, 1), generator=generator) < 0.5, -1.0, 1.0)
    polarity = polarity * torch.where(torch.rand((m, 3), generator=generator) < 0.15, -1.0, 1.0)
    gain = torch.exp(np.log(0.4) + np.log(2.5 / 0.4) * torch.rand((m, 3), generator=generator))
    matrix = permutation * (polarity * gain)[:, :, None]
    mixed = torch.rand((m, 1, 1), generator=generator) < 0.3
    grey = torch.rand((m, 1, 1), generator=generator) * mixed
    matrix = (1 - grey) * matrix + grey * matrix.sum(dim=1, keepdim=True).expand(-1, 3, -1) / 3
    centred = torch.einsum("bij,bjhw->bihw", matrix, xs - mean)
    new_mean = 30 + 195 * torch.rand((m, 3, 1, 1), generator=generator)
    x = x.clone()
    x[chosen] = (centred + new_mean).clamp(0, 255)
    return x


def _augment(x: torch.Tensor, generator: torch.Generator, config: TrainConfig) -> torch.Tensor:
    """Photometric changes of a batch (B, 3, h, w) in 0-255 (labels stay)."""
    n = x.shape[0]

    def uniform(low, high, *shape):
        return low + (high - low) * torch.rand((n, *shape), generator=generator)

    if config.colour_maps > 0:
        x = colour_maps(x, generator, config.colour_maps)
    if not config.photometric:
        return (x * uniform(0.8, 1.2, 1, 1, 1)).clamp(0, 255)
    exposure = torch.exp(uniform(np.log(0.55), np.log(1.45), 1, 1, 1))
    white_balance = uniform(0.85, 1.15, 3, 1, 1)
    mean = x.mean(dim=(1, 2, 3), keepdim=True)
    contrast = uniform(0.7, 1.3, 1, 1, 1)
    x = ((x - mean) * contrast + mean) * exposure * white_balance
    x = x + uniform(0.0, 6.0, 1, 1, 1) * torch.randn(x.shape, generator=generator)
    # a specular highlight: a bright blob anywhere in the window, clipped like a sensor
    h, w = x.shape[2:]
    glare = torch.rand(n, generator=generator) < config.glare_probability
    if glare.any():
        m = int(glare.sum())
        centre = torch.rand((m, 2), generator=generator) * torch.tensor([w - 1.0, h - 1.0])
        sigma = 1.5 + 3.5 * torch.rand((m, 1, 1), generator=generator)
        amplitude = 80 + 220 * torch.rand((m, 1, 1), generator=generator)
        yy, xx = torch.meshgrid(torch.arange(h), torch.arange(w), indexing="ij")
        d2 = (xx[None] - centre[:, 0, None, None]) ** 2 + (yy[None] - centre[:, 1, None, None]) ** 2
        x[glare] = x[glare] + (amplitude * torch.exp(-d2 / (2 * sigma**2)))[:, None]
    return x.clamp(0, 255)


def evaluate(network: nn.Module, cutouts: Cutouts, thermal_weight: float = 0.5):
    """(loss, taxel accuracy, confusion [[tn, fp], [fn, tp]]) on ``cutouts``."""
    x, y = _tensors(cutouts)
    network.eval()
    with torch.no_grad():
        logits = torch.cat([network(x[i : i + 2048]) for i in range(0, len(x), 2048)])
    loss = _loss(logits, y, thermal_weight).item()
    predicted = (logits[:, 0] > 0).numpy()
    truth = y[:, 0].numpy() >= 0.5  # soft near-miss labels count by their side of 0.5
    confusion = np.array(
        [
            [np.sum(~predicted & ~truth), np.sum(predicted & ~truth)],
            [np.sum(~predicted & truth), np.sum(predicted & truth)],
        ]
    )
    return loss, float((predicted == truth).mean()), confusion


def _loss(logits, y, thermal_weight, offset_weight=1.0):
    bce = nn.functional.binary_cross_entropy_with_logits
    known = torch.isfinite(y[:, 0])  # NaN: a cutout that teaches only its offset
    if known.all():
        loss = bce(logits[:, 0], y[:, 0]) + thermal_weight * bce(logits[:, 1], y[:, 1])
    elif known.any():
        taxel, thermal = logits[known, :2].T
        loss = bce(taxel, y[known, 0]) + thermal_weight * bce(thermal, y[known, 1])
    else:
        loss = logits.sum() * 0.0
    labelled = torch.isfinite(y[:, 2])
    if logits.shape[1] > 2 and labelled.any():
        offset = logits[labelled, 2:4]
        loss = loss + offset_weight * nn.functional.smooth_l1_loss(
            offset, y[labelled, 2:4] * OFFSET_SCALE
        )
    return loss


def train(
    train_set: Cutouts,
    val_set: Cutouts | None,
    config: TrainConfig,
    network: nn.Module | None = None,
    progress=None,
) -> TrainResult:
    """Train ``config.network`` (or continue ``network``); seeded, CPU."""
    torch.manual_seed(config.seed)
    generator = torch.Generator().manual_seed(config.seed)
    network = network or build_network(config.network, config.outputs)
    if config.optimizer == "sgd":
        optimiser = torch.optim.SGD(
            network.parameters(),
            lr=config.lr,
            momentum=config.momentum,
            weight_decay=config.weight_decay,
        )
    else:
        optimiser = torch.optim.Adam(
            network.parameters(), lr=config.lr, weight_decay=config.weight_decay
        )
    x, y = _tensors(train_set)
    steps = config.epochs * -(-len(x) // config.batch)
    scheduler = (
        torch.optim.lr_scheduler.CosineAnnealingLR(optimiser, T_max=max(1, steps))
        if config.schedule == "cosine"
        else None
    )
    result = TrainResult(network, config)
    for epoch in range(config.epochs):
        network.train()
        order = torch.randperm(len(x), generator=generator)
        total = 0.0
        for start in range(0, len(x), config.batch):
            index = order[start : start + config.batch]
            xb, yb = x[index], y[index]
            if config.augment:
                xb, yb = _turn(xb, yb, generator)
                xb = _augment(xb, generator, config)
            loss = _loss(network(xb), yb, config.thermal_weight, config.offset_weight)
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            if scheduler is not None:
                scheduler.step()
            total += loss.item() * len(index)
        result.train_loss.append(total / len(x))
        if val_set is not None and len(val_set):
            val_loss, accuracy, confusion = evaluate(network, val_set, config.thermal_weight)
            result.val_loss.append(val_loss)
            result.val_accuracy.append(accuracy)
            result.confusion = confusion
        if progress is not None:
            progress(epoch, result)
    network.eval()
    return result


def save_weights(
    result: TrainResult, path, meta: dict | None = None, verifier: TrainResult | None = None
) -> None:
    """One file: the dense pass's network, optionally the verifier's, and ``meta`` (gate,
    thresholds, training summary)."""
    import io

    from skincal.fileio import atomic_write_bytes

    content = {
        "network": result.config.network,
        "state_dict": result.network.state_dict(),
        "config": result.config.__dict__,
        "meta": meta or {},
    }
    if verifier is not None:
        content["verifier"] = {
            "network": verifier.config.network,
            "outputs": verifier.config.outputs,
            "state_dict": verifier.network.state_dict(),
            "config": verifier.config.__dict__,
        }
    buffer = io.BytesIO()
    torch.save(content, buffer)
    atomic_write_bytes(path, buffer.getvalue())


def save_fine_tuned(
    network: nn.Module, base_path, path, meta: dict, verifier: nn.Module | None = None
) -> None:
    """``network`` (the dense pass, fine-tuned from the weights at ``base_path``) and, when
    given, the fine-tuned ``verifier`` written to ``path`` with everything else of the base
    file (its verifier otherwise, thresholds), ``meta`` updating the base's."""
    import io

    from skincal.detect.detector import weights_path
    from skincal.detect.weights_file import read_weights
    from skincal.fileio import atomic_write_bytes

    content = read_weights(weights_path(base_path))
    content["state_dict"] = network.state_dict()
    if verifier is not None and "verifier" in content:
        content["verifier"]["state_dict"] = verifier.state_dict()
    content["meta"] = {**content.get("meta", {}), **meta}
    buffer = io.BytesIO()
    torch.save(content, buffer)
    atomic_write_bytes(path, buffer.getvalue())
