"""The application case in a rigid-body engine (pybullet, headless, software renderer): multirotors with mass
and inertia fly an allocation's plan under the PD + CBF position loop and a cascaded attitude / thrust
controller, render frames from downward cameras while sensing, and run a detector on the frame ranges the
plan's split gives to each computing UAV.

- :mod:`~dualgraph.app.sim3d.world`: the pybullet scene (ground, regions, targets, bodies, cameras).
- :mod:`~dualgraph.app.sim3d.quadrotor`: rigid-body constants, attitude controller, rotor mixer.
- :mod:`~dualgraph.app.sim3d.executor`: :func:`run_plan` (the flight, frames, detections, faults).
- :mod:`~dualgraph.app.sim3d.records`: :class:`SimConfig`, :class:`Detection`, :class:`Sim3dExecution`.
- :mod:`~dualgraph.app.sim3d.detect`: the :class:`Detector` interface and :class:`ColourDetector`.
- :mod:`~dualgraph.app.sim3d.experiment`: makespan vs task-graph complexity per method (``scripts/sim3d.py``).
- :mod:`~dualgraph.app.sim3d.plots`: 3-D trajectories, Gantt chart, the experiment's figure.
"""

from __future__ import annotations

from dualgraph.app.sim3d.detect import Blob, ColourDetector, Detector
from dualgraph.app.sim3d.executor import run_plan
from dualgraph.app.sim3d.quadrotor import QuadParams, rotor_thrusts
from dualgraph.app.sim3d.records import Detection, Sim3dExecution, SimConfig
from dualgraph.app.sim3d.world import Camera, Target, World

__all__ = [
    "Blob",
    "Camera",
    "ColourDetector",
    "Detection",
    "Detector",
    "QuadParams",
    "Sim3dExecution",
    "SimConfig",
    "Target",
    "World",
    "rotor_thrusts",
    "run_plan",
]
