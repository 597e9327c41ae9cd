"""The paper's UAV trajectory-planning OCP for a :class:`~jaxtraj.worlds.World`.

Criterion (paper eqs. 8–9), with fixed targets ``x_f`` (goal hover) and ``u_f = [m g, 0, 0, 0]``::

    L = (x~ - x~_f)^T Q (x~ - x~_f) + Q_q (1 - q_w / |q|) + (u - u_f)^T R (u - u_f)

where ``x~ = [r, v, omega]``. The paper's attitude term is ``|1 - q^T q_f|`` with
``q_f = [1, 0, 0, 0]``; that absolute value is not differentiable where it vanishes (at the
boundary nodes). For a unit ``q`` with ``q_w >= 0`` it equals ``1 - q_w / |q|``, which is
smooth, non-negative and invariant to the scale of ``q`` — so the optimiser cannot lower it
by letting ``|q|`` grow, as it could with the bare ``1 - q_w``.

Where we differ from the paper's literal NLP, and why:

* **No unit-norm equality at every node.** Collocating ``q' = 1/2 Gamma(q)^T omega`` at every
  node already gives ``q_j^T (D q)_j = 0`` (since ``Gamma(q) q = 0``), i.e. ``s = |p|^2 - 1``
  of the interpolating polynomial ``p`` has ``s' = 0`` at all N nodes; adding ``s = 0`` at all
  N nodes gives 2N conditions on a polynomial of degree 2N - 2, so ``s == 0``, which only a
  constant ``p`` satisfies: the literal NLP admits no attitude change and is infeasible for
  a sideways flight. We impose the norm where ``q`` is not otherwise determined — at the
  boundary nodes, whose values are fixed — and use ``q / |q|`` in the rotation and the
  criterion. :func:`quaternion_norm_error` reports the achieved ``max ||q| - 1|``.
  ``literal_quaternion_norm=True`` builds the paper's form (for the test that shows it fails).
* **No ``q_w <= 1``, ``|q_i| <= 1`` bounds.** They only restate a unit norm, and ``q_w <= 1``
  is active at hover (the boundary values), which degenerates IPOPT's barrier. We keep
  ``q_w >= 0`` (the hemisphere of ``q_f``).
* **Obstacles** are the unique obstacle cells of the world (the files of ``orchard`` and
  ``forest`` repeat cells; repeated rows would make the constraint Jacobian rank deficient).
  2D worlds: the paper's columns, ``(x - x_o)^2 + (y - y_o)^2 >= R^2`` with
  ``R = r_obs + r_safe``. 3D worlds: not the paper code's circumscribed spheres, which make the
  shipped worlds' endpoints infeasible, but the occupied cell boxes themselves, merged
  (:mod:`jaxtraj.worlds.boxes`, which says why): ``D_o(r) - R_o >= 0`` (metres), where ``D_o``
  is a smooth distance to box ``o`` (:func:`smooth_box_distance`, at most
  :data:`~jaxtraj.worlds.boxes.SMOOTHING_BOUND` above the exact distance) and
  ``R_o = required_o + SMOOTHING_BOUND``, so a satisfied row keeps the exact distance; a box
  relaxed for an endpoint gets at most that endpoint's own smooth distance. The 2D rows are
  divided by ``2R - c`` (``c`` = :data:`CLEARANCE_TOLERANCE`, 1 mm): the feasible set is
  unchanged, and the row reads in metres near the keep-out boundary — exactly so at the
  tolerance, where ``(d^2 - R^2) / (2R - c) = -c`` is ``d = R - c``. So in 2D and 3D the
  refinement loop's default path tolerance of 1e-3 (constraint units) means "clearance >= -1 mm"
  (:mod:`jaxtraj.ocp._refine`).
* **One row for many boxes (3D).** A row per box at every node and check point makes the
  NLP's inequality count the product of points and boxes (forest's first solve: 57 points x 102
  boxes = 5814 rows), and IPOPT's time per iteration grows with it, about 25 us per row, each
  bringing a slack and a multiplier into the KKT system (that solve: 0.148 s per iteration with
  5814 rows, 0.060 s with 1751). The boxes therefore share one row, the smooth minimum of their
  excesses ``e_o = D_o - R_o``: ``m(e) = -eps log sum_o exp(-e_o / eps)``, ``eps`` =
  :data:`~jaxtraj.worlds.boxes.SMOOTHING_M`. It never exceeds ``min_o e_o`` and is at most
  ``eps log n`` below it (where ``n`` boxes are equally near; ``eps log 2`` = 0.7 mm between
  two trunks), so a satisfied row keeps every box's distance and costs at most that much of a
  gap; away from ties it is the nearest box's row. Like a box row it reads the position alone
  (3 Jacobian entries, a 3 x 3 Hessian block per point). A box that an endpoint is about as near
  to as its row allows (``e_o < BOX_BACKOFF + eps log n`` there: the relaxed boxes, whose excess
  is 0 at their endpoint, and any box about as close) keeps a row of its own, so the shared row
  is at least :data:`BOX_BACKOFF` at both fixed endpoints. Forest's first solve then has 342
  rows and takes 0.026 s per IPOPT iteration. The twelve 3D plans, run side by side with a row
  per box: 0.65x the time in all (median plan 53 s against 98 s), 3985 IPOPT iterations against
  3915, all ok (``bench/results/worlds_3d.md``).
* **Nearest boxes (3D).** Evaluated over every (padded) box, the shared row costs each node and
  check point 128 smooth distances and their derivatives, most of which cannot change it: a box
  more than about ``37 eps`` beyond the nearest adds less than one rounding unit to the smooth
  minimum. So each point's row sums only its :data:`BOX_NEAREST` nearest shared boxes, chosen
  in NumPy before each kernel call by their exact excess ``d_o - R_o``
  (:func:`nearest_boxes`, the problem's :attr:`~jaxtraj.ocp.OCP.path_locals`). The row is the
  same function: the smooth excess lies within :data:`BOX_ORDER_SLACK` of the exact one that
  ranks the boxes, so the boxes left out can lower the smooth minimum by at most
  ``b = eps log(1 + n_left exp(-(g - BOX_ORDER_SLACK) / eps))``, ``g`` the gap between the
  nearest box and the first one left out, and the row subtracts ``b``. It therefore never lies
  above the row of every box (a satisfied row keeps every box's distance) and at most ``b``
  below it. On the shipped worlds ``b`` is below 1e-18 m wherever it was sampled, and the rows
  and their derivatives agree with every box's to rounding (``tests/worlds/test_boxes.py``).
  Only where more than :data:`BOX_NEAREST` boxes are about equally near does ``b`` matter, and
  there it is the small price of a row that stays safe. Per 2000 points near the boxes, the
  path Hessian kernel took 27-30 ms against 83-113 ms with every box. The twelve 3D plans
  (``bench/results/worlds_3d.md``), against the code before run right after on the same hour:
  165 s against 218 s, 3998 IPOPT iterations against 3957 (the rounding moved each plan's
  iteration path), all 12 under 30 s against 10 (2-core AMD EPYC).
* **Backoff (3D).** The optimiser imposes a row at the nodes and check points only, and the
  interpolant bulges between them; the dense check then fails it by a hair (random_spheres:
  the last solves of a plan hovered at 1.1-1.9 mm of excess, each re-solve's new check row moving
  the bulge as ``t_f`` grew, until the time ran out). The 3D problems therefore ask the NLP for
  :data:`BOX_BACKOFF` (3 mm) beyond each box's required distance (``OCP.path_backoff``), capped
  at the endpoints' own slack so the fixed endpoints stay feasible (a relaxed box: none), while
  the stop rule still measures the required distance itself. A bulge of up to 4 mm between the
  constraint points then passes; the required distance is never lowered. 2D problems impose
  the paper's rows exactly (no backoff).
* **Padding (no compilation per world).** The compiled node kernels are specialised to the
  shapes of the problem's parameters, so each new number of obstacles compiled them anew: five
  kernels, 3-5 s, for each of random_columns, columns, walls, simple2, forest and orchard in
  turn (2-core AMD EPYC, compilation cache off). The obstacles are therefore padded to
  :func:`padded_size` (the next power of two, at least :data:`MIN_PADDED`) by obstacles at
  :data:`FAR_M`, 2D columns and 3D boxes alike, and the own box rows too; the padding rows have
  no bounds, so :attr:`~jaxtraj.ocp.OCP.path_imposed` leaves them out of every NLP and check.
  The NLP is the one without them: the same rows, values and first derivatives (2D: bit for
  bit); the Hessian's sum over the rows, and the 3D smooth minimum, add exact zeros, which
  moves only the rounding (``tests/uav/test_padding.py``). A world of the same dimension and
  padded size then compiles nothing.
* **A lower bound on t_f.** The paper bounds ``t_f`` to ``[0, tf_max]``. Every flight needs
  ``t_f >= max_i |goal_i - start_i| / v_max`` (the speed bound holds per axis), so this bound is
  implied and the continuous problem is unchanged. We impose it because at ``t_f = 0`` the
  criterion vanishes: from a poor guess IPOPT was measured to drive ``t_f`` to zero and stop
  there, infeasible, at the 1000-iteration limit (simple3, PSEM, multi-segment position guess).
  ``tf_guess``, the simple guess's final time, is twice that bound (half the speed limit).
* **Time weight.** The criterion vanishes while the vehicle hovers at the goal, so ``t_f``
  is a flat direction of the paper's NLP: any hover appended to the manoeuvre is optimal, and
  PSEM stretches its last segment into one, leaving few nodes on the flight itself. The
  objective is ``J + rho t_f`` with ``rho`` = :data:`DEFAULT_TIME_WEIGHT`; the reported
  ``criterion`` is ``J`` alone. ``time_weight=0`` is the paper's problem exactly.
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
#: shared boxes whose smooth excess each point's shared row sums (module docstring, "Nearest boxes")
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
    (module docstring, "Nearest boxes")."""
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
    where :func:`nearest_boxes` has chosen them (``p["box_near"]``; "Nearest boxes"), then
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
