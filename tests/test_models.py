"""The five models: shapes, short series, parameter counts, search spaces, the LSTM's steps."""

from __future__ import annotations

import optuna
import pytest
import torch

from classifiers.models import MODELS, build_model, search_space
from classifiers.models.base import pad_to_windows
from classifiers.models.transformer import D_MODELS

torch.set_num_threads(1)

# the largest kernels and pools of Table 1, which short series must survive
LARGEST = {
    "mlp": {"n_layers": 2, "n_units": 8},
    "cnn": {"n_conv": 8, "kernel": 5, "pool": 2, "n_layers": 1, "n_units": 8},
    "lstm": {"n_lstm": 2},
    "transformer": {"n_encoder": 1, "kernel": 16, "d_model": 16},
    "vit": {"kernel": 3, "pool": 3, "d_model": 16, "n_layers": 2},
}


@pytest.mark.parametrize("name", list(MODELS))
@pytest.mark.parametrize("length", [1, 2, 3, 7, 32])
def test_every_model_scores_short_and_long_series(name: str, length: int) -> None:
    model = build_model(name, LARGEST[name], n_channels=7, length=length).eval()
    logits = model(torch.randn(4, length, 7))
    assert logits.shape == (4, 3)
    assert torch.isfinite(logits).all()
    assert model.n_params == sum(p.numel() for p in model.parameters()) > 0


@pytest.mark.parametrize("name", ["mlp", "cnn"])
def test_fixed_length_models_refuse_another_length(name: str) -> None:
    model = build_model(name, {}, n_channels=6, length=16)
    with pytest.raises(ValueError, match="built for series of length 16"):
        model(torch.randn(2, 17, 6))


@pytest.mark.parametrize("name", list(MODELS))
def test_wrong_channel_count_is_refused(name: str) -> None:
    model = build_model(name, {}, n_channels=6, length=16)
    with pytest.raises(ValueError, match="expects input"):
        model(torch.randn(2, 16, 5))


def test_bad_names_and_parameters_are_refused() -> None:
    with pytest.raises(ValueError, match="unknown model 'svm'"):
        build_model("svm", {}, 6, 16)
    with pytest.raises(ValueError, match="bad parameters.*accepted"):
        build_model("cnn", {"n_filters": 3}, 6, 16)
    with pytest.raises(ValueError, match="odd size"):
        build_model("cnn", {"kernel": 4}, 6, 16)
    with pytest.raises(ValueError, match="multiple of 4"):
        build_model("transformer", {"d_model": 18}, 6, 16)


def test_weight_decay_is_a_training_key_not_a_module_argument() -> None:
    model = build_model("mlp", {"weight_decay": 0.01, "n_layers": 3, "n_units": 5}, 2, 4)
    assert sum(isinstance(m, torch.nn.Linear) for m in model.modules()) == 4  # 3 hidden + output


def test_parameter_count_grows_with_width() -> None:
    small = build_model("cnn", {"n_units": 8}, 6, 32).n_params
    large = build_model("cnn", {"n_units": 64}, 6, 32).n_params
    assert large > small


RANGES = {
    "mlp": {
        "n_layers": (1, 10),
        "n_units": (1, 2048),
        "dropout": (0, 0.5),
        "weight_decay": (1e-3, 0.1),
    },
    "cnn": {
        "n_conv": (1, 8),
        "n_layers": (1, 6),
        "n_units": (1, 2048),
        "dropout": (0, 0.5),
        "weight_decay": (1e-3, 0.1),
    },
    "lstm": {"n_lstm": (1, 5), "dropout": (0, 0.5)},
    "transformer": {"n_encoder": (1, 8), "dropout": (0, 0.5)},
    "vit": {"n_layers": (1, 4), "dropout": (0, 0.5)},
}
CHOICES = {
    "cnn": {"kernel": {1, 3, 5}, "pool": {1, 2}},
    "transformer": {"kernel": {8, 16}, "d_model": set(D_MODELS)},
    "vit": {"kernel": {2, 3}, "pool": {2, 3}, "d_model": set(D_MODELS)},
}


@pytest.mark.parametrize("name", list(MODELS))
def test_search_spaces_follow_table_1(name: str) -> None:
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0))
    for _ in range(40):
        params = search_space(name, study.ask())
        for key, (lo, hi) in RANGES[name].items():
            assert lo <= params[key] <= hi, (key, params[key])
        assert params["dropout"] < 0.5
        for key, allowed in CHOICES.get(name, {}).items():
            assert params[key] in allowed
        assert set(params) == set(RANGES[name]) | set(CHOICES.get(name, {}))
    # a sampled configuration builds (a small one, to keep the test light)
    small = {k: (min(v, 16) if k == "n_units" else v) for k, v in params.items()}
    assert build_model(name, small, 6, 8)(torch.randn(1, 8, 6)).shape == (1, 3)


def test_lstm_steps_equal_the_whole_sequence_and_lengths_pick_the_prefix() -> None:
    torch.manual_seed(0)
    model = build_model("lstm", {"n_lstm": 2}, 3, 10).eval()
    x = torch.randn(2, 10, 3)
    with torch.no_grad():
        whole = model(x)
        logits, state = model.step(x[:, :4])
        for t in range(4, 10):
            logits, state = model.step(x[:, t : t + 1], state)
        assert torch.allclose(logits, whole, atol=1e-6)
        prefix = model(x, torch.tensor([4, 7]))
        assert torch.allclose(prefix[0], model(x[:1, :4])[0], atol=1e-6)
        assert torch.allclose(prefix[1], model(x[1:, :7])[0], atol=1e-6)


def test_same_seed_same_weights() -> None:
    torch.manual_seed(3)
    a = build_model("vit", {}, 6, 32).state_dict()
    torch.manual_seed(3)
    b = build_model("vit", {}, 6, 32).state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_windows_cover_every_step_by_repeating_the_last() -> None:
    x = torch.arange(10.0).view(1, 1, 10)
    padded = pad_to_windows(x, kernel=8, stride=4)
    assert padded.shape[2] == 12 and padded[0, 0, -3:].tolist() == [9.0, 9.0, 9.0]
    assert pad_to_windows(x, 5, 5).shape[2] == 10  # already whole windows
    assert pad_to_windows(x[..., :2], 16, 8).shape[2] == 16  # shorter than one window


@pytest.mark.parametrize("name", ["transformer", "vit"])
def test_positions_cached_under_inference_still_train(name: str) -> None:
    model = build_model(name, {"d_model": 16}, 3, 12)
    x = torch.randn(2, 12, 3)
    with torch.inference_mode():
        model.eval()(x)
    model.train()(x).sum().backward()  # the cached positions are plain tensors
    assert all(p.grad is not None for p in model.parameters() if p.requires_grad)
