"""Fuzz targets: every command on hostile input ends as documented (docs/robustness.md)."""
