"""balance_opt: humanoid standing balance in the sagittal plane.

n-link inverted pendulum models on a flat massless foot, their exact nonlinear
dynamics, ground reaction force and Center of Pressure (CasADi), the Ankle and
Uniform Torque Reduction laws with the CoP-based switching law, perturbation
bounds, pose optimisation, studies and figures.
"""

from .model import Link, LinearConstraint, Robot, RobotError
from .dynamics import Model
from .control import LQR, ControlError

__version__ = "0.1.0"

__all__ = ["Link", "LinearConstraint", "Robot", "RobotError", "Model", "LQR", "ControlError", "__version__"]
