"""Execution backends: device selection, array namespace, kernel launcher."""
from .device import DEVICES, Backend, DeviceError, cuda_available, cudasim_enabled, get_backend
from .launcher import Kernel, kernel, physics

__all__ = [
    "DEVICES", "Backend", "DeviceError", "Kernel", "cuda_available", "cudasim_enabled",
    "get_backend", "kernel", "physics",
]
