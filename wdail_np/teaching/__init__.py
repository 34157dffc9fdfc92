"""Helpers for the chapters in notebooks/: toy data, chapter probes and exercise checks."""
