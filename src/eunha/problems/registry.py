"""The registry of test problems: :data:`PROBLEMS`, ``InitialConditions.type`` -> :class:`Problem`.

The built-in problems are listed once, in :data:`BUILTIN` (their order is the order of the ``InitialConditions``
union, hence of ``eunha params --template``).  A new built-in problem is one new module in this package plus
one entry here.  Problems defined elsewhere (a user's script, a test) are added at run time with
:func:`register_problem`, which also rebuilds the parameter schema so that parameter files can name them.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping

from . import (cosmological, disc_galaxy, file, glass, gresho, kelvin_helmholtz, plummer, riemann, sedov,
               single_population, two_body, uniform_box, zeldovich)
from .base import Problem

__all__ = ["BUILTIN", "PROBLEMS", "get_problem", "register_problem", "unregister_problem", "problem_view"]

#: the built-in problems, in the order of the InitialConditions union
BUILTIN: tuple[Problem, ...] = (
    riemann.PROBLEM,
    sedov.PROBLEM,
    plummer.PROBLEM,
    two_body.PROBLEM,
    file.PROBLEM,
    cosmological.PROBLEM,
    zeldovich.PROBLEM,
    glass.PROBLEM,
    uniform_box.PROBLEM,
    single_population.PROBLEM,
    gresho.PROBLEM,
    kelvin_helmholtz.PROBLEM,
    disc_galaxy.PROBLEM,
)

#: every known problem by its InitialConditions.type
PROBLEMS: dict[str, Problem] = {p.name: p for p in BUILTIN}


def get_problem(name: str) -> Problem:
    """The problem registered as ``name`` (KeyError naming the known ones otherwise)."""
    try:
        return PROBLEMS[name]
    except KeyError:
        raise KeyError(f"unknown InitialConditions.type {name!r}; known: {', '.join(PROBLEMS)}") from None


def register_problem(problem: Problem, *, replace: bool = False) -> Problem:
    """Add ``problem`` to :data:`PROBLEMS` and rebuild the parameter schema's ``InitialConditions`` union.

    Parameter files validated afterwards may use ``InitialConditions: {type: <problem.name>, ...}``; objects
    validated before keep their classes.  Not thread-safe (it rebuilds the pydantic model in place): register
    problems at start-up, before parameters are loaded concurrently.  Returns ``problem``.
    """
    if not isinstance(problem, Problem):
        raise TypeError(f"register_problem needs a Problem, got {type(problem).__name__}")
    if problem.name in PROBLEMS and not replace:
        raise ValueError(f"a problem named {problem.name!r} is already registered (use replace=True)")
    PROBLEMS[problem.name] = problem
    _rebuild_schema()
    return problem


def unregister_problem(name: str) -> Problem:
    """Remove a problem added with :func:`register_problem` and rebuild the schema; returns it."""
    if any(p.name == name for p in BUILTIN):
        raise ValueError(f"{name!r} is a built-in problem and cannot be unregistered")
    problem = get_problem(name)
    del PROBLEMS[name]
    _rebuild_schema()
    return problem


def _rebuild_schema() -> None:
    from ..config.schema import rebuild_initial_conditions

    rebuild_initial_conditions()


class _ProblemView(Mapping):
    """A read-only, always current ``{name: pick(problem)}`` over :data:`PROBLEMS` (None values left out)."""

    def __init__(self, pick: Callable[[Problem], object]):
        self._pick = pick

    def _current(self) -> dict:
        out = {}
        for name, problem in PROBLEMS.items():
            value = self._pick(problem)
            if value is not None:
                out[name] = value
        return out

    def __getitem__(self, name: str):
        value = self._pick(PROBLEMS[name])
        if value is None:
            raise KeyError(name)
        return value

    def __iter__(self) -> Iterator[str]:
        return iter(self._current())

    def __len__(self) -> int:
        return len(self._current())

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self._current()!r})"


def problem_view(pick: Callable[[Problem], object]) -> Mapping:
    """A live read-only mapping ``name -> pick(problem)`` (for the old ``GENERATORS`` and ``POST_RUN`` dicts)."""
    return _ProblemView(pick)
