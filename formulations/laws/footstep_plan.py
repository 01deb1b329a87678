"""A footstep plan turned into a ZMP reference and per-axis support intervals (for 001's walker).

The preview controller of 001_f61f3f659a58f28f.txt tracks a desired ZMP trajectory
``p_ref(k)`` "designed during the walking trajectories generation" (after (14)); the
document does not spell the plan out, so it is built here the standard way (Kajita
2003): the ZMP rests at the centre of the support foot during single support and moves
linearly to the next foot during double support. The support region is the sole
rectangle in single support and, in double support, the bounding box of both soles
(a per-axis interval, looser than their convex hull; use it as the QP's bounds).
001's sole is 7 x 5 cm (Table I and section IV).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from formulations._checks import positive
from workbench.errors import ProblemError


class ZmpPlan(NamedTuple):
    """A ZMP reference and support intervals sampled every control period.

    Attributes:
        t: sample times [s], shape (K,).
        x_ref, y_ref: ZMP reference [m].
        x_min, x_max, y_min, y_max: support interval per axis [m].
        footsteps: sole centres in order of placement, shape (S, 2) [m]; the first two
            are the initial right and left feet.
        single_support: True where one foot supports.
    """

    t: np.ndarray
    x_ref: np.ndarray
    y_ref: np.ndarray
    x_min: np.ndarray
    x_max: np.ndarray
    y_min: np.ndarray
    y_max: np.ndarray
    footsteps: np.ndarray
    single_support: np.ndarray

    def window(self, k: int, horizon: int) -> ZmpPlan:
        """Samples ``k+1 .. k+horizon`` (the preview window), holding the last sample beyond."""
        idx = np.minimum(np.arange(k + 1, k + 1 + horizon), self.t.shape[0] - 1)
        return ZmpPlan(
            self.t[idx], self.x_ref[idx], self.y_ref[idx], self.x_min[idx], self.x_max[idx],
            self.y_min[idx], self.y_max[idx], self.footsteps, self.single_support[idx],
        )


def footstep_plan(
    n_steps: int,
    step_length: float = 0.04,
    step_width: float = 0.07,
    step_duration: float = 0.6,
    double_support: float = 0.15,
    T: float = 0.01,
    foot_length: float = 0.07,
    foot_width: float = 0.05,
    initial_time: float = 0.5,
    final_time: float = 1.0,
) -> ZmpPlan:
    """Walk ``n_steps`` forward, then bring the feet together and stand.

    The right foot supports first; each step puts the swing foot ``step_length`` ahead of
    the support foot, at ``+-step_width/2``; a last step brings the feet side by side.

    Args:
        n_steps: forward steps (>= 0).
        step_length: forward distance between consecutive footsteps [m].
        step_width: lateral distance between the feet's centres [m].
        step_duration: single plus double support of one step [s].
        double_support: double-support part of each step [s] (< step_duration).
        T: sample period [s].
        foot_length: sole length along x [m] (7 cm in 001).
        foot_width: sole width along y [m] (5 cm in 001).
        initial_time: standing on both feet before the first step [s].
        final_time: standing on both feet after the last step [s].

    Raises:
        ProblemError: a duration or size outside its valid range.
    """
    if n_steps < 0:
        raise ProblemError(f"n_steps = {n_steps}; need n_steps >= 0", field="n_steps")
    T = positive("T", T)
    ds = positive("double_support", double_support, allow_zero=True)
    dur = positive("step_duration", step_duration)
    if ds >= dur:
        raise ProblemError(
            f"double_support = {ds} >= step_duration = {dur}; double support is part of a step",
            field="double_support",
        )
    hl, hw = positive("foot_length", foot_length) / 2, positive("foot_width", foot_width) / 2
    w2 = positive("step_width", step_width) / 2
    feet = [(0.0, -w2), (0.0, w2)]  # right, left
    for i in range(1, n_steps + 1):
        feet.append((i * step_length, w2 if i % 2 == 1 else -w2))
    if n_steps > 0:
        last = feet[-1]
        feet.append((last[0], -last[1]))
    steps = np.array(feet)
    # Phases: (duration, start ZMP, end ZMP, feet under the ZMP's support region)
    phases: list[tuple[float, np.ndarray, np.ndarray, list[int]]] = []
    centre0 = steps[:2].mean(axis=0)
    support = [0] + list(range(2, len(steps)))  # support foot sequence: right, then placed feet
    if n_steps == 0:
        phases.append((initial_time + final_time, centre0, centre0, [0, 1]))
    else:
        phases.append((initial_time, centre0, centre0, [0, 1]))
        phases.append((ds, centre0, steps[0], [0, 1]))
        for j, s in enumerate(support[:-1]):
            nxt = support[j + 1]
            phases.append((dur - ds, steps[s], steps[s], [s]))
            if j < len(support) - 2:
                phases.append((ds, steps[s], steps[nxt], [s, nxt]))
            else:
                end = steps[[s, nxt]].mean(axis=0)
                phases.append((ds, steps[s], end, [s, nxt]))
                phases.append((final_time, end, end, [s, nxt]))
    total = sum(p[0] for p in phases)
    t = np.arange(int(round(total / T)) + 1) * T
    K = t.shape[0]
    ref = np.zeros((K, 2))
    lo = np.zeros((K, 2))
    hi = np.zeros((K, 2))
    ss = np.zeros(K, dtype=bool)
    t0 = 0.0
    for duration, a, b, under in phases:
        sel = (t >= t0 - 1e-12) & (t < t0 + duration - 1e-12)
        frac = (t[sel] - t0) / duration if duration > 0 else np.zeros(int(sel.sum()))
        ref[sel] = a + np.outer(frac, b - a)
        pts = steps[under]
        lo[sel] = pts.min(axis=0) - (hl, hw)
        hi[sel] = pts.max(axis=0) + (hl, hw)
        ss[sel] = len(under) == 1
        t0 += duration
    last_phase = phases[-1]
    tail = t >= t0 - 1e-12
    ref[tail] = last_phase[2]
    pts = steps[last_phase[3]]
    lo[tail] = pts.min(axis=0) - (hl, hw)
    hi[tail] = pts.max(axis=0) + (hl, hw)
    return ZmpPlan(t, ref[:, 0], ref[:, 1], lo[:, 0], hi[:, 0], lo[:, 1], hi[:, 1], steps, ss)
