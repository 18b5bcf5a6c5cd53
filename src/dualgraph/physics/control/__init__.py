"""Control (paper Sec. II-B): double-integrator UAVs, PD tracking, the CBF safety filter
(:mod:`~dualgraph.physics.control.dynamics`) and the kinematic plan executor
(:mod:`~dualgraph.physics.control.execution`)."""

from __future__ import annotations

from dualgraph.physics.control.dynamics import (
    ControlConfig,
    Reference,
    Trajectory,
    cbf_halfplanes,
    control_step,
    deadlock_bias,
    fly,
    integrate,
    nominal_control,
    project_control,
    project_control_cvxpy,
    safety_filter,
)
from dualgraph.physics.control.execution import (
    Execution,
    FrameRange,
    PlanTimes,
    PlanWalk,
    assign_frames,
    execute,
    frame_counts,
)

__all__ = [
    "ControlConfig",
    "Execution",
    "FrameRange",
    "PlanTimes",
    "PlanWalk",
    "Reference",
    "Trajectory",
    "assign_frames",
    "cbf_halfplanes",
    "control_step",
    "deadlock_bias",
    "execute",
    "frame_counts",
    "fly",
    "integrate",
    "nominal_control",
    "project_control",
    "project_control_cvxpy",
    "safety_filter",
]
