"""The live chaos flag with hysteresis and the confidence interval: :class:`ChaosFlag`.

Rules in the ``live`` package docstring ("Chaos flag").  May import: nothing of the package.
"""
from __future__ import annotations

from typing import Callable


class ChaosFlag:
    """Live chaos flag with hysteresis and the confidence interval (see the module docstring)."""

    def __init__(self, threshold: float, hold: int, judge_after: int):
        self.threshold, self.hold, self.judge_after = float(threshold), int(hold), int(judge_after)
        self.value: bool | None = None
        self.restart()

    def restart(self) -> None:
        """A new segment: forget the run, keep the value until the segment decides."""
        self.decided = False
        self.blocked = False        # the hold is complete but the interval contains zero
        self._run_sign = 0
        self._run = 0

    @property
    def run(self) -> int:
        """Consecutive intervals lambda has stayed beyond the threshold on one side."""
        return self._run

    def update(self, max_lyapunov: float, intervals: int,
               interval: Callable[[], tuple[float, float]]) -> bool:
        """Account one interval's estimate; ``True`` when the flag changed.

        ``interval()`` gives lambda's confidence interval ``(low, high)`` [1/s] (NaN while
        undefined); it is called only when the hold is complete and the flag would change
        or decide, so an expensive interval is evaluated only when it matters."""
        if intervals < self.judge_after:
            return False
        sign = 1 if max_lyapunov > self.threshold else (-1 if max_lyapunov < -self.threshold else 0)
        self._run = self._run + 1 if (sign != 0 and sign == self._run_sign) else (1 if sign else 0)
        self._run_sign = sign
        self.blocked = False
        if sign == 0 or self._run < self.hold:
            return False
        chaotic = sign > 0
        if self.decided and self.value is chaotic:
            return False
        low, high = interval()
        if not (low > 0.0 if chaotic else high < 0.0):       # NaN: not yet defined
            self.blocked = True
            return False
        self.decided = True
        if self.value is chaotic:
            return False
        self.value = chaotic
        return True

