"""Multilayer perceptron on the flattened series (the paper's MLP)."""

from __future__ import annotations

import optuna
import torch

from classifiers.models.base import SeriesModel, dense_head


class MLP(SeriesModel):
    """Dense layers on the flattened (time x channels) input.

    :param n_layers: hidden dense layers (Table 1: 1-10).
    :param n_units: neurons per hidden layer (1-2048).
    :param dropout: dropout after each hidden layer ([0, 0.5)).
    """

    def __init__(
        self, n_channels: int, length: int, n_classes: int = 3,
        n_layers: int = 2, n_units: int = 128, dropout: float = 0.2,
    ) -> None:  # fmt: skip
        super().__init__(n_channels, length, n_classes)
        self.head = dense_head(length * n_channels, n_layers, n_units, dropout, n_classes)

    def forward(self, x: torch.Tensor, lengths: torch.Tensor | None = None) -> torch.Tensor:
        self.check_input(x, fixed_length=True)
        return self.head(x.flatten(1))


def search_space(trial: optuna.Trial) -> dict:
    """Table 1: 1-10 dense layers of 1-2048 neurons, dropout [0, 0.5), L2 1e-3-0.1."""
    return {
        "n_layers": trial.suggest_int("n_layers", 1, 10),
        "n_units": trial.suggest_int("n_units", 1, 2048, log=True),
        "dropout": trial.suggest_float("dropout", 0.0, 0.5),
        "weight_decay": trial.suggest_float("weight_decay", 1e-3, 0.1, log=True),
    }
