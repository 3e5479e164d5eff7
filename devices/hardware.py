"""Lazy imports of the hardware libraries, so the toolkit runs where they are missing and a
missing one fails in one line that names the extra to install."""

from __future__ import annotations

import importlib
from types import ModuleType

from devices.base import DeviceError

INSTALL_HINTS = {
    "imu": "pip install 'ommdb-toolkit[imu]'",
    "motor": "pip install 'ommdb-toolkit[motor]'",
    "belt": "pip install 'ommdb-toolkit[belt]'",
    "camera": "sudo apt install python3-picamera2 and make the venv with --system-site-packages",
}


def require(module: str, device: str) -> ModuleType:
    try:
        return importlib.import_module(module)
    except Exception as e:  # Blinka and picamera2 raise more than ImportError off the Pi
        raise DeviceError(
            f"{device}: cannot import {module} ({type(e).__name__}: {e}); {INSTALL_HINTS[device]}"
        ) from e
