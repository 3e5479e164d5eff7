"""Building and verifying the public dataset release (DESIGN.md 8)."""
