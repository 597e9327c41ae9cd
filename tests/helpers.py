"""Problems shared by the tests."""

import jax.numpy as jnp

from jaxtraj import OCP


def double_integrator(**kw) -> OCP:
    """``x'' = u`` from rest at 0 to rest at 1; the cost defaults to ``u^2 / 2`` (``cost=`` replaces
    it), other keywords go to :class:`~jaxtraj.OCP` (e.g. ``tf_bounds``)."""
    kw.setdefault("initial_state", [0.0, 0.0])
    kw.setdefault("final_state", [1.0, 0.0])
    return OCP(
        dynamics=lambda x, u, p: jnp.array([x[1], u[0]]),
        running_cost=kw.pop("cost", lambda x, u, p: 0.5 * u[0] ** 2),
        n_states=2,
        n_controls=1,
        **kw,
    )
