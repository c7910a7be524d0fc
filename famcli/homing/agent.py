"""Agent kinematics for closed-loop homing (thesis §VII, Baddeley et al. 2012 §III).

The agent is a point in the horizontal plane with a heading (REP-103: x forward,
y left, heading counter-clockwise from +x, degrees). At every control step it
turns towards a commanded heading, limited by a maximum turn rate, receives
Gaussian heading noise (σ per step: Baddeley's ≈ 5°, or σ_t·√Δt for a noise of
σ_t degrees per √second, :class:`famcli.homing.trial.HomingParams`), then flies
forward at a constant speed for one control period::

    Δψ   = clip(wrap(ψ_cmd − ψ), −ω_max·Δt, +ω_max·Δt)
    ψ'   = ψ + Δψ + ε,            ε ~ N(0, σ²)
    x'   = x + v·Δt·cos ψ',   y' = y + v·Δt·sin ψ'
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from famcli.angles import angle_diff_deg, wrap_deg
from famcli.infra.errors import ParameterError

__all__ = ["AgentState", "limit_turn_deg", "step_agent"]


@dataclass(frozen=True)
class AgentState:
    """Pose and clock of the agent: metres, degrees, seconds."""

    x_m: float
    y_m: float
    heading_deg: float
    t_s: float = 0.0


def limit_turn_deg(heading_deg: float, target_deg: float, max_turn_deg: float) -> float:
    """The heading after turning from ``heading_deg`` towards ``target_deg`` by at most ``max_turn_deg``.

    The turn goes the short way round (a target 350° away is 10° the other way).
    ``max_turn_deg = inf`` turns all the way. Returns a heading in [0, 360).
    """
    delta_deg = float(angle_diff_deg(target_deg, heading_deg))
    delta_deg = float(np.clip(delta_deg, -max_turn_deg, max_turn_deg))
    return wrap_deg(heading_deg + delta_deg)


def step_agent(
    state: AgentState,
    target_heading_deg: float,
    speed_m_s: float,
    dt_s: float,
    max_turn_rate_deg_s: float = np.inf,
    noise_deg: float = 0.0,
    rng: np.random.Generator | None = None,
) -> AgentState:
    """One control step: turn (rate-limited), add heading noise, fly forward ``speed_m_s · dt_s``.

    Parameters
    ----------
    state : AgentState
        The pose before the step.
    target_heading_deg : float
        The heading the controller asks for.
    speed_m_s, dt_s : float
        Forward speed and the control period (1 / rate).
    max_turn_rate_deg_s : float
        Turn-rate limit; the heading changes by at most ``max_turn_rate_deg_s · dt_s``
        before noise.
    noise_deg : float
        Standard deviation of the Gaussian heading noise added each step.
    rng : numpy.random.Generator, optional
        Source of the noise (required when ``noise_deg > 0``).
    """
    heading_deg = limit_turn_deg(state.heading_deg, target_heading_deg, max_turn_rate_deg_s * dt_s)
    if noise_deg > 0:
        if rng is None:
            raise ParameterError("rng", "heading noise needs a random generator (rng)")
        heading_deg = wrap_deg(heading_deg + rng.normal(0.0, noise_deg))
    heading_rad = np.radians(heading_deg)
    step_m = speed_m_s * dt_s
    return replace(
        state,
        x_m=state.x_m + step_m * float(np.cos(heading_rad)),
        y_m=state.y_m + step_m * float(np.sin(heading_rad)),
        heading_deg=heading_deg,
        t_s=state.t_s + dt_s,
    )
