"""Seeing a run: the robot drawn hopping (`write_animation`) and a one-page HTML report
(`write_report`).

`scene` holds the geometry of a frame as pure functions (eq. 4 tips, the deflections h*, φ*,
from the core's equations);
`animate` draws and streams the frames; `report` assembles the page.
"""

from .animate import AnimationInfo, FrameRenderer, read_run, write_animation
from .report import write_report
from .scene import Robot, Scene, State, scene

__all__ = [
    "AnimationInfo",
    "FrameRenderer",
    "Robot",
    "Scene",
    "State",
    "read_run",
    "scene",
    "write_animation",
    "write_report",
]
