"""The session log format (DESIGN.md 5): channels, schemas, metadata, writer and reader.

This is the one module of `ommdb_collect` that `ommdb_label` imports.
"""
