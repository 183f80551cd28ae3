"""The paper's deep classifiers on raw time series, imbalance treatments and the study."""

# models, estimator, treatments, artifacts, online scoring
from classifiers.artifacts import Artifact, train_artifact
from classifiers.estimator import TimeSeriesClassifier
from classifiers.models import MODELS, build_model, search_space
from classifiers.online import OnlineScorer, score_prefixes
from classifiers.treatments import TREATMENTS, apply_treatment

__all__ = [
    "MODELS", "TREATMENTS", "Artifact", "OnlineScorer", "TimeSeriesClassifier",
    "apply_treatment", "build_model", "score_prefixes", "search_space", "train_artifact",
]  # fmt: skip
