"""balance_opt: humanoid standing balance in the sagittal plane.

n-link inverted pendulum models on a flat massless foot, their exact nonlinear
dynamics, ground reaction force and Center of Pressure (CasADi), the Ankle and
Uniform Torque Reduction laws and the minimum-norm CoP projection with the
CoP-based switching law (strategies and default-law controllers are plug-ins), perturbation
bounds, pose optimisation, studies and figures.
"""

from importlib import import_module

from balance_opt.version import __version__

# Names exported lazily (PEP 562), so that `balance-opt --help` does not import CasADi.
_EXPORTS = {
    "Link": "robot.model", "LinearConstraint": "robot.model", "Robot": "robot.model", "RobotError": "errors",
    "Model": "dynamics.model", "LQR": "dynamics.lqr", "ControlError": "errors",
    "Settings": "options", "Criteria": "options", "Push": "options", "LQRDesign": "options",
    "BoundSearch": "options", "PoseSearch": "options", "Noise": "options",
    "Simulator": "sim.simulator",
    "perturbation_bounds": "bounds.search", "Bounds": "bounds.result", "optimise_pose": "poses.optimise",
    "Strategy": "sim.strategies", "Situation": "sim.strategies", "Adaptation": "sim.strategies",
    "MinimumNormProjection": "sim.strategies", "Controller": "sim.controllers",
}

__all__ = [*_EXPORTS, "__version__"]


def __getattr__(name):
    if name in _EXPORTS:
        return getattr(import_module(f".{_EXPORTS[name]}", __name__), name)
    raise AttributeError(f"module 'balance_opt' has no attribute {name!r}")
