"""Adapters to outside implementations (Basilisk's planner module), for cross-checks."""
