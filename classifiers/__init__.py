"""The paper's deep classifiers on raw time series, imbalance treatments and the study."""
