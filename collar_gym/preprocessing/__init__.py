"""Pre-processing of the paper: synchronisation, outlier cleaning, fixed length, PAA, normalisation.

Each step is a function; :class:`Pipeline` chains them, is fitted on training data only,
and saves and reloads its state (:meth:`Pipeline.save`, :meth:`Pipeline.load`).
"""

from collar_gym.preprocessing.length import Pad, fix_length
from collar_gym.preprocessing.normalise import MIN_STD, Normaliser
from collar_gym.preprocessing.outliers import (
    MIN_GROUP_SIZE,
    MIN_SCALE_LOG,
    OUTLIER_THRESHOLD,
    OutlierRecord,
    OutlierReport,
    clean_outliers,
    robust_z,
)
from collar_gym.preprocessing.paa import paa
from collar_gym.preprocessing.pipeline import (
    DEFAULT_CHANNELS,
    DEFAULT_LENGTH,
    DEFAULT_SEGMENTS,
    Pipeline,
)
from collar_gym.preprocessing.streaming import StreamingTransform, complete_rows, prefix_rows
from collar_gym.preprocessing.sync import (
    BASELINE_SAMPLES,
    CONTACT_K,
    CONTACT_THRESHOLD_N,
    FORCE_CHANNELS,
    MIN_CONTACT_SAMPLES,
    contact_deviation,
    contact_time,
    first_contact_index,
    synchronise,
)

__all__ = [
    "BASELINE_SAMPLES", "CONTACT_K", "CONTACT_THRESHOLD_N", "DEFAULT_CHANNELS", "DEFAULT_LENGTH",
    "DEFAULT_SEGMENTS", "FORCE_CHANNELS", "MIN_CONTACT_SAMPLES", "MIN_GROUP_SIZE", "MIN_SCALE_LOG", "MIN_STD", "OUTLIER_THRESHOLD",
    "Normaliser", "OutlierRecord", "OutlierReport", "Pad", "Pipeline", "StreamingTransform",
    "clean_outliers", "complete_rows", "contact_deviation", "contact_time", "first_contact_index", "fix_length", "paa",
    "prefix_rows", "robust_z", "synchronise",
]  # fmt: skip
