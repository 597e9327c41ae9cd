"""One vocabulary for how a run ended: :class:`StopReason` (as optimistix's ``RESULTS``).

The refinement loop (:func:`jaxtraj.refine`), a plan (:func:`jaxtraj.plan_trajectory`) and the
command line's ``solve`` all report a member; JSON and tables hold its value, a plain string.
Only :attr:`StopReason.TOLERANCE` and :attr:`StopReason.CONVERGED` are successes.
"""

from __future__ import annotations

from enum import StrEnum

__all__ = ["StopReason"]


class StopReason(StrEnum):
    """How a run ended; the value is what JSON and tables show, :attr:`message` says it in words."""

    #: refinement: the last solve converged, eps_a,max is within tolerance, the objective has
    #: settled between meshes, and the dense check passed (path rows and bounds)
    TOLERANCE = "tolerance"
    #: fixed-mesh solve: IPOPT converged and the dense check passed
    CONVERGED = "converged"
    #: converged, but a path row is exceeded between the nodes (no check row can fix it)
    COLLISION = "collision"
    #: converged, but a state or control bound is exceeded between the nodes (no bound row can fix it)
    BOUNDS = "bounds"
    #: fixed-mesh solve: IPOPT did not converge
    NOT_CONVERGED = "not_converged"
    #: refinement: the iteration limit was reached first
    MAX_ITERATIONS = "max_iterations"
    #: refinement: the wall-clock budget ran out
    TIME_LIMIT = "time_limit"
    #: refinement: the IPOPT iteration budget of the loop is spent (a deterministic cap)
    IPOPT_BUDGET = "ipopt_budget"
    #: refinement: no segment above tolerance can be refined further
    MAX_POINTS = "max_points"
    #: refinement: the solves are moving away from an optimum, not towards one
    #: (:func:`jaxtraj.ocp.divergence` says why)
    DIVERGED = "diverged"
    #: a stop was requested (Ctrl-C, :mod:`jaxtraj._interrupt`)
    INTERRUPTED = "interrupted"

    @property
    def success(self) -> bool:
        return self in (StopReason.TOLERANCE, StopReason.CONVERGED)

    @property
    def message(self) -> str:
        return _MESSAGES[self]


_MESSAGES = {
    StopReason.TOLERANCE: "converged: error within tolerance, objective settled, constraints hold between the nodes",
    StopReason.CONVERGED: "converged, every constraint holds between the nodes",
    StopReason.COLLISION: "FAILED (collision between nodes)",
    StopReason.BOUNDS: "FAILED (a state or control bound is exceeded between the nodes)",
    StopReason.NOT_CONVERGED: "NOT CONVERGED",
    StopReason.MAX_ITERATIONS: "FAILED (iteration limit reached)",
    StopReason.TIME_LIMIT: "FAILED (time limit reached)",
    StopReason.IPOPT_BUDGET: "FAILED (IPOPT iteration budget spent)",
    StopReason.MAX_POINTS: "FAILED (no segment can be refined further)",
    StopReason.DIVERGED: "FAILED (diverging)",
    StopReason.INTERRUPTED: "INTERRUPTED",
}
