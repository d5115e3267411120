"""Training jobs for the CLI: the twin's cutouts and the weights recipe (``skincal.recipe``);
``TrainConfig`` (the training loop's settings) is loaded only when asked, since it imports
torch."""

from skincal.recipe.cutouts import (
    CutoutScenes,
    check_skin_looks,
    make_twin_cutouts,
    synth_cutouts,
)
from skincal.recipe.weights import Recipe, train_weights

__all__ = [
    "CutoutScenes",
    "Recipe",
    "check_skin_looks",
    "make_twin_cutouts",
    "synth_cutouts",
    "train_weights",
]


def __getattr__(name):
    if name == "TrainConfig":
        from skincal.detect.training import TrainConfig

        return TrainConfig
    raise AttributeError(name)
