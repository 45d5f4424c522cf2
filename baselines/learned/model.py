"""The learned reference's net: a per-step MLP from standardised features to class logits.

Trained in torch (:func:`build_mlp`); run in numpy at evaluation (:func:`forward_numpy`, the
same arithmetic on the same float32 weights), so the detector process imports no torch
(seconds per detector process and a large address space under the evaluator's memory limit).
Weights are stored in safetensors (:func:`save_weights`, :func:`load_weights`): the layers'
``weight`` / ``bias`` and the features' ``mean`` / ``std``.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

#: Hidden layer widths.
HIDDEN = (128, 128)
#: Standardised features are clipped to +-this (a dropout or a frozen sensor can put a feature
#: far outside the training range; the net never saw such values).
FEATURE_CLIP = 20.0


def build_mlp(
    n_features: int, n_classes: int, hidden: tuple[int, ...] = HIDDEN, generator: Any = None
) -> Any:
    """A torch ``Sequential`` of Linear + ReLU layers ending in ``n_classes`` logits, its
    initial weights drawn from ``generator`` (a ``torch.Generator``; reproducible)."""
    import torch
    from torch import nn

    layers: list[nn.Module] = []
    width = n_features
    for size in hidden:
        layers += [nn.Linear(width, size), nn.ReLU()]
        width = size
    layers.append(nn.Linear(width, n_classes))
    net = nn.Sequential(*layers)
    with torch.no_grad():
        for module in net:
            if isinstance(module, nn.Linear):
                bound = 1.0 / np.sqrt(module.in_features)
                module.weight.uniform_(-bound, bound, generator=generator)
                module.bias.uniform_(-bound, bound, generator=generator)
    return net


def net_tensors(net: Any) -> dict[str, NDArray[np.float32]]:
    """The Linear layers' weights of a :func:`build_mlp` net as ``layer<i>.weight`` /
    ``layer<i>.bias`` float32 arrays."""
    from torch import nn

    out: dict[str, NDArray[np.float32]] = {}
    linear = [m for m in net if isinstance(m, nn.Linear)]
    for i, module in enumerate(linear):
        out[f"layer{i}.weight"] = module.weight.detach().numpy().astype(np.float32).copy()
        out[f"layer{i}.bias"] = module.bias.detach().numpy().astype(np.float32).copy()
    return out


def standardise(
    features: NDArray[Any], mean: NDArray[np.float32], std: NDArray[np.float32]
) -> NDArray[np.float32]:
    """``clip((features - mean) / std, +-FEATURE_CLIP)`` in float32."""
    z = (np.asarray(features, dtype=np.float32) - mean) / std
    return np.clip(z, -FEATURE_CLIP, FEATURE_CLIP).astype(np.float32)


def forward_numpy(
    tensors: dict[str, NDArray[np.float32]], z: NDArray[np.float32]
) -> NDArray[np.float32]:
    """The logits ``(..., n_classes)`` of standardised features ``z`` (``(..., n_features)``):
    the :func:`build_mlp` net in numpy."""
    n_layers = sum(1 for key in tensors if key.endswith(".weight") and key.startswith("layer"))
    h = np.asarray(z, dtype=np.float32)
    for i in range(n_layers):
        h = h @ tensors[f"layer{i}.weight"].T + tensors[f"layer{i}.bias"]
        if i < n_layers - 1:
            h = np.maximum(h, 0.0)
    return h


#: The one metadata key of a weight file: a JSON object (sorted keys).
METADATA_KEY = "fdi_gym"


def save_weights(
    path: str | Path, tensors: dict[str, NDArray[np.float32]], metadata: dict[str, Any]
) -> None:
    """Write ``tensors`` (net layers plus ``mean`` / ``std``) as safetensors, ``metadata`` as
    one JSON string under :data:`METADATA_KEY`: safetensors writes its metadata map in no
    fixed order, so several keys would make the bytes differ from run to run."""
    from safetensors.numpy import save_file

    save_file(
        {k: np.ascontiguousarray(v) for k, v in sorted(tensors.items())},
        str(path),
        metadata={METADATA_KEY: json.dumps(metadata, sort_keys=True)},
    )
    # safetensors creates the file 0600; the sandboxed evaluator reads it as another user.
    os.chmod(path, 0o644)


def load_weights(path: str | Path) -> tuple[dict[str, NDArray[np.float32]], dict[str, Any]]:
    """``(tensors, metadata)`` of a :func:`save_weights` file; a missing file or missing
    tensors raise an error naming them."""
    from safetensors import safe_open
    from safetensors.numpy import load_file

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(
            f"{path} is missing: train it with python -m baselines.learned.train --env ENV"
        )
    tensors = load_file(str(path))
    with safe_open(str(path), framework="numpy") as handle:
        metadata = json.loads((handle.metadata() or {}).get(METADATA_KEY, "{}"))
    missing = sorted({"mean", "std", "layer0.weight", "layer0.bias"} - set(tensors))
    if missing:
        raise ValueError(f"{path} lacks the tensors {missing}")
    return tensors, metadata
