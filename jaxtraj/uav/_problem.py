"""The paper's UAV trajectory-planning OCP for a :class:`~jaxtraj.worlds.World`.

Criterion (paper eqs. 8–9), with fixed targets ``x_f`` (goal hover) and ``u_f = [m g, 0, 0, 0]``::

    L = (x~ - x~_f)^T Q (x~ - x~_f) + Q_q (1 - q_w / |q|) + (u - u_f)^T R (u - u_f)

where ``x~ = [r, v, omega]``. Where we differ from the paper, and why (the measurements behind
each: ``docs/design-decisions.md``, "The UAV problem"):

* **Attitude term** ``1 - q_w / |q|`` for the paper's ``|1 - q^T q_f|``: equal on unit
  quaternions with ``q_w >= 0``, smooth where it vanishes, not lowered by a growing ``|q|``.
* **No unit-norm equality at every node**: with the collocated quaternion kinematics it admits
  only a constant attitude. The norm is fixed at the boundary nodes and ``q / |q|`` is used
  where ``q`` enters; :func:`quaternion_norm_error` reports ``max ||q| - 1|``.
  ``literal_quaternion_norm=True`` builds the paper's form.
* **No ``q_w <= 1``, ``|q_i| <= 1`` bounds** (implied by the norm; active at hover, where they
  degenerate IPOPT's barrier); ``q_w >= 0`` is kept.
* **Obstacles**: 2D columns as in the paper, the rows divided by ``2R - c`` so that a path
  excess of 1e-3 is a clearance of -1 mm; 3D worlds use the occupied cell boxes through a
  smooth distance (:func:`smooth_box_distance`), not circumscribed spheres, which would put
  the shipped worlds' endpoints inside the keep-out zone.
* **One row for many boxes (3D)**: the smooth minimum of the box excesses, over each point's
  :data:`BOX_NEAREST` nearest boxes (:func:`nearest_boxes`), never above any box's own row; the
  boxes beside an endpoint keep rows of their own.
* **Backoff (3D)**: the NLP asks for :data:`BOX_BACKOFF` beyond each box's distance, so the
  interpolant's bulge between the constraint points passes the stop rule's check of the
  distance itself.
* **Padding**: obstacles are padded to :func:`padded_size` by far ones with unbounded rows, so
  a new world of the same padded size compiles nothing.
* **A lower bound on t_f**, ``max_i |goal_i - start_i| / v_max``, implied by the speed bound; at
  ``t_f = 0`` the criterion vanishes and IPOPT was seen to stop there.
* **Time weight**: the objective is ``J + rho t_f`` (``rho`` = :data:`DEFAULT_TIME_WEIGHT`),
  since ``t_f`` is a flat direction of the paper's NLP; ``time_weight=0`` is the paper's problem.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from scipy.spatial import KDTree

from ..ocp import OCP
from ..worlds import World, boxes
from . import quadrotor
from .quadrotor import CRAZYFLIE, Crazyflie

__all__ = [
    "running_cost",
    "uav_problem",
    "clearance",
    "keep_out_excess",
    "nearest_boxes",
    "quaternion_norm_error",
    "DEFAULT_TIME_WEIGHT",
    "CLEARANCE_TOLERANCE",
]

#: ``rho`` of the objective ``J + rho t_f`` (criterion units per second); see the module docstring
DEFAULT_TIME_WEIGHT = 0.05
#: clearance (m) that the obstacle rows' scaling maps onto a path excess of exactly 1e-3
CLEARANCE_TOLERANCE = 1e-3
#: the 3D problems' ``path_margin`` (m): a box row enters the NLP where the guess comes within
#: this of the box's required distance, from the second solve on (:mod:`jaxtraj.ocp._refine`)
BOX_ROW_MARGIN = 0.5
#: the 3D problems' ``interval_checks``: check points per node interval on every solve (2D: 1).
#: A PSM node interval of forest or orchard passes several trees, and with one midpoint the
#: loop spent its solves re-solving the same mesh with check rows added where the last solution
#: cut a corner. Measured on the twelve 3D plans (forest, orchard, random_spheres x PSM, PSEM x
#: position, orientation guesses, 60 s each, one after another on one machine): 1 check point
#: ended 4 ok, 2 and 3 ended 7 each (forest and orchard 4, 6 and 7 of 8; random_spheres 0, 1 and 0
#: of 4), and 3 the faster: its seven took 24-56 s (median 39 s), those of 2 took 31-62 s (52 s).
BOX_INTERVAL_CHECKS = 3
#: the 3D problems' ``path_backoff`` (m): the NLP keeps every box this much beyond its required
#: distance at the nodes and check points, while the stop rule accepts a dense-sample clearance
#: down to -:data:`CLEARANCE_TOLERANCE` (module docstring, "Backoff"). Measured on the twelve 3D
#: plans (IPOPT budget 800 per plan, no wall-clock limit), 1 mm against none: 12 ok both; IPOPT
#: iterations 5118 -> 3762 and solves 69 -> 42 in all; random_spheres 2348 -> 1197 iterations,
#: orchard 1567 -> 1042, forest 1203 -> 1523 (its first solves end at another local optimum,
#: J = 8.4 against 11.0, which then needs more points). 1 mm still left re-solves of one mesh for
#: bulges of 2.7-4.4 mm (random_spheres PSEM from the orientation guess, with the cap below: four
#: solves of 5 x 15 points, 573 IPOPT iterations). With IPOPT's ``mu_max`` capped
#: (:data:`~jaxtraj.ocp.DEFAULT_OPTIONS`), the twelve plans side by side: 3957 IPOPT iterations
#: at 3 mm, 3758 at 5 mm, 4543 at 1 mm, 12 ok each (the cap on warm starts only: 3179 at 3 mm
#: against 4602 at 1 mm). The price is clearance the plans need not keep: random_spheres' closest
#: approach is 0.26-2.88 mm beyond its required distance at 3 mm (0.26-1.42 mm at 1 mm)
BOX_BACKOFF = 3 * CLEARANCE_TOLERANCE
#: obstacles and own box rows are padded to a power of two, at least this many (module docstring)
MIN_PADDED = 8
#: how far (m, on every axis) beyond the world's position bounds the padding obstacles sit
FAR_M = 1e4
#: shared boxes whose smooth excess each point's shared row sums (module docstring, "One row for many boxes")
BOX_NEAREST = 16
#: bound (m) on how far the smooth excess ``D_o - R_o`` and the exact one ``d_o - R_o`` that ranks
#: the boxes can differ between two boxes (``D_o - d_o`` lies in ``[-eps / 2, 4.7 eps]``)
BOX_ORDER_SLACK = 6 * boxes.SMOOTHING_M


def running_cost(x, u, p):
    """The paper's integrand ``L(x, u)`` (module docstring) for states ``(13,)``, controls ``(4,)`` and
    the problem's ``params``."""
    q = x[6:10]
    dx = jnp.concatenate([x[0:6], x[10:13]]) - p["target_state"]
    du = u - p["target_control"]
    attitude = 1.0 - q[0] / jnp.sqrt(jnp.dot(q, q))
    return dx @ (p["Q"] * dx) + p["Q_q"] * attitude + du @ (p["R"] * du)


def _obstacle_constraints(x, u, p):
    centres = p["obstacle_centres"]
    d = x[None, : centres.shape[1]] - centres
    radius = p["keep_out_radius"]
    return (jnp.sum(d * d, axis=1) - radius**2) / (2.0 * radius - p["clearance_tolerance"])


def smooth_box_distance(position, centres, halves, smoothing=boxes.SMOOTHING_M):
    """Smooth signed distance (m) from a position ``(3,)`` to boxes (centres and half-extents
    ``(n, 3)``), ``(n,)``, negative inside: ``|e| - s(-m)`` with ``q = |y| - h`` (``y = r - c``),
    ``e_i = s(q_i)``, ``m`` a smooth ``max_i q_i`` (log-sum-exp) and
    ``s(v) = (v + sqrt(v^2 + eps^2)) / 2`` a smooth ``max(v, 0)``; ``|.|`` of ``y`` is smoothed
    the same way. Infinitely differentiable; at most the exact distance plus
    :data:`~jaxtraj.worlds.boxes.SMOOTHING_BOUND` outside the box; and inside it, where an
    unsigned distance would be flat, its gradient still points out of the box."""
    eps = smoothing

    def s(v):
        return 0.5 * (v + jnp.sqrt(v * v + eps**2))

    y = position[None, :3] - centres
    q = jnp.sqrt(y * y + eps**2) - halves
    outside = jnp.sqrt(jnp.sum(s(q) ** 2, axis=1))
    inside = s(-eps * jax.nn.logsumexp(q / eps, axis=1))
    return outside - inside


def _box_excess(position, p, index):
    """``D_o - R_o`` (m) at ``position`` ``(3,)`` of the boxes ``index`` (``(k,)`` indices, or a
    slice), one per box."""
    return (
        smooth_box_distance(position, p["box_centres"][index], p["box_halves"][index], p["box_smoothing"])
        - p["box_radius"][index]
    )


def nearest_boxes(w: np.ndarray, p) -> dict[str, np.ndarray]:
    """The 3D rows' per-point parameters (:attr:`~jaxtraj.ocp.OCP.path_locals`) at the points ``w``
    ``(M, n_w)``: ``box_near`` ``(M, BOX_NEAREST)``, the indices of the shared boxes with the
    smallest exact excess ``d_o - R_o`` (``d_o`` the exact signed distance), and ``box_bound``
    ``(M,)`` (m), the most that the shared boxes left out can lower the smooth minimum
    (module docstring, "One row for many boxes")."""
    position = np.asarray(w, dtype=float)[:, None, :3]
    exact = boxes.signed_distance(position, np.asarray(p["box_centres"])[None], np.asarray(p["box_halves"])[None])
    key = np.where(np.asarray(p["box_shared"]) > 0, exact - np.asarray(p["box_radius"]), np.inf)
    order = np.argpartition(key, BOX_NEAREST, axis=1)
    nearest = key.min(axis=1)
    following = np.take_along_axis(key, order[:, BOX_NEAREST : BOX_NEAREST + 1], axis=1)[:, 0]
    eps = float(p["box_smoothing"])
    with np.errstate(invalid="ignore"):  # inf - inf: no shared box left out
        gap = np.where(np.isinf(following), np.inf, following - nearest)
    left_out = (key.shape[1] - BOX_NEAREST) * np.exp(-np.maximum(gap - BOX_ORDER_SLACK, 0.0) / eps)
    return {"box_near": order[:, :BOX_NEAREST].astype(np.int32), "box_bound": eps * np.log1p(left_out)}


def _box_constraints(x, u, p):
    """A 3D world's rows, ``(1 + n_own,)`` (m): the smooth minimum over the shared boxes of
    ``D_o - R_o`` (module docstring, "One row for many boxes"), over each point's nearest boxes
    where :func:`nearest_boxes` has chosen them (``p["box_near"]``; module docstring), then
    ``D_o - R_o`` of each box with a row of its own (``p["box_own"]``)."""
    eps = p["box_smoothing"]
    position = x[:3]
    if "box_near" in p:
        index, bound = p["box_near"], p["box_bound"]
    else:
        index, bound = slice(None), 0.0
    shared = -eps * jax.nn.logsumexp(-_box_excess(position, p, index) / eps, b=p["box_shared"][index]) - bound
    return jnp.concatenate([shared[None], _box_excess(position, p, p["box_own"])])


def _norm_constraint(x, u, p):
    q = x[6:10]
    return jnp.array([jnp.dot(q, q) - 1.0])


def _with_norm(rows):
    """``rows`` followed by the paper's unit-norm row (its literal NLP)."""

    def path(x, u, p):
        return jnp.concatenate([rows(x, u, p), _norm_constraint(x, u, p)])

    return path


def uav_problem(
    world: World,
    *,
    model: Crazyflie = CRAZYFLIE,
    literal_quaternion_norm: bool = False,
    time_weight: float = DEFAULT_TIME_WEIGHT,
) -> OCP:
    """The paper's OCP for ``world``: hover to hover, free ``t_f`` up to ``model.tf_max`` (and at
    least the implied minimum, see the module docstring).

    Args:
        world: the scenario (start, goal, obstacles, position bounds).
        model: quadrotor parameters and weights.
        time_weight: ``rho`` of the objective ``J + rho t_f`` (see the module docstring);
            0 is the paper's problem.
        literal_quaternion_norm: build the paper's literal NLP instead (``|q| = 1`` at every
            node and the bounds ``q_w <= 1``, ``|q_i| <= 1``); it is infeasible for any
            flight that needs to tilt (see the module docstring).

    Raises:
        WorldError: the start or goal of a 2D world lies within the keep-out radius of a column
            (:meth:`~jaxtraj.worlds.World.check_endpoints`): every trajectory would violate an
            obstacle row at its fixed end, and IPOPT would grind to "infeasible" instead. (3D
            worlds relax the cells next to such an endpoint, :meth:`~jaxtraj.worlds.World.endpoint_notes`.)
    """
    world.check_endpoints()
    hover_u = quadrotor.hover_control(model)
    params = {
        **model.as_arrays(),
        "target_state": jnp.concatenate([jnp.asarray(world.goal), jnp.zeros(6)]),
        "target_control": jnp.asarray(hover_u),
        "Q": jnp.asarray(model.Q),
        "Q_q": jnp.asarray(model.Q_q),
        "R": jnp.asarray(model.R),
        "clearance_tolerance": jnp.asarray(CLEARANCE_TOLERANCE),
    }
    far = float(np.abs(world.position_bounds).max()) + FAR_M  # where the padding obstacles sit
    if world.boxes is None:
        rows = _obstacle_constraints
        row_params, row_lower, backoff = _column_params(world, far)
    else:
        rows = _box_constraints
        row_params, row_lower, backoff = _box_params(world.boxes, [world.start, world.goal], far)
    params.update(row_params)
    n_obs = len(row_lower)
    vmax = model.velocity_max
    tf_min = float(np.max(np.abs(np.asarray(world.goal) - np.asarray(world.start)))) / vmax
    q_upper = 1.0 if literal_quaternion_norm else np.inf
    q_lower_vec = -1.0 if literal_quaternion_norm else -np.inf
    state_lower = np.concatenate([world.position_bounds[:, 0], [-vmax] * 3, [0.0], [q_lower_vec] * 3, [-np.inf] * 3])
    state_upper = np.concatenate([world.position_bounds[:, 1], [vmax] * 3, [q_upper] * 4, [np.inf] * 3])
    if literal_quaternion_norm:
        path = _with_norm(rows) if n_obs else _norm_constraint
        path_lower = np.concatenate([row_lower, [0.0]])
        path_upper = np.concatenate([np.full(n_obs, np.inf), [0.0]])
        path_backoff = np.concatenate([backoff, [0.0]])
    else:
        path = rows if n_obs else None
        path_lower = row_lower if n_obs else None
        path_upper = None
        path_backoff = backoff if n_obs else None
    return OCP(
        dynamics=quadrotor.dynamics,
        running_cost=running_cost,
        n_states=quadrotor.N_STATES,
        n_controls=quadrotor.N_CONTROLS,
        params=params,
        state_lower=state_lower,
        state_upper=state_upper,
        control_lower=np.concatenate([[model.thrust_min], -model.torque_max]),
        control_upper=np.concatenate([[model.thrust_max], model.torque_max]),
        initial_state=quadrotor.hover_state(world.start),
        final_state=quadrotor.hover_state(world.goal),
        initial_control=hover_u,
        final_control=hover_u,
        path_constraints=path,
        path_lower=path_lower,
        path_upper=path_upper,
        path_backoff=path_backoff,
        path_margin=BOX_ROW_MARGIN if world.boxes is not None else np.inf,
        path_locals=nearest_boxes if "box_centres" in params and len(params["box_centres"]) > BOX_NEAREST else None,
        interval_checks=BOX_INTERVAL_CHECKS if world.boxes is not None else 1,
        tf_bounds=(tf_min, model.tf_max),
        tf_guess=min(2.0 * tf_min, model.tf_max) if tf_min > 0 else None,
        time_weight=time_weight,
        state_names=quadrotor.STATE_NAMES,
        control_names=quadrotor.CONTROL_NAMES,
    )


def padded_size(n: int) -> int:
    """How many obstacles (or own box rows) a problem with ``n`` of them carries: the next power of
    two, at least :data:`MIN_PADDED` (module docstring, "Padding")."""
    return max(MIN_PADDED, 1 << max(int(n) - 1, 0).bit_length())


def _column_params(world: World, far: float) -> tuple[dict, np.ndarray, np.ndarray]:
    """The parameters of a 2D world's column rows (:func:`_obstacle_constraints`), with the centres
    padded to :func:`padded_size` by columns at ``far`` (m) on every axis, beyond the world; each
    row's lower bound (0, ``-inf`` for the padding: never imposed) and backoff (0); no rows
    without columns."""
    centres = np.asarray(world.obstacle_centres, dtype=float).reshape(-1, world.dimension)
    n = len(centres)
    pad = padded_size(n) - n if n else 0
    params = {
        "obstacle_centres": jnp.asarray(np.concatenate([centres, np.full((pad, world.dimension), far)])),
        "keep_out_radius": jnp.asarray(world.keep_out_radius),
    }
    lower = np.concatenate([np.zeros(n), np.full(pad, -np.inf)])
    return params, lower, np.zeros(n + pad)


def _box_params(obstacles: boxes.Boxes, endpoints, far: float) -> tuple[dict, np.ndarray, np.ndarray]:
    """The parameters of the box rows (:func:`_box_constraints`), and each row's lower bound and
    backoff ``(1 + padded_size(n_own),)`` (m); no rows without boxes.

    The ``n`` boxes are padded to :func:`padded_size` of ``n + 1`` by boxes centred at ``far`` (m)
    on every axis, beyond the world (at least one: the smooth minimum always has a term), which
    join the shared row (their share of it is exactly 0), and the own rows to :func:`padded_size`
    of ``n_own`` by rows of a padding box, with no bounds. Where every box has a row of its own,
    the shared row has no bounds either.

    Each box's row radius is ``R_o = min(required + SMOOTHING_BOUND, D_o(start), D_o(goal))``, so
    the fixed endpoints satisfy its row (a relaxed box: the endpoint's own smooth distance). A box
    gets a row of its own where an endpoint's excess ``D_o - R_o`` over it is below
    ``BOX_BACKOFF + eps log(n)`` (the relaxed boxes, whose excess there is 0, and any box about
    as close); the others share the smooth-minimum row, which at both endpoints is then at least
    ``BOX_BACKOFF``, so that row gets all of the backoff. An own row's backoff is
    :data:`BOX_BACKOFF`, but at most the endpoints' slack ``D_o - R_o``, so they satisfy the
    tightened rows too (a relaxed box: 0)."""
    n = len(obstacles)
    if n == 0:
        return {}, np.zeros(0), np.zeros(0)
    centres, halves = jnp.asarray(obstacles.centres), jnp.asarray(obstacles.halves)
    own = np.minimum(*[np.asarray(smooth_box_distance(jnp.asarray(e), centres, halves)) for e in endpoints])
    radius = np.minimum(obstacles.required + boxes.SMOOTHING_BOUND, own)
    slack = own - radius
    alone = slack < BOX_BACKOFF + boxes.SMOOTHING_M * np.log(n)
    pad = padded_size(n + 1) - n
    own_rows = np.flatnonzero(alone)
    own_pad = padded_size(len(own_rows)) - len(own_rows)
    params = {
        "box_centres": jnp.asarray(np.concatenate([obstacles.centres, np.full((pad, 3), far)])),
        "box_halves": jnp.asarray(np.concatenate([obstacles.halves, np.tile(obstacles.halves.min(axis=0), (pad, 1))])),
        "box_radius": jnp.asarray(np.concatenate([radius, np.zeros(pad)])),
        "box_smoothing": jnp.asarray(boxes.SMOOTHING_M),
        "box_shared": jnp.asarray(np.concatenate([(~alone).astype(float), np.ones(pad)])),
        "box_own": jnp.asarray(np.concatenate([own_rows, np.full(own_pad, n)]), dtype=jnp.int32),
    }
    shared = not alone.all()
    lower = np.concatenate([[0.0 if shared else -np.inf], np.zeros(len(own_rows)), np.full(own_pad, -np.inf)])
    backoff = np.concatenate(
        [[BOX_BACKOFF if shared else 0.0], np.clip(slack[alone], 0.0, BOX_BACKOFF), np.zeros(own_pad)]
    )
    return params, lower, backoff


def clearance(world: World, positions) -> np.ndarray:
    """Signed clearance (m) of positions ``(K, 3)``, negative where the UAV is too close:
    2D, the xy distance to the nearest column centre minus the keep-out radius; 3D, the smallest
    exact distance to an occupied cell box minus the distance required of it (the UAV's radius,
    or an endpoint's own for a relaxed box, :mod:`jaxtraj.worlds.boxes`).
    Returns ``(K,)``; ``+inf`` where the world has no obstacles."""
    if world.boxes is not None:
        return boxes.clearance(world.boxes, positions)[0]
    return world.nearest_obstacle(positions)[0] - world.keep_out_radius


def keep_out_excess(world: World, positions) -> np.ndarray:
    """Summed depth (m) inside keep-out zones of positions ``(K, 3)``:
    ``sum_o max(0, r_o - d_o)``, with ``d_o`` and ``r_o`` as in :func:`clearance` (2D: the
    column centre distance and the keep-out radius; 3D: the box distance and its required
    distance). Returns ``(K,)``. Only the obstacles within reach of each position are visited
    (k-d trees), so it costs no ``K x n`` arrays."""
    p = np.atleast_2d(np.asarray(positions, dtype=float))[:, : world.dimension]
    out = np.zeros(len(p))
    if world.boxes is not None:
        b = world.boxes
        point, box, distance = boxes.box_distances(b, p, b.required.max() if len(b) else 0.0)
        np.add.at(out, point, np.maximum(b.required[box] - distance, 0.0))
        return out
    if len(world.obstacle_centres) == 0:
        return out
    pairs = KDTree(p).sparse_distance_matrix(
        KDTree(world.obstacle_centres), world.keep_out_radius, output_type="ndarray"
    )
    np.add.at(out, pairs["i"], world.keep_out_radius - pairs["v"])
    return out


def quaternion_norm_error(states) -> float:
    """``max ||q| - 1|`` over states ``(K, 13)``."""
    q = np.asarray(states)[:, 6:10]
    return float(np.max(np.abs(np.linalg.norm(q, axis=1) - 1.0)))
