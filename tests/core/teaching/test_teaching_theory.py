"""The theory the tutorials state exactly: DIC, Niederlinski, fixed modes, disk margins,
the fault classes, and Proposition 1's parameter-sharing hypothesis."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("control")

from decentral.teaching import decentralized_theory as dt
from decentral.teaching import mimo_pi as mp


@pytest.fixture(scope="module")
def loop():
    gains = [mp.simc_pi(mp.WOOD_BERRY[i][i]) for i in range(2)]
    pi = mp.decentralized_pi(gains)
    w = np.logspace(-4, 2, 2000)
    return gains, w, pi.feedback_freq(w) @ mp.plant_frequency_response(mp.WOOD_BERRY, w)


def test_diagonal_pairing_is_dic_and_the_other_is_not() -> None:
    gain = mp.dc_gain(mp.WOOD_BERRY)
    good, bad = dt.dic_check(gain), dt.dic_check(gain[:, ::-1])
    assert good.niederlinski == pytest.approx(0.4977, abs=1e-4) and good.dic
    assert good.rga_diagonal[0] == pytest.approx(2.0094, abs=1e-4)
    assert bad.niederlinski == pytest.approx(-0.9907, abs=1e-4) and not bad.dic
    assert bad.rga_diagonal[0] == pytest.approx(-1.0094, abs=1e-4)


def test_negative_rga_pairing_keeps_an_unstable_pole_under_detuning() -> None:
    swapped = dt.paired(mp.WOOD_BERRY, (1, 0))
    for i in range(2):  # each SIMC loop alone is stable with SIMC's margins
        g, e = mp.simc_pi(swapped[i][i]), swapped[i][i]
        assert mp.loop_margins(lambda w, g=g, e=e: g.freq(w) * e.freq(w)).gain_margin > 3
    assert dt.detuned_pole(swapped, 1.0) == pytest.approx(0.0502, abs=1e-4)
    assert all(dt.detuned_pole(swapped, f) > 0 for f in (0.5, 0.2, 0.05))
    assert dt.detuned_pole(mp.WOOD_BERRY, 1.0) < 0


def test_fixed_mode_example() -> None:
    ex = dt.FIXED_MODE_EXAMPLE
    assert dt.decentralized_fixed_modes(ex.A, ex.b, ex.c) == [1.0]
    central_b, central_c = [np.column_stack(ex.b)], [np.vstack(ex.c)]
    assert dt.decentralized_fixed_modes(ex.A, central_b, central_c) == []
    rng = np.random.default_rng(0)
    for k in rng.normal(scale=10.0, size=(50, 2)):
        assert np.isclose(np.linalg.eigvals(ex.closed_loop(np.diag(k))), 1.0).any()
    assert np.linalg.eigvals(ex.closed_loop([[0.0, -3.0], [0.0, 0.0]])).real.max() < 0


def test_simultaneous_disk_margin_is_below_loop_at_a_time(loop) -> None:
    _gains, w, open_loop = loop
    alpha, _ = dt.multiloop_disk_margin(open_loop, w)
    per_loop = [dt.disk_margin(mp.loop_at_a_time(open_loop, j)) for j in range(2)]
    assert alpha == pytest.approx(0.351, abs=2e-3)
    assert per_loop == pytest.approx([0.706, 0.509], abs=2e-3)
    assert dt.disk_margin_phase(alpha) == pytest.approx(19.9, abs=0.2)
    m = np.array([[0.3, 2.0], [0.01, 0.2]])  # mu <= sigma_max, >= spectral radius
    assert max(abs(np.linalg.eigvals(m))) - 1e-9 <= dt.mu_diagonal(m) <= np.linalg.norm(m, 2)


def test_closing_the_other_loop_raises_loop_2s_phase_margin(loop) -> None:
    gains, _, _ = loop
    pi = mp.decentralized_pi(gains)
    e = mp.WOOD_BERRY[1][1]
    alone = mp.loop_margins(lambda w: gains[1].freq(w) * e.freq(w))
    closed = mp.loop_margins(
        lambda w: mp.loop_at_a_time(
            pi.feedback_freq(w) @ mp.plant_frequency_response(mp.WOOD_BERRY, w), 1
        )
    )
    assert alone.phase_margin == pytest.approx(61.35, abs=0.05)
    assert closed.phase_margin == pytest.approx(97.99, abs=0.05)
    assert closed.gain_margin < alone.gain_margin


def test_marginal_splits_into_ramping_input_and_diverging_output() -> None:
    plant = mp.mimo_state_space(mp.WOOD_BERRY, mp.WOOD_BERRY_FEED, pade_order=5)
    pi = mp.decentralized_pi([mp.simc_pi(mp.WOOD_BERRY[i][i]) for i in range(2)])
    classes = {}
    for fault in (mp.Fault("actuator", 0), mp.Fault("sensor_zero", 0)):
        sim = mp.simulate(plant, pi, fault)
        out = mp.fault_outcome(plant, pi, fault, sim=sim)
        assert out.verdict == "marginal"
        classes[fault.kind] = dt.fault_class(out, sim, mp.Scenario().t_fault)
    assert classes == {
        "actuator": "marginal: input ramps, outputs bounded",
        "sensor_zero": "marginal: output diverges",
    }


def test_copied_trunk_drifts_tied_trunk_does_not() -> None:
    torch = pytest.importorskip("torch")
    from decentral.teaching import pg_hypotheses as ph
    from decentral.teaching import policy_gradient as pg

    torch.manual_seed(0)
    central = pg.CentralGaussianPolicy(10, [2, 3, 1]).double()
    batch = pg.random_batch(central, 10, 1024, seed=1)
    copied = ph.sgd_drift(central, batch, steps=5, lr=0.05).max_abs_log_prob_gap
    tied = ph.sgd_drift(central, batch, steps=5, lr=0.05, sharing="tied").max_abs_log_prob_gap
    assert copied[0] < 1e-12 and copied[-1] == pytest.approx(0.0359, abs=5e-4)
    assert max(tied) < 1e-12
