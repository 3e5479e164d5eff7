"""Device drivers (real and fake) for the Ommie robot rig; no knowledge of sessions."""
