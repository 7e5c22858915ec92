"""Cumulative link (mixed) models for ordinal ratings, as R's ``ordinal::clmm`` and ``clm`` fit them.

A five-point rating ``Y`` of observation ``i`` falls in category ``j`` or below with probability

    P(Y_i <= j) = F(theta_j - x_i' beta - b_subject(i) [- b_item(i)]),

``F`` the logistic CDF (logit link), ``theta_1 < ... < theta_{J-1}`` the thresholds, ``x_i`` the
fixed-effects design row with R's default coding (treatment contrasts, the first level of each
factor the reference, so that the coefficients are the ones ``clmm`` prints, named as R names them:
``modelvr``, ``knowledgenovice``, ``modelvr:knowledgenovice``) and ``b ~ N(0, sigma^2)`` random
intercepts. The categories are the response values that occur (as ``ordered(score)`` makes them),
so a statement nobody rated 1 has thresholds ``2|3``, ``3|4``, ``4|5``.

The random effects are integrated out of the likelihood as ``clmm`` does:

- one grouping factor (per statement: a random intercept per respondent) by adaptive Gauss-Hermite
  quadrature with ``nagq`` nodes (10 by default): per respondent, the conditional mode ``u`` of the
  standardised random effect and the curvature ``D`` there, then nodes ``u + sqrt(2 / D) x_q``;
- crossed grouping factors (across statements: respondents and statements) by the Laplace
  approximation at the joint conditional mode, ``sum log p - |u|^2 / 2 - log det(D) / 2``.

The modes are found by Newton's method with step halving (the penalised log-likelihood is concave
in ``u``, so a halved step gains where a full one overshoots): with a large SD (the demo's 12
respondents give SDs up to 14.5) the ratings sit in the logistic's tails, where a full step
overshoots and plain Newton cycles between two points; the likelihood and its gradient are then
wrong and the fit stops short of its maximum.

Each probability is ``F(a) - F(b)`` computed in logs (``log(F(a) - F(b)) = -softplus(-a) -
softplus(b) + log(-expm1(b - a))``), so no rating underflows; the thresholds are optimised as the
first one and the logs of the increments, so they stay ordered. The marginal log-likelihood is
maximised by scipy's L-BFGS-B on its exact analytic gradient (for the quadrature and the Laplace
approximation: the conditional modes' and the curvature's movement with the parameters included,
through the third derivative of log p) and polished by Newton steps to a gradient near 1e-8; the
standard errors come from the inverse of its Hessian (central differences of that gradient) over
all parameters (thresholds, coefficients, log random-effect SDs), as ``vcov(clmm)``; the threshold
block is mapped back from the increments to the thresholds themselves. A fit of one statement
(72 ratings) takes about 0.15 s of CPU, the crossed model (720 ratings, 46 random effects) about
0.3 to 0.6 s; clmm's own Laplace Hessian is differenced with steps of 1e-4 around modes settled only
to a gradient of 1e-4, which leaves its crossed SEs ~3e-3 off (``clmm.control(gradTol = 1e-8)``
agrees with these to 1e-5). On the demo's 12 respondents that tolerance costs more: clmm's SEs of
s7 in the plan's coding come out at a fifth to a half of its settled fit's (which these match to
5e-4), and on s4 and s10, whose Hessians are nearly singular, its two fits disagree by 20-100 %.

A fit is ``converged`` when the largest absolute gradient is below 1e-4 and the Hessian is positive
definite, both over the parameters not held at a limit; :attr:`ClmmAnalysis.fits` reports it for every
model rather than dropping the fit. A random-intercept SD the likelihood cannot tell from 0 is held
at 0 (its limit): the other SEs are then those given it, the fixed-effects model's, and its own is
NaN (inverting the near-zero curvature in log SD would give nonsense).

Likelihood-ratio tests (:func:`clmm_lr_tests`), ``anova(m0, m1)`` of nested fits: each term
against the model holding every term of its order or lower, without it. The models are fitted
smallest first, each started from the best of its default start and its nested models' optima (the
new coefficients 0), so a larger model's log-likelihood is never below a nested one's. For Model x Knowledge:
the interaction is the full model against ``model + knowledge``; ``model`` is ``model +
knowledge`` against ``knowledge``; ``knowledge`` is ``model + knowledge`` against ``model``.

Proportional odds (:func:`nominal_test`) is checked as ``ordinal::nominal_test`` does on the
fixed-effects model ``clm(ordered(score) ~ model * knowledge)``: for each term, the model in which
the thresholds differ between the term's cells (the term's effect varies by threshold, its own and
its marginal terms leave the location part) against the proportional-odds model. Where a cell
lacks a category that model has no finite maximum; its thresholds then sit at limits (a category
probability of 1e-13, see ``_LIMIT_*``), the log-likelihood is the supremum to ~1e-10 and the row
says ``boundary`` (R reports about the same value, or nothing where ``clm`` gives up).

The public API (stable; the analysis stage and report call it):

- :func:`fit_clmm` ``(data, *, response, fixed, subject, item=None, terms=None, link="logit",
  nagq=None, levels=None) -> ClmmResult``
- :func:`fit_clm` ``(data, *, response, fixed, terms=None, nominal=None, levels=None) -> ClmmResult``
- :func:`clmm_lr_tests` ``(data, *, response, fixed, subject, item=None, nagq=None, levels=None)
  -> (DataFrame of LR_COLUMNS, dict of fits)``
- :func:`nominal_test` ``(data, *, response, fixed, levels=None) -> DataFrame of NOMINAL_COLUMNS``
- :func:`clmm_analysis` ``(data, *, response, fixed, subject, by, levels=None, crossed=True) ->
  ClmmAnalysis``: every statement (nAGQ = 10) and the crossed model across them (Laplace), in four
  tidy tables (coefficients, lr_tests, nominal, fits).
- :func:`marginal_loglik` ``(data, *, response, fixed, thresholds, coefficients, subject=None,
  item=None, sds=(), ...) -> float``: the objective at given parameters (checks, profiles).
"""

from __future__ import annotations

import contextlib
import itertools
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import linalg, optimize, stats
from statsmodels.tools.numdiff import approx_hess3

try:  # installed with scikit-learn (pingouin's dependency)
    from threadpoolctl import threadpool_limits
except ImportError:  # pragma: no cover - then BLAS threads as it likes
    threadpool_limits = None

COEFFICIENT_COLUMNS = ("term", "kind", "estimate", "se", "z", "p")
"""Columns of :attr:`ClmmResult.coefficients`.

``term``: a threshold ``"j|k"`` (between response categories j and k) or a fixed-effect column
named as R names it (``modelvr``, ``modelvr:knowledgenovice``); ``kind``: ``threshold`` or
``fixed``; ``estimate``: on the logit scale (a positive coefficient shifts ratings up);
``se``: from the inverse Hessian of the marginal log-likelihood; ``z``: estimate / se;
``p``: two-sided Wald p-value of a fixed effect (NaN for thresholds, as clmm prints none).
"""

RANDOM_COLUMNS = ("group", "sd", "variance", "n_groups")
"""Columns of :attr:`ClmmResult.random`: the grouping column, the random intercept's SD and
variance, and how many groups there are."""

LR_COLUMNS = ("effect", "smaller", "larger", "loglik_smaller", "loglik_larger", "chisq", "df", "p")
"""Columns of :func:`clmm_lr_tests`: the tested term; the two models' terms (``+``-joined,
``1`` for none); their log-likelihoods; the likelihood-ratio statistic ``2 (l1 - l0)``, its
degrees of freedom and chi-squared p-value (``anova(m0, m1)``)."""

NOMINAL_COLUMNS = ("term", "df", "loglik", "aic", "lrt", "p", "boundary")
"""Columns of :func:`nominal_test` (as ``ordinal::nominal_test`` prints): ``term``: ``<none>``
(the proportional-odds model) or the term made nominal; ``df``: extra parameters; ``loglik``,
``aic``; ``lrt``: 2 (l_nominal - l_none); ``p``: its chi-squared p-value; ``boundary``: whether
the nominal model's maximum lies at infinity (a cell lacks a category; loglik is the supremum)."""

FIT_COLUMNS = (
    "by",
    "fit",
    "method",
    "nagq",
    "loglik",
    "n_params",
    "n_obs",
    "sd_subject",
    "sd_item",
    "converged",
    "max_grad",
    "seconds",
)
"""Columns of :attr:`ClmmAnalysis.fits`: ``by``: the statement (or ``all`` for the crossed
model); ``fit``: ``full`` or the smaller models of the LR tests (``main``, ``no_<factor>``);
``method``: ``agq`` or ``laplace``; ``converged``: :attr:`ClmmResult.converged` (a small gradient
and a positive definite Hessian; a fit that is not is reported, not dropped); ``max_grad``: the
largest absolute gradient there; ``seconds``: the fit's wall time."""


def _softplus(x: np.ndarray) -> np.ndarray:
    return np.logaddexp(0.0, x)


def interval_logprob(upper: np.ndarray, lower: np.ndarray) -> np.ndarray:
    """``log(F(upper) - F(lower))`` of the logistic CDF ``F``, computed without cancellation.

    ``upper`` may be ``+inf`` (the top category) and ``lower`` ``-inf`` (the bottom one).

    Examples
    --------
    >>> round(float(interval_logprob(np.array([0.0]), np.array([-np.inf]))[0]), 6)  # log(1/2)
    -0.693147
    """
    with np.errstate(divide="ignore"):
        return -_softplus(-upper) - _softplus(lower) + np.log(-np.expm1(lower - upper))


# Bounds stand in for the infinite outer thresholds inside the fits: every formula below then
# gives the limits (F = 0 or 1, density 0) without inf - inf, and costs no masking.
_BIG = 1e8


def _logp(upper: np.ndarray, lower: np.ndarray) -> np.ndarray:
    """:func:`interval_logprob` for finite (``_BIG``-padded) bounds, two softplus cheaper."""
    return upper - _softplus(upper) - _softplus(lower) + np.log(-np.expm1(lower - upper))


def _derivatives(upper: np.ndarray, lower: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """log p and its first two derivatives in a shift ``e`` of the linear predictor (``F(upper - e) - ...``).

    With ``softplus(x) - softplus(-x) = x``: ``log F(x) = x - softplus(x)`` and the logistic
    density ``f(x) = exp(x - 2 softplus(x))``; the ratios f / p are taken in logs.
    """
    sp_u, sp_l = _softplus(upper), _softplus(lower)
    logp = upper - sp_u - sp_l + np.log(-np.expm1(lower - upper))
    ra = np.exp(upper - 2 * sp_u - logp)
    rb = np.exp(lower - 2 * sp_l - logp)
    s1 = rb - ra
    s2 = ra * (1 - 2 * np.exp(upper - sp_u)) - rb * (1 - 2 * np.exp(lower - sp_l)) - s1**2
    return logp, s1, s2


def _bound_derivatives(up: np.ndarray, lo: np.ndarray) -> dict[str, np.ndarray]:
    """Derivatives of log p (p = F(up - e) - F(lo - e)) for the exact gradients of the approximations.

    ``ra``, ``rb``: f(up) / p and f(lo) / p (d log p / d up and -d log p / d lo); ``s1``, ``s2``,
    ``s3``: the first three derivatives in the shift ``e``; ``s1_u``, ``s1_l``, ``s2_u``, ``s2_l``:
    the partial derivatives of ``s1`` and ``s2`` in the upper and the lower bound.
    """
    sp_u, sp_l = _softplus(up), _softplus(lo)
    logp = up - sp_u - sp_l + np.log(-np.expm1(lo - up))
    ra, rb = np.exp(up - 2 * sp_u - logp), np.exp(lo - 2 * sp_l - logp)
    fu, fl = np.exp(up - sp_u), np.exp(lo - sp_l)  # F(up), F(lo)
    d1u, d1l = ra * (1 - 2 * fu), rb * (1 - 2 * fl)  # f' / p; the logistic f' = f (1 - 2F)
    d2u, d2l = ra * (1 - 6 * fu + 6 * fu**2), rb * (1 - 6 * fl + 6 * fl**2)  # f'' / p
    s1 = rb - ra
    p2 = d1u - d1l  # (d^2 p / de^2) / p
    s2 = p2 - s1**2
    s1_u, s1_l = -d1u - s1 * ra, d1l + s1 * rb
    s2_u = d2u - p2 * ra - 2 * s1 * s1_u
    s2_l = -d2l + p2 * rb - 2 * s1 * s1_l
    return {
        "ra": ra,
        "rb": rb,
        "s1": s1,
        "s2": s2,
        "s3": -(s2_u + s2_l),
        "s1_u": s1_u,
        "s1_l": s1_l,
        "s2_u": s2_u,
        "s2_l": s2_l,
    }


@dataclass
class _Design:
    """The numbers a fit needs: response codes, design, threshold cells and grouping codes."""

    y: np.ndarray  # category codes 0 .. J-1
    categories: list[str]
    x: np.ndarray  # fixed-effects design without intercept
    columns: list[str]
    cells: np.ndarray  # which threshold set each observation uses (nominal effects); all 0 otherwise
    cell_names: list[str]  # the nominal term's cells ("vr:novice"), or [""]
    groups: list[np.ndarray]  # codes per grouping factor
    group_names: list[str]
    n_groups: list[int]

    @property
    def n_cells(self) -> int:
        return len(self.cell_names)

    @property
    def n_thresholds(self) -> int:
        return len(self.categories) - 1


class _Likelihood:
    """The negative marginal log-likelihood of one design, in the optimiser's parameters.

    Parameters: per threshold cell ``theta_1`` and the logs of the increments; ``beta``; the log SD
    of each grouping factor's random intercept.
    """

    def __init__(self, design: _Design, nagq: int):
        self.d = design
        self.nagq = nagq
        self.k = design.n_thresholds
        self.n_alpha = design.n_cells * self.k
        self.p = design.x.shape[1]
        self.q = len(design.groups)
        self.n_params = self.n_alpha + self.p + self.q
        self.u = [np.zeros(n) for n in design.n_groups] if self.q == 1 else [np.zeros(sum(design.n_groups))]
        if self.q == 1:
            self.order = np.argsort(design.groups[0], kind="stable")
            codes = design.groups[0][self.order]
            self.starts = np.flatnonzero(np.r_[True, codes[1:] != codes[:-1]])
            self.sorted_codes = codes
        if self.q > 1:
            offsets = np.r_[0, np.cumsum(design.n_groups)]
            self.total = int(offsets[-1])
            self.index = np.stack([offsets[k] + g for k, g in enumerate(design.groups)])  # (q, n)
            self.pairs = np.stack([a * self.total + b for a in self.index for b in self.index])  # (q*q, n)
            self.blocks = [np.arange(offsets[k], offsets[k + 1]) for k in range(self.q)]
        if nagq > 1:
            nodes, weights = np.polynomial.hermite.hermgauss(nagq)
            self.nodes = nodes
            self.log_weights = np.log(weights) + nodes**2

    def thresholds(self, params: np.ndarray) -> np.ndarray:
        """Thresholds, shape (n_cells, J-1), from the cumulative parameters."""
        a = params[: self.n_alpha].reshape(self.d.n_cells, self.k)
        steps = np.concatenate([a[:, :1], np.exp(a[:, 1:])], axis=1)
        return np.cumsum(steps, axis=1)

    def bounds(self, params: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Each observation's upper and lower threshold minus its fixed linear predictor."""
        theta = self.thresholds(params)
        padded = np.concatenate(
            [np.full((self.d.n_cells, 1), -_BIG), theta, np.full((self.d.n_cells, 1), _BIG)], axis=1
        )
        eta = self.d.x @ params[self.n_alpha : self.n_alpha + self.p]
        upper = padded[self.d.cells, self.d.y + 1] - eta
        lower = padded[self.d.cells, self.d.y] - eta
        return upper, lower

    def _ratios(self, upper: np.ndarray, lower: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """d log p / d upper and -d log p / d lower: the logistic density over p at each bound."""
        sp_u, sp_l = _softplus(upper), _softplus(lower)
        logp = upper - sp_u - sp_l + np.log(-np.expm1(lower - upper))
        return np.exp(upper - 2 * sp_u - logp), np.exp(lower - 2 * sp_l - logp)

    def _chain(self, params: np.ndarray, ra: np.ndarray, rb: np.ndarray) -> np.ndarray:
        """The gradient of sum log p in the thresholds' cumulative parameters and beta, from the ratios."""
        d = self.d
        width = self.k + 2
        flat = d.cells * width + d.y
        pad = np.bincount(flat + 1, ra, d.n_cells * width) - np.bincount(flat, rb, d.n_cells * width)
        g_theta = pad.reshape(d.n_cells, width)[:, 1:-1]
        a = params[: self.n_alpha].reshape(d.n_cells, self.k)
        tail = np.cumsum(g_theta[:, ::-1], axis=1)[:, ::-1]  # sum over j >= m
        g_alpha = np.concatenate([tail[:, :1], tail[:, 1:] * np.exp(a[:, 1:])], axis=1)
        g_beta = d.x.T @ (rb - ra)
        return np.r_[g_alpha.ravel(), g_beta]

    def gradient(self, params: np.ndarray) -> np.ndarray | None:
        """The analytic gradient of the negative log-likelihood, where there is one.

        Without random effects, with adaptive quadrature and with crossed random effects
        (Laplace); ``None`` for the Laplace approximation of a single random intercept
        (``nagq=1``), which is fitted on finite differences.
        """
        upper, lower = self.bounds(params)
        if self.q == 0:
            ra, rb = self._ratios(upper, lower)
            self._value = -float(_logp(upper, lower).sum())
            return -self._chain(params, ra, rb)
        if self.q > 1:
            return self._crossed_gradient(params, upper, lower)
        if self.nagq <= 1:
            return None
        return self._agq_gradient(params, upper, lower)

    def value_and_gradient(self, params: np.ndarray) -> tuple[float, np.ndarray]:
        """The objective and its analytic gradient from one pass (the gradient computes both)."""
        grad = self.gradient(params)
        if grad is None or not np.isfinite(self._value):
            return np.inf, np.zeros_like(params)
        return self._value, grad

    def _agq_gradient(self, params: np.ndarray, upper: np.ndarray, lower: np.ndarray) -> np.ndarray | None:
        """The exact gradient of the adaptive quadrature, the nodes' movement included.

        Per group, ``l = log sum_q exp(c_q + log s + h(u + s x_q))`` with the mode ``u`` (``h'(u) =
        0``) and ``s = sqrt(2 / D)``, ``D = -h''(u)``: ``dl = sum_q pi_q dh/dpar(u_q) + B du/dpar
        + C ds/dpar``, ``B = sum_q pi_q h'(u_q)``, ``C = 1 / s + sum_q pi_q h'(u_q) x_q``;
        ``du/dpar = (dg/dpar) / D`` (``g = h'``) and ``ds/dpar = -s / (2 D) dD/dpar``.
        """
        sd = float(np.exp(params[-1]))
        self._value = self(params)
        if not np.isfinite(self._value):
            return None
        at, post, mode, curv = self._nodes, self._posterior, self.u[0], self._curv  # set by the call above
        codes, n_groups = self.d.groups[0], self.d.n_groups[0]
        e = sd * at[codes]  # (n, nodes)
        ra, rb = self._ratios(upper[:, None] - e, lower[:, None] - e)
        w = post[codes]
        s1_nodes = rb - ra
        # h'(u_q) per group and node, its posterior means
        slope = sd * np.stack([np.bincount(codes, s1_nodes[:, q], n_groups) for q in range(at.shape[1])], 1) - at
        big_b = (post * slope).sum(axis=1)
        scale = np.sqrt(2 / curv)
        big_c = 1 / scale + (post * slope * self.nodes[None, :]).sum(axis=1)
        # derivatives at the mode
        b = _bound_derivatives(upper - sd * mode[codes], lower - sd * mode[codes])
        sum_s1, sum_s2, sum_s3 = (np.bincount(codes, b[k], n_groups) for k in ("s1", "s2", "s3"))
        # du/dpar picks up the curvature's change through the mode too: one coefficient per group
        k_s = big_c * scale / (2 * curv)  # C ds/dpar = k_s (sd^2 sum ds2/dpar + sd^3 S3 du/dpar)
        k_u = (big_b + k_s * sd**3 * sum_s3) / curv  # times dg/dpar
        ku, ks = k_u[codes], k_s[codes]
        # per observation: d/d upper and d/d lower of everything the thresholds and beta reach
        q_upper = (w * ra).sum(axis=1) + ku * sd * b["s1_u"] + ks * sd**2 * b["s2_u"]
        q_lower = -(w * rb).sum(axis=1) + ku * sd * b["s1_l"] + ks * sd**2 * b["s2_l"]
        grad = self._chain(params, q_upper, -q_lower)
        g_sd = (
            np.sum(w * s1_nodes * e)
            + np.sum(k_u * (sd * sum_s1 + sd**2 * mode * sum_s2))
            + np.sum(k_s * (2 * sd**2 * sum_s2 + sd**3 * mode * sum_s3))
        )
        return -np.r_[grad, g_sd]

    def _crossed_gradient(self, params: np.ndarray, upper: np.ndarray, lower: np.ndarray) -> np.ndarray | None:
        """The exact gradient of the Laplace approximation, the mode's own movement included.

        With ``h(u)`` the penalised log-likelihood, ``D = I - Lambda Z' diag(s2) Z Lambda`` its
        curvature at the mode and ``l = h - log det D / 2``: ``dl = dh/dpar - (d log det D / dpar
        + (d log det D / du)' du/dpar) / 2``, where ``dh/du = 0`` at the mode, ``du/dpar = D^-1
        dg/dpar`` (``g = dh/du``) and ``d log det D = tr(D^-1 dD)`` needs the third derivative of
        log p in the linear predictor.
        """
        sds = np.exp(params[-self.q :])
        self._value = -self._crossed(upper, lower, sds)
        if not np.isfinite(self._value):
            return None
        u, index, total, factor = self.u[0], self.index, self.total, self._factor
        scale = sds[:, None]
        e = (u[index] * scale).sum(axis=0)
        b = _bound_derivatives(upper - e, lower - e)
        ra, rb, s1, s2, s3 = b["ra"], b["rb"], b["s1"], b["s2"], b["s3"]
        s1_u, s1_l, s2_u, s2_l = b["s1_u"], b["s1_l"], b["s2_u"], b["s2_l"]
        inverse = linalg.cho_solve(factor, np.eye(total), check_finite=False)
        lev = sum(sds[k] * sds[m] * inverse[index[k], index[m]] for k in range(self.q) for m in range(self.q))
        own = u[index] * scale  # d e / d log sd_k, per factor k: (q, n)
        # dh/dpar at the mode
        g_h = np.r_[self._chain(params, ra, rb), (s1 * own).sum(axis=1)]
        # d log det D / dpar with u held
        g_det = -self._chain(params, lev * s2_u, -lev * s2_l)
        diag = np.diag(inverse)
        g_det_sd = [
            -2 * (diag[self.blocks[k]].sum() - len(self.blocks[k])) - np.sum(lev * s3 * own[k]) for k in range(self.q)
        ]
        # d log det D / du, and w = D^-1 of it: the mode's movement, dg/dpar taken against w
        v = -np.bincount(index.ravel(), (scale * (lev * s3)).ravel(), total)
        w = linalg.cho_solve(factor, v, check_finite=False)
        c = (w[index] * scale).sum(axis=0)
        g_move = self._chain(params, c * s1_u, -c * s1_l)
        per_effect = np.bincount(index.ravel(), (scale * s1).ravel(), total)
        g_move_sd = [w[self.blocks[k]] @ per_effect[self.blocks[k]] + np.sum(c * s2 * own[k]) for k in range(self.q)]
        grad = g_h - 0.5 * np.r_[g_det, g_det_sd] - 0.5 * np.r_[g_move, g_move_sd]
        return -grad

    def __call__(self, params: np.ndarray) -> float:
        upper, lower = self.bounds(params)
        if self.q == 0:
            value = _logp(upper, lower).sum()
        elif self.q == 1:
            value = self._single(upper, lower, float(np.exp(params[-1])))
        else:
            value = self._crossed(upper, lower, np.exp(params[-self.q :]))
        return float(-value) if np.isfinite(value) else np.inf

    def _single(self, upper: np.ndarray, lower: np.ndarray, sd: float) -> float:
        upper, lower = upper[self.order], lower[self.order]
        codes, starts = self.sorted_codes, self.starts
        u = self.u[0]
        if not np.all(np.isfinite(u)):
            u = np.zeros_like(u)
        # Newton on each group's concave h(u) = sum log p - u^2 / 2, safeguarded: where a full step
        # lowers h it is halved. Undamped, Newton overshoots where h is nearly linear (a large SD puts
        # the ratings in the logistic's tails) and can cycle between two points for ever; the value and
        # the gradient (which assumes h'(u) = 0) are then wrong, and the outer fit stops short.
        e = sd * u[codes]
        logp, s1, s2 = _derivatives(upper - e, lower - e)
        h = np.add.reduceat(logp, starts) - u**2 / 2
        for _ in range(200):
            grad = sd * np.add.reduceat(s1, starts) - u
            curv = 1 - sd**2 * np.add.reduceat(s2, starts)  # D = -h''(u) >= 1
            step = np.clip(grad / curv, -5, 5)
            if not np.max(np.abs(step)) >= 1e-11:
                break
            length = np.ones_like(u)
            for _ in range(50):
                trial = u + length * step
                e = sd * trial[codes]
                logp, s1, s2 = _derivatives(upper - e, lower - e)
                h_trial = np.add.reduceat(logp, starts) - trial**2 / 2
                worse = ~(h_trial >= h - 1e-12 * (1 + np.abs(h)))
                if not worse.any():
                    break
                length = np.where(worse, length / 2, length)
            u, h = trial, h_trial
        if not np.all(np.isfinite(u)):
            self.u[0] = np.zeros_like(u)
            return -np.inf
        self.u[0] = u
        e = sd * u[codes]
        logp, _, s2 = _derivatives(upper - e, lower - e)
        curv = 1 - sd**2 * np.add.reduceat(s2, starts)
        if self.nagq <= 1:
            return float(np.sum(np.add.reduceat(logp, starts) - u**2 / 2 - np.log(curv) / 2))
        scale = np.sqrt(2 / curv)
        at = u[:, None] + scale[:, None] * self.nodes[None, :]  # (groups, nodes)
        e = sd * at[codes]
        logp = _logp(upper[:, None] - e, lower[:, None] - e)
        h = np.add.reduceat(logp, starts, axis=0) - at**2 / 2 - 0.5 * np.log(2 * np.pi)
        terms = np.log(scale)[:, None] + self.log_weights[None, :] + h
        total = _logsumexp_rows(terms)
        self._nodes = at
        self._posterior = np.exp(terms - total[:, None])
        self._curv = curv
        return float(np.sum(total))

    def _crossed(self, upper: np.ndarray, lower: np.ndarray, sds: np.ndarray) -> float:
        index, pairs, total = self.index, self.pairs, self.total
        scale = sds[:, None]
        pair_scale = (sds[:, None] * sds[None, :]).reshape(-1, 1)
        identity = np.eye(total).ravel()
        u = self.u[0]
        if not np.all(np.isfinite(u)):
            u = np.zeros_like(u)
        h, length, step = -np.inf, 1.0, np.zeros_like(u)
        for iteration in range(200):
            e = (u[index] * scale).sum(axis=0)
            logp, s1, s2 = _derivatives(upper - e, lower - e)
            h_new = logp.sum() - u @ u / 2
            if iteration > 0 and not h_new >= h - 1e-12 * (1 + abs(h)) and length > 1e-12:
                # the Newton step overshot (h is concave, so a shorter one gains): halve it, as in _single
                length /= 2
                u = u - length * step
                continue
            h, length = h_new, 1.0
            grad = np.bincount(index.ravel(), (scale * s1).ravel(), total) - u
            # D = I - Lambda Z' diag(s2) Z Lambda, the curvature of the penalised log-likelihood in u
            curv = identity - np.bincount(pairs.ravel(), (pair_scale * s2).ravel(), total * total)
            try:
                factor = linalg.cho_factor(curv.reshape(total, total), lower=True, check_finite=False)
            except linalg.LinAlgError:
                return -np.inf
            step = linalg.cho_solve(factor, grad, check_finite=False)
            if not np.all(np.isfinite(step)):
                return -np.inf
            if iteration > 0 and np.max(np.abs(step)) < 1e-11:
                break
            step = np.clip(step, -5, 5)
            u = u + step
        self.u[0] = u
        self._factor = factor
        # u is the mode to within the last, sub-1e-11 step: logp and the factor are those at it
        log_det = 2 * np.log(np.diag(factor[0])).sum()
        return float(logp.sum() - u @ u / 2 - log_det / 2)


def _logsumexp_rows(a: np.ndarray) -> np.ndarray:
    top = a.max(axis=1)
    return top + np.log(np.exp(a - top[:, None]).sum(axis=1))


def _gradient(f, x: np.ndarray) -> np.ndarray:
    """Central differences, steps scaled to each parameter."""
    steps = 1e-6 * np.maximum(1.0, np.abs(x))
    grad = np.empty_like(x)
    for i, h in enumerate(steps):
        up, down = x.copy(), x.copy()
        up[i] += h
        down[i] -= h
        grad[i] = (f(up) - f(down)) / (2 * h)
    return grad


@dataclass
class ClmmResult:
    """A fitted cumulative link (mixed) model.

    Attributes
    ----------
    coefficients : DataFrame
        Thresholds, then fixed effects (:data:`COEFFICIENT_COLUMNS`).
    random : DataFrame
        One row per grouping factor (:data:`RANDOM_COLUMNS`); empty for :func:`fit_clm`.
    loglik : float
        The maximised (approximate, for mixed models) log-likelihood.
    n_params : int
        Thresholds + fixed effects + random-effect SDs (R's ``edf``).
    n_obs : int
    method : str
        ``agq`` (adaptive Gauss-Hermite), ``laplace`` or ``fixed`` (no random effects).
    nagq : int
        Quadrature nodes (1 for Laplace, 0 for fixed).
    terms : list of str
        The fixed terms fitted (``model``, ``model:knowledge``).
    categories : list of str
        The response categories, lowest first.
    cov : DataFrame
        Covariance of thresholds, fixed effects and log SDs (named ``sd_<group>``, on the log scale).
    converged : bool
        Whether the largest absolute gradient at the optimum is below 1e-4 (clmm's ``gradTol``) and the
        Hessian positive definite, both over the parameters not held at a limit (see ``boundary``).
    max_grad : float
    seconds : float
        Wall time of the fit.
    boundary : bool
        A nominal or fixed model whose maximum lies at infinity (an empty category in a cell).
    """

    coefficients: pd.DataFrame
    random: pd.DataFrame
    loglik: float
    n_params: int
    n_obs: int
    method: str
    nagq: int
    terms: list[str]
    categories: list[str]
    cov: pd.DataFrame
    converged: bool
    max_grad: float
    seconds: float
    boundary: bool = False

    @property
    def aic(self) -> float:
        """``-2 loglik + 2 n_params``."""
        return -2 * self.loglik + 2 * self.n_params

    def coef(self, term: str) -> float:
        """One estimate by its term name."""
        return float(self.coefficients.set_index("term").loc[term, "estimate"])

    def sd(self, group: str) -> float:
        """One random intercept's SD by its grouping column."""
        return float(self.random.set_index("group").loc[group, "sd"])


def _label(value: object) -> str:
    if isinstance(value, float) and value.is_integer():
        return str(int(value))
    return str(value)


def _factor_levels(data: pd.DataFrame, column: str, levels: Mapping[str, Sequence[object]] | None) -> list[str]:
    if levels and column in levels:
        return [str(v) for v in levels[column]]
    series = data[column]
    if isinstance(series.dtype, pd.CategoricalDtype):
        return [str(v) for v in series.cat.categories if (series == v).any()]
    return sorted({str(v) for v in series})


def _full_terms(fixed: Sequence[str]) -> list[tuple[str, ...]]:
    return [combo for order in range(1, len(fixed) + 1) for combo in itertools.combinations(fixed, order)]


def _parse_terms(terms: Sequence[str] | None, fixed: Sequence[str]) -> list[tuple[str, ...]]:
    if terms is None:
        return _full_terms(fixed)
    parsed = []
    for term in terms:
        parts = tuple(term.split(":"))
        unknown = [p for p in parts if p not in fixed]
        if unknown:
            raise ValueError(f"term {term!r}: {unknown[0]!r} is not one of the fixed factors {list(fixed)}")
        parsed.append(tuple(f for f in fixed if f in parts))
    return parsed


def _design(
    data: pd.DataFrame,
    response: str,
    fixed: Sequence[str],
    terms: list[tuple[str, ...]],
    groups: Sequence[str],
    nominal: tuple[str, ...] | None,
    levels: Mapping[str, Sequence[object]] | None,
) -> _Design:
    needed = [response, *fixed, *groups]
    missing = [c for c in needed if c not in data.columns]
    if missing:
        raise ValueError(f"no column {missing[0]!r} in the data (columns: {', '.join(map(str, data.columns))})")
    data = data.dropna(subset=needed)
    values = np.sort(pd.unique(data[response].to_numpy()))
    if len(values) < 2:
        raise ValueError(f"{response!r} takes fewer than two values; an ordinal model needs two categories")
    y = np.searchsorted(values, data[response].to_numpy())
    factor_levels = {f: _factor_levels(data, f, levels) for f in fixed}
    indicators = {}
    for f in fixed:
        as_text = data[f].astype(str).to_numpy()
        unknown = sorted(set(as_text) - set(factor_levels[f]))
        if unknown:
            raise ValueError(f"factor {f!r}: value {unknown[0]!r} is not among its levels {factor_levels[f]}")
        indicators[f] = {lv: (as_text == lv).astype(float) for lv in factor_levels[f][1:]}
    # a nominal term's cells carry their own thresholds; its marginal terms leave the location part
    location = [t for t in terms if not (nominal is not None and set(t) <= set(nominal))]
    columns, blocks = [], []
    for term in location:
        for combo in itertools.product(*(factor_levels[f][1:] for f in term)):
            columns.append(":".join(f"{f}{lv}" for f, lv in zip(term, combo, strict=True)))
            blocks.append(np.prod([indicators[f][lv] for f, lv in zip(term, combo, strict=True)], axis=0))
    x = np.column_stack(blocks) if blocks else np.zeros((len(data), 0))
    if x.shape[1] and np.linalg.matrix_rank(np.column_stack([np.ones(len(x)), x])) < x.shape[1] + 1:
        raise ValueError(f"the fixed effects {', '.join(columns)} are not estimable: a cell has no observations")
    if nominal:
        keys = data[list(nominal)].astype(str).agg(":".join, axis=1)
        cell_codes, cell_names = pd.factorize(keys, sort=True)
        cells = [str(c) for c in cell_names]
    else:
        cell_codes, cells = np.zeros(len(data), dtype=int), [""]
    group_codes, n_groups = [], []
    for g in groups:
        codes, names = pd.factorize(data[g].astype(str), sort=True)
        group_codes.append(codes)
        n_groups.append(len(names))
    return _Design(
        y=y,
        categories=[_label(v.item() if hasattr(v, "item") else v) for v in values],
        x=x,
        columns=columns,
        cells=np.asarray(cell_codes),
        cell_names=cells,
        groups=group_codes,
        group_names=list(groups),
        n_groups=n_groups,
    )


def _start(design: _Design) -> np.ndarray:
    """Starting values: each threshold cell's empirical logits, its missing categories at their limits.

    A cell without the bottom categories has its first thresholds at -infinity, without the top
    ones its last at +infinity, without a middle one two thresholds equal: those are the maximum,
    so they start (and, held by the optimiser's bounds, stay) at the limits, and the rest has a
    finite optimum that L-BFGS-B reaches in tens of steps instead of crawling off to infinity.
    """
    k = design.n_thresholds
    alphas = []
    for c in range(design.n_cells):
        counts = np.bincount(design.y[design.cells == c], minlength=k + 1)
        seen = np.flatnonzero(counts)
        cumulative = np.cumsum(counts)[:-1] / counts.sum()
        alpha = np.empty(k)
        theta_prev = None
        for j in range(k):
            if j < seen[0] or j >= seen[-1]:
                # -inf below the lowest category seen, +inf from the highest on
                if j == 0:
                    alpha[j] = _LIMIT_FIRST[0] if j < seen[0] else _LIMIT_FIRST[1]
                elif j == seen[-1]:
                    alpha[j] = _LIMIT_LOG_STEP[1]
                else:
                    alpha[j] = _LIMIT_LOG_STEP[0]
            elif j > 0 and counts[j] == 0:
                alpha[j] = _LIMIT_LOG_STEP[0]  # an empty middle category: equal to the threshold below
            else:
                theta = float(np.log(cumulative[j] / (1 - cumulative[j])))
                alpha[j] = theta if j == 0 else np.log(max(theta - theta_prev, 1e-3))
            theta_prev = alpha[0] if j == 0 else theta_prev + np.exp(alpha[j])
        alphas.append(alpha)
    return np.r_[np.concatenate(alphas), np.zeros(design.x.shape[1]), np.zeros(len(design.groups))]


def _nested_start(design: _Design, fit: ClmmResult) -> np.ndarray | None:
    """A nested model's optimum as a start: its thresholds and SDs, its coefficients by name, 0 for the rest."""
    theta = fit.coefficients.query("kind == 'threshold'").estimate.to_numpy()
    if design.n_cells != 1 or len(theta) != design.n_thresholds or list(fit.random.group) != design.group_names:
        return None
    steps = np.diff(theta)
    if np.any(steps <= 0):
        return None
    known = dict(zip(fit.coefficients.term, fit.coefficients.estimate, strict=True))
    beta = [known.get(c, 0.0) for c in design.columns]
    with np.errstate(divide="ignore"):
        log_sd = np.log(fit.random.sd.to_numpy(dtype=float))
    return np.r_[theta[0], np.log(steps), beta, log_sd]


def _forward_gradient(f, x: np.ndarray) -> np.ndarray:
    """Forward differences: half the evaluations of central ones, enough to steer BFGS near the optimum."""
    steps = 1e-7 * np.maximum(1.0, np.abs(x))
    fx = f(x)
    grad = np.empty_like(x)
    for i, h in enumerate(steps):
        up = x.copy()
        up[i] += h
        grad[i] = (f(up) - fx) / h
    return grad


def _optimise(nll: _Likelihood, start: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """BFGS to near the optimum, then Newton steps; returns the optimum and the Hessian there (for the SEs).

    Where the objective has an analytic gradient (no random effects, adaptive quadrature, crossed
    Laplace) BFGS and Newton use it and the Hessian is its numerical Jacobian; otherwise (a single
    random intercept by Laplace) finite differences, and statsmodels' ``approx_hess3``.
    """
    exact = nll.gradient(start) is not None

    def jac(x: np.ndarray) -> np.ndarray:
        g = nll.gradient(x) if exact else None
        return g if g is not None else _forward_gradient(nll, x)

    def exact_gradient(x: np.ndarray) -> np.ndarray:
        g = nll.gradient(x) if exact else None
        return g if g is not None else _gradient(nll, x)

    def hessian(x: np.ndarray) -> np.ndarray:
        if not exact:
            return approx_hess3(x, nll)
        # central differences of the exact gradient: good to ~1e-9
        steps = 1e-5 * np.maximum(1.0, np.abs(x))
        columns = []
        for i, h in enumerate(steps):
            up, down = x.copy(), x.copy()
            up[i] += h
            down[i] -= h
            columns.append((exact_gradient(up) - exact_gradient(down)) / (2 * h))
        hess = np.column_stack(columns)
        return (hess + hess.T) / 2

    lower, upper = _limits(nll)
    result = optimize.minimize(
        nll.value_and_gradient if exact else nll,
        np.clip(start, lower, upper),
        jac=True if exact else jac,
        method="L-BFGS-B",
        bounds=optimize.Bounds(lower, upper),
        options={"gtol": 1e-6, "ftol": 1e-14, "maxiter": 1000},
    )
    x = start_x = result.x
    # a parameter held at its limit (an estimate running off to infinity) stays there; Newton moves the rest
    free = (x > lower + 1e-7) & (x < upper - 1e-7)
    hess = hessian(x)
    fx = nll(x)
    for _ in range(10 if free.any() else 0):
        try:
            step = np.zeros_like(x)
            step[free] = np.linalg.solve(hess[np.ix_(free, free)], exact_gradient(x)[free])
        except np.linalg.LinAlgError:
            break
        if not np.all(np.isfinite(step)):
            break
        trial = np.clip(x - step, lower, upper)
        f_trial = nll(trial)
        if not f_trial <= fx + 1e-12 * max(1.0, abs(fx)):
            break
        x, fx = trial, f_trial
        if np.max(np.abs(step)) < 1e-9:
            break
    # an SD the likelihood cannot tell from 0 (flat in log sd there) goes to its limit, as a collapsed
    # variance: the others' SEs are then those given it (clm's), not the inverse of a near-zero curvature
    for i in range(nll.n_params - nll.q, nll.n_params):
        if lower[i] < x[i] < -5:
            trial = x.copy()
            trial[i] = lower[i]
            f_trial = nll(trial)
            if f_trial <= fx + 1e-9:
                x, fx = trial, f_trial
    # the SEs from the Hessian of the marginal log-likelihood itself, at the optimum
    if exact and np.max(np.abs(x - start_x)) < 1e-6:
        return x, hess  # moved too little to change the SEs beyond ~1e-6
    return x, hessian(x)


# Where the optimiser stops an estimate that runs off to infinity (a cell without a category): a
# category probability of e^-30 (1e-13) or a shift of 40 on the logit scale, the likelihood then
# within ~1e-11 of its supremum. SDs stop at e^-20 (no variance) and e^5.
_LIMIT_FIRST, _LIMIT_LOG_STEP, _LIMIT_BETA, _LIMIT_LOG_SD = (-40.0, 40.0), (-30.0, 4.0), (-40.0, 40.0), (-20.0, 5.0)


def _limits(nll: _Likelihood) -> tuple[np.ndarray, np.ndarray]:
    per_cell = [_LIMIT_FIRST] + [_LIMIT_LOG_STEP] * (nll.k - 1)
    pairs = per_cell * nll.d.n_cells + [_LIMIT_BETA] * nll.p + [_LIMIT_LOG_SD] * nll.q
    lower, upper = np.array(pairs, dtype=float).T
    return lower, upper


def _at_limit(nll: _Likelihood, x: np.ndarray) -> np.ndarray:
    lower, upper = _limits(nll)
    return (x <= lower + 1e-6) | (x >= upper - 1e-6)


def _fit(
    data: pd.DataFrame,
    *,
    response: str,
    fixed: Sequence[str],
    groups: Sequence[str],
    terms: list[tuple[str, ...]],
    nagq: int,
    nominal: tuple[str, ...] | None,
    levels: Mapping[str, Sequence[object]] | None,
    nested: Sequence[ClmmResult] = (),
) -> ClmmResult:
    began = time.perf_counter()
    design = _design(data, response, fixed, terms, groups, nominal, levels)
    nll = _Likelihood(design, nagq)
    lower, upper = _limits(nll)
    candidates = [_start(design), *(_nested_start(design, fit) for fit in nested)]
    candidates = [np.clip(c, lower, upper) for c in candidates if c is not None]
    # the crossed fit factors a 46 x 46 matrix thousands of times: BLAS threads only cost there
    # (three times the CPU time on a busy two-core machine)
    single = threadpool_limits(limits=1, user_api="blas") if threadpool_limits else contextlib.nullcontext()
    with single:
        # the best of the empirical start and the optima of the nested models given (their missing
        # coefficients 0): started at a nested model's optimum, a descent method cannot end below it
        start = min(candidates, key=nll)
        x, hess = _optimise(nll, start)
        grad = nll.gradient(x)
        if grad is None:
            grad = _gradient(nll, x)
    k, n_alpha, p = nll.k, nll.n_alpha, nll.p
    # the Jacobian of (thresholds, beta, log sd) in the optimiser's (theta_1, log increments, beta, log sd)
    jac = np.eye(nll.n_params)
    a = x[:n_alpha].reshape(design.n_cells, k)
    for c in range(design.n_cells):
        block = np.tril(np.ones((k, k))) * np.r_[1.0, np.exp(a[c, 1:])][None, :]
        jac[c * k : (c + 1) * k, c * k : (c + 1) * k] = block
    # a parameter at its limit (an SD collapsed to 0, a threshold of an empty category) is not
    # estimated: the covariance is that of the others given it, its own SE NaN (clm's SEs where the
    # SD is 0), and convergence asks a small gradient and a positive definite Hessian of the others
    free = ~_at_limit(nll, x)
    cov_internal = np.full_like(hess, np.nan)
    hess_free = hess[np.ix_(free, free)]
    eigen = np.linalg.eigvalsh(hess_free) if free.any() and np.all(np.isfinite(hess_free)) else np.array([np.nan])
    positive = bool(np.all(eigen > 0))
    if positive:
        cov_internal[np.ix_(free, free)] = np.linalg.inv(hess_free)
    cov = jac @ np.nan_to_num(cov_internal) @ jac.T
    cov[~free, :] = np.nan
    cov[:, ~free] = np.nan
    if not positive:
        cov[:] = np.nan
    se = np.sqrt(np.where(np.diag(cov) >= 0, np.diag(cov), np.nan))
    theta = nll.thresholds(x)
    names = [f"{design.categories[j]}|{design.categories[j + 1]}" for j in range(k)]
    beta = x[n_alpha : n_alpha + p]
    estimate = np.r_[theta[0] if design.n_cells == 1 else theta.ravel(), beta]
    if design.n_cells == 1:
        threshold_terms = names
    else:
        threshold_terms = [f"{name} [{cell}]" for cell in design.cell_names for name in names]
    term_names = [*threshold_terms, *design.columns]
    z = estimate / se[: n_alpha + p]
    table = pd.DataFrame(
        {
            "term": term_names,
            "kind": ["threshold"] * n_alpha + ["fixed"] * p,
            "estimate": estimate,
            "se": se[: n_alpha + p],
            "z": z,
            "p": np.r_[np.full(n_alpha, np.nan), 2 * stats.norm.sf(np.abs(z[n_alpha:]))],
        },
        columns=list(COEFFICIENT_COLUMNS),
    )
    sds = np.exp(x[n_alpha + p :])
    random = pd.DataFrame(
        {"group": design.group_names, "sd": sds, "variance": sds**2, "n_groups": design.n_groups},
        columns=list(RANDOM_COLUMNS),
    )
    labels = [*term_names, *(f"sd_{g}" for g in design.group_names)]
    loglik = -nll(x)
    max_grad = float(np.max(np.abs(grad[free]))) if free.any() else 0.0
    boundary = bool(np.any(_at_limit(nll, x)[: n_alpha + p]))
    return ClmmResult(
        coefficients=table,
        random=random,
        loglik=float(loglik),
        n_params=nll.n_params,
        n_obs=len(design.y),
        method="fixed" if not groups else ("agq" if nagq > 1 else "laplace"),
        nagq=0 if not groups else nagq,
        terms=[":".join(t) for t in terms],
        categories=design.categories,
        cov=pd.DataFrame(cov, index=labels, columns=labels),
        converged=bool(max_grad < 1e-4 and positive),
        max_grad=max_grad,
        seconds=time.perf_counter() - began,
        boundary=boundary,
    )


def _check_link(link: str) -> None:
    if link != "logit":
        raise ValueError(f"link must be 'logit' (the only one implemented), got {link!r}")


def fit_clmm(
    data: pd.DataFrame,
    *,
    response: str,
    fixed: Sequence[str],
    subject: str,
    item: str | None = None,
    terms: Sequence[str] | None = None,
    link: str = "logit",
    nagq: int | None = None,
    levels: Mapping[str, Sequence[object]] | None = None,
) -> ClmmResult:
    """Fit a cumulative link mixed model: ``clmm(ordered(response) ~ fixed + (1|subject) [+ (1|item)])``.

    Parameters
    ----------
    data : DataFrame
        Long format, one rating per row; rows missing any named column are dropped.
    response : str
        The ordinal rating column (numbers; their observed values are the categories).
    fixed : sequence of str
        Factor columns of the fixed part, e.g. ``("model", "knowledge")``.
    subject : str
        The column of the random intercept (the respondent).
    item : str, optional
        A second, crossed random intercept (the statement); the fit then uses the Laplace approximation.
    terms : sequence of str, optional
        The fixed terms (``"model"``, ``"model:knowledge"``); default the full factorial of ``fixed``.
    link : {"logit"}
    nagq : int, optional
        Adaptive Gauss-Hermite nodes: default 10 with one random intercept, 1 (Laplace) with two;
        more than 1 with ``item`` raises, as clmm does.
    levels : mapping of str to sequence, optional
        Each factor's levels, reference first; default the sorted values (R's default) or a
        categorical column's categories.

    Returns
    -------
    ClmmResult

    Examples
    --------
    >>> rng = np.random.default_rng(1)
    >>> subjects = np.repeat(np.arange(30), 2)
    >>> frame = pd.DataFrame({"subject": subjects, "model": np.tile(["a", "b"], 30),
    ...                       "score": rng.integers(1, 6, 60)})
    >>> fit = fit_clmm(frame, response="score", fixed=["model"], subject="subject")
    >>> fit.method, fit.nagq, list(fit.coefficients.term)
    ('agq', 10, ['1|2', '2|3', '3|4', '4|5', 'modelb'])
    """
    _check_link(link)
    groups = [subject] if item is None else [subject, item]
    return _fit(
        data,
        response=response,
        fixed=fixed,
        groups=groups,
        terms=_parse_terms(terms, fixed),
        nagq=_mixed_nagq(nagq, item),
        nominal=None,
        levels=levels,
    )


def _mixed_nagq(nagq: int | None, item: str | None) -> int:
    if nagq is None:
        nagq = 10 if item is None else 1
    if nagq < 1:
        raise ValueError(f"nagq must be at least 1 (1: the Laplace approximation), got {nagq}")
    if item is not None and nagq > 1:
        raise ValueError("adaptive quadrature (nagq > 1) needs a single random intercept; crossed ones use nagq=1")
    return nagq


def fit_clm(
    data: pd.DataFrame,
    *,
    response: str,
    fixed: Sequence[str],
    terms: Sequence[str] | None = None,
    nominal: str | None = None,
    levels: Mapping[str, Sequence[object]] | None = None,
) -> ClmmResult:
    """Fit a fixed-effects cumulative link model, ``clm(ordered(response) ~ terms, nominal = ~nominal)``.

    Parameters
    ----------
    data, response, fixed, terms, levels
        As :func:`fit_clmm`.
    nominal : str, optional
        A term (``"model"``, ``"model:knowledge"``) whose cells get thresholds of their own (a
        threshold-specific effect); its marginal terms leave the location part, as clm drops them
        as aliased. The threshold rows are then named ``"j|k [cell]"``, the cell's levels joined
        by ``:`` (``"2|3 [vr:novice]"``).

    Returns
    -------
    ClmmResult
        ``method`` ``fixed``, an empty ``random`` table.
    """
    nominal_term = _parse_terms([nominal], fixed)[0] if nominal else None
    return _fit(
        data,
        response=response,
        fixed=fixed,
        groups=[],
        terms=_parse_terms(terms, fixed),
        nagq=0,
        nominal=nominal_term,
        levels=levels,
    )


def marginal_loglik(
    data: pd.DataFrame,
    *,
    response: str,
    fixed: Sequence[str],
    thresholds: Sequence[float],
    coefficients: Sequence[float],
    subject: str | None = None,
    item: str | None = None,
    sds: Sequence[float] = (),
    terms: Sequence[str] | None = None,
    nagq: int | None = None,
    levels: Mapping[str, Sequence[object]] | None = None,
) -> float:
    """The (approximate) marginal log-likelihood the fits maximise, at given parameters.

    Parameters
    ----------
    data, response, fixed, subject, item, terms, levels
        As :func:`fit_clmm`; without ``subject`` the fixed-effects (clm) likelihood.
    thresholds : sequence of float
        Increasing, one fewer than the response categories.
    coefficients : sequence of float
        In the order of :attr:`ClmmResult.coefficients`' fixed rows.
    sds : sequence of float
        The random intercepts' SDs, ``subject``'s first.
    nagq : int, optional
        As :func:`fit_clmm` (10 nodes with one random intercept, Laplace with two).

    Returns
    -------
    float
    """
    groups = [g for g in (subject, item) if g is not None]
    if nagq is None:
        nagq = 0 if not groups else (10 if len(groups) == 1 else 1)
    design = _design(data, response, fixed, _parse_terms(terms, fixed), groups, None, levels)
    theta = np.asarray(thresholds, dtype=float)
    if len(theta) != design.n_thresholds or np.any(np.diff(theta) <= 0):
        raise ValueError(f"thresholds must be {design.n_thresholds} increasing values, got {list(theta)}")
    if len(coefficients) != design.x.shape[1] or len(sds) != len(groups):
        raise ValueError(f"need {design.x.shape[1]} coefficients ({', '.join(design.columns)}) and {len(groups)} SDs")
    params = np.r_[theta[0], np.log(np.diff(theta)), np.asarray(coefficients, float), np.log(np.asarray(sds, float))]
    return -_Likelihood(design, nagq)(params)


def _join(terms: Sequence[tuple[str, ...]]) -> str:
    return " + ".join(":".join(t) for t in terms) or "1"


def lr_comparisons(fixed: Sequence[str]) -> list[tuple[str, list[tuple[str, ...]], list[tuple[str, ...]]]]:
    """The nested pairs :func:`clmm_lr_tests` compares: ``(effect, smaller terms, larger terms)``.

    Examples
    --------
    >>> pairs = lr_comparisons(["model", "knowledge"])
    >>> [(e, _join(s), _join(l)) for e, s, l in pairs]  # doctest: +NORMALIZE_WHITESPACE
    [('model', 'knowledge', 'model + knowledge'),
     ('knowledge', 'model', 'model + knowledge'),
     ('model:knowledge', 'model + knowledge', 'model + knowledge + model:knowledge')]
    """
    full = _full_terms(fixed)
    pairs = []
    for term in full:
        larger = [t for t in full if len(t) <= len(term)]
        pairs.append((":".join(term), [t for t in larger if t != term], larger))
    return pairs


def _model_name(terms: list[tuple[str, ...]], fixed: Sequence[str]) -> str:
    full = _full_terms(fixed)
    if terms == full:
        return "full"
    if terms == [t for t in full if len(t) == 1] and len(fixed) > 1:
        return "main"
    missing = [t for t in full if len(t) == 1 and t not in terms]
    return "no_" + "_".join(":".join(t) for t in missing) if missing else _join(terms)


def clmm_lr_tests(
    data: pd.DataFrame,
    *,
    response: str,
    fixed: Sequence[str],
    subject: str,
    item: str | None = None,
    nagq: int | None = None,
    levels: Mapping[str, Sequence[object]] | None = None,
) -> tuple[pd.DataFrame, dict[str, ClmmResult]]:
    """Likelihood-ratio tests of each fixed term, ``anova(m0, m1)`` of nested clmm fits.

    Each term is tested against the model holding every term of its order or lower (see
    :func:`lr_comparisons`; the module docstring spells out Model x Knowledge).

    Returns
    -------
    tests : DataFrame
        One row per term (:data:`LR_COLUMNS`), main effects first.
    fits : dict of str to ClmmResult
        Every model fitted, keyed ``full``, ``main`` (the main effects) and ``no_<factor>``.
    """
    nagq = _mixed_nagq(nagq, item)
    comparisons = lr_comparisons(fixed)
    models: dict[str, list[tuple[str, ...]]] = {}
    for _, smaller, larger in comparisons:
        for terms in (smaller, larger):
            models.setdefault(_model_name(terms, fixed), terms)
    # smallest first, each started from the best of its nested models' optima too: the larger model's
    # log-likelihood is then at least theirs, as it must be (a poor start gave negative LR statistics)
    fits: dict[str, ClmmResult] = {}
    for name in sorted(models, key=lambda n: len(models[n])):
        terms = models[name]
        fits[name] = _fit(
            data,
            response=response,
            fixed=fixed,
            groups=[subject] if item is None else [subject, item],
            terms=terms,
            nagq=nagq,
            nominal=None,
            levels=levels,
            nested=[fits[m] for m in fits if set(models[m]) < set(terms)],
        )
    rows = []
    for effect, smaller, larger in comparisons:
        m0, m1 = fits[_model_name(smaller, fixed)], fits[_model_name(larger, fixed)]
        chisq = 2 * (m1.loglik - m0.loglik)
        df = m1.n_params - m0.n_params
        rows.append((effect, _join(smaller), _join(larger), m0.loglik, m1.loglik, chisq, df, stats.chi2.sf(chisq, df)))
    return pd.DataFrame(rows, columns=list(LR_COLUMNS)), fits


def nominal_test(
    data: pd.DataFrame,
    *,
    response: str,
    fixed: Sequence[str],
    levels: Mapping[str, Sequence[object]] | None = None,
) -> pd.DataFrame:
    """Likelihood-ratio tests of proportional odds, as ``ordinal::nominal_test(clm(...))``.

    The fixed-effects model of the full factorial of ``fixed`` against, for each of its terms,
    the model with that term nominal (:func:`fit_clm`'s ``nominal``).

    Returns
    -------
    DataFrame
        ``<none>`` then one row per term (:data:`NOMINAL_COLUMNS`).
    """
    base = fit_clm(data, response=response, fixed=fixed, levels=levels)
    rows = [("<none>", np.nan, base.loglik, base.aic, np.nan, np.nan, base.boundary)]
    for term in base.terms:
        fit = fit_clm(data, response=response, fixed=fixed, nominal=term, levels=levels)
        df = fit.n_params - base.n_params
        lrt = 2 * (fit.loglik - base.loglik)
        rows.append((term, df, fit.loglik, fit.aic, lrt, stats.chi2.sf(lrt, df), fit.boundary))
    return pd.DataFrame(rows, columns=list(NOMINAL_COLUMNS))


@dataclass
class ClmmAnalysis:
    """:func:`clmm_analysis`'s tables, each with a leading ``by`` column (a statement, or ``all``).

    Attributes
    ----------
    coefficients : DataFrame
        The full model's thresholds and fixed effects (``by`` + :data:`COEFFICIENT_COLUMNS`).
    lr_tests : DataFrame
        ``by`` + :data:`LR_COLUMNS`.
    nominal : DataFrame
        ``by`` + :data:`NOMINAL_COLUMNS` (per statement only; the crossed model has none).
    fits : DataFrame
        :data:`FIT_COLUMNS`, every model fitted.
    """

    coefficients: pd.DataFrame
    lr_tests: pd.DataFrame
    nominal: pd.DataFrame
    fits: pd.DataFrame


def clmm_analysis(
    data: pd.DataFrame,
    *,
    response: str,
    fixed: Sequence[str],
    subject: str,
    by: str,
    levels: Mapping[str, Sequence[object]] | None = None,
    crossed: bool = True,
) -> ClmmAnalysis:
    """The ordinal analysis of every dependent variable and, crossed, of all of them together.

    Per value of ``by`` (each statement): :func:`clmm_lr_tests` with a random intercept per
    ``subject`` by adaptive quadrature (10 nodes) and :func:`nominal_test`; then, if ``crossed``,
    the same LR tests over all rows with random intercepts per ``subject`` and per ``by``
    (Laplace), as ``by = "all"``.

    Parameters
    ----------
    data : DataFrame
        Long-format responses.
    response, fixed, subject, levels
        As :func:`fit_clmm`.
    by : str
        The dependent-variable column (``statement``).
    crossed : bool
        Whether to fit the crossed model across all values of ``by``.

    Returns
    -------
    ClmmAnalysis
    """
    levels = dict(levels or {})
    for f in fixed:
        levels.setdefault(f, _factor_levels(data, f, None))
    coefficients, lrts, nominals, fits = [], [], [], []
    groups = [(str(value), frame, None) for value, frame in data.groupby(by, sort=False)]
    if crossed:
        groups.append(("all", data, by))
    for name, frame, item in groups:
        tests, fitted = clmm_lr_tests(frame, response=response, fixed=fixed, subject=subject, item=item, levels=levels)
        coefficients.append(fitted["full"].coefficients.assign(by=name))
        lrts.append(tests.assign(by=name))
        if item is None:
            nominals.append(nominal_test(frame, response=response, fixed=fixed, levels=levels).assign(by=name))
        for label, fit in fitted.items():
            sds = fit.random.set_index("group")["sd"]
            fits.append(
                (
                    name,
                    label,
                    fit.method,
                    fit.nagq,
                    fit.loglik,
                    fit.n_params,
                    fit.n_obs,
                    float(sds[subject]),
                    float(sds[item]) if item else np.nan,
                    fit.converged,
                    fit.max_grad,
                    fit.seconds,
                )
            )

    def lead(frames: list[pd.DataFrame], columns: Sequence[str]) -> pd.DataFrame:
        if not frames:
            return pd.DataFrame(columns=["by", *columns])
        return pd.concat(frames, ignore_index=True)[["by", *columns]]

    return ClmmAnalysis(
        coefficients=lead(coefficients, COEFFICIENT_COLUMNS),
        lr_tests=lead(lrts, LR_COLUMNS),
        nominal=lead(nominals, NOMINAL_COLUMNS),
        fits=pd.DataFrame(fits, columns=list(FIT_COLUMNS)),
    )
