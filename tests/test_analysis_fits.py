"""Weibull (004 eq (18)) and Gumbel (seed 000) fits, q_0 and Q_0 against closed forms."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy import integrate, stats

from granulab.analysis import (
    AnalysisInputError,
    cumulative,
    gumbel_cdf,
    gumbel_fit,
    gumbel_pdf,
    number_density,
    weibull_cdf,
    weibull_fit,
    weibull_mean,
    weibull_pdf,
)

N_SAMPLES = 10_000
# 004 table 4, u = 2 u_mf
A_TABLE4, B_TABLE4 = 0.09, 2.05


def test_weibull_pdf_cdf_closed_forms():
    a, b = A_TABLE4, B_TABLE4
    # at t = a: q0 = b a^-b a^(b-1) e^-1 = (b / a) / e ; Q0 = 1 - 1/e  (004 eq (18))
    assert weibull_pdf(a, a, b) == pytest.approx(b / a / math.e, rel=1e-14)
    assert weibull_cdf(a, a, b) == pytest.approx(1.0 - 1.0 / math.e, rel=1e-14)
    t = np.array([0.0, 0.01, 0.05, 0.2, 0.5])
    # eq (18) written out term by term
    hand = b * a ** -b * t ** (b - 1) * np.exp(-(t / a) ** b)
    np.testing.assert_allclose(weibull_pdf(t, a, b), hand, rtol=1e-14, atol=0)
    np.testing.assert_allclose(weibull_pdf(t, a, b), stats.weibull_min.pdf(t, b, scale=a), rtol=1e-12)
    assert weibull_pdf(-1.0, a, b) == 0.0 and weibull_cdf(-1.0, a, b) == 0.0
    # normalised, and its mean is a Gamma(1 + 1/b) (quad: relative error ~1e-10)
    assert integrate.quad(lambda s: weibull_pdf(s, a, b), 0, np.inf)[0] == pytest.approx(1.0, rel=1e-8)
    mean = integrate.quad(lambda s: s * weibull_pdf(s, a, b), 0, np.inf)[0]
    assert weibull_mean(a, b) == pytest.approx(mean, rel=1e-8)
    # 004 table 4's (a, b) give a mean of 0.0797 s, not the tabulated 0.0524 s (docstring)
    assert weibull_mean(a, b) == pytest.approx(0.0797, abs=5e-5)


def test_weibull_fit_recovers_parameters():
    rng = np.random.default_rng(20240518)
    samples = A_TABLE4 * rng.weibull(B_TABLE4, N_SAMPLES)
    fit = weibull_fit(samples)
    # Asymptotic MLE standard errors (Fisher information of the Weibull):
    #   var(b_hat) = 6 b^2 / (pi^2 n)         -> relative SE sqrt(6)/pi/sqrt(n) = 0.78 %
    #   var(a_hat) = 1.109 a^2 / (b^2 n)      -> relative SE 1.053/(b sqrt(n)) = 0.51 %
    # for n = 1e4, b = 2.05; 2 % is 2.6 and 3.9 standard errors (fixed seed).
    assert fit.b == pytest.approx(B_TABLE4, rel=0.02)
    assert fit.a == pytest.approx(A_TABLE4, rel=0.02)
    assert fit.n == N_SAMPLES
    # KS distance of a correct model ~ 0.87/sqrt(n) = 0.0087 on average; 0.02 ~ p = 1e-3
    assert 0.0 < fit.ks_statistic < 0.02
    # same estimator as scipy (its optimiser stops ~1e-5 short of the root)
    b_sp, _, a_sp = stats.weibull_min.fit(samples, floc=0)
    assert fit.b == pytest.approx(b_sp, rel=1e-4) and fit.a == pytest.approx(a_sp, rel=1e-4)
    # the profile equation is solved: d lnL/db = 0 at (a, b)
    t = samples
    dlnl_db = t.size / fit.b + np.log(t / fit.a).sum() - ((t / fit.a) ** fit.b * np.log(t / fit.a)).sum()
    assert abs(dlnl_db) < 1e-6 * t.size
    assert json.loads(json.dumps(fit._asdict()))["a"] == fit.a


def test_weibull_fit_rejects_bad_samples():
    with pytest.raises(AnalysisInputError):
        weibull_fit([0.1, 0.1, 0.1])
    with pytest.raises(AnalysisInputError):
        weibull_fit([0.1, -0.2, 0.3])
    with pytest.raises(AnalysisInputError):
        weibull_fit([0.1])


@pytest.mark.parametrize("kind", ["max", "min"])
def test_gumbel_pdf_cdf_closed_forms(kind):
    mu, beta = 0.5, 0.1
    # at x = mu (the mode): f = e^-1 / beta for both forms; F = e^-1 (max), 1 - e^-1 (min)
    assert gumbel_pdf(mu, mu, beta, kind) == pytest.approx(1.0 / (math.e * beta), rel=1e-14)
    want_cdf = 1.0 / math.e if kind == "max" else 1.0 - 1.0 / math.e
    assert gumbel_cdf(mu, mu, beta, kind) == pytest.approx(want_cdf, rel=1e-14)
    x = np.linspace(-0.2, 1.5, 9)
    ref = stats.gumbel_r if kind == "max" else stats.gumbel_l
    np.testing.assert_allclose(gumbel_pdf(x, mu, beta, kind), ref.pdf(x, loc=mu, scale=beta), rtol=1e-12, atol=1e-300)
    np.testing.assert_allclose(gumbel_cdf(x, mu, beta, kind), ref.cdf(x, loc=mu, scale=beta), rtol=1e-12, atol=1e-300)
    assert integrate.quad(lambda s: gumbel_pdf(s, mu, beta, kind), -np.inf, np.inf)[0] == pytest.approx(1.0, rel=1e-8)
    with pytest.raises(AnalysisInputError):
        gumbel_pdf(0.0, mu, beta, "middle")


@pytest.mark.parametrize("kind", ["max", "min"])
def test_gumbel_fit_recovers_parameters(kind):
    mu, beta = 0.5, 0.1          # a particle speed distribution [m/s]
    rng = np.random.default_rng(20240518)
    g = rng.gumbel(0.0, beta, N_SAMPLES)                 # max-Gumbel about 0
    samples = mu + g if kind == "max" else mu - g        # min-Gumbel: mirror image
    fit = gumbel_fit(samples, kind)
    # MLE standard errors: var(beta_hat) = 0.608 beta^2/n -> 0.78 % of beta;
    # var(mu_hat) = 1.109 beta^2/n -> 1.05e-3 m/s = 0.21 % of mu (n = 1e4): 2 % is > 2.5 SE.
    assert fit.beta == pytest.approx(beta, rel=0.02)
    assert fit.mu == pytest.approx(mu, rel=0.02)
    assert fit.kind == kind and fit.n == N_SAMPLES
    assert 0.0 < fit.ks_statistic < 0.02
    ref = stats.gumbel_r if kind == "max" else stats.gumbel_l
    mu_sp, beta_sp = ref.fit(samples)
    assert fit.mu == pytest.approx(mu_sp, rel=1e-7) and fit.beta == pytest.approx(beta_sp, rel=1e-7)
    # a right-skewed sample fits the max form better than the min form (seed 000: Gumbel
    # max vs min tells the skew)
    other = gumbel_fit(samples, "min" if kind == "max" else "max")
    assert fit.ks_statistic < other.ks_statistic


def test_number_density_and_cumulative():
    samples = [0.1, 0.2, 0.2, 0.7, 1.7]                 # 1.7 lies outside the edges
    centres, q0 = number_density(samples, bins=[0.0, 0.5, 1.0])
    np.testing.assert_allclose(centres, [0.25, 0.75])
    # 4 samples inside: counts (3, 1), width 0.5: q0 = count / (4 * 0.5)
    np.testing.assert_allclose(q0, [1.5, 0.5], rtol=1e-15)
    assert (q0 * 0.5).sum() == pytest.approx(1.0, rel=1e-15)
    centres, q0 = number_density(np.linspace(0.0, 1.0, 11), bins=4)
    np.testing.assert_allclose(centres, [0.125, 0.375, 0.625, 0.875])
    # 11 points in [0,1], bins [0,.25) [.25,.5) [.5,.75) [.75,1]: counts 3, 2, 3, 3
    np.testing.assert_allclose(q0, np.array([3, 2, 3, 3]) / (11 * 0.25), rtol=1e-14)
    x, Q0 = cumulative([3.0, 1.0, 2.0])
    np.testing.assert_array_equal(x, [1.0, 2.0, 3.0])
    np.testing.assert_allclose(Q0, [1 / 3, 2 / 3, 1.0], rtol=1e-15)
