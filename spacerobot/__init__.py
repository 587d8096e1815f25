"""spacerobot: free-floating space manipulator dynamics, RNS planning and NFTSM + ADC control.

Public API (docs/getting-started.md, "The Python API")::

    import spacerobot as sr
    cfg = sr.load_config("examples/paper.toml")   # or sr.parse_config({...}) from a dict
    run = sr.run_case(cfg.cases[0])               # plant, planner, law; simulate and summarize
    df = sr.to_dataframe(run)                     # the time series (needs pandas)

and the pieces to build a run from objects: :class:`~spacerobot.model.robot.Robot`,
:class:`~spacerobot.model.params.RobotParams`, :class:`DeadZone`, the planners :class:`~spacerobot.plan.rns.RNSPlanner`
and :class:`CapturePlanner` (:class:`Target`), the laws
:class:`NFTSMController` (:class:`NFTSMGains`) and
:class:`BaselineController` (:class:`ComputedTorqueGains`,
:class:`SMCGains`), the loops :func:`simulate_compiled` and
:func:`simulate`, and :func:`run_batch`; spatial chains: :class:`~spacerobot.model.spatial_params.SpatialParams`
(:class:`SpatialBody`, :class:`SpatialLink`) and :class:`~spacerobot.model.spatial_robot.SpatialRobot`
(``Robot(spatial_params)`` returns one).  Equations: docs/theory.md.
"""
try:
    from .model import _kernels  # noqa: F401  (compiled; built by `pip install .`)
except ImportError as exc:  # pragma: no cover - exercised only on a broken install
    raise ImportError(
        "spacerobot's compiled kernels (spacerobot.model._kernels) are missing. Build them with "
        "`pip install .` (or `make install`) from the source tree; spacerobot has no slow fallback."
    ) from exc

from .model.robot import Robot
from .model.params import RobotParams

__version__ = "0.1.0"

_EXPORTS = {
    "ActuatorConfig": "control.actuation", "DisturbanceConfig": "control.actuation",
    "SensorConfig": "control.actuation", "DeadZone": "control.deadzone",
    "BaselineController": "control.laws", "ComputedTorqueGains": "control.laws", "NFTSMController": "control.laws",
    "NFTSMGains": "control.laws", "SMCGains": "control.laws", "Reference": "control.protocols",
    "CapturePlanner": "plan.capture", "Target": "plan.capture", "RNSPlanner": "plan.rns",
    "simulate_compiled": "sim.engine", "SimResult": "sim.reference", "simulate": "sim.reference",
    "CaseConfig": "study.schema", "ConfigError": "study.schema", "RunConfig": "study.schema",
    "load_config": ("study.config", "load"), "parse_config": ("study.config", "parse"),
    "CaseRun": "study.case", "build": "study.case", "run_case": "study.case", "to_dataframe": "study.case",
    "run_batch": "study.batch",
    "SpatialBody": "model", "SpatialLink": "model", "SpatialParams": "model", "SpatialRobot": "model",
}
"""Names exported from their modules on first use (PEP 562), so ``import spacerobot`` stays light and
``python -m spacerobot.study.config_docs`` / ``.run`` / ``.sweep`` do not import themselves twice."""


def __getattr__(name: str):
    where = _EXPORTS.get(name)
    if where is None:
        raise AttributeError(f"module 'spacerobot' has no attribute {name!r}")
    import importlib

    module, attr = where if isinstance(where, tuple) else (where, name)
    value = getattr(importlib.import_module(f".{module}", __name__), attr)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))


__all__ = ["Robot", "RobotParams", "__version__", *sorted(_EXPORTS)]
