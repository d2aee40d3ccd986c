"""The keys each table of a problem file accepts (the reader rejects any other), the
key paths a scenario may not change, and the forms of the solver's settings."""

from __future__ import annotations

import dataclasses

from dlcc.problem.schema import SCHEMES, Solver

# Keys each table accepts (the reader rejects any other).
_TOP_KEYS = ("problem", "robot", "tool", "payload", "trajectory", "constraints", "controller", "solver", "scenarios")
# Key paths a scenario may not change: one NLP with one horizon serves every scenario.
_SCENARIO_FIXED = {
    "solver": "one solver serves every scenario",
    "scenarios": "scenarios do not nest",
    "trajectory.duration": "every scenario shares the one motor command's horizon",
    "problem.name": "the scenarios belong to one problem",
}
_PROBLEM_KEYS = ("name", "gravity")
_ROBOT_KEYS = ("base", "joints", "urdf", "tip", "hold", "drives")
_URDF_ONLY_KEYS = ("tip", "hold", "drives")
_BASE_KEYS = ("xyz", "rpy")
_JOINT_KEYS = ("type", "a", "alpha", "d", "theta", "offset", "limits", "link", "drive")
_LINK_KEYS = ("mass", "com", "inertia")
_DRIVE_KEYS = (
    "stiffness",
    "rotor_inertia",
    "damping",
    "friction",
    "stall_torque",
    "no_load_speed",
    "torque_limit",
    "rated_torque",
    "motor",
    "gear",
)
_MOTOR_KEYS = ("stall_torque", "no_load_speed", "rotor_inertia", "rated_torque", "friction")
_GEAR_KEYS = ("ratio", "efficiency", "rotor_inertia", "stiffness", "rated_torque", "peak_torque", "max_input_speed")
_PAYLOAD_KEYS = ("tool", "experimental_mass", "radius_of_gyration", "cog", "shape", "inertia_per_kg", "rpy")
_TOOL_KEYS = ("tcp", "mass", "cog", "inertia")
_SHAPE_KEYS = {
    "polynomial": ("x", "y", "z"),
    "line": ("from", "to"),
    "circle": ("center", "radius", "normal", "turns", "start_angle"),
}
_TRAJECTORY_KEYS = (
    "duration",
    "space",
    "start",
    "goal",
    "shape",
    "timing",
    "ik_seed",
    "x",
    "y",
    "z",
    "from",
    "to",
    "center",
    "radius",
    "normal",
    "turns",
    "start_angle",
    "orientation",
    "cycle_time",
)
_ORIENTATION_KEYS = ("rpy",)
_CONSTRAINT_KEYS = ("deflection", "settle", "orientation")
_CONTROLLER_KEYS = ("kp", "kd")
_SOLVER_KEYS = tuple(f.name for f in dataclasses.fields(Solver))
_SOLVER_INTEGERS = ("nodes", "degree", "max_iter", "max_refinements")
_SOLVER_BOOLEANS = ("iterate", "refine")
_SOLVER_CHOICES = {
    "method": ("collocation", "pointwise"),
    "mode": ("tracking", "point-to-point"),
    "inverse_model": ("rigid", "elastic"),
    "scheme": SCHEMES,
    "nlp_solver": ("ipopt",),
}
_SOLVER_LIMITS = {"nodes": (2, None), "degree": (1, 9), "max_iter": (1, None), "max_refinements": (0, None)}
