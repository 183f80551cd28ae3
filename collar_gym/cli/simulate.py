"""``collar-screw simulate``."""
