"""The torsional chain as a :class:`~drillstring_analysis.chaos.lyapunov.TangentFlow`.

The adapter of :mod:`drillstring_sim.torsion.hybrid` (state and tangent vectors through every
stick/slip switch with its saltation matrix) to the generic Lyapunov estimator; it lives on the
analysis side so that ``drillstring_sim`` does not import ``drillstring_analysis``.
"""
from __future__ import annotations

from drillstring_sim.integration.torsional_kernel import TorsionalKernel
from drillstring_sim.torsion.chain import TorsionalChain
from drillstring_sim.torsion.hybrid import DEFAULT_ATOL, DEFAULT_RTOL, integrate

from drillstring_analysis.chaos.lyapunov import TangentFlow


class ChainTangentFlow(TangentFlow):
    """The chain as a :class:`~drillstring_analysis.chaos.lyapunov.TangentFlow`: state
    and tangent vectors through every switch with its saltation matrix (or the smooth
    regularised law if ``smooth``).  The mode is recovered from the state at each call
    (:meth:`TorsionalChain.mode_of`), so the flow holds no hidden state."""

    def __init__(self, chain: TorsionalChain, smooth: bool = False, rtol: float = DEFAULT_RTOL,
                 atol: float = DEFAULT_ATOL):
        self.chain, self.smooth, self.rtol, self.atol = chain, smooth, rtol, atol
        self.dim = chain.dim
        self.switch_count = 0

    def advance(self, t, x, Q, dt):
        _, x_new, Q_new, switches = integrate(self.chain, t, x, t + dt, Q, smooth=self.smooth,
                                           rtol=self.rtol, atol=self.atol)
        self.switch_count += len(switches)
        return x_new, Q_new


class KernelTangentFlow(TangentFlow):
    """A :class:`~drillstring_sim.integration.torsional_kernel.TorsionalKernel` (the compiled
    event-driven integrator with saltation matrices) as a TangentFlow.  The mode is recovered
    from the state at each call (the kernel projects a stuck bit onto zero speed), so the flow
    holds no hidden state."""

    def __init__(self, kernel: TorsionalKernel):
        self.kernel, self.dim = kernel, kernel.system.dim
        self._work = {}

    def advance(self, t, x, Q, dt):
        k = Q.shape[1]
        work = self._work.setdefault(k, self.kernel.workspace(k))
        run = self.kernel.run(x, dt, Q, t0=t, sample_every=1 << 62, work=work)
        return run.x_end, run.Q_end
