"""The thesis's network comparison, reproduced on twin cutouts.

    .venv/bin/python benchmarks/detector_networks.py [--cutouts DIR] [--train-size 12000]
        [--epochs 80] [--optimizer sgd] [--out benchmarks/results/detector_networks.json]
        [--figure docs/images/detector_learning_curves.png]

Every network of the family (MLP, CNN1-CNN5) is trained with the same data and settings
(default: the thesis's SGD, lr 1e-3, 80 epochs, batch 32); the script prints validation loss,
accuracy and confusion matrix per network, writes JSON, and plots the learning curves.
Validation cutouts come from scenes never used for training.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from skincal.detect.dataset import load_cutouts
from skincal.detect.networks import NETWORKS, build_network, count_parameters
from skincal.detect.training import TrainConfig, train
from skincal.recipe.cutouts import make_twin_cutouts


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--cutouts", type=Path)
    parser.add_argument("--train-size", type=int, default=12000)
    parser.add_argument("--epochs", type=int, default=80)
    parser.add_argument("--optimizer", default="sgd")
    parser.add_argument("--lr", type=float, default=1e-3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="benchmarks/results/detector_networks.json")
    parser.add_argument("--figure", default="docs/images/detector_learning_curves.png")
    args = parser.parse_args()
    torch.set_num_threads(2)
    with tempfile.TemporaryDirectory() as scratch:
        folder = args.cutouts
        if folder is None:
            folder = Path(scratch) / "cutouts"
            make_twin_cutouts(folder, seed=args.seed, scenes=3)
        data = load_cutouts(folder)
    rng = np.random.default_rng(args.seed)
    train_index = np.flatnonzero(data.split != "val")
    train_index = rng.permutation(train_index)[: args.train_size]
    train_set = data.subset(train_index)
    val_set = data.subset(data.split == "val")
    rows, curves = [], {}
    for name in NETWORKS:
        config = TrainConfig(
            network=name,
            epochs=args.epochs,
            batch=32,
            lr=args.lr,
            optimizer=args.optimizer,
            seed=args.seed,
        )
        start = time.perf_counter()
        result = train(train_set, val_set, config)
        seconds = time.perf_counter() - start
        tn, fp, fn, tp = result.confusion.ravel().tolist()
        rows.append(
            {
                "network": name,
                "parameters": count_parameters(build_network(name)),
                "val_loss": result.val_loss[-1],
                "val_accuracy": result.val_accuracy[-1],
                "best_val_loss": min(result.val_loss),
                "confusion": [[tn, fp], [fn, tp]],
                "false_positive_rate": fp / max(1, tn + fp),
                "recall": tp / max(1, tp + fn),
                "train_seconds": seconds,
            }
        )
        curves[name] = {"train": result.train_loss, "val": result.val_loss}
        print(
            f"{name}: val loss {result.val_loss[-1]:.4f} accuracy {result.val_accuracy[-1]:.4f} "
            f"({seconds:.0f} s)",
            flush=True,
        )
    print(
        f"\n{len(train_set)} training and {len(val_set)} validation cutouts (other scenes); "
        f"{args.optimizer} lr {args.lr}, {args.epochs} epochs, batch 32\n"
    )
    print("| network | parameters | val loss | val accuracy | TN | FP | FN | TP | train s |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        (tn, fp), (fn, tp) = r["confusion"]
        print(
            f"| {r['network']} | {r['parameters']} | {r['val_loss']:.4f} | {r['val_accuracy']:.4f} "
            f"| {tn} | {fp} | {fn} | {tp} | {r['train_seconds']:.0f} |"
        )
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(
        json.dumps(
            {
                "settings": vars(args) | {"cutouts": str(args.cutouts)},
                "train_cutouts": len(train_set),
                "val_cutouts": len(val_set),
                "rows": rows,
                "curves": curves,
            },
            indent=1,
        )
    )
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4), dpi=120)
    for name, curve in curves.items():
        axes[0].plot(curve["train"], label=name)
        axes[1].plot(curve["val"], label=name)
    for ax, title in zip(axes, ("training loss", "validation loss"), strict=True):
        ax.set_title(title)
        ax.set_xlabel("epoch")
        ax.set_yscale("log")
        ax.legend()
    fig.suptitle(f"{args.optimizer} lr {args.lr}, batch 32, twin cutouts")
    fig.tight_layout()
    Path(args.figure).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.figure)


if __name__ == "__main__":
    main()
