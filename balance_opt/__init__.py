"""balance_opt: humanoid standing balance in the sagittal plane.

n-link inverted pendulum models on a flat massless foot, their exact nonlinear
dynamics, ground reaction force and Center of Pressure (CasADi), the Ankle and
Uniform Torque Reduction laws and the minimum-norm CoP projection with the
CoP-based switching law (strategies are plug-ins), perturbation
bounds, pose optimisation, studies and figures.
"""

from importlib import import_module

__version__ = "0.1.0"

# Names exported lazily (PEP 562), so that `balance-opt --help` does not import CasADi.
_EXPORTS = {
    "Link": "model", "LinearConstraint": "model", "Robot": "model", "RobotError": "model",
    "Model": "dynamics", "LQR": "control", "ControlError": "control",
    "Settings": "simulate", "Criteria": "simulate", "Simulator": "simulate",
    "perturbation_bounds": "bounds", "Bounds": "bounds", "optimise_pose": "poses",
    "Strategy": "strategies", "Situation": "strategies", "Adaptation": "strategies",
    "MinimumNormProjection": "strategies",
}

__all__ = [*_EXPORTS, "__version__"]


def __getattr__(name):
    if name in _EXPORTS:
        return getattr(import_module(f".{_EXPORTS[name]}", __name__), name)
    raise AttributeError(f"module 'balance_opt' has no attribute {name!r}")
