"""How well an output-error fit knows K·d·GL: the parameter covariance and a 1σ band on the response.

At the optimum of a weighted least-squares fit, with J the Jacobian of the weighted residual in
every parameter (the searched poles and Bouc-Wen parameters, and the linear output weights),
the covariance is the sandwich (JᵀJ)⁻¹ (Jᵀ V J) (JᵀJ)⁻¹, V the variance of the weighted residual:
each log's weight squared times its noise variance, estimated from that log's raw residual (a log
the model misses more counts as noisier). The
band on d·GL(jω) follows by linearisation: var G = g C gᴴ with g = ∂G/∂θ. That is what the data
say about the model when its structure is right; the difference to the runner-up structure of the
order choice is added to cover the choice itself.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .output_error import OEFit, modal_ss

__all__ = ["ResponseBand", "response_band"]


@dataclass(frozen=True)
class ResponseBand:
    """d·GL at ``f`` (Hz) with its standard deviation (the same units); ``rel`` = std / |G|."""

    f: np.ndarray
    G: np.ndarray
    std: np.ndarray

    @property
    def rel(self) -> np.ndarray:
        return self.std / np.maximum(np.abs(self.G), 1e-300)


def _kdgl(fit: OEFit, x, c, f) -> np.ndarray:
    m, bw = fit.problem.unpack(x)
    sys = modal_ss(m, c, 0.0)
    d = 1.0 if bw is None else bw.d
    A, B, C, D = (np.asarray(v, float) for v in (sys.A, sys.B, sys.C, sys.D))
    eye = np.eye(A.shape[0])
    return d * np.array([(C @ np.linalg.solve(2j * np.pi * fi * eye - A, B) + D)[0, 0] for fi in f])


def _jacobian(fit: OEFit, func, x, c, base):
    cols = []
    for i in range(x.size):
        for h in (1e-6 * max(1.0, abs(x[i])), -1e-6 * max(1.0, abs(x[i]))):  # backward where forward diverges
            xp = x.copy()
            xp[i] += h
            col = (func(xp, c) - base) / h
            if np.all(np.isfinite(col)):
                break
        cols.append(col)
    for i in range(c.size):
        h = 1e-6 * max(abs(c[i]), 1e-12)
        cp = c.copy()
        cp[i] += h
        cols.append((func(x, cp) - base) / h)
    return np.column_stack(cols)


def response_band(fit: OEFit, f, alternative: OEFit | None = None) -> ResponseBand:
    """1σ band of d·GL at frequencies ``f`` (Hz) from the fit's parameter covariance.

    The covariance holds only if the structure is right. With ``alternative`` (the runner-up
    structure of the order choice, which the data could not rule out as clearly), the difference
    between the two responses is added in quadrature: the band then also covers the order choice.

    Raises ValueError when the fit's Jacobian is not finite at its optimum (a parameter on the edge
    of where the hysteresis diverges): no band can be stated there.

    Examples
    --------
    >>> from apt_design.models import paper_sim_fsm
    >>> from apt_design.sim import generate_fsm_log
    >>> from apt_design.identify.output_error import fit_output_error
    >>> m = paper_sim_fsm()
    >>> logs = [generate_fsm_log(m, "chirp", duration=0.5, amplitude=0.5, f0=5, f1=1000, noise=0.02, seed=1),
    ...         generate_fsm_log(m, "sine", duration=0.5, amplitude=50, freq=4, noise=0.02, seed=2)]
    >>> fit = fit_output_error(logs, np.linalg.eigvals(m.linear.A), m.hysteresis[0], fit_n=False)
    >>> band = response_band(fit, [10.0, 100.0])
    >>> bool(np.all(band.rel < 0.01))
    True
    """
    f = np.asarray(f, float)
    prob, x, c = fit.problem, np.asarray(fit.x, float), np.asarray(fit.c, float)
    r = prob.solve(x)[3]

    def resid(xx, cc):
        m, bw = prob.unpack(xx)
        with np.errstate(over="ignore", invalid="ignore"):
            return prob.regressors(m, bw) @ cc - prob.ys

    J = _jacobian(fit, resid, x, c, resid(x, c))
    if not np.all(np.isfinite(J)):
        raise ValueError("the output-error Jacobian is not finite at the optimum")
    N, p = J.shape
    ends = np.cumsum([0] + [lg.n for lg in prob.logs])
    dof = N / max(N - p, 1)
    V = np.concatenate([np.full(b - a, dof * np.mean(r[a:b] ** 2)) for a, b in zip(ends[:-1], ends[1:])])
    JtJ_inv = np.linalg.pinv(J.T @ J, rcond=1e-12)
    cov = JtJ_inv @ (J.T @ (J * V[:, None])) @ JtJ_inv
    G = _kdgl(fit, x, c, f)
    g = _jacobian(fit, lambda xx, cc: _kdgl(fit, xx, cc, f), x, c, G)
    var = np.maximum(np.real(np.einsum("ij,jk,ik->i", g, cov, np.conj(g))), 0.0)
    if alternative is not None:
        var = var + np.abs(_kdgl(alternative, alternative.x, alternative.c, f) - G) ** 2
    return ResponseBand(f, G, np.sqrt(var))
