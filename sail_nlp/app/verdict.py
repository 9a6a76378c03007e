"""Two words for every result a person or a program reads, and one exit-code rule.

A result has two separate verdicts, never merged into one "ok":

- the **solver outcome**: did the numerics produce an answer? ``converged`` (IPOPT met its
  tolerance at a trajectory that exists), ``evaluated`` (``run`` in evaluate mode: Eq 12 at the
  file's controls, nothing optimized) or ``failed`` (no start converged, infeasible, or the
  trajectory does not exist: theta_dot^2 <= 0, Eq 9);
- the **physical verdict**: does the trajectory satisfy the equation of motion, Eq 1, in the
  independent re-integration of :mod:`sail_nlp.verify`? ``flies`` (verified), ``does not fly``
  (Eq 1 not satisfied) or ``not checked`` (``--no-verify``, ``[run] verify = false``, or no
  trajectory to check).

The paper's semi-analytic trajectories (Eqs 9-12) converge but do not fly (docs/verification.md):
that is a finding about the model, not a failure of the tool, so it has its own exit code.

Exit codes of ``solve``, ``run``, ``ocp`` and ``verify`` (:func:`exit_code`):

- 0: converged (or evaluated) and flies, or converged and not checked;
- 1: the solver failed: no answer (the result files still say why);
- 2: bad input (one line naming the file and the key; nothing written);
- 3: converged, but does not fly (Eq 1 not satisfied);
- 130: interrupted (Ctrl-C).

Several results (a family) exit with the worst: 1 before 3 before 0 (:func:`worst_exit_code`).
"""

from __future__ import annotations

from collections.abc import Iterable

EXIT_OK = 0
EXIT_SOLVER_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_DOES_NOT_FLY = 3
EXIT_INTERRUPTED = 130

CONVERGED, EVALUATED, FAILED = "converged", "evaluated", "failed"
FLIES, DOES_NOT_FLY, NOT_CHECKED = "flies", "does not fly", "not checked"

#: The exit codes as the ``--help`` epilog of ``solve``, ``run``, ``ocp`` and ``verify`` prints
#: them (README "Command line" says the same).
EXIT_CODES_HELP = (
    "exit codes: 0 converged and flies (verified against Eq 1), or converged and not checked; "
    "1 the solver failed (no answer; the files say why); 2 bad input (nothing written); "
    "3 converged but does not fly (Eq 1 not satisfied: the paper's semi-analytic trajectories "
    "do); 130 interrupted. A family exits with its worst member: 1, then 3, then 0."
)

#: Worst first: a failed solve hides nothing behind a physical verdict.
_SEVERITY = (EXIT_INTERRUPTED, EXIT_BAD_INPUT, EXIT_SOLVER_FAILED, EXIT_DOES_NOT_FLY, EXIT_OK)


def solver_outcome(success: bool, evaluated: bool = False) -> str:
    """``converged`` / ``evaluated`` (no optimization: ``run`` evaluate mode) / ``failed``."""
    if not success:
        return FAILED
    return EVALUATED if evaluated else CONVERGED


def flies_word(passed: bool | None) -> str:
    """``flies`` (verified), ``does not fly`` or ``not checked`` (``passed`` None)."""
    if passed is None:
        return NOT_CHECKED
    return FLIES if passed else DOES_NOT_FLY


def physical_verdict(passed: bool | None) -> str:
    """The physical verdict as one phrase: ``does not fly (Eq 1 not satisfied)``, ..."""
    if passed is None:
        return f"{NOT_CHECKED} (no verification against Eq 1)"
    if passed:
        return f"{FLIES} (verified against Eq 1)"
    return f"{DOES_NOT_FLY} (Eq 1 not satisfied)"


def both_words(success: bool, passed: bool | None, evaluated: bool = False) -> str:
    """The solver outcome and the physical verdict together: ``converged, does not fly``."""
    return f"{solver_outcome(success, evaluated)}, {flies_word(passed if success else None)}"


def exit_code(converged: bool, flies: bool | None) -> int:
    """The exit code of one result (module docstring): 0, 1 (solver failed) or 3 (does not fly).

    ``converged`` is the solver outcome (``evaluated`` counts as converged); ``flies`` the
    verification's verdict, None when it did not run.
    """
    if not converged:
        return EXIT_SOLVER_FAILED
    return EXIT_DOES_NOT_FLY if flies is False else EXIT_OK


def worst_exit_code(codes: Iterable[int]) -> int:
    """The exit code of several results: the worst of theirs (1, then 3, then 0)."""
    found = set(codes)
    return next((c for c in _SEVERITY if c in found), EXIT_OK)


__all__ = [
    "CONVERGED",
    "DOES_NOT_FLY",
    "EVALUATED",
    "EXIT_BAD_INPUT",
    "EXIT_CODES_HELP",
    "EXIT_DOES_NOT_FLY",
    "EXIT_INTERRUPTED",
    "EXIT_OK",
    "EXIT_SOLVER_FAILED",
    "FAILED",
    "FLIES",
    "NOT_CHECKED",
    "both_words",
    "exit_code",
    "flies_word",
    "physical_verdict",
    "solver_outcome",
    "worst_exit_code",
]
