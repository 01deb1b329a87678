"""What every family's terrain shares: the height of the ground under a world point."""

from __future__ import annotations

import numpy as np

from sims.scenario import Physics


def ground_height(physics: Physics, x: float, y: float) -> float:
    """Height of the ground [m] under the world point ``(x, y)`` (0 on flat ground)."""
    model = physics.model
    if model.nhfield == 0:
        return 0.0
    nrow, ncol = int(model.hfield_nrow[0]), int(model.hfield_ncol[0])
    rx, ry, top, _ = model.hfield_size[0]
    data = model.hfield_data[: nrow * ncol].reshape(nrow, ncol)
    col = (x + rx) / (2.0 * rx) * (ncol - 1)
    row = (y + ry) / (2.0 * ry) * (nrow - 1)
    r0, c0 = int(np.clip(np.floor(row), 0, nrow - 2)), int(np.clip(np.floor(col), 0, ncol - 2))
    fr, fc = row - r0, col - c0
    h = (data[r0, c0] * (1 - fr) * (1 - fc) + data[r0, c0 + 1] * (1 - fr) * fc
         + data[r0 + 1, c0] * fr * (1 - fc) + data[r0 + 1, c0 + 1] * fr * fc)
    return float(h * top)
