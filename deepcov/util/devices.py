"""The torch device a command runs on, checked before anything is computed or written."""

from __future__ import annotations

import torch


def resolve_device(name: str, what: str = "--device") -> torch.device:
    """``torch.device(name)`` when such a device is present here; ValueError (one line) otherwise.

    what: where the name came from (``--device``, ``settings.device``), for the message.
    """
    try:
        device = torch.device(name)
    except (RuntimeError, TypeError, ValueError):
        raise ValueError(f"{what} {name!r} is not a torch device (use cpu or cuda)") from None
    if device.type == "cpu":
        return device
    if device.type == "cuda":
        if not torch.cuda.is_available():
            raise ValueError(f"{what} {name}: no CUDA device is available")
        if device.index is not None and device.index >= torch.cuda.device_count():
            raise ValueError(f"{what} {name}: only {torch.cuda.device_count()} CUDA device(s) here")
        return device
    if device.type == "mps" and torch.backends.mps.is_available():
        return device
    raise ValueError(f"{what} {name}: no such device here (use cpu or cuda)")
