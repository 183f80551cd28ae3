"""Helpers shared by the tests, in modules named for what they build (no tests here)."""
