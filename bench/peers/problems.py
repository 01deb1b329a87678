"""The problems both sides of ``make bench-peers`` solve (plain data: imported by every venv).

Each: a robot of example-robot-data standing on its contacts, a sinusoidal CoM sway
(reference position, velocity, acceleration) plus a posture task around the reference
configuration, torque limits, at 1 kHz; the QP's accelerations are integrated
(semi-implicit Euler, no physics) by both sides in the same way.
"""

from __future__ import annotations

PROBLEMS = {
    "talos": {
        "robot": "talos",
        "q_ref": "half_sitting",
        "surface": True,
        "frames": ("left_sole_link", "right_sole_link"),
        "half_length": 0.10,  # [m] sole rectangle about the sole frame
        "half_width": 0.062,
        "tau_max": None,  # the model's effortLimit
        "sway": (0.0, 0.03, 0.0),  # CoM sway amplitude [m]
    },
    "solo12": {
        "robot": "solo12",
        "q_ref": "standing",
        "surface": False,
        "frames": ("FL_FOOT", "FR_FOOT", "HL_FOOT", "HR_FOOT"),
        "tau_max": 2.7,  # [N m] every joint
        "sway": (0.0, 0.01, 0.0),
    },
}
COMMON = {
    "dt": 1e-3,  # [s]
    "frequency": 0.5,  # sway [Hz]
    "mu": 0.3,
    "f_min": 1.0,  # [N]
    "f_max": 1e4,
    "w_com": 1.0,
    "w_posture": 1e-2,
    "w_force": 1e-7,  # small: a larger one pulls the CoM down (cheaper normal forces)
    "kp_com": 30.0,  # [1/s^2], kd = 2 sqrt(kp)
    "kp_posture": 10.0,
    "warmup": 300,  # ticks before the first timed block
}


def sway(problem: dict, t: float) -> tuple[list[float], list[float], list[float]]:
    """Offset of the CoM reference from its start: position, velocity, acceleration."""
    import math

    w = 2 * math.pi * COMMON["frequency"]
    amp = problem["sway"]
    s, c = math.sin(w * t), math.cos(w * t)
    return [a * s for a in amp], [a * w * c for a in amp], [-a * w * w * s for a in amp]
