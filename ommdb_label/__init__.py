"""Labeling and release building for OMMDB: reads the session logs written by `collect`."""
