"""Closed-loop homing by scene familiarity (thesis §VII; Baddeley et al. 2012 §III; docs/architecture.md §6).

- :mod:`famcli.homing.agent`: kinematics (rate-limited turns, heading noise, constant speed).
- :mod:`famcli.homing.strategies`: the ``window`` (thesis) and ``scan`` (Baddeley) heading strategies.
- :mod:`famcli.homing.trial`: training routes, one trial, many trials, metrics.
- :mod:`famcli.homing.experiment`: models from specs, control rate (fixed or ``auto``), whole runs.
- :mod:`famcli.homing.openloop`: heading error along a recorded traversal.

The model a trial flies with (representation + crop + memory) is :class:`famcli.model.FamiliarityModel`.
"""

from famcli.homing.agent import AgentState, limit_turn_deg, step_agent
from famcli.homing.strategies import STRATEGIES, Decision, ScanStrategy, WindowStrategy, make_strategy
from famcli.homing.trial import (
    HomingParams, TrainingRoute, TrialResult, distance_to_polyline_m, rate_from_step_time_hz, recorded_area_limit_m,
    run_trial, run_trials, summarise_trials, training_views,
)

__all__ = [
    "AgentState", "limit_turn_deg", "step_agent",
    "Decision", "ScanStrategy", "WindowStrategy", "make_strategy", "STRATEGIES",
    "HomingParams", "TrainingRoute", "TrialResult", "distance_to_polyline_m", "rate_from_step_time_hz",
    "recorded_area_limit_m", "run_trial", "run_trials", "summarise_trials", "training_views",
]
