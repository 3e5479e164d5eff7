"""The paper's breathing-phase model (OMMDB paper, 4.2-4.4) as a reference: trained on a
release, it shows the release can be learned from. Nothing in the toolkit imports it; it
reads a release only through the documented Parquet files (docs/reference-model.md)."""
