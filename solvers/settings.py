"""Named accuracy presets. Each backend maps a preset to its own options inside its file.

``default`` runs each backend with its own default options and judges the answer at
1e-5; ``low``, ``mid`` and ``high`` set the backend's tolerances to 1e-3, 1e-6 and
1e-9 and judge at the same level (the convention of qpbenchmark). ``mid`` is what
controllers use unless told otherwise.

Every preset, ``default`` included, bounds the time of a solve: an iteration cap where
the backend's own is unbounded (HiGHS, ProxQP's inner loop) and a wall-time limit on the
backends that take one (:attr:`solvers.backend.Capabilities.time_limit`).
"""

from __future__ import annotations

from dataclasses import dataclass

from workbench.errors import WorkbenchError


@dataclass(frozen=True)
class Settings:
    """An accuracy target.

    Attributes:
        name: the preset's name.
        eps_abs: absolute tolerance on primal residual, dual residual and gap.
        eps_rel: relative tolerance, times the magnitude of the terms each residual sums.
        max_iter: iteration cap passed to iterative backends (with ``native``, only to
            those whose own default is unbounded).
        time_limit: wall-time cap [s] passed to the backends that take one (daqp, osqp,
            scs, clarabel, highs; None: no cap); a solve that reaches it returns
            TIME_LIMIT. ProxQP, PIQP and quadprog have none: their bound is the iteration
            cap (``workbench list backends`` says so).
        native: use the backend's own default tolerances instead of mapping eps_abs and
            eps_rel into them; the residuals are still judged at eps_abs and eps_rel.
    """

    name: str
    eps_abs: float
    eps_rel: float
    max_iter: int = 10_000
    time_limit: float | None = 1.0
    native: bool = False

    def solver_tolerances(self, factor: float, floor: float = 1e-10) -> tuple[float, float]:
        """(absolute, relative) tolerances for a backend's own criteria: ``factor`` times
        the check's, at least ``floor``."""
        return max(self.eps_abs * factor, floor), max(self.eps_rel * factor, floor)

    def accepts(self, residual: float, scale: float) -> bool:
        """True if ``residual <= eps_abs + eps_rel * scale``."""
        return residual <= self.eps_abs + self.eps_rel * scale


PRESETS: dict[str, Settings] = {
    "low": Settings("low", eps_abs=1e-3, eps_rel=1e-3),
    "default": Settings("default", eps_abs=1e-5, eps_rel=1e-5, native=True),
    "mid": Settings("mid", eps_abs=1e-6, eps_rel=1e-6, max_iter=50_000),
    "high": Settings("high", eps_abs=1e-9, eps_rel=1e-9, max_iter=100_000, time_limit=30.0),
}


def get_settings(settings: str | Settings) -> Settings:
    """A preset by name, or the Settings given.

    Raises:
        WorkbenchError: an unknown preset name; the message lists the valid ones.
    """
    if isinstance(settings, Settings):
        return settings
    try:
        return PRESETS[settings]
    except KeyError:
        raise WorkbenchError(
            f"unknown settings preset {settings!r}; valid presets: {', '.join(PRESETS)}"
        ) from None
