"""The time line of the modal stream: duplicates, out-of-order samples, jumps and lost samples.

:class:`SampleTimeline` judges each sample's time against the last accepted one and learns the
stream's spacing, so that a missing sample is seen (rules in the ``live`` package docstring,
"Samples missing from the stream").  May import: nothing of the package.
"""
from __future__ import annotations

from dataclasses import dataclass

#: A step in simulated time longer than this many times the previous step means samples were
#: lost (the simulator samples on a uniform grid; 1.5 leaves room for rounding of the stamps
#: and is exceeded by a single missing sample).
GAP_SPACING_RATIO = 1.5
#: Two steps in time this close (relative) are one uniform spacing (stamps are rounded to 1 ns).
UNIFORM_REL_TOL = 1e-6
#: Consecutive equal steps that make a stream uniform (an adaptive integrator's steps repeat
#: at most twice or three times, when it splits one).
UNIFORM_STEPS = 5


@dataclass(frozen=True)
class TimeCheck:
    """What a sample's time means: ``kind`` is ok, duplicate, out_of_order (dropped), jump_back
    (a step back the next sample confirmed), jump_forward (a gap beyond ``time_jump_s``) or lost
    (``missing`` samples between the last one and this)."""

    kind: str
    detail: str = ""
    missing: int = 0


IN_TIME = TimeCheck("ok")


class SampleTimeline:
    """The last accepted time ``last_t`` [s] and the stream's uniform spacing, once seen."""

    def __init__(self):
        self.last_t: float | None = None
        self._step: float | None = None            # s, step between the last two samples
        self._uniform_steps = 0                    # consecutive steps equal to the one before
        self._spacing: float | None = None         # s, the stream's uniform spacing, once seen
        self._jump_candidate: float | None = None  # s, a step back far enough to be a new time line

    def check(self, t: float, time_jump_s: float, in_segment: bool) -> TimeCheck:
        """Judge ``t`` [s]; ``in_segment``: the estimator runs (only its steps teach the spacing)."""
        last = self.last_t
        candidate, self._jump_candidate = self._jump_candidate, None
        if last is None:
            return IN_TIME
        if t == last:
            return TimeCheck("duplicate", f"t = {t!r} s again")
        if t < last:
            return self._step_back(t, last, candidate, time_jump_s)
        if t - last > time_jump_s:
            return TimeCheck("jump_forward")
        if self._spacing is not None and t - last > GAP_SPACING_RATIO * self._spacing:
            missing = max(1, round((t - last) / self._spacing) - 1)
            return TimeCheck("lost", f"{missing} sample(s) missing between t = {last!r} s and {t!r} s", missing)
        self._learn_step(t - last if in_segment else None)
        return IN_TIME

    def _step_back(self, t: float, last: float, candidate: float | None, time_jump_s: float) -> TimeCheck:
        """A step back is out of order, unless it is far and the sample after it continues it."""
        if last - t > time_jump_s and candidate is not None and candidate < t <= candidate + time_jump_s:
            return TimeCheck("jump_back")
        if last - t > time_jump_s:
            self._jump_candidate = t      # a new time line if the next sample continues it
        return TimeCheck("out_of_order", f"t = {t!r} s after {last!r} s")

    def _learn_step(self, step: float | None) -> None:
        """A spacing is known once UNIFORM_STEPS steps of one segment agree: a stream on a uniform
        grid (the simulator's); an irregular one (integrator steps) is never checked for losses."""
        same = step is not None and self._step is not None and abs(step - self._step) <= UNIFORM_REL_TOL * step
        self._uniform_steps = self._uniform_steps + 1 if same else 0
        self._step = step
        self._spacing = step if self._uniform_steps >= UNIFORM_STEPS - 1 else None

    def forget_spacing(self) -> None:
        """A sample was there, or the stream was interrupted: the next step teaches anew."""
        self._step = self._spacing = None

    def restart(self) -> None:
        """Time jumped: the next sample starts a new time line."""
        self.last_t = None
        self.forget_spacing()
