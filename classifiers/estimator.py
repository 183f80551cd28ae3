"""A scikit-learn classifier that trains one of the paper's PyTorch models on series."""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.model_selection import train_test_split
from sklearn.utils.multiclass import check_classification_targets
from sklearn.utils.validation import check_is_fitted

from classifiers.models import MODELS, build_model
from classifiers.models.base import SeriesModel
from classifiers.treatments import TREATMENTS, apply_treatment, count_class_weights

#: Series scored per forward pass at prediction time.
PREDICT_BATCH = 256


def resolve_device(device: str) -> torch.device:
    """``"auto"``: CUDA when present, else the CPU; otherwise the named torch device.

    :raises ValueError: for a name torch does not know, or a CUDA device that is not visible.
    """
    if device == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        dev = torch.device(device)
    except RuntimeError as err:
        raise ValueError(f"device {device!r}: {err}; expected auto, cpu, cuda or cuda:N") from None
    if dev.type == "cuda":
        visible = torch.cuda.device_count() if torch.cuda.is_available() else 0
        if (dev.index or 0) >= visible:
            raise ValueError(
                f"device {device!r}: {visible} CUDA device(s) visible to this process"
                + ("" if visible else " (this torch build or machine has none)")
            )
    return dev


def check_series(X: Any, name: str = "X") -> np.ndarray:
    """``X`` as a finite float32 array of shape (N, T, C), or a ValueError saying what is wrong."""
    X = np.asarray(X, dtype=np.float32)
    if X.ndim != 3 or 0 in X.shape:
        raise ValueError(
            f"{name} must be a non-empty array of shape (n_series, time, channels), got {X.shape}"
        )
    bad = ~np.isfinite(X)
    if bad.any():
        n, t, c = np.argwhere(bad)[0]
        raise ValueError(
            f"{name} holds {int(bad.sum())} NaN or infinite values, the first at series {n}, step {t}, channel {c}"
        )
    return X


def hold_after(x: torch.Tensor, lengths: torch.Tensor) -> torch.Tensor:
    """Series ``x`` (B, T, C) cut to their first ``lengths`` steps, the last one held to T.

    The fixed-length view of a prefix the models are trained and queried on
    (:mod:`classifiers.online`): an edge-padded prefix, as the pre-processing pads.
    """
    steps = torch.arange(x.shape[1], device=x.device)[None, :, None]
    last = x[torch.arange(x.shape[0], device=x.device), lengths - 1][:, None, :]
    return torch.where(steps >= lengths[:, None, None], last, x)


def keep_every_class(
    fit_idx: np.ndarray, val_idx: np.ndarray, y: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """A split with every class of ``y[val_idx]`` also in the fitted part.

    A stratified split can leave a small class wholly in validation when the fitted part is
    small (a large ``val_fraction``); for each such class, its first validation series swaps
    places with the last fitted series of the class most frequent in the fitted part. Both
    parts keep their sizes; a split that already has every class is returned unchanged.

    :param fit_idx: indices of the fitted part (at least one per class of the rest).
    :param val_idx: indices of the validation part.
    :param y: class indices of all series.
    :return: ``(fit_idx, val_idx)``, new arrays where a swap was needed.
    """
    fit_idx, val_idx = fit_idx.copy(), val_idx.copy()
    for c in np.setdiff1d(y[val_idx], y[fit_idx]):
        classes, counts = np.unique(y[fit_idx], return_counts=True)
        donor = np.flatnonzero(y[fit_idx] == classes[counts.argmax()])[-1]
        taken = np.flatnonzero(y[val_idx] == c)[0]
        fit_idx[donor], val_idx[taken] = val_idx[taken], fit_idx[donor]
    return fit_idx, val_idx


# eq and repr stay scikit-learn's (identity, and the parameters that differ from the defaults)
@dataclass(eq=False, repr=False)
class TimeSeriesClassifier(ClassifierMixin, BaseEstimator):
    """One of the paper's models trained with Adam and early stopping, scikit-learn style.

    ``fit`` holds out a stratified ``val_fraction`` of the training data (real samples only),
    applies ``treatment`` to the rest, trains, and keeps the weights of the epoch with the
    lowest validation loss; it stops after ``patience`` epochs without improvement.

    :param model: ``mlp``, ``cnn``, ``lstm``, ``transformer`` or ``vit``.
    :param params: the model's hyperparameters (:func:`~classifiers.models.build_model`),
        plus ``weight_decay`` (Table 1's L2 of the fully connected layers: Adam's weight decay
        on the dense head's weights; 0 if absent).
    :param epochs: the most passes over the training data.
    :param batch_size: series per gradient step.
    :param lr: Adam's learning rate.
    :param patience: epochs without a better validation loss before stopping.
    :param val_fraction: share of the training data held out for early stopping; 0 trains
        all ``epochs`` on everything and keeps the last weights.
    :param class_weight: loss weights: None, ``"balanced"`` (from the class counts of the
        fitted part), an array (one per sorted class) or a dict {class: weight}.
    :param treatment: imbalance treatment of the fitted part (:data:`~classifiers.treatments.TREATMENTS`);
        ``cw`` sets count weights unless ``class_weight`` is given. The validation part is never treated.
    :param prefix_augmentation: probability that a training series is replaced, in each
        batch, by a random prefix of it (uniform length 1..T, last step held to T), so the
        model learns to score the stream seen so far (:mod:`classifiers.online`).
    :param device: ``"auto"`` (CUDA when present), ``"cpu"``, ``"cuda"``...
    :param seed: seed of the weights, the split, SMOTE, shuffling, augmentation and dropout.
    :param verbose: print one line per epoch when true.

    The constructor is the dataclass's: it stores each parameter under its own name and does
    nothing else, as scikit-learn's contract asks (``get_params``, ``clone``); the checks run
    in ``fit``.
    """

    model: str = "cnn"
    params: dict[str, Any] | None = None
    epochs: int = 100
    batch_size: int = 32
    lr: float = 1e-3
    patience: int = 10
    val_fraction: float = 0.1
    class_weight: None | str | np.ndarray | dict = None
    treatment: str = "original"
    prefix_augmentation: float = 0.0
    device: str = "auto"
    seed: int = 0
    verbose: bool = False

    # -- checks -----------------------------------------------------------------------
    def _check_settings(self) -> None:
        if self.model not in MODELS:
            raise ValueError(f"unknown model {self.model!r}: expected one of {list(MODELS)}")
        if self.treatment not in TREATMENTS:
            raise ValueError(
                f"unknown treatment {self.treatment!r}: expected one of {list(TREATMENTS)}"
            )
        if self.epochs < 1 or self.batch_size < 1 or self.patience < 1:
            raise ValueError("epochs, batch_size and patience must be at least 1")
        if not 0.0 <= self.val_fraction < 1.0:
            raise ValueError(f"val_fraction must be in [0, 1), got {self.val_fraction}")
        if not 0.0 <= self.prefix_augmentation <= 1.0:
            raise ValueError(
                f"prefix_augmentation must be in [0, 1], got {self.prefix_augmentation}"
            )

    def _loss_weights(
        self, y_fit: np.ndarray, treatment_weights: np.ndarray | None
    ) -> np.ndarray | None:
        k = len(self.classes_)
        cw = self.class_weight
        if cw is None:
            w = treatment_weights
        elif isinstance(cw, str):
            if cw != "balanced":
                raise ValueError(
                    f"class_weight must be None, 'balanced', an array or a dict, got {cw!r}"
                )
            w = count_class_weights(y_fit)
        elif isinstance(cw, dict):
            unknown = set(cw) - set(self.classes_.tolist())
            if unknown:
                raise ValueError(
                    f"class_weight names classes {sorted(unknown)} not in y {self.classes_.tolist()}"
                )
            w = np.array([float(cw.get(c, 1.0)) for c in self.classes_.tolist()])
        else:
            w = np.asarray(cw, dtype=np.float64)
        if w is not None and (w.shape != (k,) or np.any(w < 0) or not np.all(np.isfinite(w))):
            raise ValueError(f"class weights must be {k} finite non-negative numbers, got {w}")
        return w

    def _split(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        idx = np.arange(len(y))
        if self.val_fraction == 0:
            return idx, idx[:0]
        n_val = max(len(self.classes_), int(round(self.val_fraction * len(y))))
        # a class with a single sample stays in the fitted part: held out, it would never be learnt
        alone = np.bincount(y, minlength=len(self.classes_)) < 2
        kept, rest = idx[alone[y]], idx[~alone[y]]
        # stratified, and every class of the rest keeps a series in the fitted part (a class
        # seen only in validation would never be learnt, its count weight would be missing)
        n_left = len(np.unique(y[rest]))
        if n_val > len(rest) - n_left:
            raise ValueError(
                f"{len(y)} series are too few to hold out a validation part of {n_val} and keep "
                f"a series of each of the {len(self.classes_)} classes to fit on"
                + (
                    f" ({len(kept)} of a class seen once stay in the fitted part)"
                    if len(kept)
                    else ""
                )
                + "; lower val_fraction (0 holds nothing out)"
            )
        fit_idx, val_idx = train_test_split(
            rest, test_size=n_val, stratify=y[rest], random_state=self.seed, shuffle=True
        )
        fit_idx, val_idx = keep_every_class(fit_idx, val_idx, y)
        return np.concatenate([fit_idx, kept]), val_idx

    # -- training -----------------------------------------------------------------------
    def fit(self, X: np.ndarray, y: np.ndarray) -> TimeSeriesClassifier:
        """Train on series ``X`` (N, T, C) with labels ``y`` (N,).

        :return: self, with ``classes_``, ``model_``, ``history_`` (one dict per epoch),
            ``best_epoch_`` and ``n_params_`` set. A fit that raises leaves the estimator
            unfitted, never the previous model under this call's classes and shape.
        """
        self._forget()
        try:
            return self._fit(X, y)
        except BaseException:
            self._forget()  # nor half of this one: classes_ and shape without a model
            raise

    def _forget(self) -> None:
        """Drop what a fit learnt (scikit-learn's fitted attributes: names ending in "_")."""
        for name in [a for a in vars(self) if a.endswith("_") and not a.startswith("__")]:
            delattr(self, name)

    def _fit(self, X: np.ndarray, y: np.ndarray) -> TimeSeriesClassifier:
        self._check_settings()
        X = check_series(X)
        y = np.asarray(y)
        if y.shape != (len(X),):
            raise ValueError(f"y must have one label per series: shape ({len(X)},), got {y.shape}")
        check_classification_targets(y)
        self.classes_, y_idx = np.unique(y, return_inverse=True)
        if len(self.classes_) < 2:
            raise ValueError(
                f"need at least two classes to train, y holds only {self.classes_.tolist()}"
            )
        _, self.length_, self.n_channels_ = X.shape
        device = resolve_device(self.device)
        if device.type == "cuda":  # cuDNN's deterministic kernels cost little for these sizes
            torch.backends.cudnn.deterministic = True
            torch.backends.cudnn.benchmark = False
        params = dict(self.params or {})

        fit_idx, val_idx = self._split(y_idx)
        X_fit, y_fit, treatment_weights = apply_treatment(
            self.treatment, X[fit_idx], y_idx[fit_idx], self.seed, labels=self.classes_
        )
        weights = self._loss_weights(y_fit, treatment_weights)

        cuda_ids = (
            [torch.cuda.current_device() if device.index is None else device.index]
            if device.type == "cuda"
            else []
        )
        with torch.random.fork_rng(devices=cuda_ids):
            torch.manual_seed(self.seed)
            model = build_model(
                self.model, params, self.n_channels_, self.length_, len(self.classes_)
            ).to(device)
            self._train(
                model,
                X_fit,
                y_fit,
                X[val_idx],
                y_idx[val_idx],
                weights,
                float(params.get("weight_decay", 0.0)),
                device,
            )
        self.model_ = model.eval()
        return self

    def _train(
        self, model: SeriesModel, X_fit: np.ndarray, y_fit: np.ndarray, X_val: np.ndarray, y_val: np.ndarray,
        weights: np.ndarray | None, weight_decay: float, device: torch.device,
    ) -> None:  # fmt: skip
        gen = torch.Generator().manual_seed(self.seed)
        xt = torch.as_tensor(X_fit, device=device)
        yt = torch.as_tensor(y_fit, dtype=torch.long, device=device)
        xv = torch.as_tensor(X_val, device=device)
        yv = torch.as_tensor(y_val, dtype=torch.long, device=device)
        w = (
            None
            if weights is None
            else torch.as_tensor(weights, dtype=torch.float32, device=device)
        )
        # Table 1's L2 is on the fully connected layers: weight decay on the dense head only
        head = {id(p) for p in model.head.parameters()}
        rest = [p for p in model.parameters() if id(p) not in head]
        groups = [{"params": list(model.head.parameters()), "weight_decay": weight_decay}]
        opt = torch.optim.Adam(
            groups + ([{"params": rest, "weight_decay": 0.0}] if rest else []), lr=self.lr
        )
        n, length = len(xt), xt.shape[1]
        best, best_state, stale = float("inf"), None, 0
        self.history_: list[dict[str, float]] = []
        self.best_epoch_ = self.epochs
        for epoch in range(1, self.epochs + 1):
            model.train()
            order = torch.randperm(n, generator=gen).to(device)
            total = 0.0
            for start in range(0, n, self.batch_size):
                b = order[start : start + self.batch_size]
                xb, lengths = xt[b], None
                if self.prefix_augmentation > 0:
                    cut = torch.randint(1, length + 1, (len(b),), generator=gen)
                    keep = torch.rand(len(b), generator=gen) >= self.prefix_augmentation
                    lengths = torch.where(keep, length, cut).to(device)
                    xb = hold_after(xb, lengths)
                loss = F.cross_entropy(model(xb, lengths), yt[b], weight=w)
                opt.zero_grad(set_to_none=True)
                loss.backward()
                opt.step()
                total += loss.item() * len(b)
            row = {"epoch": epoch, "loss": total / n}
            if len(xv):
                model.eval()
                with torch.no_grad():
                    row["val_loss"] = float(F.cross_entropy(self._logits(model, xv), yv, weight=w))
            self.history_.append(row)
            if self.verbose:
                print(
                    "  ".join(
                        f"{k} {v:.4f}" if isinstance(v, float) else f"{k} {v}"
                        for k, v in row.items()
                    ),
                    flush=True,
                )
            if len(xv):
                if row["val_loss"] < best - 1e-6:
                    best, best_state, stale, self.best_epoch_ = (
                        row["val_loss"],
                        copy.deepcopy(model.state_dict()),
                        0,
                        epoch,
                    )
                else:
                    stale += 1
                    if stale >= self.patience:
                        break
        if best_state is not None:
            model.load_state_dict(best_state)

    # -- prediction -----------------------------------------------------------------------
    @staticmethod
    def _logits(
        model: SeriesModel, x: torch.Tensor, lengths: torch.Tensor | None = None
    ) -> torch.Tensor:
        parts = []
        for s in range(0, len(x), PREDICT_BATCH):
            part = None if lengths is None else lengths[s : s + PREDICT_BATCH]
            parts.append(model(x[s : s + PREDICT_BATCH], part))
        return torch.cat(parts)

    def predict_proba(self, X: np.ndarray, lengths: np.ndarray | None = None) -> np.ndarray:
        """Class probabilities (N, n_classes), columns in ``classes_`` order.

        :param X: series (N, T, C) of the length and channels fitted.
        :param lengths: optional (N,) valid leading steps of each series (a prefix held
            after that step, see :func:`hold_after`); None scores whole series.
        """
        check_is_fitted(self, "model_")
        X = check_series(X)
        if X.shape[1:] != (self.length_, self.n_channels_):
            raise ValueError(
                f"X has series of {X.shape[1]} steps x {X.shape[2]} channels; the classifier was "
                f"fitted on {self.length_} x {self.n_channels_}"
            )
        device = next(self.model_.parameters()).device
        x = torch.as_tensor(X, device=device)
        lt = None
        if lengths is not None:
            given = np.asarray(lengths)
            # a fractional length is refused, not truncated to a shorter prefix
            whole = given.dtype.kind in "iu" or (
                given.dtype.kind == "f" and np.array_equal(given, np.floor(given))
            )
            lengths = given.astype(np.int64) if whole else given
            if (
                not whole
                or lengths.shape != (len(X),)
                or lengths.min() < 1
                or lengths.max() > self.length_
            ):
                raise ValueError(
                    f"lengths must be ({len(X)},) whole numbers in [1, {self.length_}], got "
                    f"shape {given.shape} of {given.dtype}"
                )
            lt = torch.as_tensor(lengths, device=device)
            x = hold_after(x, lt)
        self.model_.eval()
        with torch.no_grad():
            # in float64, so that each row sums to 1 as scikit-learn's scorers check
            return torch.softmax(self._logits(self.model_, x, lt).double(), dim=1).cpu().numpy()

    def predict(self, X: np.ndarray) -> np.ndarray:
        """The most probable class of each series, as labels from ``classes_``."""
        proba = self.predict_proba(X)  # first: it raises NotFittedError before fit
        return self.classes_[proba.argmax(axis=1)]

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        # series (N, T, C): scikit-learn's common checks of 2-D input do not apply
        tags.input_tags.two_d_array = False
        tags.input_tags.three_d_array = True
        return tags

    @property
    def n_params_(self) -> int:
        """Trainable parameters of the fitted model."""
        check_is_fitted(self, "model_")
        return self.model_.n_params
