"""spacerobot: free-floating space manipulator dynamics, RNS planning and NFTSM + ADC control.

Public API (README "Python API")::

    import spacerobot as sr
    cfg = sr.load_config("examples/paper.toml")   # or sr.parse_config({...}) from a dict
    run = sr.run_case(cfg.cases[0])               # plant, planner, law; simulate and summarize
    df = sr.to_dataframe(run)                     # the time series (needs pandas)

and the pieces to build a run from objects: :class:`Robot`,
:class:`RobotParams`, :class:`DeadZone`, the planners :class:`RNSPlanner`
and :class:`CapturePlanner` (:class:`Target`), the laws
:class:`NFTSMController` (:class:`NFTSMGains`) and
:class:`BaselineController` (:class:`ComputedTorqueGains`,
:class:`SMCGains`), the loops :func:`simulate_compiled` and
:func:`simulate`, and :func:`run_batch`.  Equations: docs/theory.md.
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

from .actuation import ActuatorConfig, DisturbanceConfig, SensorConfig  # noqa: E402
from .batch import run_batch  # noqa: E402
from .capture import CapturePlanner, Target  # noqa: E402
from .config import CaseConfig, ConfigError, RunConfig  # noqa: E402
from .config import load as load_config  # noqa: E402
from .config import parse as parse_config  # noqa: E402
from .controller import (  # noqa: E402
    BaselineController,
    ComputedTorqueGains,
    NFTSMController,
    NFTSMGains,
    SMCGains,
)
from .deadzone import DeadZone  # noqa: E402
from .engine import simulate_compiled  # noqa: E402
from .experiment import CaseRun, build, run_case, to_dataframe  # noqa: E402
from .planner import RNSPlanner  # noqa: E402
from .protocols import Reference  # noqa: E402
from .sim import SimResult, simulate  # noqa: E402

__all__ = [
    "ActuatorConfig", "BaselineController", "CapturePlanner", "CaseConfig", "CaseRun", "ComputedTorqueGains",
    "ConfigError", "DeadZone", "DisturbanceConfig", "NFTSMController", "NFTSMGains", "RNSPlanner", "Reference",
    "Robot", "RobotParams", "RunConfig", "SMCGains", "SensorConfig", "SimResult", "Target", "__version__", "build",
    "load_config", "parse_config", "run_batch", "run_case", "simulate", "simulate_compiled", "to_dataframe",
]
