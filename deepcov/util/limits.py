"""Size limits: a request whose memory would exceed what the machine has is refused before it allocates.

``check_memory(nbytes, what, device)`` compares an estimate with the memory of the device (this machine's
RAM for the CPU, the card's for CUDA) and raises ``SizeLimitError`` (a ValueError, one line, with the
estimate) when it is larger. The limit is lifted, for machines that have the memory or swap, by
``deepcov --no-size-limit ...``, by the environment variable ``DEEPCOV_NO_SIZE_LIMIT=1`` or by
``lift(True)``.
"""

from __future__ import annotations

import os

ENV_VAR = "DEEPCOV_NO_SIZE_LIMIT"
_lifted = False


class SizeLimitError(ValueError):
    """A request that would need more memory than the machine has (one-line message with the estimate)."""


def lift(on: bool = True) -> None:
    """Lift (or restore) the size limits for this process."""
    global _lifted
    _lifted = on


def lifted() -> bool:
    return _lifted or os.environ.get(ENV_VAR, "") not in ("", "0")


def device_memory(device=None) -> int | None:
    """Bytes of memory of ``device`` (a CUDA card's, else this machine's RAM); None where unknown."""
    if device is not None and str(device).startswith("cuda"):
        import torch

        if torch.cuda.is_available():
            return int(torch.cuda.get_device_properties(torch.device(device)).total_memory)
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return None


def gib(nbytes: float) -> str:
    return f"{nbytes / 2**30:.3g} GiB"


def check_memory(nbytes: float, what: str, device=None) -> None:
    """SizeLimitError when ``what`` would need about ``nbytes`` and the device has less (unless lifted)."""
    if lifted():
        return
    have = device_memory(device)
    if have is not None and nbytes > have:
        raise SizeLimitError(
            f"{what} would need about {gib(nbytes)}, more than this machine's {gib(have)} "
            f"(deepcov --no-size-limit or {ENV_VAR}=1 lifts the limit)"
        )


def check_file_size(path, what: str, bytes_per_byte: float = 12.0) -> None:
    """SizeLimitError when reading a JSON file ``path`` (about ``bytes_per_byte`` bytes of Python objects per
    byte of text) would need more memory than the machine has; a missing file is left to the reader."""
    try:
        size = os.path.getsize(path)
    except OSError:
        return
    check_memory(size * bytes_per_byte, f"{what} {path} ({size} bytes)")
