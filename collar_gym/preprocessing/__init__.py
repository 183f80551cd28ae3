"""Pre-processing of the paper: synchronisation, outlier cleaning, fixed length, PAA, normalisation."""
