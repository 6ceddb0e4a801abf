"""The sensor and actuator links: quantisation, delay and packet loss (``[link]``).

The channel models are checked against their closed forms (the quantiser's error bound, the
Markov chain's stationary share and mean burst); the loop against what a controller must see
by construction: a user controller records each measurement, and each is compared with the
log's true state of the period it was sent, quantised by hand, or with the one before it on a
lost packet.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import study
from study.errors import StudyError
from study.model.link import link_losses, loss_sequence, quantise
from study.model.scenario import ScenarioError

STEPS = {"x": 0.05, "z": 0.02, "theta": 0.01, "u": 0.005, "w": 0.004, "q": 0.002}


@given(st.floats(-1e3, 1e3), st.floats(1e-4, 10.0))
def test_the_quantiser_rounds_to_a_multiple_within_half_a_step(v, step):
    out = quantise(v, step)
    n = out / step
    assert abs(n - round(n)) < 1e-6  # a multiple of the step (to the division's rounding)
    assert abs(out - v) <= step / 2 * (1 + 1e-9) + 1e-12  # mid-tread: error at most step / 2


def test_the_quantiser_with_step_zero_is_the_identity():
    assert quantise(0.123456789, 0.0) == 0.123456789


def _bursts(flags: np.ndarray) -> np.ndarray:
    edges = np.diff(np.concatenate(([0.0], flags, [0.0])))
    return np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)


@pytest.mark.parametrize("p", [0.05, 0.3])
def test_bernoulli_losses_have_the_share_and_the_geometric_bursts(p):
    n = 200_000
    flags = loss_sequence(p, n, np.random.default_rng(1))
    # the share: 5 binomial standard deviations
    assert abs(flags.mean() - p) < 5 * math.sqrt(p * (1 - p) / n)
    # independent losses: bursts are geometric with mean 1 / (1 - p); 2 % covers its noise
    assert _bursts(flags).mean() == pytest.approx(1 / (1 - p), rel=0.02)


@pytest.mark.parametrize(("p", "burst"), [(0.1, 4.0), (0.3, 10.0)])
def test_gilbert_elliott_losses_have_the_share_and_the_mean_burst_of_l1(p, burst):
    n = 400_000
    flags = loss_sequence(p, n, np.random.default_rng(2), "gilbert-elliott", burst)
    up, down = 1 / burst, p / (burst * (1 - p))
    rho = 1 - up - down  # the chain's autocorrelation at lag 1
    sd = math.sqrt(p * (1 - p) / n * (1 + rho) / (1 - rho))  # of a Markov chain's mean
    assert abs(flags.mean() - p) < 5 * sd
    assert _bursts(flags).mean() == pytest.approx(burst, rel=0.05)  # bursts are geometric


def test_loss_draws_follow_the_seeds_and_the_links_are_independent():
    link = study.load_scenario("paper", {"link.sensor_loss": 0.2, "link.actuator_loss": 0.2}).link
    a, b = link_losses(link, 5000, 7), link_losses(link, 5000, 7)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, link_losses(link, 5000, 8))  # another disturbance seed
    assert not np.array_equal(a[:, 0], a[:, 1])  # two streams, not one copied


class _Recorder:
    name = "recorder"

    def __init__(self) -> None:
        self.seen = []

    def reset(self, setup):
        self.seen.clear()

    def step(self, m):
        self.seen.append(m)
        # a slow pitch-up with a forward push: the state keeps changing, so a held packet shows
        return study.ControlOutput(5.0 + math.sin(m.t), 0.2 * math.cos(3 * m.t))


def _run(overrides: dict, seconds: float = 4.0):
    sets = {"simulation.duration": seconds, **overrides}
    sc = study.load_scenario("paper", sets)
    rec = _Recorder()
    run = study.simulate(sc, rec)
    return run, rec.seen


def _measured(m) -> np.ndarray:
    return np.array([m.x, m.z, m.theta, m.u, m.w, m.q])


def _sent(run, k: int) -> np.ndarray:
    """What the sensor sent in period k: the log's true state, quantised by hand."""
    row = run.log.iloc[k]
    out = []
    for name, step in STEPS.items():
        out.append(step * math.floor(row[name] / step + 0.5))
    return np.array(out)


def test_a_perfect_link_shows_the_controller_the_plant():
    run, seen = _run({})
    for k in (0, 1, 57, 300):
        truth = run.log.iloc[k][list(STEPS)].to_numpy(float)
        np.testing.assert_array_equal(_measured(seen[k]), truth)  # the same numbers: no link


def test_quantised_delayed_and_lost_measurements_are_what_the_link_delivers():
    delay = 3
    sets = {f"link.quant_{k}": v for k, v in STEPS.items()}
    sets |= {"link.delay": delay, "link.sensor_loss": 0.3}
    run, seen = _run(sets)
    lost = run.log.sensor_lost.to_numpy()
    assert 0.2 < lost.mean() < 0.4  # 401 draws at 0.3
    held = delivered = 0
    for k in range(1, len(seen)):
        if lost[k]:
            # a lost packet: the controller holds the last measurement it had
            np.testing.assert_array_equal(_measured(seen[k]), _measured(seen[k - 1]))
            held += 1
        else:
            # the packet sent delay periods ago (before t = 0: the quantised initial state)
            expected = _sent(run, max(k - delay, 0))
            np.testing.assert_allclose(_measured(seen[k]), expected, rtol=0, atol=1e-12)
            delivered += 1
    assert held > 50 and delivered > 200


def test_a_lost_command_leaves_the_last_applied_input():
    run, _ = _run({"link.actuator_loss": 0.4, "link.loss_model": "gilbert-elliott",
                   "link.burst": 5.0})  # fmt: skip
    log = run.log
    lost = log.actuator_lost.to_numpy().astype(bool)
    assert lost.any() and (~lost).any()
    tau, cmd = log.tau_u.to_numpy(), log.tau_u_cmd.to_numpy()
    # paper.toml saturates: a delivered command arrives clipped to (4)
    sent = np.clip(cmd, log.tau_u_min.to_numpy(), log.tau_u_max.to_numpy())
    for k in range(len(log)):
        if lost[k]:
            assert tau[k] == (tau[k - 1] if k > 0 else 0.0)  # held; zero before the first
        else:
            assert tau[k] == sent[k]  # delivered


@pytest.mark.parametrize(
    ("key", "value", "says"),
    [
        ("link.sensor_loss", 1.0, "a probability in [0, 1)"),
        ("link.delay", -1, "an integer >= 0"),
        ("link.delay", 101, "must be <= 100 periods"),
        ("link.burst", 3.0, 'needs link.loss_model = "gilbert-elliott"'),
        ("link.loss_model", "bursty", "one of bernoulli, gilbert-elliott"),
        ("link.quant_u", -0.1, ">= 0"),
    ],
)
def test_bad_link_values_are_refused_by_name(key, value, says):
    with pytest.raises(ScenarioError, match=key.replace(".", r"\.")) as e:
        study.load_scenario("paper", {key: value})
    assert says in str(e.value)


def test_a_gilbert_elliott_share_its_bursts_cannot_make_is_refused():
    # P(G -> B) = 0.9 / (1.5 * 0.1) = 6 > 1: no chain has that share with that mean burst
    sets = {"link.sensor_loss": 0.9, "link.loss_model": "gilbert-elliott", "link.burst": 1.5}
    with pytest.raises(ScenarioError, match="burst must be >= 9"):
        study.load_scenario("paper", sets)


def test_the_continuous_time_loop_refuses_a_sampled_link():
    sc = study.load_scenario("paper", {"link.delay": 2})
    with pytest.raises(StudyError, match=r"\[link\]"):
        study.build_loop(sc, "eso")


def test_the_compiled_and_the_python_loop_apply_the_same_link():
    sets = {f"link.quant_{k}": v for k, v in STEPS.items()}
    sets |= {"link.delay": 2, "link.sensor_loss": 0.2, "link.actuator_loss": 0.1}
    sc = study.load_scenario("paper", {"simulation.duration": 5.0, **sets})
    fast, slow = study.simulate(sc, "proposed"), study.simulate(sc, "proposed", loop="python")
    assert (fast.loop, slow.loop) == ("compiled", "python")
    cols = ["x", "z", "theta", "u", "q", "tau_u", "tau_q", "sensor_lost", "actuator_lost"]
    # the same kernels called one by one: equal to the last bits of 500 periods of rounding
    np.testing.assert_allclose(fast.log[cols], slow.log[cols], rtol=0, atol=1e-9)


def test_the_campaign_rates_bin_by_each_link_parameter_as_counted_by_hand():
    import pandas as pd

    from study.experiments.sensitivity import QUANT_BASE
    from study.report.links import campaign_rates

    n = 8
    loss = np.arange(n) / 10.0  # 0.0 .. 0.7: two equal-count bins split at the median
    rows = {
        "controller": ["proposed"] * n,
        "status": ["ok"] * n,
        "sample.link.sensor_loss": loss,
        "sample.link.actuator_loss": np.zeros(n),
        "sample.link.delay": np.arange(n),
        "p.tracked": [True, True, True, False, True, False, False, False],
        "p.input_bounds_kept": [False] * n,
        "m.input_violations.q.all.largest": [np.nan, 1, 2, 3, 4, 5, 6, 7.0],
    }
    rows |= {f"sample.link.quant_{k}": np.full(n, 2 * b) for k, b in QUANT_BASE.items()}
    out = campaign_rates(pd.DataFrame(rows), bins=2)
    got = out[(out.parameter == "sensor loss (share)") & (out.property == "tracked")]
    assert list(got.n) == [4, 4] and list(got.holds) == [3, 1]  # runs 0-3 and 4-7
    assert list(got.excess_median) == [1.5, 5.5]  # NaN (no breach) counts as 0
    quant = out[out.parameter == "quantisation (x base, mean)"]
    assert quant.n.sum() == 2 * n  # one value (2 x base): one bin, both properties
    assert quant.mid.iloc[0] == pytest.approx(2.0)


def test_a_predicted_measurement_moves_the_last_one_by_1_and_takes_the_eso_speeds():
    run, seen = _run({"link.sensor_loss": 0.3, "link.on_sensor_loss": "predict"})
    lost = run.log.sensor_lost.to_numpy()
    dt = 0.01
    checked = 0
    for k in range(1, len(seen)):
        if not lost[k]:
            continue
        a, b = seen[k - 1], seen[k]
        # (1) by hand, one Euler step of the last measured state; u, q: the ESO's (13)
        assert b.x == pytest.approx(a.x + dt * (a.u * math.cos(a.theta) + a.w * math.sin(a.theta)),
                                    abs=1e-12)  # fmt: skip
        assert b.z == pytest.approx(a.z + dt * (-a.u * math.sin(a.theta) + a.w * math.cos(a.theta)),
                                    abs=1e-12)  # fmt: skip
        assert b.theta == pytest.approx(a.theta + dt * a.q, abs=1e-12)
        assert (b.u, b.w, b.q) == (b.u_hat, a.w, b.q_hat)
        checked += 1
    assert checked > 50


def test_the_3d_campaign_rates_bin_the_four_step_groups_and_the_moment_excess_by_hand():
    import pandas as pd

    from study.report.links import QUANT_BASE_KIND, campaign_rates

    n = 6
    rows = {
        "controller": ["pi"] * n,
        "status": ["ok"] * n,
        "sample.link.sensor_loss": np.zeros(n),
        "sample.link.actuator_loss": np.arange(n) / 10.0,  # two bins: runs 0-2 and 3-5
        "sample.link.delay": np.zeros(n),
        "p.tracked": [True, False, True, True, True, False],
        "p.input_bounds_kept": [True] * n,
        "m.moment_excess": [0.0, 2.0, 4.0, np.nan, 1.0, 3.0],
    }
    # group steps of 1, 2, 3, 6 base resolutions: their mean is 3 in every run
    for mult, k in zip((1, 2, 3, 6), QUANT_BASE_KIND, strict=True):
        rows[f"sample.link.quant_{k}"] = np.full(n, mult * QUANT_BASE_KIND[k])
    out = campaign_rates(pd.DataFrame(rows), bins=2, family="6dof")
    got = out[(out.parameter == "command loss (share)") & (out.property == "tracked")]
    assert list(got.holds) == [2, 2] and list(got.n) == [3, 3]
    assert list(got.excess_median) == [2.0, 1.0]  # NaN counts as 0: [0, 2, 4], [0, 1, 3]
    assert list(got.excess_max) == [4.0, 3.0]
    quant = out[out.parameter == "quantisation (x base, mean)"]
    assert quant.mid.iloc[0] == pytest.approx(3.0)
