"""MUMPS's own statistics on the UAV NLP's KKT systems, late in a large PSEM solve.

IPOPT's default MUMPS scaling (``mumps_scaling = 77``) is computed once, in the analysis of the
solve's first KKT matrix, and kept; as the barrier terms move, the late matrices' pivots fail
MUMPS's threshold test and are delayed by the thousand, which is what made large PSEM meshes slow
down in their late iterations. For meshes of more than one segment
:data:`jaxtraj.ocp.MULTI_SEGMENT_OPTIONS` has MUMPS scale every matrix afresh
(``mumps_scaling = 7``). The solve runs in a subprocess: MUMPS prints its statistics from
Fortran, whose buffered output only the process's exit flushes.
"""

import re
import subprocess
import sys

import pytest

SOLVE = """
import sys, json
import jaxtraj as jt
from jaxtraj.ocp import constrain
world = jt.load_world("random_columns")
problem = jt.uav_problem(world)
guess = constrain(jt.path_guess(world.cells_to_metres(world.lazy_theta_path_cells), world.start, world.goal), problem)
options = {"max_iter": int(sys.argv[2]), "mumps_print_level": 2, **json.loads(sys.argv[3])}
jt.solve(problem, jt.Mesh.uniform(int(sys.argv[1]), 15), guess, options=options)
"""


def delayed_pivots(segments: int, iterations: int, options: str) -> tuple[int, list[int]]:
    """The KKT matrix's order and the delayed pivots of each factorisation of one solve."""
    out = subprocess.run(
        [sys.executable, "-c", SOLVE, str(segments), str(iterations), options],
        capture_output=True, text=True, check=True, timeout=600,
    ).stdout  # fmt: skip
    order = int(re.search(r"JOB, N, NNZ =\s+1\s+(\d+)", out).group(1))
    delayed = [int(d) for d in re.findall(r"INFOG\(13\)\s+Number of delayed pivots\s+=\s+(\d+)", out)]
    assert len(delayed) >= iterations  # one factorisation per iteration at least
    return order, delayed


@pytest.mark.slow
def test_late_kkt_factorisations_delay_few_pivots_at_24_segments():
    # measured on random_columns 24 x 15 (a KKT matrix of order 30644): the second half of the
    # factorisations delayed at most 507 pivots each with the defaults, 11792 with IPOPT's scaling
    order, delayed = delayed_pivots(24, 30, "{}")
    late = delayed[len(delayed) // 2 :]
    assert max(late) <= 0.03 * order, (order, max(late))
    # IPOPT's own default, the analysis's scaling kept for the whole solve: the storm this avoids
    order_77, delayed_77 = delayed_pivots(24, 30, '{"mumps_scaling": 77}')
    assert order_77 == order
    assert max(delayed_77[len(delayed_77) // 2 :]) > 0.2 * order
