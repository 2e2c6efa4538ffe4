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


# the config's [sensors]: columns beside the truth

SENSORS_ON = {
    "sensors.mocap.rate_hz": 100.0,
    "sensors.mocap.sigma_x_m": 2e-4,
    "sensors.mocap.bias_z_m": -1e-4,
    "sensors.mocap.delay_s": 0.01,
    "sensors.mocap.seed": 3,
    "sensors.imu.rate_hz": 250.0,
    "sensors.imu.sigma_gyro_rad_s": 1e-3,
    "sensors.motor.rate_hz": 1000.0,
    "sensors.motor.sigma_rad_s": 1.0,
    "sensors.motor.seed": 5,
}


def test_the_sensors_section_records_held_readings_as_columns():
    r = ciliahop.simulate(0.5, overrides=SENSORS_ON, rate_hz=1000.0)
    labels = [c for c in r.columns if "." in c]
    assert labels == [
        "mocap.x_m",
        "mocap.z_m",
        "mocap.theta_rad",
        "imu.accel_x_m_s2",
        "imu.accel_z_m_s2",
        "imu.gyro_rad_s",
        "motor.motor_speed_rad_s",
    ]
    assert "ax_m_s2" in r.columns  # the IMU made the run record its accelerations
    same = {
        "mocap": Sensor("mocap", 100.0, (2e-4, 0.0, 0.0), (0.0, -1e-4, 0.0), 0.01, 3),
        "imu": Sensor("imu", 250.0, (0.0, 0.0, 1e-3)),
        "motor": Sensor("motor", 1000.0, 1.0, seed=5),
    }
    readings = read_sensors(r, same)
    every = {"mocap": 10, "imu": 4, "motor": 1}  # samples per reading
    held = np.arange(501)  # sample i holds reading i // every, the latest taken at or before it
    for kind, sensor in same.items():
        assert readings[kind]["t_s"].size == {"mocap": 51, "imu": 126, "motor": 501}[kind]
        for channel in sensor.channels:
            column = r[f"{kind}.{channel}"]
            assert np.array_equal(column, readings[kind][channel][held // every[kind]])
    assert np.all(np.diff(r["mocap.x_m"][:10]) == 0.0) and r["mocap.x_m"][10] != r["mocap.x_m"][9]


def test_the_sensor_columns_have_the_configured_noise():
    overrides = {
        "sensors.mocap.rate_hz": 1000.0,
        "sensors.mocap.sigma_x_m": 2e-4,
        "sensors.mocap.bias_x_m": 1e-4,
        "sensors.mocap.seed": 11,
    }
    r = ciliahop.simulate(2.0, overrides=overrides, rate_hz=1000.0)
    error = r["mocap.x_m"] - r["x_m"]
    n = error.size
    assert n == 2001
    assert abs(error.mean() - 1e-4) < 4 * 2e-4 / np.sqrt(n)
    assert abs(error.std(ddof=1) - 2e-4) < 4 * 2e-4 / np.sqrt(2 * n)
    assert np.array_equal(r["mocap.z_m"], r["z_m"])  # no noise, no bias, no delay: the truth
    # the same seed, the same columns; off by default
    again = ciliahop.simulate(2.0, overrides=overrides, rate_hz=1000.0)
    assert np.array_equal(again["mocap.x_m"], r["mocap.x_m"])
    assert not any("." in c for c in ciliahop.simulate(0.1).columns)


def test_streamed_and_batched_runs_record_the_same_sensor_columns(tmp_path):
    whole = ciliahop.simulate(0.3, overrides=SENSORS_ON, rate_hz=1000.0)
    path = tmp_path / "run.parquet"
    ciliahop.simulate_to_parquet(path, 0.3, overrides=SENSORS_ON, rate_hz=1000.0, chunk_samples=77)
    streamed = ciliahop.read_parquet(path)
    (batched,) = ciliahop.simulate_batch([SENSORS_ON], 0.3, rate_hz=1000.0)
    for name in whole.columns:
        assert np.array_equal(streamed[name], whole[name], equal_nan=True), name
        assert np.array_equal(batched[name], whole[name], equal_nan=True), name


def test_the_environment_takes_the_configured_sensors():
    from ciliahop.envs import CiliaHopEnv

    env = CiliaHopEnv(overrides={"sensors.motor.rate_hz": 1000.0, "sensors.motor.sigma_rad_s": 2.0})
    assert env.observation_labels == ("motor.motor_speed_rad_s",)
    assert env.suite.sensors["motor"].sigmas == (2.0,)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (1,)
    assert env.params.sensors.motor.rate_hz == 0.0  # its steps record no sensor columns


def test_bad_sensor_keys_are_refused():
    with pytest.raises(ConfigError, match=r"`sensors.mocap.sigma_x_m` = -1"):
        ciliahop.simulate(0.1, overrides={"sensors.mocap.sigma_x_m": -1.0})
    with pytest.raises(ConfigError, match=r"unknown key `sensors.mocap.sigma_m`"):
        ciliahop.simulate(0.1, overrides={"sensors.mocap.sigma_m": 1.0})
