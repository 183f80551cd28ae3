"""The paper's five classifiers as PyTorch modules built from a hyperparameter dict.

How Table 1 is read (where it leaves something open):

- "FC layers x neurons" counts hidden dense layers of one width; the output layer to the
  three classes comes on top. The LSTM's "1 x 1" is read as the output layer alone, and the
  Transformer's "1 x 64" and the ViT's "1-4 x 64" as hidden layers of 64.
- "conv/enc layers": the CNN's conv blocks (32 filters each, not in Table 1), the
  Transformer's encoder layers, the LSTM's stacked layers, the ViT's 5 blocks.
- "kernel": the CNN's convolution, the Transformer's front-end convolution (stride
  kernel // 2), the ViT's patch length; "pool": max-pool sizes (CNN after each block, ViT
  over tokens). Encoders use 4 heads and a feed-forward width of 4 x d_model.
- "L2" (of the FC layers) is weight decay: Adam's ``weight_decay`` on the dense head (every
  model's ``head``), searched for the MLP and CNN only, as in Table 1; the others train without.
- Short series never crash on shapes: convolutions are padded, pools larger than what is
  left are dropped, series shorter than a patch or front-end window are padded by repeating
  their last step.

``params`` may carry ``weight_decay`` (the L2 term of Table 1), a training setting the
estimator reads; :func:`build_model` passes every other key to the model's constructor.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from typing import Any

import optuna

from classifiers.models import cnn, lstm, mlp, transformer, vit
from classifiers.models.base import SeriesModel
from classifiers.models.cnn import CNN
from classifiers.models.lstm import LSTM
from classifiers.models.mlp import MLP
from classifiers.models.transformer import Transformer
from classifiers.models.vit import ViT

#: Model name -> module class.
MODELS: dict[str, type[SeriesModel]] = {
    "mlp": MLP,
    "cnn": CNN,
    "lstm": LSTM,
    "transformer": Transformer,
    "vit": ViT,
}

_SEARCH_SPACES: dict[str, Callable[[optuna.Trial], dict[str, Any]]] = {
    "mlp": mlp.search_space,
    "cnn": cnn.search_space,
    "lstm": lstm.search_space,
    "transformer": transformer.search_space,
    "vit": vit.search_space,
}

#: Keys of ``params`` that configure training, not the module.
TRAINING_KEYS: frozenset[str] = frozenset({"weight_decay"})


def _check_name(name: str) -> None:
    if name not in MODELS:
        raise ValueError(f"unknown model {name!r}: expected one of {list(MODELS)}")


def build_model(
    name: str, params: dict[str, Any] | None, n_channels: int, length: int, n_classes: int = 3
) -> SeriesModel:
    """Build a model from its name and hyperparameters.

    :param name: one of :data:`MODELS` (``mlp``, ``cnn``, ``lstm``, ``transformer``, ``vit``).
    :param params: constructor keyword arguments (plus ``weight_decay``, ignored here);
        missing keys take the model's defaults.
    :param n_channels: input channels.
    :param length: input series length (time steps after pre-processing).
    :param n_classes: output classes.
    :raises ValueError: for an unknown model, an unknown parameter or an impossible value.
    """
    _check_name(name)
    kwargs = {k: v for k, v in (params or {}).items() if k not in TRAINING_KEYS}
    cls = MODELS[name]
    try:
        return cls(n_channels, length, n_classes, **kwargs)
    except TypeError as err:  # an unknown keyword: name it and the accepted ones
        accepted = [
            p
            for p in inspect.signature(cls).parameters
            if p not in ("n_channels", "length", "n_classes")
        ]
        raise ValueError(
            f"bad parameters {sorted(kwargs)} for model {name!r} ({err}); accepted: {accepted}"
        ) from None


#: ``weight_decay`` of the default configuration: the geometric centre of Table 1's L2 range.
DEFAULT_WEIGHT_DECAY = 0.01


def default_params(name: str) -> dict[str, Any]:
    """A model's default configuration: its constructor's defaults, and Table 1's middle L2.

    Every value lies inside the model's Table 1 ranges, so a study can start from it.
    """
    _check_name(name)
    params = {
        p.name: p.default
        for p in inspect.signature(MODELS[name]).parameters.values()
        if p.default is not inspect.Parameter.empty and p.name != "n_classes"
    }
    return params | {"weight_decay": DEFAULT_WEIGHT_DECAY}


def search_space(name: str, trial: optuna.Trial) -> dict[str, Any]:
    """Sample one configuration of a model from the paper's Table 1 ranges.

    :return: params for :func:`build_model` and :class:`~classifiers.TimeSeriesClassifier`
        (``weight_decay`` included for the MLP and CNN, whose L2 is searched).
    """
    _check_name(name)
    return _SEARCH_SPACES[name](trial)


__all__ = ["MODELS", "TRAINING_KEYS", "DEFAULT_WEIGHT_DECAY", "SeriesModel", "build_model", "default_params", "search_space", "CNN", "LSTM", "MLP", "Transformer", "ViT"]  # fmt: skip
