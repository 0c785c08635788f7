"""Tests for multiswipt.physics: the sanity figures of docs/MODEL.md, the beam edge, and properties.

Reference values are recomputed here from the formulas with the ``math`` module (scalar, written
independently of the vectorised code); the functions must match them to 1e-6 relative, and the
rounded table of docs/MODEL.md must match the reference to its printed precision.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from multiswipt import physics as ph
from multiswipt.config import PhysicsConfig

P = PhysicsConfig()
NOISE_W = ph.noise_power_w(P.bandwidth_hz, P.noise_density_dbm_per_hz)
PROFILE = settings(max_examples=60, deadline=None)


# ------------------------------------------------------------------------------ reference model
def ref_path_loss_db(d: float, h: float = P.altitude_m) -> float:
    r = math.sqrt(d * d + h * h)
    theta = 90.0 if d == 0 else math.degrees(math.atan(h / d))
    p_los = 1.0 / (1.0 + 4.88 * math.exp(-0.43 * (theta - 4.88)))
    return 20 * math.log10(4 * math.pi * 2.4e9 * r / 3e8) + p_los * 0.1 + (1 - p_los) * 21.0


def ref_link(d: float, h: float = P.altitude_m, beta: float = math.pi / 6) -> dict[str, float]:
    """Rates (bit/s) and harvest rate (W) of a terminal at horizontal distance d."""
    g = 10 ** (-ref_path_loss_db(d, h) / 10)
    ant = 2.28 / beta**2 if d <= h * math.tan(beta) else 0.0
    noise = 10 ** ((-174 - 30) / 10) * 1e6
    down = 1e6 * math.log2(1 + (1 - 0.8) * g * 40.0 * ant / noise)
    up = 1e6 * math.log2(1 + 0.1 * g * ant / noise)
    p_in = 0.8 * 40.0 * g * ant
    omega = 1 / (1 + math.exp(150 * 0.014))
    harvest = (0.024 / (1 + math.exp(-150 * (p_in - 0.014))) - 0.024 * omega) / (1 - omega)
    return {"loss_db": ref_path_loss_db(d, h), "down": down, "up": up, "harvest": harvest}


def ref_propulsion_w(v: float) -> float:
    """Zeng, Xu & Zhang (2019) rotary-wing power, in the textbook form."""
    v0 = 4.03
    induced = 88.63 * math.sqrt(math.sqrt(1 + v**4 / (4 * v0**4)) - v**2 / (2 * v0**2))
    return 79.86 * (1 + 3 * v**2 / 120.0**2) + induced + 0.5 * 0.6 * 1.225 * 0.05 * 0.503 * v**3


def link(d, h: float = P.altitude_m, beta: float = P.beamwidth_rad) -> dict[str, np.ndarray]:
    """The library's figures at horizontal distance(s) d."""
    loss = ph.path_loss_db(d, h, P.carrier_hz, P.los_a, P.los_b, P.eta_los_db, P.eta_nlos_db)
    g = ph.channel_gain(loss)
    ant = ph.antenna_gain(d, h, beta, P.antenna_gain_constant)
    down = ph.downlink_rate_bps(
        g, ant, P.uav_transmit_power_w, P.power_split, NOISE_W, P.bandwidth_hz
    )
    up = ph.uplink_rate_bps(g, ant, P.terminal_transmit_power_w, NOISE_W, P.bandwidth_hz)
    p_in = ph.harvested_input_power_w(g, ant, P.uav_transmit_power_w, P.power_split)
    harvest = ph.harvest_power_w(p_in, P.harvest_max_w, P.harvest_a, P.harvest_b_w)
    return {
        "loss_db": loss,
        "gain": g,
        "ant": ant,
        "down": down,
        "up": up,
        "p_in": p_in,
        "harvest": harvest,
    }


def propulsion(v) -> np.ndarray:
    return ph.propulsion_power_w(
        v,
        P.blade_power_w,
        P.induced_power_w,
        P.tip_speed_mps,
        P.hover_induced_velocity_mps,
        P.fuselage_drag_ratio,
        P.air_density_kg_m3,
        P.rotor_solidity,
        P.rotor_disc_area_m2,
    )


# ------------------------------------------------------------------------------ sanity figures
# docs/MODEL.md, section 7: distance (m), path loss (dB), R_down (Mbit/s), R_up (Mbit/s),
# harvest (uW).
TABLE = [
    (0.0, 54.125, 35.91, 29.59, 429.32),
    (1.0, 54.296, 35.86, 29.53, 411.86),
    (2.0, 54.770, 35.70, 29.38, 367.06),
    (2.88, 55.370, 35.50, 29.18, 317.59),
]


@pytest.mark.parametrize(("d", "loss", "down", "up", "harvest"), TABLE)
def test_table_matches_the_formulas(d, loss, down, up, harvest):
    ref = ref_link(d)
    assert round(ref["loss_db"], 3) == pytest.approx(loss, abs=1e-9)
    assert round(ref["down"] / 1e6, 2) == pytest.approx(down, abs=1e-9)
    assert round(ref["up"] / 1e6, 2) == pytest.approx(up, abs=1e-9)
    assert round(ref["harvest"] * 1e6, 2) == pytest.approx(harvest, abs=1e-9)


@pytest.mark.parametrize("d", [row[0] for row in TABLE])
def test_link_functions_match_the_formulas(d):
    ref = ref_link(d)
    got = link(d)
    for key in ("loss_db", "down", "up", "harvest"):
        assert float(got[key]) == pytest.approx(ref[key], rel=1e-6), key


def test_noise_and_antenna_gain():
    assert NOISE_W == pytest.approx(10 ** (-20.4) * 1e6, rel=1e-12)
    assert round(NOISE_W * 1e15, 3) == 3.981
    gain = float(ph.antenna_gain(0.0, P.altitude_m, math.pi / 6))
    assert gain == pytest.approx(2.28 / (math.pi / 6) ** 2, rel=1e-12)
    assert round(gain, 3) == 8.316


def test_beam_radius_default():
    assert ph.beam_radius_m(5.0, math.pi / 6) == pytest.approx(5 * math.tan(math.pi / 6), rel=1e-12)
    assert round(ph.beam_radius_m(5.0, math.pi / 6), 4) == 2.8868
    assert P.beam_radius_m == pytest.approx(
        ph.beam_radius_m(P.altitude_m, P.beamwidth_rad), rel=1e-12
    )


@pytest.mark.parametrize(
    ("v", "table_w"),
    [(0, 168.49), (5, 143.61), (10, 126.03), (15, 138.55), (20, 178.30), (30, 356.29)],
)
def test_propulsion_figures(v, table_w):
    assert round(ref_propulsion_w(v), 2) == pytest.approx(table_w, abs=1e-9)
    assert float(propulsion(v)) == pytest.approx(ref_propulsion_w(v), rel=1e-6)


def test_propulsion_minimum_near_10_2_mps():
    v = np.linspace(0.0, 30.0, 30001)
    power = propulsion(v)
    best = float(v[np.argmin(power)])
    assert 10.0 <= best <= 10.4
    assert float(power.min()) == pytest.approx(126.0, abs=0.1)


def test_computation_energies():
    local = ph.compute_energy_j(
        P.task_bits, P.cycles_per_bit, P.terminal_cpu_hz, P.capacitance, P.cpu_exponent
    )
    uav = ph.compute_energy_j(
        P.task_bits, P.cycles_per_bit, P.uav_cpu_hz, P.capacitance, P.cpu_exponent
    )
    assert local == pytest.approx(1e-5, rel=1e-9)
    assert uav == pytest.approx(2.5e-4, rel=1e-9)
    assert float(ph.cpu_power_w(5e9, 1e-28, 3)) == pytest.approx(12.5, rel=1e-12)
    assert float(ph.cpu_power_w(1e9, 1e-28, 3)) == pytest.approx(0.1, rel=1e-12)
    assert ph.compute_time_s(P.task_bits, P.cycles_per_bit, P.uav_cpu_hz) == pytest.approx(
        20e-6, rel=1e-12
    )
    assert uav == pytest.approx(12.5 * 20e-6, rel=1e-9)


# ------------------------------------------------------------------------------ beam edge
@pytest.mark.parametrize(
    ("h", "beta"),
    [(5.0, math.pi / 6), (5.0, math.pi / 4), (10.0, math.pi / 6), (7.3, 0.3), (5.0, 1.2)],
)
def test_terminal_on_the_beam_edge_is_inside(h, beta):
    edge = h * math.tan(beta)
    assert float(ph.antenna_gain(edge, h, beta)) > 0.0
    assert float(ph.antenna_gain(np.nextafter(edge, 0.0), h, beta)) > 0.0
    assert float(ph.antenna_gain(edge * (1 + 1e-9), h, beta)) == 0.0
    assert float(ph.antenna_gain(edge + 1e-6, h, beta)) == 0.0


def test_beam_edge_pi_over_4_at_5_m():
    # tan(pi/4) rounds to 0.9999999999999999: the edge evaluates to 4.999999999999999 m.
    assert 5.0 * math.tan(math.pi / 4) < 5.0
    assert float(ph.antenna_gain(5.0, 5.0, math.pi / 4)) == pytest.approx(2.28 / (math.pi / 4) ** 2)
    got = link(5.0, h=5.0, beta=math.pi / 4)
    assert float(got["down"]) > 0.0 and float(got["up"]) > 0.0 and float(got["harvest"]) > 0.0
    beyond = link(5.0 + 1e-9, h=5.0, beta=math.pi / 4)
    assert (
        float(beyond["down"]) == 0.0
        and float(beyond["up"]) == 0.0
        and float(beyond["harvest"]) == 0.0
    )


# ------------------------------------------------------------------------------ properties
E_MIN, E_MAX = P.battery_min_j, P.battery_max_j
energy = st.floats(0.0, 1e-3, allow_nan=False)


@PROFILE
@given(
    battery=hnp.arrays(float, st.integers(1, 12), elements=st.floats(E_MIN, E_MAX)),
    drain=energy,
    compute=energy,
    transmit=energy,
    harvested=energy,
)
def test_battery_update_stays_in_bounds(battery, drain, compute, transmit, harvested):
    new = ph.battery_update_j(battery, drain, compute, transmit, harvested, E_MIN, E_MAX)
    assert new.shape == battery.shape
    assert np.all(new >= E_MIN) and np.all(new <= E_MAX)
    expected = np.clip(battery - drain - compute - transmit + harvested, E_MIN, E_MAX)
    np.testing.assert_allclose(new, expected, rtol=0, atol=1e-18)


@PROFILE
@given(
    d=st.floats(0.0, 1e3),
    v=st.floats(0.0, 100.0),
    battery=st.floats(0.0, 2 * E_MAX),
    harvest_w=st.floats(0.0, 0.03),
)
def test_energies_are_non_negative_and_finite(d, v, battery, harvest_w):
    fig = link(d)
    tau_up = ph.offload_time_s(P.task_bits, P.uplink_overhead_bits, fig["up"])
    t_id = ph.info_decoding_time_s(P.downlink_bits, P.downlink_overhead_bits, fig["down"])
    t_eh = ph.harvest_time_s(battery, E_MAX, harvest_w, P.slot_s, np.minimum(tau_up, P.slot_s))
    assert np.isfinite(t_eh) and 0.0 <= t_eh <= P.slot_s
    move = propulsion(v)
    assert np.isfinite(move) and move > 0.0
    offload = ph.offload_energy_j(P.terminal_transmit_power_w, tau_up)
    assert offload >= 0.0  # infinite outside the beam: no link
    for serving in (True, False):
        tx = ph.uav_transmit_energy_j(
            P.uav_transmit_power_w, np.minimum(t_id, P.slot_s), t_eh, serving
        )
        assert np.isfinite(tx) and tx >= 0.0
    assert ph.harvest_time_s(E_MAX, E_MAX, harvest_w, P.slot_s, 0.0) == 0.0


@PROFILE
@given(values=hnp.arrays(float, st.integers(1, 16), elements=st.floats(0.0, 1e-3)), data=st.data())
def test_jain_index_bounds(values, data):
    n = values.size
    j = float(ph.jain_index(values))
    assert 1.0 / n - 1e-12 <= j <= 1.0 + 1e-12
    mask = data.draw(hnp.arrays(bool, n))
    if not mask.any():
        mask[data.draw(st.integers(0, n - 1))] = True
    jm = float(ph.jain_index(values, mask))
    assert 1.0 / mask.sum() - 1e-12 <= jm <= 1.0 + 1e-12
    assert jm == pytest.approx(float(ph.jain_index(values[mask])), rel=1e-12)
    # padded rows, each with its own mask, get their own index
    stacked = np.stack([values, values])
    masks = np.stack([mask, np.ones(n, bool)])
    np.testing.assert_allclose(ph.jain_index(stacked, masks), [jm, j], rtol=1e-12)


def test_jain_index_extremes():
    assert float(ph.jain_index(np.full(5, 3e-4))) == pytest.approx(1.0)
    assert float(ph.jain_index(np.array([1e-4, 0, 0, 0]))) == pytest.approx(0.25)
    assert np.isfinite(ph.jain_index(np.zeros(4)))


@PROFILE
@given(a=st.floats(0.0, 1.0), b=st.floats(0.0, 1.0))
def test_harvest_power_monotone_and_bounded(a, b):
    lo, hi = min(a, b), max(a, b)
    f_lo, f_hi = (
        float(ph.harvest_power_w(x, P.harvest_max_w, P.harvest_a, P.harvest_b_w)) for x in (lo, hi)
    )
    assert 0.0 <= f_lo <= f_hi <= P.harvest_max_w


def test_harvest_power_zero_at_zero_and_saturates():
    assert float(ph.harvest_power_w(0.0, P.harvest_max_w, P.harvest_a, P.harvest_b_w)) == 0.0
    grid = np.linspace(0.0, 10.0, 10001)
    f = ph.harvest_power_w(grid, P.harvest_max_w, P.harvest_a, P.harvest_b_w)
    assert np.all(np.diff(f) >= 0.0)
    assert float(f.max()) <= P.harvest_max_w
    assert float(f[-1]) == pytest.approx(P.harvest_max_w, rel=1e-9)


@PROFILE
@given(h=st.floats(1.0, 50.0), beta=st.floats(0.05, 1.5), excess=st.floats(1e-6, 1e3))
def test_rates_and_harvest_zero_outside_the_beam(h, beta, excess):
    d = h * math.tan(beta) + excess
    fig = link(d, h=h, beta=beta)
    assert float(fig["ant"]) == 0.0
    assert float(fig["down"]) == 0.0 and float(fig["up"]) == 0.0 and float(fig["harvest"]) == 0.0
    assert ph.offload_time_s(P.task_bits, P.uplink_overhead_bits, fig["up"]) == np.inf


@PROFILE
@given(
    d=hnp.arrays(float, st.integers(1, 8), elements=st.floats(0.0, 1e3)),
    v=hnp.arrays(float, st.integers(1, 8), elements=st.floats(0.0, 100.0)),
)
def test_no_nan_anywhere(d, v):
    with np.errstate(divide="raise", over="raise", invalid="raise", under="ignore"):
        fig = link(d)
        for key, value in fig.items():
            assert not np.any(np.isnan(value)), key
        tau_up = ph.offload_time_s(P.task_bits, P.uplink_overhead_bits, fig["up"])
        t_id = ph.info_decoding_time_s(P.downlink_bits, P.downlink_overhead_bits, fig["down"])
        for battery in (E_MAX, E_MIN, 0.0):
            t_eh = ph.harvest_time_s(battery, E_MAX, fig["harvest"], P.slot_s, tau_up)
            assert np.all(np.isfinite(t_eh))
            tau_s = ph.swipt_time_s(2e-5, t_eh, t_id)
            assert not np.any(np.isnan(tau_s))
        assert np.all(np.isfinite(propulsion(v)))
        assert np.all(np.isfinite(ph.elevation_deg(d, P.altitude_m)))


def test_special_points_are_finite():
    with np.errstate(divide="raise", over="raise", invalid="raise", under="ignore"):
        above = link(0.0)  # UAV straight above the terminal
        assert float(ph.elevation_deg(0.0, 5.0)) == pytest.approx(90.0)
        assert all(np.isfinite(v) for v in above.values())
        # full battery: no harvesting time; harvest rate 0: the remaining slot, never NaN
        assert float(ph.harvest_time_s(E_MAX, E_MAX, 4e-4, 1.0, 0.1)) == 0.0
        assert float(ph.harvest_time_s(E_MAX, E_MAX, 0.0, 1.0, 0.1)) == 0.0
        assert float(ph.harvest_time_s(1e-4, E_MAX, 0.0, 1.0, 0.1)) == pytest.approx(0.9)
        assert float(ph.harvest_time_s(1e-4, E_MAX, 4e-4, 1.0, 2.0)) == 0.0  # never negative
        assert float(propulsion(0.0)) == pytest.approx(168.49, abs=5e-3)
        assert float(ph.energy_objective_uj(np.zeros(3))) == 0.0
        assert float(ph.mean_energy(np.ones(3), np.zeros(3, bool))) == 0.0


def test_harvest_time_is_the_fill_time_when_short():
    room = E_MAX - 7e-4
    assert float(ph.harvest_time_s(7e-4, E_MAX, 4e-4, 1.0, 0.0)) == pytest.approx(
        room / 4e-4, rel=1e-12
    )


def test_swipt_and_transmit_energy():
    assert float(ph.swipt_time_s(2e-5, 0.5, 3e-5)) == 0.5
    assert float(ph.uav_transmit_energy_j(40.0, 3e-5, 0.5, True)) == pytest.approx(20.0)
    assert float(ph.uav_transmit_energy_j(40.0, 3e-5, 0.5, False)) == 0.0
    assert float(ph.offload_energy_j(0.1, 2.0)) == pytest.approx(0.2)


@PROFILE
@given(battery=hnp.arrays(float, st.integers(1, 10), elements=st.floats(0.0, 1e-3)))
def test_energy_objective_is_jain_times_mean(battery):
    expected = float(ph.jain_index(battery)) * float(battery.mean()) * 1e6
    assert float(ph.energy_objective_uj(battery)) == pytest.approx(expected, rel=1e-12, abs=1e-12)
