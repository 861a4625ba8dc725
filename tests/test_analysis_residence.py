"""Spray-zone passes (004 section 3, table 4), accumulated residence (002 section 4.2) and
compartment transfers (002 Fig 4.9) against analytic paths and hand-made tables."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from granulab.analysis import (
    AnalysisInputError,
    accumulated_residence,
    accumulated_residence_histogram,
    compartment_counts_and_fluxes,
    crossing_lengths,
    pass_statistics,
    passes_from_trajectory,
    residence_times,
    weibull_fit,
)
from granulab.geometry.regions import FrustumRegion

# Spray cone: apex at the top (the nozzle) at z = Z_APEX, opening downwards with
# half-angle ALPHA over height H; depth below the apex s = Z_APEX - z.
Z_APEX, H, ALPHA = 0.3, 0.1, math.radians(20.0)
TAN = math.tan(ALPHA)


def cone_contains(points):
    p = np.asarray(points, dtype=np.float64)
    s = Z_APEX - p[:, 2]
    rho2 = p[:, 0] ** 2 + p[:, 1] ** 2
    return (s >= 0.0) & (s <= H) & (rho2 <= (s * TAN) ** 2)


DT, N_T = 0.002, 101
TIMES = np.arange(N_T) * DT                       # 0 .. 0.2 s


def straight(x0, v):
    """Positions (T, 3) of a constant-velocity path x0 + v t."""
    return np.asarray(x0, float)[None, :] + TIMES[:, None] * np.asarray(v, float)[None, :]


def cone_paths():
    """Paths with their analytic passes [(t_in, t_out, length)] from line-cone intersection."""
    paths, passes = [], []
    # P0 horizontal chord at depth s0, offset b from the axis, speed u along x:
    # cone radius R = s0 tan(alpha), half chord c = sqrt(R^2 - b^2); x from -0.04
    s0, b, u = 0.06, 0.01, 0.5
    c = math.sqrt((s0 * TAN) ** 2 - b * b)
    paths.append(straight([-0.04, b, Z_APEX - s0], [u, 0, 0]))
    passes.append([((0.04 - c) / u, (0.04 + c) / u, 2 * c)])
    # P1 down the axis through the apex to the base: length H, time H / w
    z0, w = Z_APEX + 0.0213, 1.0
    paths.append(straight([0, 0, z0], [0, 0, -w]))
    passes.append([((z0 - Z_APEX) / w, (z0 - Z_APEX + H) / w, H)])
    # P2 vertical at radius b: enters at depth b / tan(alpha), leaves through the base
    b, w, z0 = 0.02, 0.8, 0.31
    s_in = b / TAN
    paths.append(straight([b, 0, z0], [0, 0, -w]))
    passes.append([((z0 - (Z_APEX - s_in)) / w, (z0 - (Z_APEX - H)) / w, H - s_in)])
    # P3 slanted in the xz-plane (the cone's section is |x| <= s tan(alpha)): x = x0 + vx t,
    # s = s0 + vs t, enters on the left flank x = -s tan, leaves on the right x = s tan
    x0, s0, vx, vs = -0.05, 0.02, 0.6, 0.15
    t_in = (-s0 * TAN - x0) / (vx + vs * TAN)
    t_out = (s0 * TAN - x0) / (vx - vs * TAN)
    assert s0 + vs * t_out < H                          # leaves through the flank
    paths.append(straight([x0, 0, Z_APEX - s0], [vx, 0, -vs]))
    passes.append([(t_in, t_out, math.hypot(vx, vs) * (t_out - t_in))])
    # P4 inside at t = 0 (depth 0.05, on the axis), leaves sideways at t = R / u
    u, R = 0.3, 0.05 * TAN
    paths.append(straight([0, 0, Z_APEX - 0.05], [u, 0, 0]))
    passes.append([(0.0, R / u, R)])                    # only with count_initial
    # P5 enters at depth 0.08 and is still inside at the end: an open pass
    u, R = 0.05, 0.08 * TAN
    paths.append(straight([-0.03, 0, Z_APEX - 0.08], [u, 0, 0]))
    passes.append([((0.03 - R) / u, None, None)])
    # P6 crosses at depth 0.05, turns at t = 0.1 s outside the cone (x = 0.02) and
    # crosses back: two passes
    u, R = 0.5, 0.05 * TAN
    x = np.where(TIMES <= 0.1, -0.03 + u * TIMES, 0.02 - u * (TIMES - 0.1))
    paths.append(np.stack([x, np.zeros(N_T), np.full(N_T, Z_APEX - 0.05)], axis=1))
    passes.append([((0.03 - R) / u, (0.03 + R) / u, 2 * R),
                   (0.1 + (0.02 - R) / u, 0.1 + (0.02 + R) / u, 2 * R)])
    return np.stack(paths, axis=1), passes


PIDS = np.array([100, 101, 102, 103, 104, 105, 106])


def expected_closed(passes, count_initial):
    rows = []
    for i, plist in enumerate(passes):
        for t_in, t_out, length in plist:
            if t_out is None or (i == 4 and not count_initial):
                continue
            rows.append((PIDS[i], t_in, t_out, length))
    return rows


@pytest.mark.parametrize("count_initial", [False, True])
def test_passes_through_cone_exact(count_initial):
    positions, passes = cone_paths()
    table = passes_from_trajectory(TIMES, positions, cone_contains, pids=PIDS, count_initial=count_initial)
    rows = expected_closed(passes, count_initial)
    np.testing.assert_array_equal(table["pid"], [r[0] for r in rows])
    # bisection to 2^-51 of a 2 ms segment (~1e-18 s) and round-off in the cone test
    # (~1e-16 relative) leave errors far below 1e-9 relative
    np.testing.assert_allclose(table["t_in"], [r[1] for r in rows], rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(table["t_out"], [r[2] for r in rows], rtol=1e-9)
    np.testing.assert_allclose(crossing_lengths(table), [r[3] for r in rows], rtol=1e-9)
    np.testing.assert_allclose(residence_times(table), [r[2] - r[1] for r in rows], rtol=1e-9)
    # entry and exit points lie on the path at the crossing times
    for row, x_in, _x_out in zip(rows, table["x_in"], table["x_out"]):
        i = int(np.nonzero(PIDS == row[0])[0][0])
        np.testing.assert_allclose(x_in, [np.interp(row[1], TIMES, positions[:, i, d]) for d in range(3)],
                                   rtol=1e-9, atol=1e-12)
    # P5's pass is open at the end, entered at (0.03 - R)/u
    op = table["open_passes"]
    np.testing.assert_array_equal(op["pid"], [105])
    np.testing.assert_allclose(op["t_in"], [passes[5][0][0]], rtol=1e-9)


def test_cone_region_of_the_geometry_module_gives_the_same_passes():
    positions, passes = cone_paths()
    cone = FrustumRegion.spray_cone([0, 0, Z_APEX], [0, 0, -1], ALPHA, H)
    a = passes_from_trajectory(TIMES, positions, cone.contains, pids=PIDS)
    b = passes_from_trajectory(TIMES, positions, cone_contains, pids=PIDS)
    np.testing.assert_array_equal(a["pid"], b["pid"])
    np.testing.assert_allclose(a["t_out"], b["t_out"], rtol=1e-12)


def test_reentry_gives_two_passes_and_recirculation_time():
    positions, passes = cone_paths()
    table = passes_from_trajectory(TIMES, positions[:, 6:7], cone_contains)
    (ti1, to1, _), (ti2, to2, _) = passes[6]
    np.testing.assert_allclose(table["t_in"], [ti1, ti2], rtol=1e-9)
    np.testing.assert_allclose(table["t_out"], [to1, to2], rtol=1e-9)
    stats = pass_statistics(table, duration=0.2, n_particles=1)
    assert stats["n_passes"] == 2
    # re-circulation = successive entries; drying-zone time = leave -> re-enter
    assert stats["recirculation_time_mean"] == pytest.approx(ti2 - ti1, rel=1e-9)
    assert stats["drying_time_mean"] == pytest.approx(ti2 - to1, rel=1e-9)


def test_pass_statistics_hand_table():
    dx = np.array([[0.03, 0.04, 0.0], [0.0, 0.0, 0.01], [0.006, 0.0, 0.008], [0.012, 0.016, 0.0], [0, 0.1, 0]])
    x_in = np.arange(15, dtype=float).reshape(5, 3) * 0.01
    table = {"pid": [0, 1, 0, 2, 1], "t_in": [1.0, 2.0, 5.0, 3.0, 8.0],
             "t_out": [1.1, 2.3, 5.2, 3.05, 8.15], "x_in": x_in, "x_out": x_in + dx}
    s = pass_statistics(table, duration=10.0, n_particles=4)
    tau = np.array([0.1, 0.3, 0.2, 0.05, 0.15])          # t_out - t_in
    assert s["n_passes"] == 5
    assert s["pass_rate"] == pytest.approx(0.5, rel=1e-15)                     # 5 / 10 s
    assert s["passes_per_particle_per_second"] == pytest.approx(0.125, rel=1e-15)
    assert s["tau_alpha_mean"] == pytest.approx(0.16, rel=1e-12)
    assert s["tau_alpha_max"] == pytest.approx(0.3, rel=1e-12)
    assert s["tau_alpha_std"] == pytest.approx(math.sqrt(0.037 / 5), rel=1e-12)   # sum of squared deviations 0.037
    assert s["l_alpha_mean"] == pytest.approx((0.05 + 0.01 + 0.01 + 0.02 + 0.1) / 5, rel=1e-12)
    assert s["l_alpha_max"] == pytest.approx(0.1, rel=1e-12)
    # particle 0: entries 1.0, 5.0; particle 1: 2.0, 8.0 -> (4 + 6) / 2
    assert s["recirculation_time_mean"] == pytest.approx(5.0, rel=1e-12)
    assert s["drying_time_mean"] == pytest.approx(((5.0 - 1.1) + (8.0 - 2.3)) / 2, rel=1e-12)
    assert s["recirculation_time_from_rate"] == pytest.approx(8.0, rel=1e-12)      # 4 / 0.5
    assert s["drying_time_from_rate"] == pytest.approx(8.0 - 0.16, rel=1e-12)
    assert s["spray_zone_fraction"] == pytest.approx(0.16 * 0.5 / 4, rel=1e-12)
    fit = weibull_fit(tau)
    assert s["weibull_a"] == pytest.approx(fit.a, rel=1e-12) and s["weibull_b"] == pytest.approx(fit.b, rel=1e-12)
    assert json.loads(json.dumps(s))["n_passes"] == 5


def test_pass_statistics_reproduce_table4_relations():
    # 004 table 4 (u = 2 u_mf): 1707 passes/s, tau_alpha 0.0524 s, 100 000 particles
    n = 1707
    table = {"pid": np.arange(n), "t_in": np.linspace(0.0, 0.9, n), "x_in": np.zeros((n, 3)),
             "x_out": np.tile([0.0, 0.0, 0.0307], (n, 1))}
    table["t_out"] = table["t_in"] + 0.0524
    s = pass_statistics(table, duration=1.0, n_particles=100_000)
    # tau_re = N_p / N_alpha = 58.58 s (table: 58.5 s); alpha = tau N_alpha / N_p = 8.94e-4 (8.9e-4)
    assert s["recirculation_time_from_rate"] == pytest.approx(58.5, rel=2e-3)
    assert s["spray_zone_fraction"] == pytest.approx(8.9e-4, rel=6e-3)
    assert s["l_alpha_mean"] == pytest.approx(0.0307, rel=1e-12)
    # one pass per particle: no successive entries; equal residence times: no Weibull fit
    assert math.isnan(s["recirculation_time_mean"]) and math.isnan(s["weibull_b"])


def test_batch_standard_errors_match_the_sampling_error_of_independent_passes():
    # Passes as a Poisson stream (rate 1700 1/s, as 004 table 4's N_alpha) with exponential
    # residence times (mean 0.05 s) over 10 s: for independent passes the standard error of
    # the mean is sigma / sqrt(n) and that of alpha = sum tau / (N_p T) is
    # sqrt(rate E[tau^2] / T) / N_p (compound Poisson: Var(sum tau) = rate T E[tau^2]).
    # The batch-means estimate with B = 20 blocks is itself uncertain by about
    # 1 / sqrt(2 (B - 1)) = 16 %: asserted within 50 % over each of 5 seeds, and the lag-1
    # correlation of independent blocks near 0 (|r| < 0.6, its spread being ~ 1 / sqrt(B)).
    from granulab.analysis import batch_standard_errors

    rate, t_end, mean, n_p = 1700.0, 10.0, 0.05, 100_000
    for seed in range(5):
        rng = np.random.default_rng(seed)
        n = rng.poisson(rate * t_end)
        t_in = np.sort(rng.uniform(0.0, t_end, n))
        tau = rng.exponential(mean, n)
        table = {"pid": np.arange(n), "t_in": t_in, "t_out": t_in + tau,
                 "x_in": np.zeros((n, 3)), "x_out": np.zeros((n, 3))}
        out = batch_standard_errors(table, 0.0, t_end, n_p, batches=20)
        assert out["batches"] == 20 and out["batch_length"] == pytest.approx(0.5)
        assert out["tau_alpha_se"] == pytest.approx(tau.std() / np.sqrt(n), rel=0.5)
        alpha_se = np.sqrt(rate * 2.0 * mean ** 2 / t_end) / n_p   # E[tau^2] = 2 mean^2
        assert out["alpha_se"] == pytest.approx(alpha_se, rel=0.5)
        assert abs(out["tau_alpha_batch_lag1"]) < 0.6 and abs(out["alpha_batch_lag1"]) < 0.6
    with pytest.raises(AnalysisInputError, match="batches must be >= 2"):
        batch_standard_errors(table, 0.0, t_end, n_p, batches=1)
    with pytest.raises(AnalysisInputError, match="window"):
        batch_standard_errors(table, 1.0, 1.0, n_p)
    one = {k: v[:1] for k, v in table.items()}
    assert math.isnan(batch_standard_errors(one, 0.0, t_end, n_p)["tau_alpha_se"])


def test_pass_table_errors():
    with pytest.raises(AnalysisInputError):
        pass_statistics({"pid": [0], "t_in": [1.0], "t_out": [0.5], "x_in": [[0, 0, 0]], "x_out": [[0, 0, 0]]}, 1.0, 1)
    with pytest.raises(AnalysisInputError):
        pass_statistics({"pid": [0]}, 1.0, 1)
    with pytest.raises(AnalysisInputError):
        passes_from_trajectory(TIMES, np.zeros((N_T, 2, 3)), lambda p: np.ones(3, bool))


def test_accumulated_residence_hand_series():
    times = [0.0, 1.0, 2.0]
    zone = np.array([[0.0, 0.0, 0.0, 0.0],
                     [0.0, 0.1, 0.0, 0.3],
                     [0.2, 0.1, 0.4, 0.3]])
    r = accumulated_residence(times, zone)
    np.testing.assert_allclose(r["fraction_never_entered"], [1.0, 0.5, 0.0])
    np.testing.assert_allclose(r["mean"], [0.0, 0.1, 0.25], rtol=1e-14)
    # population std: t=1: deviations (-0.1, 0, -0.1, 0.2) -> sqrt(0.06/4); t=2: (-.05,-.15,.15,.05) -> sqrt(0.05/4)
    np.testing.assert_allclose(r["std"], [0.0, math.sqrt(0.06 / 4), math.sqrt(0.05 / 4)], rtol=1e-12)
    assert math.isnan(r["cv"][0])
    np.testing.assert_allclose(r["cv"][1:], [math.sqrt(0.015) / 0.1, math.sqrt(0.0125) / 0.25], rtol=1e-12)
    centres, frac = accumulated_residence_histogram(zone[1], [0.0, 0.05, 0.2, 0.5])
    np.testing.assert_allclose(centres, [0.025, 0.125, 0.35])
    np.testing.assert_allclose(frac, [0.5, 0.25, 0.25])        # 2 never entered, 0.1, 0.3
    with pytest.raises(AnalysisInputError):
        accumulated_residence(times, -zone)


def test_compartment_counts_and_transfers_hand_series():
    times = [0.0, 0.005, 0.010, 0.015]
    # particle 3 is inserted at the second sample (-1 before); 0 = bottom, 1 = top
    comp = np.array([[0, 0, 1, -1],
                     [0, 1, 1, 0],
                     [1, 1, 0, 0],
                     [1, 0, 0, 1]])
    speed = np.array([[1.0, 2.0, 3.0, 0.0],
                      [1.0, 2.0, 4.0, 5.0],
                      [1.0, 2.0, 3.0, 4.0],
                      [1.0, 2.0, 3.0, 4.0]])
    r = compartment_counts_and_fluxes(times, comp, 2, fields={"speed": speed})
    np.testing.assert_array_equal(r["counts"], [[2, 1], [2, 2], [2, 2], [2, 2]])
    # 0->1: particle 1 at k=1, particle 0 at k=2, particle 3 at k=3; 1->0: particle 2 at k=2, particle 1 at k=3
    np.testing.assert_array_equal(r["transfers"][:, 0, 1], [1, 1, 1])
    np.testing.assert_array_equal(r["transfers"][:, 1, 0], [0, 1, 1])
    np.testing.assert_array_equal(r["transfers_total"], [[0, 3], [2, 0]])
    np.testing.assert_allclose(r["transfer_rate"], [[0, 3 / 0.015], [2 / 0.015, 0]], rtol=1e-12)
    np.testing.assert_allclose(r["net_rate"][0, 1], 1 / 0.015, rtol=1e-12)
    np.testing.assert_allclose(r["mean_speed"], [[1.5, 3.0], [3.0, 3.0], [3.5, 1.5], [2.5, 2.5]], rtol=1e-15)
