"""The model's inputs and one step of the exported model, on arrays: the code that training
(`ommdb_model`) and the live estimate on the robot share, so the two compute the same
features. It imports nothing else of the toolkit's, and no torch (DESIGN.md 2)."""
