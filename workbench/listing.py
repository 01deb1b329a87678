"""Rows of ``workbench list backends``: version, capabilities, or the install hint."""

from __future__ import annotations

import solvers
from solvers.registry import BACKENDS
from workbench.errors import SolverNotFound


def backend_rows() -> list[tuple[str, str, str, str, str, str, str]]:
    """(name, version, dense, sparse, warm start, update, note) for every known backend."""
    yes = lambda b: "yes" if b else "-"  # noqa: E731
    rows = []
    for name, entry in BACKENDS.items():
        try:
            cls = solvers.backend_class(name)
        except SolverNotFound:
            rows.append((name, "-", "", "", "", "", f"not installed: pip install {entry.dist}"))
            continue
        c = cls.capabilities
        notes = ["needs P > 0"] if c.needs_pd else []
        if not c.time_limit:  # bounded by its iteration cap only (a stall inside one is not)
            notes.append("no time limit: iteration cap only")
        note = "; ".join(notes)
        rows.append((name, solvers.version(name) or "?", yes(c.dense), yes(c.sparse),
                     yes(c.warm_start), yes(c.update), note))
    for name in solvers.qpsolvers_backends():
        rows.append((name, solvers.version(name) or "?", "yes", "yes", "initvals", "-",
                     "stateless (rebuilt each call); solver's time limit if any"))
    return rows
