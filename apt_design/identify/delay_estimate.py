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

from ..errors import ConfigError
from .factor_fit import bic, candidate_starts, n_params
from .frf import FRF
from .order import continuous_from_vf, select_order
from .structured import FactorFit, Factors, fit_factors_delay

__all__ = ["DelayEstimate", "estimate_delay", "MIN_BAND_FRACTION"]

MIN_BAND_FRACTION = 1 / 20
"""The FRF must reach this fraction of the sample rate for a delay to be estimated: there one sample of delay is
18° of phase. Below it the plant's own phase takes up several samples (a 1 s chirp's FRF on the paper plant, to
303 Hz at 10 kHz, gives more than 3 samples where there are none: ``tests/test_delay_estimate.py``)."""


@dataclass(frozen=True)
class DelayEstimate:
    """What decided the delay: the best fit with a free delay (``fitted``: its delay, s; ``bic_delay``), the best
    without one (``bic_none``) and the chosen fit's ``factors``; ``fs`` the logs' rate (Hz)."""

    fitted: float
    bic_delay: float
    bic_none: float
    factors: Factors
    fs: float

    @property
    def delay(self) -> float:
        """The delay chosen (s): the fitted one where BIC prefers it, else 0."""
        return self.fitted if self.bic_delay < self.bic_none else 0.0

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


def estimate_delay(frf: FRF, max_samples: float, max_order: int = 12) -> DelayEstimate:
    """Estimate a SISO FRF's input delay (at most ``max_samples`` log samples) from its factor-form fits.

    The starts come from a vector fit of the response as measured, then again from one of the response with
    the first pass's delay taken out (there the vector fit's poles are the plant's, not a delay's stand-ins).

    Parameters
    ----------
    frf : FRF
        The measured response, delay not taken out.
    max_samples : float
        Largest delay considered (log samples).
    max_order : int
        Largest vector-fit order for the starts (chosen on held-out FRF points).

    Returns
    -------
    DelayEstimate

    Raises
    ------
    ConfigError
        Where the FRF ends below :data:`MIN_BAND_FRACTION` of the sample rate.

    Examples
    --------
    >>> from apt_design.identify.frf import FRF
    >>> from apt_design.identify.structured import factor_frf
    >>> f = np.linspace(5.0, 2000.0, 200)
    >>> truth = Factors(10.0, (1 / (2 * np.pi * 900),), ((2 * np.pi * 600, 0.05, None, None),))
    >>> G = factor_frf(truth, f, 1e4, "zoh", delay=1.5e-4)[:, None, None]
    >>> est = estimate_delay(FRF(f, G, np.ones(G.shape), 1e4, intersample="zoh"), max_samples=8)
    >>> round(est.samples, 2)
    1.5
    """
    top = float(frf.f.max())
    if top < MIN_BAND_FRACTION * frf.fs:
        raise ConfigError(f"the measured response reaches {top:.0f} Hz, where one sample of delay is "
                          f"{360 * top / frf.fs:.0f} deg of phase: too little to tell a delay from the plant's own "
                          f"phase; excite up to {MIN_BAND_FRACTION * frf.fs:.0f} Hz or more, or state the delay in "
                          "samples", field="--delay")
    best: dict = {}
    _fit_starts(frf, frf, max_samples, max_order, 0.0, (False, True), best)
    if True not in best:
        raise ValueError("no factor form fits this response: the delay cannot be estimated")
    first = best[True][1].delay
    _fit_starts(frf, frf.without_delay(first), max_samples, max_order, first, (True,), best)
    b_d, fit_d = best[True]
    b_0 = best[False][0] if False in best else np.inf
    chosen: FactorFit = best[b_d < b_0][1]
    return DelayEstimate(fit_d.delay, float(b_d), float(b_0), chosen.factors, frf.fs)


def _fit_starts(frf: FRF, shown: FRF, max_samples: float, max_order: int, delay0: float, kinds, best: dict):
    """Fit ``frf`` from every start of the vector fit of ``shown``, with no delay (``False`` in ``kinds``) and with
    a free one from ``delay0`` (``True``); the best of each kind by BIC kept in ``best`` as (BIC, fit)."""
    G, W = frf.G[:, 0, 0], frf.weight[:, 0, 0]
    scale2 = float(np.sum(np.abs(G * W) ** 2))
    n = select_order(shown, max_order)[0]
    for init in candidate_starts(shown, n, continuous_from_vf(shown, n)[0]):
        for free in kinds:
            try:
                with np.errstate(over="ignore", invalid="ignore"):
                    fit = fit_factors_delay(frf.f, G, W, frf.fs, init, free_delay=free, delay=delay0 if free else 0.0,
                                            max_delay=max_samples / frf.fs, intersample=frf.intersample)
            except (np.linalg.LinAlgError, ValueError):
                continue
            if not np.isfinite(fit.rel_error):
                continue
            b = bic(fit.rel_error ** 2 * scale2, frf.f.size, n_params(fit.factors) + int(free))
            if free not in best or b < best[free][0]:
                best[free] = (b, fit)
