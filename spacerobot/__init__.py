"""spacerobot: free-floating space manipulator dynamics, RNS planning and NFTSM + ADC control.

Public API::

    from spacerobot import RobotParams, Robot
"""
try:
    from . import _kernels  # noqa: F401  (compiled; built by `pip install .`)
except ImportError as exc:  # pragma: no cover - exercised only on a broken install
    raise ImportError(
        "spacerobot's compiled kernels (spacerobot._kernels) are missing. Build them with "
        "`pip install .` (or `make install`) from the source tree; spacerobot has no slow fallback."
    ) from exc

from .dynamics import Robot
from .params import RobotParams

__version__ = "0.1.0"
__all__ = ["Robot", "RobotParams", "__version__"]
