"""The two kinds of failure femgran reports (DESIGN §9).

* Bad input is a :class:`ValueError` (raised while inputs are validated, before
  any work starts): the command line exits with code 2.
* A computation that failed on valid input — an unstable cell, a solver that did
  not converge, a magnet with no flexural mode in range — is a
  :class:`ComputationError`: exit code 1, with a message naming what failed.
"""

from __future__ import annotations

__all__ = ["ComputationError", "UnstableCellError"]


class ComputationError(RuntimeError):
    """A computation on valid input failed (not the user's input: exit code 1)."""


class UnstableCellError(ComputationError):
    """The Bloch cell has omega^2 < 0 (a negative effective stiffness)."""
