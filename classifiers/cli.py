"""``collar-screw study``."""
