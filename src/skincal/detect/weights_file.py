"""The detector's weights file (``.pt``): read without running code, and checked.

A weights file is a ``torch.save`` of ``{"network": name, "state_dict": ..., "meta": {...}}``
plus an optional ``"verifier"`` of the same shape. It is read with ``weights_only=True``
(tensors, containers and numbers only, never arbitrary objects: a weights file from elsewhere
cannot run code), and every field the detector uses is checked, so a corrupt or foreign file
is refused naming the file and field.
"""

from __future__ import annotations

import pickle
from pathlib import Path

from skincal.errors import SkincalError
from skincal.validate import check_array, check_number, check_object, require

# what torch.load raises on a truncated, corrupted or foreign file (found by fuzzing it)
LOAD_ERRORS = (
    pickle.UnpicklingError,
    RuntimeError,
    OSError,
    EOFError,
    UnicodeDecodeError,
    IndexError,
    KeyError,
    AttributeError,
    ValueError,
    TypeError,
)


def _safe_globals() -> list:
    import numpy as np

    # numpy scalars and dtypes: older skincal weights store thresholds as numpy floats
    core = getattr(np, "_core", None) or np.core  # numpy 2 renamed np.core
    return [core.multiarray.scalar, np.dtype] + [
        type(np.dtype(name)) for name in ("float32", "float64", "int64", "bool")
    ]


def read_weights(path: str | Path) -> dict:
    """The checked content of a weights file: ``network`` (a known name), ``state_dict`` (of
    finite tensors that fit that network), ``meta`` (thresholds in [0, 1], the colour gate)
    and the optional ``verifier``. Raises ``SkincalError`` naming the file and field."""
    import torch

    path = Path(path)
    if not path.is_file():
        raise SkincalError("weights file not found", path=path, field="--weights")
    try:
        with torch.serialization.safe_globals(_safe_globals()):
            data = torch.load(path, map_location="cpu", weights_only=True)
    except LOAD_ERRORS as exc:
        reason = str(exc).splitlines()[0][:120] if str(exc) else type(exc).__name__
        raise SkincalError(
            f"not skincal detector weights ({reason})", path=path, field="--weights"
        ) from None
    data = check_object(data, path=path, field="weights")
    _check_network(data, path, "network")
    if "verifier" in data:
        _check_network(
            check_object(data["verifier"], path=path, field="verifier"), path, "verifier"
        )
    meta = check_object(data.get("meta", {}), path=path, field="meta")
    for key in ("threshold", "candidate_threshold", "threshold_without_verifier"):
        if key in meta:
            meta[key] = check_number(
                meta[key], path=path, field=f"meta.{key}", minimum=0, maximum=1
            )
    if "pad_pitch_m" in meta:
        # the pad pitch of the skin the networks learnt from: 0.1 mm to 10 cm
        meta["pad_pitch_m"] = check_number(
            meta["pad_pitch_m"], path=path, field="meta.pad_pitch_m", minimum=1e-4, maximum=0.1
        )
    if "verifier" in data and "candidate_threshold" not in meta:
        raise SkincalError("a verifier needs meta.candidate_threshold", path=path, field="meta")
    gate = meta.get("color_gate")
    if gate is not None:
        gate = check_object(gate, path=path, field="meta.color_gate")
        if gate.get("space") not in ("rgb", "hsv"):
            raise SkincalError("must be rgb or hsv", path=path, field="meta.color_gate.space")
        for key in ("low", "high"):
            bound = check_array(
                list(require(gate, key, path=path)), (3,), path=path, field=f"meta.color_gate.{key}"
            )
            if bound.min() < 0 or bound.max() > 255:
                raise SkincalError("must be 0-255", path=path, field=f"meta.color_gate.{key}")
    return data


def _check_network(part: dict, path: Path, field: str) -> None:
    """``part["network"]`` names a known network whose parameters ``part["state_dict"]``
    holds, finite and of the right shapes; ``part["outputs"]`` (optional) a logit count."""
    import torch

    from skincal.detect.networks import NETWORKS, build_network

    name = part.get("network")
    if name not in NETWORKS:
        raise SkincalError(
            f"unknown network {name!r}; networks: {', '.join(NETWORKS)}", path=path, field=field
        )
    kwargs = {}
    if "outputs" in part:
        kwargs["outputs"] = check_number(
            part["outputs"],
            path=path,
            field=f"{field}.outputs",
            integer=True,
            minimum=1,
            maximum=16,
        )
    state = part.get("state_dict")
    if not isinstance(state, dict) or not all(isinstance(v, torch.Tensor) for v in state.values()):
        raise SkincalError("expected a dict of tensors", path=path, field=f"{field}.state_dict")
    network = build_network(name, **kwargs)
    expected = network.state_dict()
    for key, tensor in state.items():
        if key not in expected or expected[key].shape != tensor.shape:
            raise SkincalError(
                f"'{key}' does not fit the {name} network", path=path, field=f"{field}.state_dict"
            )
        if tensor.is_floating_point() and not torch.isfinite(tensor).all():
            raise SkincalError(
                f"'{key}' holds non-finite values", path=path, field=f"{field}.state_dict"
            )
    missing = sorted(set(expected) - set(state))
    if missing:
        raise SkincalError(
            f"'{missing[0]}' is missing for the {name} network",
            path=path,
            field=f"{field}.state_dict",
        )
