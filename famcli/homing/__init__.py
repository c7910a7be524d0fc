"""Closed-loop homing by scene familiarity (thesis §VII; Baddeley et al. 2012 §III; DESIGN §6).

- :mod:`famcli.homing.agent`: kinematics (rate-limited turns, heading noise, constant speed).
- :mod:`famcli.homing.strategies`: the ``window`` (thesis) and ``scan`` (Baddeley) heading strategies,
  :class:`FamiliarityModel` (representation + memory).
- :mod:`famcli.homing.trial`: training routes, one trial, many trials, metrics.
- :mod:`famcli.homing.experiment`: models by name, control rate (fixed or ``auto``), whole runs.
- :mod:`famcli.homing.openloop`: heading error along a recorded traversal.
"""

from famcli.homing.agent import AgentState, limit_turn_deg, step_agent
from famcli.homing.strategies import (
    Decision, FamiliarityModel, ScanStrategy, WindowStrategy, crop_bounds_px, make_strategy, stored_part,
    texton_window_histograms, hsv_window_histograms,
)
from famcli.homing.trial import (
    HomingParams, TrainingRoute, TrialResult, distance_to_polyline_m, rate_from_step_time_hz, recorded_area_limit_m,
    run_trial, run_trials, summarise_trials, train_model, training_views,
)

__all__ = [
    "AgentState", "limit_turn_deg", "step_agent",
    "Decision", "FamiliarityModel", "ScanStrategy", "WindowStrategy", "crop_bounds_px", "make_strategy",
    "stored_part", "texton_window_histograms", "hsv_window_histograms",
    "HomingParams", "TrainingRoute", "TrialResult", "distance_to_polyline_m", "rate_from_step_time_hz",
    "recorded_area_limit_m", "run_trial", "run_trials", "summarise_trials", "train_model", "training_views",
]
