"""Lazy imports of the hardware libraries, so the toolkit runs where they are missing and a
missing one fails in one line that names the extra to install."""

from __future__ import annotations

import importlib
import importlib.metadata
from types import ModuleType

from devices.base import DeviceError

INSTALL_HINTS = {
    "imu": "pip install 'ommdb-toolkit[imu]'",
    "motor": "pip install 'ommdb-toolkit[motor]'",
    "belt": "pip install 'ommdb-toolkit[belt]'",
    "camera": "sudo apt install python3-picamera2 and make the venv with --system-site-packages",
}


# What an extension module built for numpy 1.x says when it meets numpy 2 (picamera2 issues
# #1088, #1211): Raspberry Pi OS Bookworm's picamera2 and simplejpeg are built for numpy 1.24.
# One built with the old C API raises ImportError("numpy.core.multiarray failed to import")
# after printing its warning to stderr, so the message alone must be recognised too.
NUMPY_ABI_SIGNS = (
    "numpy.dtype size changed",
    "_ARRAY_API not found",
    "compiled using NumPy 1",
    "numpy.core.multiarray failed to import",
)


def require(module: str, device: str) -> ModuleType:
    try:
        return importlib.import_module(module)
    except Exception as e:  # Blinka and picamera2 raise more than ImportError off the Pi
        if any(sign in str(e) for sign in NUMPY_ABI_SIGNS):
            raise DeviceError(
                f"{device}: cannot import {module}: the OS's build needs numpy 1.x but this "
                f"venv has numpy {importlib.metadata.version('numpy')} ({e}); "
                "pip install 'numpy<2' (the robot extra pins it, see docs/pi-setup.md)"
            ) from e
        raise DeviceError(
            f"{device}: cannot import {module} ({type(e).__name__}: {e}); {INSTALL_HINTS[device]}"
        ) from e
