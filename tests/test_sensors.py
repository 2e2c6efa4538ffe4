"""The sensors: noise statistics, seeds, delay, the IMU's specific force, pieces of a run
(docs/control.md, "Sensors")."""

from __future__ import annotations

import ciliahop
import numpy as np
import pytest
from ciliahop.errors import ConfigError
from ciliahop.sensors import Sensor, SensorSuite, read_sensors


@pytest.fixture(scope="module")
def run() -> ciliahop.Result:
    # 1 s sampled at 10 kHz: 10,001 readings of a 10 kHz sensor, each on a sample
    return ciliahop.simulate(1.0, rate_hz=10_000, record_accelerations=True)


def test_the_noise_has_the_configured_bias_and_sigma(run):
    sigma = {"mocap": (2e-4, 3e-4, 1e-3), "imu": (0.05, 0.02, 2e-3), "motor": (2.0,)}
    bias = {"mocap": (1e-4, -2e-4, 5e-3), "imu": (0.01, -0.03, 1e-3), "motor": (0.5,)}
    noisy = {k: Sensor(k, 10_000.0, sigma[k], bias[k], seed=7 + i) for i, k in enumerate(sigma)}
    exact = {k: Sensor(k, 10_000.0) for k in sigma}
    readings, truth = read_sensors(run, noisy), read_sensors(run, exact)
    for kind, sensor in noisy.items():
        n = readings[kind]["t_s"].size
        assert n == 10_001
        for j, channel in enumerate(sensor.channels):
            error = readings[kind][channel] - truth[kind][channel]
            s = sigma[kind][j]
            # 4 standard errors: of the mean σ/√n, of the standard deviation σ/√(2n)
            assert abs(error.mean() - bias[kind][j]) < 4 * s / np.sqrt(n), (kind, channel)
            assert abs(error.std(ddof=1) - s) < 4 * s / np.sqrt(2 * n), (kind, channel)
            # white: neighbours uncorrelated (standard error 1/√n)
            e = error - error.mean()
            assert abs(np.dot(e[1:], e[:-1]) / np.dot(e, e)) < 4 / np.sqrt(n)


def test_the_same_seed_gives_the_same_readings_and_another_seed_others(run):
    one = read_sensors(run, {"m": Sensor("motor", 1000.0, 1.0, seed=3)})
    again = read_sensors(run, {"m": Sensor("motor", 1000.0, 1.0, seed=3)})
    other = read_sensors(run, {"m": Sensor("motor", 1000.0, 1.0, seed=4)})
    a, b, c = (r["m"]["motor_speed_rad_s"] for r in (one, again, other))
    assert np.array_equal(a, b)
    assert not np.allclose(a, c)
    # reseeding a suite gives the noise again
    suite = SensorSuite({"m": Sensor("motor", 1000.0, 1.0, seed=3)}, gravity_m_s2=5e-4)
    first = suite.update(run)["m"]["motor_speed_rad_s"]
    suite.reset()
    assert np.array_equal(suite.update(run)["m"]["motor_speed_rad_s"], first)
    suite.reset(seed=11)
    assert not np.allclose(suite.update(run)["m"]["motor_speed_rad_s"], first)


def test_the_readings_are_at_k_over_rate_whatever_the_sampling():
    r = ciliahop.simulate(0.3, rate_hz=1000)
    out = read_sensors(r, {"p": Sensor("mocap", 120.0)})["p"]
    assert np.array_equal(out["t_s"], np.arange(37) / 120.0)
    # between samples, the truth interpolated linearly
    assert np.array_equal(out["x_m"], np.interp(out["t_s"], r["t_s"], r["x_m"]))


def test_the_delay_shifts_the_readings_by_exactly_that_time(run):
    plain = read_sensors(run, {"p": Sensor("mocap", 100.0)})["p"]
    late = read_sensors(run, {"p": Sensor("mocap", 100.0, delay_s=0.03)})["p"]
    assert np.array_equal(late["t_s"], plain["t_s"])
    for channel in ("x_m", "z_m", "theta_rad"):
        # three periods late; before the run's start plus the delay, the start is held
        np.testing.assert_allclose(late[channel][3:], plain[channel][:-3], rtol=0, atol=1e-15)
        assert np.all(late[channel][:3] == run[channel][0])
    # a delay off the reading grid: the truth at t − delay
    odd = read_sensors(run, {"p": Sensor("mocap", 100.0, delay_s=0.01234)})["p"]
    at = np.maximum(odd["t_s"] - 0.01234, 0.0)
    assert np.array_equal(odd["x_m"], np.interp(at, run["t_s"], run["x_m"]))


def test_the_accelerometer_reads_the_specific_force_in_the_body_frame():
    # motor off: the robot rests on its cilia and the accelerometer reads +g along the
    # body's z (upward), rotated by its small pitch
    r = ciliahop.simulate(0.2, overrides={"motor.duty": 0.0}, record_accelerations=True)
    imu = read_sensors(r, {"i": Sensor("imu", 1000.0)})["i"]
    g = r.params.environment.gravity_m_s2
    assert g == 5e-4
    np.testing.assert_allclose(imu["accel_z_m_s2"][100:], g, rtol=1e-3)
    np.testing.assert_allclose(imu["accel_x_m_s2"][100:], 0.0, atol=1e-6)
    # under drive: the rotation of (a_x, a_z + g) by −θ, and the gyro reads θ̇
    d = ciliahop.simulate(0.2, record_accelerations=True)
    imu = read_sensors(d, {"i": Sensor("imu", 1000.0)})["i"]
    th = d["theta_rad"]
    fx, fz = d["ax_m_s2"], d["az_m_s2"] + g
    np.testing.assert_allclose(imu["accel_x_m_s2"], np.cos(th) * fx + np.sin(th) * fz)
    np.testing.assert_allclose(imu["accel_z_m_s2"], -np.sin(th) * fx + np.cos(th) * fz)
    assert np.array_equal(imu["gyro_rad_s"], d["theta_dot_rad_s"])
    assert np.abs(imu["accel_x_m_s2"]).max() > 100 * g  # the eccentric mass shakes it


def test_a_run_read_in_resumed_pieces_reads_as_one(run):
    whole = ciliahop.simulate(0.5, record_accelerations=True)
    suite = SensorSuite(gravity_m_s2=5e-4)
    pieces, state = [], None
    for d in (0.1234, 0.2, 0.1766):
        r = ciliahop.simulate(d, record_accelerations=True, initial_state=state)
        state = r.final_state
        pieces.append(suite.update(r))
    once = read_sensors(whole)
    for name, channels in once.items():
        for channel, values in channels.items():
            joined = np.concatenate([p[name][channel] for p in pieces])
            assert np.array_equal(joined, values), (name, channel)


def test_bad_sensors_are_refused():
    with pytest.raises(ConfigError, match="kind"):
        Sensor("lidar")
    with pytest.raises(ConfigError, match="sigma"):
        Sensor("mocap", sigma=(1.0, 2.0))
    with pytest.raises(ConfigError, match="delay_s"):
        Sensor("motor", delay_s=-1.0)
    with pytest.raises(ConfigError, match="record_accelerations"):
        read_sensors(ciliahop.simulate(0.01), {"i": Sensor("imu")})
