"""symcal: kinematic calibration of serial robots from closed-loop constraints.

``import symcal`` is light: it imports nothing heavy (no CasADi, OpenCV, cvxpy
or matplotlib). Import the submodules you need::

    from symcal.kinematics.model_toml import load_model
    from symcal.measurements.campaign_csv import campaign_from_csv
    from symcal.fit.identify import Identification, SolveOptions
"""

__version__ = "0.1.0"

from .errors import CampaignError, InputError, ModelError, SymcalError  # noqa: F401
