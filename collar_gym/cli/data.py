"""``collar-screw data describe|validate|plot``."""
