"""The logs' input-to-output delay estimated from the FRF (``apt-identify fsm --delay auto``).

A free-form fit cannot see a delay: the vector fit and the modal output-error fit take it up in their zeros
(docs/identify.md). The factor form (docs/physics.md) cannot: its zeros are pairs in the left half-plane
beside the modes, so the phase of e^{−jωτ} is only explained by τ. Every factor-form start of
:func:`~apt_design.identify.factor_fit.candidate_starts` is fitted to the FRF twice, with no delay and with the
delay as one more parameter; the delay is kept when the best fit with it beats the best without it by BIC.

What the logs cannot tell apart stays so: a lag far above the band and a delay have the same phase there, so
the estimate can trade one for the other. The product the loop sees, K·d·GL·e^{−sτ}, is what the FRF fixes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .factor_fit import bic, candidate_starts, n_params
from .frf import FRF
from .structured import FactorFit, Factors, fit_factors_delay

__all__ = ["DelayEstimate", "estimate_delay"]


@dataclass(frozen=True)
class DelayEstimate:
    """The delay chosen (``delay``, s; 0 when no delay fits better) with what decided it: the best fit with a free
    delay (``fitted``: its delay, s; ``bic_delay``), the best without one (``bic_none``) and the chosen fit's
    ``factors``; ``fs`` the logs' rate (Hz)."""

    delay: float
    fitted: float
    bic_delay: float
    bic_none: float
    factors: Factors
    fs: float

    @property
    def samples(self) -> float:
        """The chosen delay in log samples."""
        return self.delay * self.fs

    def summary(self) -> str:
        """One line for the progress report."""
        fa = self.factors
        return (f"input delay {self.samples:.3f} samples ({1e6 * self.delay:.4g} µs): factor form with "
                f"{len(fa.taus)} lag(s), {len(fa.pairs)} pole pair(s), {fa.n_zeros} zeros and a delay of "
                f"{self.fitted * self.fs:.3f} samples, BIC {self.bic_delay:.1f} (without a delay {self.bic_none:.1f})")


def estimate_delay(frf: FRF, n: int, vf_sys, max_samples: float) -> DelayEstimate:
    """Estimate a SISO FRF's input delay (at most ``max_samples`` log samples) from its factor-form fits.

    Parameters
    ----------
    frf : FRF
        The measured response, delay not taken out.
    n : int
        The vector fit's order; ``vf_sys`` its continuous model (the starts' poles and zeros).
    max_samples : float
        Largest delay considered (log samples).

    Returns
    -------
    DelayEstimate

    Examples
    --------
    >>> import control
    >>> from apt_design.identify.frf import FRF
    >>> from apt_design.identify.order import continuous_from_vf
    >>> from apt_design.identify.structured import factor_frf
    >>> f = np.linspace(5.0, 2000.0, 200)
    >>> truth = Factors(10.0, (1 / (2 * np.pi * 900),), ((2 * np.pi * 600, 0.05, None, None),))
    >>> G = factor_frf(truth, f, 1e4, "zoh", delay=1.5e-4)[:, None, None]
    >>> frf = FRF(f, G, np.ones(G.shape), 1e4, intersample="zoh")
    >>> est = estimate_delay(frf, 3, continuous_from_vf(frf, 3)[0], max_samples=8)
    >>> round(est.samples, 2)
    1.5
    """
    G, W = frf.G[:, 0, 0], frf.weight[:, 0, 0]
    scale2 = float(np.sum(np.abs(G * W) ** 2))
    best: dict = {}
    for init in candidate_starts(frf, n, vf_sys):
        for free in (False, True):
            try:
                with np.errstate(over="ignore", invalid="ignore"):
                    fit = fit_factors_delay(frf.f, G, W, frf.fs, init, free_delay=free,
                                            max_delay=max_samples / frf.fs, intersample=frf.intersample)
            except (np.linalg.LinAlgError, ValueError):
                continue
            if not np.isfinite(fit.rel_error):
                continue
            b = bic(fit.rel_error ** 2 * scale2, frf.f.size, n_params(fit.factors) + int(free))
            if free not in best or b < best[free][0]:
                best[free] = (b, fit)
    if True not in best:
        raise ValueError("no factor form fits this response: the delay cannot be estimated")
    b_d, fit_d = best[True]
    b_0 = best[False][0] if False in best else np.inf
    kept = b_d < b_0
    chosen: FactorFit = best[kept][1]
    return DelayEstimate(fit_d.delay if kept else 0.0, fit_d.delay, float(b_d), float(b_0), chosen.factors, frf.fs)
