"""The recipe that makes detector weights: train the dense pass (over seeds), mine hard
examples and retrain, train the verifier, choose the thresholds, save it all in one file."""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import partial
from pathlib import Path

from skincal.errors import SkincalError
from skincal.model.module_geometry import TRIANGLE_10PAD
from skincal.recipe.cutouts import TWIN_LOOK, threshold_frames
from skincal.recipe.mining import (
    CANDIDATE_THRESHOLD,
    DETECTION_CANDIDATE_THRESHOLD,
    HARD_REPEAT,
    THRESHOLD_SCENES,
    choose_threshold,
    frame_scores,
    hard_examples,
    verifier_cutouts,
)

# the twin draws iCub triangles: the pad pitch the networks learn, from which the depth gives
# the pitch in pixels
TWIN_PAD_PITCH_M = float(TRIANGLE_10PAD.pitch_m)


@dataclass(frozen=True)
class Recipe:
    """How weights are made beyond the training loop's ``TrainConfig``.

    ``dense_seeds`` > 1: that many seeds, keeping the network whose candidates find most
    taxels on fresh frames. ``bootstrap_rounds`` of hard examples mined on
    ``bootstrap_scenes`` fresh scenes (detections above ``mining_threshold``, inside the gate
    ``mining_gate_name``, default the colour gate), each retrained ``bootstrap_epochs``.
    ``gate_name`` the colour gate stored with the weights (``detect.filters.GATES``), or one
    learnt from the taxel cutouts with ``learn_gate``. A verifier from ``verifier_scenes``
    fresh scenes (0: none), ``verifier_epochs``. The scenes that mining, the verifier and the
    thresholds see take ``skin_looks`` in turn, as the cutouts' scenes should.
    ``mine_without_depth``: hard negatives over the whole frame, not only where the depth
    gate lets the dense pass look (for weights meant for photos without depth)."""

    bootstrap_rounds: int = 1
    bootstrap_scenes: int = 6
    bootstrap_epochs: int = 4
    learn_gate: bool = False
    gate_name: str = "thesis"
    mining_threshold: float = 0.5
    mining_gate_name: str | None = None
    verifier_scenes: int = 0
    verifier_epochs: int = 20
    dense_seeds: int = 1
    skin_looks: tuple = TWIN_LOOK
    mine_without_depth: bool = False


def train_weights(
    cutout_dirs: list[Path], out: Path, config, recipe: Recipe = Recipe(), progress=None
) -> dict:
    """Weights made by ``recipe`` from the cutout folders, with the training loop's
    ``config`` (``detect.training.TrainConfig``), saved to ``out`` with their colour gate,
    thresholds and the twin's pad pitch. Returns a summary (numbers for the note and docs)."""
    from skincal.detect.dataset import Cutouts, load_cutouts
    from skincal.detect.training import evaluate, save_weights

    _gates(recipe, None)  # a wrong gate's name stops before the cutouts are read
    data = Cutouts.concatenate([load_cutouts(d) for d in cutout_dirs])
    train_set = data.subset(data.split != "val")
    val_set = data.subset(data.split == "val")
    gate, mining_gate = _gates(recipe, train_set)
    twin_detector = partial(_twin_detector, name=config.network)
    summary = {
        "cutouts": len(data),
        "train": len(train_set),
        "val": len(val_set),
        "gate": gate.__dict__,
        "skin_looks": list(recipe.skin_looks),
        "mined_without_depth": recipe.mine_without_depth,
        "rounds": [],
    }
    frames = threshold_frames(config.seed + 2000, THRESHOLD_SCENES, recipe.skin_looks)
    result = _dense_network(train_set, val_set, config, recipe, gate, frames, summary, progress)
    result = _mined(result, train_set, val_set, config, recipe, mining_gate, summary, progress)
    verifier = _verifier(result, config, recipe, gate, summary, progress)
    threshold = choose_threshold(
        twin_detector(
            result.network,
            gate=gate,
            verifier=None if verifier is None else verifier.network,
            candidate_threshold=DETECTION_CANDIDATE_THRESHOLD,
        ),
        frames,
    )
    summary["threshold"] = threshold
    loss, accuracy, confusion = evaluate(result.network, val_set) if len(val_set) else (0, 0, None)
    summary.update(
        {
            "val_loss": loss,
            "val_accuracy": accuracy,
            "confusion": None if confusion is None else confusion.tolist(),
        }
    )
    meta = {
        "color_gate": {"space": gate.space, "low": list(gate.low), "high": list(gate.high)},
        "threshold": threshold,
        "pad_pitch_m": TWIN_PAD_PITCH_M,
        "summary": summary,
    }
    if verifier is not None:
        meta["candidate_threshold"] = DETECTION_CANDIDATE_THRESHOLD
        # for running the dense pass alone (benchmarks, --no-verifier)
        meta["threshold_without_verifier"] = choose_threshold(
            twin_detector(result.network, gate=gate), frames
        )
    save_weights(result, out, meta=meta, verifier=verifier)
    return summary


def _gates(recipe: Recipe, train_set):
    """(the colour gate stored with the weights, the gate hard negatives are mined in);
    ``train_set`` None: only checked (a learnt gate is then not learnt yet)."""
    from skincal.detect.filters import GATES, ColorGate

    if recipe.gate_name not in GATES:
        raise SkincalError(
            f"unknown gate '{recipe.gate_name}' ({', '.join(GATES)})", field="--gate"
        )
    if recipe.mining_gate_name is not None and recipe.mining_gate_name not in GATES:
        raise SkincalError(
            f"unknown gate '{recipe.mining_gate_name}' ({', '.join(GATES)})",
            field="--mining-gate",
        )
    gate = GATES[recipe.gate_name]
    if recipe.learn_gate and train_set is not None:
        gate = ColorGate.learn(train_set.images[train_set.taxel > 0.5])
    # the region hard negatives are mined on (default: the gate itself)
    return gate, gate if recipe.mining_gate_name is None else GATES[recipe.mining_gate_name]


def _twin_detector(network, name: str, verifier=None, **settings):
    """A ``TaxelDetector`` of the recipe's ``network`` (called ``name``) and ``verifier`` on the
    twin's skin (``TWIN_PAD_PITCH_M``); ``settings``: the other ``DetectorSettings``."""
    from skincal.detect.detector import DetectorSettings, TaxelDetector

    settings = DetectorSettings(pad_pitch_m=TWIN_PAD_PITCH_M, **settings)
    return TaxelDetector(network, name, verifier, settings)


def _candidates(network, config, gate, threshold: float = CANDIDATE_THRESHOLD, **settings):
    """The dense pass alone (``TaxelDetector``) as the recipe sees it: the stages that came
    after the shipped weights (steps 8 to 10: clipped pads, lattice rules, peak centring) and
    the neighbour rule off, so that the recipe still makes those weights."""
    from skincal.detect.detector import DetectorSettings, TaxelDetector

    settings = DetectorSettings(
        threshold=threshold, gate=gate, pad_pitch_m=TWIN_PAD_PITCH_M, **settings
    ).scores_alone()
    return TaxelDetector(network, config.network, settings=settings)


def _dense_network(train_set, val_set, config, recipe, gate, frames, summary, progress):
    """The dense pass trained; over ``recipe.dense_seeds`` seeds, the one whose candidates
    find most taxels on ``frames`` (networks from other seeds differ by about a percent)."""
    from skincal.detect.training import train

    if recipe.dense_seeds <= 1:
        return train(train_set, val_set, config, progress=progress)
    tried = []
    for k in range(recipe.dense_seeds):
        trial = train(train_set, val_set, replace(config, seed=config.seed + k), progress=progress)
        candidates = _candidates(trial.network, config, gate)
        found, good = frame_scores(candidates, frames, [CANDIDATE_THRESHOLD])[0, :2]
        tried.append((found / max(good, 1), k, trial))
    summary["dense_seeds"] = {config.seed + k: recall for recall, k, _ in tried}
    _, best, result = max(tried, key=lambda t: (t[0], -t[1]))
    summary["dense_seed"] = config.seed + best
    return result


def _mined(result, train_set, val_set, config, recipe, mining_gate, summary, progress):
    """``result`` retrained ``recipe.bootstrap_rounds`` times on the hard examples its
    detections give on fresh scenes (mining sees every detection of the dense pass)."""
    from skincal.detect.dataset import Cutouts
    from skincal.detect.training import train

    for round_index in range(recipe.bootstrap_rounds):
        detector = _candidates(
            result.network,
            config,
            mining_gate,
            recipe.mining_threshold,
            use_depth_gate=not recipe.mine_without_depth,
        )
        hard, missed = hard_examples(
            detector,
            config.seed + 1000 + round_index,
            recipe.bootstrap_scenes,
            skin_looks=recipe.skin_looks,
        )
        summary["rounds"].append({"hard_negatives": len(hard), "missed_taxels": len(missed)})
        if len(hard) or len(missed):
            # hard examples are few next to the rest: repeat them so each round counts
            train_set = Cutouts.concatenate([train_set] + [hard, missed] * HARD_REPEAT)
            result = train(
                train_set,
                val_set,
                replace(config, epochs=recipe.bootstrap_epochs, seed=config.seed + round_index + 1),
                network=result.network,
                progress=progress,
            )
    return result


def _verifier(result, config, recipe, gate, summary, progress):
    """The verifier trained on the dense pass's candidates on fresh scenes; None without
    ``recipe.verifier_scenes``."""
    from skincal.detect.dataset import Cutouts
    from skincal.detect.networks import VERIFIER_OUTPUTS
    from skincal.detect.training import train

    if recipe.verifier_scenes <= 0:
        return None
    candidates = _candidates(result.network, config, gate)
    context = verifier_cutouts(
        candidates, config.seed + 3000, recipe.verifier_scenes, skin_looks=recipe.skin_looks
    )
    wrong = context.subset(context.taxel < 0.5)
    summary["verifier"] = {"cutouts": len(context), "wrong_candidates": len(wrong)}
    # wrong candidates are about one in eight: repeat them so both classes count
    return train(
        Cutouts.concatenate([context] + [wrong] * 2),
        None,
        replace(
            config,
            epochs=recipe.verifier_epochs,
            seed=config.seed + 3000,
            photometric=True,
            outputs=VERIFIER_OUTPUTS,
        ),
        progress=progress,
    )
