"""Session recording on the Ommie robot: composes devices and protocols into MCAP logs."""

__version__ = "0.1.0"
