"""How a compiled run ended: one code per outcome, each carrying its message."""

from __future__ import annotations

from enum import IntEnum


class Status(IntEnum):
    """The status a kernel returns, with the index of the state or signal it is about.

    The kernel module gets these codes as constants of the same names, so the
    generated code and its readers agree by construction.
    """

    OK = 0
    STATE_BOUND = 1  # a state left |y_i| <= bound, or became NaN/inf
    SIGNAL_NONFINITE = 2  # a recorded signal became NaN or infinite
    INITIAL_NONFINITE = 3  # the initial state y(0) is not finite

    @property
    def is_state(self) -> bool:
        """Whether the index that comes with this status is a state's (else a recorded signal's)."""
        return self in (Status.STATE_BOUND, Status.INITIAL_NONFINITE)

    def describe(self, signal: str, *, bound: float | None = None) -> str:
        """What happened, in words, for the state or signal named ``signal``."""
        if self is Status.OK:
            return "finished"
        if self is Status.STATE_BOUND:
            limit = f" |{signal}| <= {bound:g}" if bound is not None else ""
            return f"the state {signal} left the bound{limit} (or became NaN/inf)"
        if self is Status.SIGNAL_NONFINITE:
            return f"the signal {signal} became NaN or infinite"
        return f"the initial state {signal} is not finite"
