"""One-dimensional convolutional network (the paper's CNN)."""

from __future__ import annotations

import optuna
import torch
from torch import nn

from classifiers.models.base import SeriesModel, clamped_pool, dense_head


class CNN(SeriesModel):
    """Stacked conv-ReLU-pool blocks over time, flattened into dense layers.

    Convolutions are padded to keep the length ("same"), and each pool is dropped where
    the series is already shorter than it, so any length >= 1 builds.

    :param n_conv: convolutional blocks (Table 1: 1-8).
    :param kernel: kernel size ({1, 3, 5}).
    :param pool: max-pool size after each block ({1, 2}; 1 = none).
    :param filters: channels of every convolution (not in Table 1; fixed, 32 by default).
    :param n_layers: hidden dense layers (1-6).
    :param n_units: neurons per dense layer (1-2048).
    :param dropout: dropout in the dense head ([0, 0.5)).
    """

    def __init__(
        self, n_channels: int, length: int, n_classes: int = 3,
        n_conv: int = 2, kernel: int = 3, pool: int = 2, filters: int = 32,
        n_layers: int = 1, n_units: int = 64, dropout: float = 0.2,
    ) -> None:  # fmt: skip
        super().__init__(n_channels, length, n_classes)
        if kernel < 1 or kernel % 2 == 0:
            raise ValueError(
                f"CNN kernel must be an odd size >= 1 (Table 1: 1, 3, 5), got {kernel}"
            )
        if n_conv < 1 or filters < 1 or pool < 1:
            raise ValueError(
                f"CNN needs n_conv, filters and pool >= 1, got {n_conv}, {filters}, {pool}"
            )
        blocks: list[nn.Module] = []
        width, steps = n_channels, length
        for _ in range(n_conv):
            pool_layer, steps = clamped_pool(pool, steps)
            blocks += [
                nn.Conv1d(width, filters, kernel, padding=kernel // 2),
                nn.ReLU(),
                pool_layer,
            ]
            width = filters
        self.features = nn.Sequential(*blocks)
        self.head = dense_head(width * steps, n_layers, n_units, dropout, n_classes)

    def forward(self, x: torch.Tensor, lengths: torch.Tensor | None = None) -> torch.Tensor:
        self.check_input(x, fixed_length=True)
        return self.head(self.features(x.transpose(1, 2)).flatten(1))


def search_space(trial: optuna.Trial) -> dict:
    """Table 1: 1-8 conv layers, kernel {1,3,5}, pool {1,2}; 1-6 dense layers of 1-2048; L2."""
    return {
        "n_conv": trial.suggest_int("n_conv", 1, 8),
        "kernel": trial.suggest_categorical("kernel", [1, 3, 5]),
        "pool": trial.suggest_categorical("pool", [1, 2]),
        "n_layers": trial.suggest_int("n_layers", 1, 6),
        "n_units": trial.suggest_int("n_units", 1, 2048, log=True),
        "dropout": trial.suggest_float("dropout", 0.0, 0.5),
        "weight_decay": trial.suggest_float("weight_decay", 1e-3, 0.1, log=True),
    }
