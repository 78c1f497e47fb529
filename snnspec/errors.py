"""Located diagnostics: every problem with a spec names file, line, column, field path and cause.

A :class:`SpecError` carries one or more :class:`Diagnostic`; the CLI prints each (up to ``MAX_REPORTED``,
in file order, then a count of the rest) as ``file:line:col: path: message`` and exits with status 2.
"""

from __future__ import annotations

import difflib
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Iterable, Iterator, Sequence

PathPart = str | int
Path = tuple[PathPart, ...]


def format_path(path: Sequence[PathPart]) -> str:
    """``("network", "projections", 2, "rule")`` -> ``network.projections[2].rule``."""
    out = ""
    for part in path:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out


def did_you_mean(word: str, candidates: Iterable[str]) -> str:
    """A ``" (did you mean 'x'?)"`` suffix for the closest candidate, or ``""``."""
    best = difflib.get_close_matches(str(word), [str(c) for c in candidates], n=1, cutoff=0.6)
    return f" (did you mean '{best[0]}'?)" if best else ""


def suggest(word: str, candidates: Iterable[str], limit: int = 10) -> str:
    """``did_you_mean``, or else a short list of what is known (``"; known: a, b"``)."""
    cands = [str(c) for c in candidates]
    hint = did_you_mean(word, cands)
    if hint or not cands:
        return hint
    shown = ", ".join(cands[:limit]) + (", ..." if len(cands) > limit else "")
    return f"; known: {shown}"


@dataclass(frozen=True)
class Diagnostic:
    """One located problem. ``line`` and ``col`` are 1-based; 0 means 'not known'."""

    file: str
    line: int
    col: int
    path: str
    message: str

    def __str__(self) -> str:
        where = self.file
        if self.line:
            where += f":{self.line}:{self.col}"
        return f"{where}: {self.path}: {self.message}" if self.path else f"{where}: {self.message}"


@dataclass
class SpecError(Exception):
    """A spec could not be loaded, validated or compiled; ``diagnostics`` says where and why."""

    diagnostics: list[Diagnostic] = field(default_factory=list)

    def __post_init__(self) -> None:
        super().__init__(str(self))

    def __str__(self) -> str:
        if not self.diagnostics:
            return "invalid spec"
        shown = [str(d) for d in self.diagnostics[:MAX_REPORTED]]
        more = len(self.diagnostics) - len(shown)
        return "\n".join(shown) + (f"\n  (and {more} more error{'s' if more > 1 else ''})" if more else "")


#: how many errors one run reports (in file order); the rest are counted
MAX_REPORTED = 20


class Collector:
    """Gathers the errors of independent items (each item's first) so that one run reports them all::

        errors = Collector()
        for item in items:
            with errors.item():
                check(item)
        errors.raise_if_any()          # one SpecError, diagnostics ordered by file and position
    """

    def __init__(self) -> None:
        self.diagnostics: list[Diagnostic] = []

    @contextmanager
    def item(self) -> Iterator[None]:
        try:
            yield
        except SpecError as exc:
            self.diagnostics.extend(exc.diagnostics)

    def raise_if_any(self) -> None:
        if self.diagnostics:
            unique = list(dict.fromkeys(self.diagnostics))
            raise SpecError(sorted(unique, key=lambda d: (d.file, d.line, d.col)))
