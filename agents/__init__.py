"""Policies that decide when to commit and abort, RL early stopping, and their evaluation."""
