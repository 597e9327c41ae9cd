"""The generic optimal-control core: Chebyshev pseudospectral (CGL) transcription, IPOPT, refinement.

It knows nothing about quadrotors, grid maps or worlds (``tests/test_layout.py`` checks the
import boundary). The layers, each a private module:

- ``_problem``: :class:`OCP`, the problem description (dynamics, cost, bounds, path
  constraints, boundary states, free final time);
- ``chebyshev``: CGL nodes, differentiation and quadrature (a public namespace of formulas);
- ``_mesh``: :class:`Mesh`, the segments' break fractions and points, which owns the segment
  indexing;
- ``_kernels``: the per-node JAX kernels and their sparse block patterns;
- ``_transcription``: the NLP (:class:`NLP`, :class:`NLPArrays`) and its exact sparse
  derivatives;
- ``_ipopt``: the cyipopt run, options and the iterate record;
- ``_guess``, ``_solve``, ``_warmstart``, ``_solution``: initial guesses, :func:`solve`,
  the warm start of a refined mesh and the :class:`Solution`;
- ``_checks``, ``_error``: the dense check of path rows and bounds between the nodes, and the
  discretisation-error evaluator and bound junctions;
- ``_rules``, ``_refine``: the refinement rules as objects (:class:`PSM`, :class:`PSEM`,
  :class:`AlgebraicPoints`, :class:`PaperPoints`), :func:`refine`, its :func:`stop_rule` and
  :func:`next_mesh`;
- ``_textbook``: the classic problems with published optima (:data:`TEXTBOOK`);
- ``_results``: :class:`StopReason`, the one vocabulary of outcomes;
- ``_cache``: the persistent XLA compilation cache switch.
"""

from typing import TYPE_CHECKING

from .._lazy import lazy_exports

#: public name -> the private module that defines it
_EXPORTS = {
    "default_cache_dir": "_cache",
    "enable_compilation_cache": "_cache",
    "BoundExcess": "_checks",
    "bound_interval_checks": "_checks",
    "CheckPoints": "_checks",
    "DenseCheck": "_checks",
    "describe_bound": "_checks",
    "relative_bound_excess": "_checks",
    "dense_check": "_checks",
    "interval_checks": "_checks",
    "path_excess": "_checks",
    "RequiredRows": "_checks",
    "bound_junctions": "_error",
    "discretisation_error": "_error",
    "ErrorReport": "_error",
    "simpson_weights": "_error",
    "constrain": "_guess",
    "Guess": "_guess",
    "simple_guess": "_guess",
    "check_options": "_ipopt",
    "DEFAULT_OPTIONS": "_ipopt",
    "default_options": "_ipopt",
    "ipopt_backend": "_ipopt",
    "MULTI_SEGMENT_OPTIONS": "_ipopt",
    "IpoptIterate": "_ipopt",
    "OptionError": "_ipopt",
    "run_ipopt": "_ipopt",
    "compilation_count": "_kernels",
    "compile_kernels": "_kernels",
    "Mesh": "_mesh",
    "MIN_POINTS": "_mesh",
    "OCP": "_problem",
    "IterationRecord": "_refine",
    "next_mesh": "_refine",
    "objective_settled": "_refine",
    "divergence": "_refine",
    "refine": "_refine",
    "stop_rule": "_refine",
    "Refinement": "_refine",
    "RefinementSettings": "_refine",
    "StopReason": "_results",
    "TEXTBOOK": "_textbook",
    "TextbookProblem": "_textbook",
    "textbook_problem": "_textbook",
    "AlgebraicPoints": "_rules",
    "check_method": "_rules",
    "MeshRule": "_rules",
    "method_named": "_rules",
    "PaperPoints": "_rules",
    "points_rule_named": "_rules",
    "points_to_add": "_rules",
    "PointsRule": "_rules",
    "PSEM": "_rules",
    "PSM": "_rules",
    "bound_excess": "_solution",
    "piecewise": "_solution",
    "dense_times": "_solution",
    "Solution": "_solution",
    "build_nlp": "_solve",
    "initial_point": "_solve",
    "solve": "_solve",
    "check_size": "_transcription",
    "MAX_NLP_BYTES": "_transcription",
    "NLP": "_transcription",
    "nlp_bytes": "_transcription",
    "NLPArrays": "_transcription",
    "transcribe": "_transcription",
    "carry_multipliers": "_warmstart",
}

__all__ = [
    "AlgebraicPoints",
    "BoundExcess",
    "CheckPoints",
    "DEFAULT_OPTIONS",
    "DenseCheck",
    "ErrorReport",
    "Guess",
    "IpoptIterate",
    "IterationRecord",
    "MAX_NLP_BYTES",
    "MIN_POINTS",
    "MULTI_SEGMENT_OPTIONS",
    "Mesh",
    "MeshRule",
    "NLP",
    "NLPArrays",
    "OCP",
    "OptionError",
    "PSEM",
    "PSM",
    "PaperPoints",
    "PointsRule",
    "Refinement",
    "RefinementSettings",
    "RequiredRows",
    "Solution",
    "StopReason",
    "TEXTBOOK",
    "TextbookProblem",
    "bound_excess",
    "bound_interval_checks",
    "bound_junctions",
    "build_nlp",
    "carry_multipliers",
    "check_method",
    "check_options",
    "check_size",
    "compilation_count",
    "compile_kernels",
    "constrain",
    "default_cache_dir",
    "default_options",
    "dense_check",
    "dense_times",
    "describe_bound",
    "discretisation_error",
    "divergence",
    "enable_compilation_cache",
    "initial_point",
    "interval_checks",
    "ipopt_backend",
    "method_named",
    "next_mesh",
    "nlp_bytes",
    "objective_settled",
    "path_excess",
    "piecewise",
    "points_rule_named",
    "points_to_add",
    "refine",
    "relative_bound_excess",
    "run_ipopt",
    "simple_guess",
    "simpson_weights",
    "solve",
    "stop_rule",
    "textbook_problem",
    "transcribe",
]  # == sorted(_EXPORTS); tests/test_api.py checks it
if TYPE_CHECKING:  # the names for static analysis; at run time they load on first use
    from ._cache import default_cache_dir, enable_compilation_cache
    from ._checks import (
        BoundExcess,
        CheckPoints,
        DenseCheck,
        RequiredRows,
        bound_interval_checks,
        dense_check,
        describe_bound,
        interval_checks,
        path_excess,
        relative_bound_excess,
    )
    from ._error import ErrorReport, bound_junctions, discretisation_error, simpson_weights
    from ._guess import Guess, constrain, simple_guess
    from ._ipopt import (
        DEFAULT_OPTIONS,
        MULTI_SEGMENT_OPTIONS,
        IpoptIterate,
        OptionError,
        check_options,
        default_options,
        ipopt_backend,
        run_ipopt,
    )
    from ._kernels import compilation_count, compile_kernels
    from ._mesh import MIN_POINTS, Mesh
    from ._problem import OCP
    from ._refine import (
        IterationRecord,
        Refinement,
        RefinementSettings,
        divergence,
        next_mesh,
        objective_settled,
        refine,
        stop_rule,
    )
    from ._results import StopReason
    from ._rules import (
        PSEM,
        PSM,
        AlgebraicPoints,
        MeshRule,
        PaperPoints,
        PointsRule,
        check_method,
        method_named,
        points_rule_named,
        points_to_add,
    )
    from ._solution import Solution, bound_excess, dense_times, piecewise
    from ._solve import build_nlp, initial_point, solve
    from ._textbook import TEXTBOOK, TextbookProblem, textbook_problem
    from ._transcription import MAX_NLP_BYTES, NLP, NLPArrays, check_size, nlp_bytes, transcribe
    from ._warmstart import carry_multipliers

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
