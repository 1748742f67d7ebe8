"""The pool tasks of a contingency set for the gain studies (``optimize``, ``sweep-load``).

One place turns a contingency, gains λ and the case's load scale into a task: a bus
fault becomes a ``sim_task`` (``grad_task``, ``cct``) of its bus, duration and fault
reactance; an event list (an N-1 list: ``pfscreen contingencies``) an ``event_task``
(``grad_event_task``, ``cct_event_task``) of its own events. The optimizer's
continuation clears a contingency after a working duration: for an event list its
clearing events and every later one move (``sequence.shift_clearing``); at the
contingency's own duration (the sweep's screening, the optimizer's targets) the events
run as the file gives them. The runs use the spread stability rule and no security
criteria (the paper's penalty decides), so a contingency's penalty and status are the
same whichever study asks.
"""

from __future__ import annotations

from pfscreen.case import Case
from pfscreen.io.contingencies import ContingencySet
from pfscreen.run.pool import cct_event_task, event_task, grad_event_task, grad_task, sim_task
from pfscreen.studies.sequence import shift_clearing


class ContingencyTasks:
    """The tasks of ``cset`` on ``case`` (at ``case.scale``); contingency ``i`` as in the set."""

    def __init__(self, case: Case, cset: ContingencySet):
        self.scale = case.scale
        self.items = cset.items
        self.seqs = [c.sequence(case) if c.events is not None else None for c in cset]
        self.clear = [c.clearing_events(case) if c.events is not None else None for c in cset]

    def events(self, i: int, duration: float | None = None) -> list:
        """The engine events of event list ``i`` cleared ``duration`` s after its first fault
        (None or its own duration: as given)."""
        if duration is None or duration == self.items[i].duration or not self.clear[i]:
            return self.seqs[i]
        return shift_clearing(self.seqs[i], self.clear[i], duration)

    def sim(self, i: int, gains, duration: float | None = None) -> tuple:
        """One run of contingency ``i`` under ``gains``, cleared after ``duration`` (None: its own)."""
        c = self.items[i]
        if self.seqs[i] is None:
            return sim_task(self.scale, c.bus, c.duration if duration is None else duration, c.x, gains)
        return event_task(self.scale, self.events(i, duration), gains)

    def grad(self, i: int, gains, duration: float | None = None) -> tuple:
        """As :meth:`sim`, with the exact gradient of the penalty (adjoint)."""
        c = self.items[i]
        if self.seqs[i] is None:
            return grad_task(self.scale, c.bus, c.duration if duration is None else duration, c.x, gains)
        return grad_event_task(self.scale, self.events(i, duration), gains)

    def cct(self, i: int, gains, tol: float, max_duration: float) -> tuple:
        """The critical clearing time search of contingency ``i`` under ``gains``, from its
        own duration (an event list without one: from 0.1 s)."""
        c = self.items[i]
        if self.seqs[i] is None:
            return ("cct", self.scale, c.bus, c.x, tuple(map(float, gains)), c.duration, tol, max_duration)
        return cct_event_task(self.scale, self.seqs[i], self.clear[i], gains, None,
                              c.duration if c.duration > 0 else 0.1, tol, max_duration)

