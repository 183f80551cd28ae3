"""The paper's five classifiers as PyTorch modules built from a hyperparameter dict.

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


def search_space(name: str, trial: optuna.Trial) -> dict[str, Any]:
    """Sample one configuration of a model from the paper's Table 1 ranges.

    :return: params for :func:`build_model` and :class:`~classifiers.TimeSeriesClassifier`
        (``weight_decay`` included for the MLP and CNN, whose L2 is searched).
    """
    _check_name(name)
    return _SEARCH_SPACES[name](trial)


__all__ = ["MODELS", "TRAINING_KEYS", "SeriesModel", "build_model", "search_space", "CNN", "LSTM", "MLP", "Transformer", "ViT"]  # fmt: skip
