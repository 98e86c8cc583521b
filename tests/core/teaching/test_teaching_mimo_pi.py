"""Decentralized PI on the Wood-Berry column: pairing, SIMC tuning, margins, faults."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("control")

from decentral.teaching.mimo_pi import (
    FOPTD,
    WOOD_BERRY,
    WOOD_BERRY_FEED,
    Fault,
    closed_loop_poles,
    dc_gain,
    decentralized_pi,
    fault_outcome,
    loop_at_a_time,
    loop_margins,
    lqgi_controller,
    mimo_state_space,
    plant_frequency_response,
    relative_gain_array,
    simc_pi,
    simulate,
)


@pytest.fixture(scope="module")
def setup():
    plant = mimo_state_space(WOOD_BERRY, WOOD_BERRY_FEED, pade_order=5)
    gains = [simc_pi(WOOD_BERRY[i][i]) for i in range(2)]
    return plant, gains, decentralized_pi(gains), lqgi_controller(plant)


def test_rga_selects_diagonal_pairing() -> None:
    rga = relative_gain_array(dc_gain(WOOD_BERRY))
    assert np.allclose(rga.sum(0), 1.0) and np.allclose(rga.sum(1), 1.0)
    assert rga[0, 0] == pytest.approx(2.0094, abs=1e-4)
    assert rga[0, 1] < 0  # off-diagonal pairing would be a negative relative gain


def test_simc_rule() -> None:
    gains = simc_pi(FOPTD(2.0, 10.0, 1.0))
    assert gains.kc == pytest.approx(10.0 / (2.0 * 2.0))
    assert gains.ti == pytest.approx(8.0)


def test_each_loop_alone_has_simc_margins(setup) -> None:
    _, gains, _, _ = setup
    for i, gain in enumerate(gains):
        element = WOOD_BERRY[i][i]
        m = loop_margins(lambda w, g=gain, e=element: g.freq(w) * e.freq(w))  # exact delay
        assert m.gain_margin > 2.5
        assert m.phase_margin > 45.0


def test_pade_matches_exact_delay_margins(setup) -> None:
    _, gains, _, _ = setup
    import control as ct

    loop = gains[0].tf() * WOOD_BERRY[0][0].tf(5)
    gm, pm, _, _ = ct.margin(loop)
    exact = loop_margins(lambda w: gains[0].freq(w) * WOOD_BERRY[0][0].freq(w))
    assert gm == pytest.approx(exact.gain_margin, rel=0.02)
    assert pm == pytest.approx(exact.phase_margin, rel=0.02)


def test_decentralized_mimo_loop_is_stable_with_margins(setup) -> None:
    plant, _, pi, _ = setup
    assert closed_loop_poles(plant, pi).real.max() < -0.01
    for j in range(2):  # break one loop at a time, the other stays closed (exact delays)
        m = loop_margins(
            lambda w, j=j: loop_at_a_time(
                pi.feedback_freq(w) @ plant_frequency_response(WOOD_BERRY, w), j
            )
        )
        assert m.gain_margin > 1.5
        assert m.phase_margin > 30.0


def test_centralized_lqg_is_stable(setup) -> None:
    plant, _, _, lqg = setup
    assert closed_loop_poles(plant, lqg).real.max() < -0.01


def test_nominal_tracking_is_offset_free(setup) -> None:
    plant, _, pi, lqg = setup
    for ctrl in (pi, lqg):
        outcome = fault_outcome(plant, ctrl, Fault())
        assert outcome.verdict == "stable" and outcome.settled
        assert np.abs(outcome.final_error).max() < 1e-3


def test_actuator_fault_is_confined_to_its_loop_only_for_decentralized(setup) -> None:
    plant, _, pi, lqg = setup
    for channel in range(2):
        healthy = 1 - channel
        dec = fault_outcome(plant, pi, Fault("actuator", channel))
        cen = fault_outcome(plant, lqg, Fault("actuator", channel))
        assert dec.settled and abs(dec.final_error[healthy]) < 1e-3
        assert dec.u_drifting  # the orphaned integrator winds up (pole at 0)
        assert cen.settled and abs(cen.final_error[healthy]) > 1e-2


def test_frozen_sensor_leaves_the_healthy_output_on_target(setup) -> None:
    plant, _, pi, lqg = setup
    for ctrl in (pi, lqg):
        for channel in range(2):
            outcome = fault_outcome(plant, ctrl, Fault("sensor_frozen", channel))
            assert outcome.settled and abs(outcome.final_error[1 - channel]) < 1e-3
            assert abs(outcome.final_error[channel]) > 0.1  # the frozen output is lost


def test_zero_reading_sensor_winds_up_integrators(setup) -> None:
    plant, _, pi, lqg = setup
    for ctrl in (pi, lqg):
        for channel in range(2):
            fault = Fault("sensor_zero", channel)
            outcome = fault_outcome(plant, ctrl, fault)
            assert outcome.verdict == "marginal" and not outcome.settled
            assert abs(outcome.final_error[channel]) > 10.0  # the failed output diverges
            sim = simulate(plant, ctrl, fault)
            tail = sim.y[1 - channel, sim.t >= sim.t[-1] - 50.0]
            assert np.ptp(tail) < 1e-3  # the healthy output settles (with an offset)
