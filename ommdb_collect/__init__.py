"""Session recording on the Ommie robot: composes devices and protocols into MCAP logs."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("ommdb-toolkit")  # pyproject.toml's, the one place it is written
except PackageNotFoundError:  # run from a checkout that was never installed
    __version__ = "0+unknown"
