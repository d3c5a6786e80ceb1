"""The Python package against the `duckiebot` command (the same input gives
the same numbers, to 1e-12) and against numbers checked by hand; bad
arguments raise Python exceptions with the command's messages."""

import csv
import json
import math
import os
import pickle
import subprocess
import threading
import time as clock
from pathlib import Path

import numpy as np
import pytest

import duckiebot as db
import duckiebot.gym  # noqa: F401  (db.gym)
from duckiebot import fleet

ROOT = Path(__file__).resolve().parents[2]
FIXTURES = ROOT / "fixtures"
DUCKIEBOT = os.environ.get("DUCKIEBOT", str(ROOT / "target" / "release" / "duckiebot"))


def cli(*args, cwd, code=0):
    p = subprocess.run([DUCKIEBOT, *map(str, args)], cwd=cwd, capture_output=True, text=True)
    assert p.returncode == code, p.stderr
    return p


def columns(path):
    """A CSV file as {column: array}; t kept as text too."""
    with open(path) as f:
        rows = list(csv.DictReader(f))
    out = {k: np.array([float(r[k]) if r[k] not in ("left", "right") else (0 if r[k] == "left" else 1) for r in rows]) for k in rows[0]}
    out["t_text"] = [r["t"] for r in rows]
    return out


def refused(exception, match, call, *args):
    """call(*args) raises exception with a message matching match."""
    with pytest.raises(exception, match=match):
        call(*args)


# --- Robot -----------------------------------------------------------------


def test_the_default_robot_is_the_db21m_preset():
    r = db.Robot.preset("db21m")
    assert (r.name, r.wheel_radius_left, r.baseline, r.ticks_per_revolution) == ("DB21M", 0.0318, 0.1, 135)
    assert db.Robot() == r and db.PRESETS == ["DB21M", "DB21J", "DB19", "DB18"]


def test_a_robots_toml_is_the_params_commands_and_reads_back(tmp_path):
    r = db.Robot()
    assert r.to_toml() == cli("params", cwd=tmp_path).stdout
    assert db.Robot.from_toml(r.to_toml()) == r


def test_a_changed_copy_differs_from_the_original_and_saves_and_loads(tmp_path):
    r = db.Robot()
    r2 = r.copy()
    r2.wheel_radius_left = 0.0312
    r2.baseline = 0.104
    assert (r2.half_axle, r2 == r) == (0.052, False)
    r2.save(tmp_path / "r.toml")
    assert db.Robot.load(tmp_path / "r.toml").wheel_radius_left == 0.0312


def test_every_digit_of_a_robot_survives_pickling():
    # (Dask sends robots to workers.)
    r = db.Robot()
    r.wheel_radius_left = 0.0312
    r.baseline = 0.104
    r.wheel_radius_right = 0.1 / 3
    assert pickle.loads(pickle.dumps(r)) == r
    assert r.to_dict()["wheel_radius_right"] == 0.1 / 3


@pytest.mark.parametrize(
    "value,match",
    [
        pytest.param(-0.03, "^wheel_radius_left= takes a number from 0.001 to 10 m, got -0.03$", id="negative"),
        pytest.param(float("nan"), "^wheel_radius_left= takes a number from 0.001 to 10 m, got NaN$", id="NaN"),
    ],
)
def test_a_refused_robot_parameter_is_a_value_error_and_changes_nothing(value, match):
    r = db.Robot()
    with pytest.raises(ValueError, match=match):
        r.wheel_radius_left = value
    assert r.wheel_radius_left == 0.0318, "a refused value changes nothing"


def _bad_toml(tmp):
    (tmp / "bad.toml").write_text("wheel_radius_left = 'big'\n")
    return db.Robot.load(tmp / "bad.toml")


@pytest.mark.parametrize(
    "exception,match,call",
    [
        pytest.param(ValueError, "unknown robot preset 'DB99': expected one of DB21M, DB21J, DB19, DB18", lambda tmp: db.Robot.preset("DB99"), id="an unknown preset"),
        pytest.param(OSError, "nowhere.toml", lambda tmp: db.Robot.load(tmp / "nowhere.toml"), id="loading a missing file"),
        pytest.param(ValueError, "bad.toml", _bad_toml, id="loading a bad file"),
        # As the command refuses it.
        pytest.param(ValueError, "is not a regular file", lambda tmp: db.Robot().save(tmp), id="saving over a folder"),
        pytest.param(ValueError, "not a regular file", lambda tmp: db.Robot().save("-"), id="saving to -"),
    ],
)
def test_robot_errors_are_python_exceptions_naming_the_file(exception, match, call, tmp_path):
    refused(exception, match, call, tmp_path)


def test_a_duckietown_calibration_yaml_gives_gain_trim_k_and_the_geometry(tmp_path):
    (tmp_path / "cal.yaml").write_text("baseline: 0.104\ngain: 0.9\nk: 27.0\nlimit: 1.0\nradius: 0.0331\ntrim: 0.05\n")
    r = db.Robot.from_duckietown_yaml(tmp_path / "cal.yaml")
    assert (r.gain, r.trim, r.k) == (0.9, 0.05, 27.0)
    # The YAML's geometry sets the wheels (MODEL.md §8).
    assert math.isclose(r.baseline, 0.104) and math.isclose(r.wheel_radius_left, 0.0331)


FIFO_READERS = [
    pytest.param(lambda fifo: db.read_log(fifo), id="read_log"),
    pytest.param(lambda fifo: db.Robot.load(fifo), id="Robot.load"),
    pytest.param(lambda fifo: db.Robot.from_duckietown_yaml(fifo), id="Robot.from_duckietown_yaml"),
    pytest.param(lambda fifo: db.calibrate.motor(fifo), id="calibrate.motor"),
]


@pytest.mark.parametrize("call", FIFO_READERS)
def test_reading_a_fifo_is_refused_not_waited_on(call, tmp_path):
    fifo = tmp_path / "f"
    os.mkfifo(fifo)
    refused(ValueError, "is a FIFO or a socket, not a file: save the data to a file first", call, fifo)


def test_saving_a_robot_to_a_fifo_is_refused_not_waited_on(tmp_path):
    fifo = tmp_path / "f"
    os.mkfifo(fifo)
    refused(ValueError, "is not a regular file", db.Robot().save, fifo)


@pytest.mark.parametrize("path", [None, 5], ids=["None", "an int"])
def test_a_log_path_of_the_wrong_type_is_a_type_error(path):
    refused(TypeError, "path must be a path \\(str or os.PathLike\\)", db.read_log, path)


# --- Kinematics ------------------------------------------------------------


def test_forward_kinematics_by_hand():
    r = db.Robot()
    # Both wheels at 10 rad/s: v = Rω, no turn; opposite: ω = 2Rφ̇/2L.
    v, w = db.forward(r, [10.0, 10.0], [10.0, -10.0])
    assert np.allclose(v, [0.318, 0.0], atol=1e-15) and np.allclose(w, [0.0, -6.36], atol=1e-12)
    assert db.forward(r, 1.0, 1.0) == (0.0318, 0.0)


def test_inverse_kinematics_undoes_forward():
    r = db.Robot()
    wl, wr = db.inverse(r, *db.forward(r, np.linspace(-5, 5, 11), np.linspace(3, -2, 11)))
    assert np.allclose(wl, np.linspace(-5, 5, 11), atol=1e-12) and np.allclose(wr, np.linspace(3, -2, 11), atol=1e-12)


def test_duties_and_wheel_speeds_for_a_twist_equal_the_kinematics_command(tmp_path):
    r = db.Robot()
    j = json.loads(cli("kinematics", "--json", "inverse", "--v", "0.3", "--omega", "1", cwd=tmp_path).stdout)
    dl, dr = db.duty_from_twist(r, 0.3, 1.0)
    assert math.isclose(dl, j["duty_left"], rel_tol=1e-11) and math.isclose(dr, j["duty_right"], rel_tol=1e-11)
    wl, wr = db.inverse(r, 0.3, 1.0)
    assert math.isclose(wl, j["wheel_speed_left"], rel_tol=1e-11) and math.isclose(wr, j["wheel_speed_right"], rel_tol=1e-11)


def test_wheel_speeds_and_twist_for_duties_equal_the_kinematics_command(tmp_path):
    r = db.Robot()
    j = json.loads(cli("kinematics", "--json", "forward", "--left", "0.5", "--right", "0.6", cwd=tmp_path).stdout)
    sl, sr = db.wheel_speeds_from_duty(r, 0.5, 0.6)
    # (The command's JSON carries 12 significant digits.)
    assert np.allclose((sl, sr), (j["wheel_speed_left"], j["wheel_speed_right"]), rtol=1e-11, atol=0)
    v, w = db.forward(r, sl, sr)
    assert math.isclose(v, j["v"], rel_tol=1e-11) and math.isclose(w, j["omega"], rel_tol=1e-11)


def test_kinematics_broadcast_shapes_and_a_2d_array_keeps_its_shape():
    v, w = db.forward(db.Robot(), np.ones((2, 3)), 2.0)
    assert v.shape == (2, 3)


@pytest.mark.parametrize(
    "match,call",
    [
        pytest.param(None, lambda r: db.forward(r, [1.0, 2.0], [1.0, 2.0, 3.0]), id="shapes that do not broadcast"),
        # As the command refuses them.
        pytest.param("arrays:0", lambda r: db.forward(r, float("nan"), 1.0), id="a NaN speed"),
        pytest.param("arrays:1", lambda r: db.inverse(r, [0.1, float("inf")], [0.0, 0.0]), id="an infinite v"),
    ],
)
def test_kinematics_refuse_what_is_not_a_number_or_does_not_broadcast(match, call):
    refused(ValueError, match, call, db.Robot())


def _masked(values, hidden):
    return np.ma.masked_array(np.asarray(values, dtype=float), mask=[i in hidden for i in range(len(values))])


@pytest.mark.parametrize(
    "match,call",
    [
        # A masked array's hidden values and a complex one's imaginary parts
        # are refused, not taken (numpy would take the first and drop the
        # second without a word).
        pytest.param("v has 1 masked value \\(the first at 1\\)", lambda r: db.inverse(r, _masked([0.1, 9e9], {1}), [0.0, 0.0]), id="a masked v"),
        pytest.param("t is complex", lambda r: db.odometry(np.array([0.0, 0.1j]), left=[0, 1], right=[0, 1], robot=r), id="a complex t"),
        pytest.param("ticks has 2 masked values", lambda r: db.odometry([0.0, 0.1, 0.2], wheel=[0, 1, 0], ticks=_masked([0, 1, 2], {1, 2}), robot=r), id="masked ticks"),
        pytest.param("x is complex", lambda r: db.calibrate.umbmark(["cw", "ccw"], np.array([0.1 + 1j, 0.2]), [0.0, 0.0], 4.0, robot=r), id="complex return errors"),
        pytest.param("t has 1 masked value", lambda r: db.calibrate.least_squares({"t": _masked([0.0, 0.1], {0}), "left": [0, 1], "right": [0, 1]}, {"t": [0.0], "x": [0.0], "y": [0.0]}, robot=r), id="a masked column of a dict"),
    ],
)
def test_masked_and_complex_arrays_are_refused_naming_the_array(match, call):
    refused(ValueError, match, call, db.Robot())


def test_a_masked_array_with_nothing_masked_is_its_data():
    r = db.Robot()
    v, w = db.inverse(r, np.ma.masked_array([0.1, 0.2]), [0.0, 0.0])
    assert np.array_equal((v, w), db.inverse(r, [0.1, 0.2], [0.0, 0.0]))


# --- Odometry --------------------------------------------------------------


@pytest.fixture(scope="module")
def figure_eight(tmp_path_factory):
    """The simulator's figure-eight: its folder (encoders.csv, truth.csv...)."""
    d = tmp_path_factory.mktemp("figure-eight")
    cli("simulate", "--scenario", "figure-eight", "--out", "s", cwd=d)
    return d / "s"


@pytest.mark.parametrize("method", db.METHODS)
def test_odometry_of_an_event_log_equals_the_command(method, figure_eight, tmp_path):
    enc = figure_eight / "encoders.csv"
    cli("odometry", enc, "--method", method, "--covariance", "0.001,0.002", "--out", "o.csv", cwd=tmp_path)
    want = columns(tmp_path / "o.csv")
    log = db.read_log(enc)
    assert log.format == "events"
    got = log.odometry(method=method, covariance=(0.001, 0.002))
    assert len(got["x"]) == len(want["x"]) > 1000
    for k in ("x", "y", "theta", "var_x", "var_y", "var_theta"):
        assert np.allclose(got[k], want[k], rtol=1e-12, atol=1e-12), (method, k)
    # The full covariance: symmetric pieces the CSV does not carry.
    assert np.all(got["var_x"] * got["var_y"] >= got["cov_xy"] ** 2 * (1 - 1e-9))


def test_odometry_of_paired_counts_by_hand():
    r = db.Robot()
    # One revolution of both wheels: 2πR straight ahead.
    p = db.odometry([0.0, 1.0], [0, 135], [0, 135], robot=r)
    assert math.isclose(p["x"][-1], 2 * math.pi * 0.0318, rel_tol=1e-12) and p["y"][-1] == 0.0
    # 67 ticks each way in place: θ = 2·67·(2πR/135)/2L.
    p = db.odometry([0.0, 1.0], [0, -67], [0, 67], robot=r)
    assert math.isclose(p["theta"][-1], 67 / 135 * 2 * math.pi * 0.0318 / 0.05, rel_tol=1e-12)


def random_counts():
    """100 s of paired counts at 30 Hz, 0 to 5 ticks a row on each wheel."""
    rng = np.random.default_rng(3)
    t = np.arange(3000) / 30.0
    left = np.cumsum(rng.integers(0, 6, 3000))
    right = np.cumsum(rng.integers(0, 6, 3000))
    return t, left, right


def test_odometry_of_paired_counts_equals_the_command(tmp_path):
    t, left, right = random_counts()
    with open(tmp_path / "paired.csv", "w") as f:
        f.write("t,left,right\n")
        for row in zip(t, left, right):
            f.write(f"{float(row[0])!r},{row[1]},{row[2]}\n")
    cli("odometry", "paired.csv", "--out", "o.csv", cwd=tmp_path)
    want = columns(tmp_path / "o.csv")
    got = db.odometry(t, left, right, robot=db.Robot())
    for k in ("x", "y", "theta"):
        assert np.allclose(got[k], want[k], rtol=1e-12, atol=1e-12), k
    assert np.array_equal(got["t"], t)


def test_odometry_as_a_frame_has_a_row_per_sample_and_the_pose_columns():
    t, left, right = random_counts()
    frame = db.odometry(t, left, right, robot=db.Robot(), as_frame=True)
    assert list(frame.columns) == ["t", "x", "y", "theta"] and len(frame) == 3000


def test_floats_that_are_whole_counts_are_counts():
    t, left, right = random_counts()
    r = db.Robot()
    assert np.array_equal(db.odometry(t, left.astype(float), right, robot=r)["x"], db.odometry(t, left, right, robot=r)["x"])


def test_odometrys_times_are_a_copy_of_the_callers():
    t = np.arange(3.0)
    out = db.odometry(t, [0, 1, 2], [0, 1, 2], robot=db.Robot())
    out["t"][0] = 99.0
    assert t[0] == 0.0


def straight_wheels_and_a_turning_gyro():
    """4 s of both wheels at 30 ticks/s (straight on) and a 100 Hz gyro that
    turns at 1 rad/s from 2 s to 2.5 s: (t, left, right, t_imu, gyro_z)."""
    t = np.arange(0, 4.0, 1 / 30)
    left = np.arange(len(t), dtype=np.int64)
    right = left.copy()
    ti = np.arange(0, 4.0, 0.01)
    gyro = np.where((ti > 2) & (ti < 2.5), 1.0, 0.0)
    return t, left, right, ti, gyro


def _with_imu(imu=None, **kwargs):
    t, left, right, ti, gyro = straight_wheels_and_a_turning_gyro()
    return db.odometry(t, left, right, robot=db.Robot(), imu=(ti, gyro) if imu is None else imu, **kwargs)


@pytest.mark.parametrize(
    "exception,match,call",
    [
        pytest.param(ValueError, r"arrays:2: field 't': time 0.5 is earlier than the previous row's 1.0",
                     lambda r: db.odometry([0.0, 1.0, 0.5], [0, 1, 2], [0, 1, 2], robot=r), id="a time going back"),
        pytest.param(ValueError, "arrays:1: field 't': NaN is not a time",
                     lambda r: db.odometry([0.0, float("nan")], [0, 1], [0, 1], robot=r), id="a NaN time"),
        pytest.param(ValueError, "differ in length",
                     lambda r: db.odometry([0.0, 1.0], [0, 1, 2], [0, 1], robot=r), id="arrays of different lengths"),
        pytest.param(ValueError, "method= takes one of euler, euler-new-heading, midpoint, exact, got 'rk5'",
                     lambda r: db.odometry([0.0, 1.0], [0, 1], [0, 1], robot=r, method="rk5"), id="an unknown method"),
        pytest.param(ValueError, "arrays:1: field 'left': 1.5 is not a whole count",
                     lambda r: db.odometry([0.0, 1.0], [0, 1.5], [0, 1], robot=r), id="a fractional count"),
        # A float count of 2^63 does not wrap.
        pytest.param(ValueError, "not a whole count",
                     lambda r: db.odometry([0.0, 1.0], [0.0, 2.0**63], [0, 0], robot=r), id="a float count of 2^63"),
        pytest.param(ValueError, "neither 0 \\(left\\) nor 1 \\(right\\)",
                     lambda r: db.odometry([0.0, 1.0], wheel=[0, 2], ticks=[0, 1], robot=r), id="a wheel neither 0 nor 1"),
        # A change of count no wheel can make: refused with its sample.
        pytest.param(ValueError, "arrays:1",
                     lambda r: db.odometry([0.0, 0.01], [0, 100000], [0, 0], robot=r), id="a count no wheel can make"),
        pytest.param(ValueError, "no rows", lambda r: db.odometry([], [], [], robot=r), id="no paired counts"),
        pytest.param(ValueError, "no rows", lambda r: db.odometry([], wheel=[], ticks=[], robot=r), id="no events"),
        pytest.param(ValueError, "imu needs the keys",
                     lambda r: db.odometry([0.0, 1.0], [0, 1], [0, 1], robot=r, imu={"t": [0.0]}), id="an imu without gyro_z"),
        pytest.param(ValueError, "imu:1: field 'gyro_z'",
                     lambda r: _with_imu(imu=([0.0, 0.01], [0.0, float("inf")])), id="an infinite gyro rate"),
        pytest.param(ValueError, "fusion= takes one of ekf, gyrodometry", lambda r: _with_imu(fusion="kalman"), id="an unknown fusion"),
        pytest.param(TypeError, "robot must be a duckiebot.Robot, got str",
                     lambda r: db.odometry([0.0, 1.0], [0, 1], [0, 1], robot="DB21M"), id="a robot by name"),
        pytest.param(TypeError, "t must be an array of numbers, got None",
                     lambda r: db.odometry(None, [0, 1], [0, 1], robot=r), id="no times"),
    ],
)
def test_odometry_refuses_bad_input_naming_the_sample(exception, match, call):
    refused(exception, match, call, db.Robot())


@pytest.mark.parametrize("fusion", ["ekf", "gyrodometry"])
def test_gyro_aided_odometry_equals_the_command(fusion, tmp_path):
    bag = FIXTURES / "duckie.bag"
    cli("odometry", bag, "--gyro", "--fusion", fusion, "--out", "f.csv", cwd=tmp_path)
    want = columns(tmp_path / "f.csv")
    got = db.read_log(bag).odometry(gyro=True, fusion=fusion)
    for k in ("x", "y", "theta", "var_x", "var_y", "var_theta", "gyro_bias"):
        assert np.allclose(got[k], want[k], rtol=1e-12, atol=1e-12), (fusion, k)
    assert np.array_equal(got["slip"], want["slip"].astype(bool))
    g = got["gyro"]
    # One IMU sample after the encoders' last row is two nodes stopping
    # together: not worth a word, here as from the command.
    assert g["imu_samples"] == 150 and g["warnings"] == [], g["warnings"]


def test_a_gyro_turning_while_the_wheels_go_straight_is_slip_found_and_sized():
    t, left, right, ti, gyro = straight_wheels_and_a_turning_gyro()
    turning = (t > 2) & (t < 2.5)
    out = db.odometry(t, left, right, robot=db.Robot(), imu=(ti, gyro))
    assert out["slip"][turning].any() and not out["slip"][t < 1.8].any()
    slips = out["gyro"]["slips"]
    assert slips and abs(sum(s["turn"] for s in slips) - 0.5) < 0.05


def test_long_odometry_releases_the_gil():
    # While odometry of 3·10⁶ samples runs in a thread, Python code in this
    # one keeps running: a counter advances during the call.
    n = 3_000_000
    t = np.arange(n) / 30.0
    left = np.cumsum(np.ones(n, dtype=np.int64))
    done = threading.Event()
    result = {}

    def work():
        result["x"] = db.odometry(t, left, left, robot=db.Robot())["x"]
        done.set()

    worker = threading.Thread(target=work)
    counts = 0
    worker.start()
    while not done.is_set():
        counts += 1
    worker.join()
    assert counts > 1000, counts
    assert math.isclose(result["x"][-1], (n - 1) * 2 * math.pi * 0.0318 / 135, rel_tol=1e-9)


# --- Logs and the simulator --------------------------------------------------


@pytest.mark.parametrize("name", ["duckie.bag", "duckie-lz4.bag", "duckie-ros1.mcap", "duckie-cdr.mcap", "duckie-json.mcap"])
def test_read_log_equals_the_commands_export(name, tmp_path):
    log = db.read_log(FIXTURES / name)
    cli("logs", "export", FIXTURES / name, "--out", "x", cwd=tmp_path)
    enc = columns(tmp_path / "x" / "encoders.csv")
    assert np.array_equal(log.encoders["ticks"], enc["ticks"]) and np.array_equal(log.encoders["wheel"], enc["wheel"])
    # Exact stamps, as the CSV's decimal text.
    ns = [int(round(float(s) * 1e9)) for s in enc["t_text"]]
    assert np.all(np.abs(log.encoders["t_ns"] - np.array(ns)) <= 256), name
    truth = columns(tmp_path / "x" / "truth.csv")
    for k in ("x", "y", "theta"):
        assert np.allclose(log.truth[k], truth[k], rtol=1e-12, atol=1e-12), (name, k)
    imu = columns(tmp_path / "x" / "imu.csv")
    assert np.allclose(log.imu["gyro_z"], imu["gyro_z"], rtol=1e-12, atol=1e-12)
    cmd = columns(tmp_path / "x" / "commands.csv")
    assert np.allclose(log.commands["left"], cmd["left"], rtol=1e-12)
    assert log.topics["left encoder"].endswith("left_wheel_encoder_node/tick")


def test_read_log_recovers_a_bag_whose_index_is_damaged_as_the_command_does(tmp_path):
    whole = (FIXTURES / "duckie.bag").read_bytes()
    # Cut among the index's connections (it starts at byte 159 277).
    (tmp_path / "bad.bag").write_bytes(whole[:160_575])
    good, bad = db.read_log(FIXTURES / "duckie.bag"), db.read_log(tmp_path / "bad.bag")
    assert len(bad.encoders["ticks"]) == 300
    for k in ("t_ns", "wheel", "ticks"):
        assert np.array_equal(good.encoders[k], bad.encoders[k]), k
    assert np.array_equal(good.truth["x"], bad.truth["x"]) and np.array_equal(good.imu["gyro_z"], bad.imu["gyro_z"])
    assert any("the bag's index is damaged" in w for w in bad.warnings), bad.warnings
    assert not good.warnings
    # Cut inside the chunk: refused, naming the byte, as by the command.
    (tmp_path / "cut.bag").write_bytes(whole[:100_000])
    with pytest.raises(ValueError, match="truncated: the record at byte 4109 runs past the end"):
        db.read_log(tmp_path / "cut.bag")


def test_a_calibration_from_a_damaged_bag_warns_as_the_command_does(tmp_path):
    """The reading's warnings reach Python as UserWarning (the command
    prints them), before the calibration's own verdict."""
    whole = (FIXTURES / "duckie.bag").read_bytes()
    (tmp_path / "bad.bag").write_bytes(whole[:160_575])
    bad = tmp_path / "bad.bag"
    with pytest.warns(UserWarning, match="the bag's index is damaged") as caught:
        with pytest.raises(ValueError, match="the wheels did not turn against each other"):
            db.calibrate.two_step(bad, bad, distance=3.5, angle=4.4)
    assert len(caught) == 2, [str(w.message) for w in caught]
    assert all(w.filename == __file__ for w in caught), [w.filename for w in caught]


def test_read_log_of_a_truth_csv_is_its_columns():
    truth = db.read_log(FIXTURES / "duckie-truth.csv")
    assert truth.format == "truth" and truth.encoders is None
    want = columns(FIXTURES / "duckie-truth.csv")
    assert np.array_equal(truth.truth["x"], want["x"]) and np.array_equal(truth.truth["theta"], want["theta"])


def test_read_log_of_an_imu_csv_is_its_columns():
    imu = db.read_log(FIXTURES / "duckie-imu.csv")
    assert imu.format == "imu" and np.array_equal(imu.imu["gyro_z"], columns(FIXTURES / "duckie-imu.csv")["gyro_z"])


def test_read_log_reads_the_kind_it_is_told():
    want = columns(FIXTURES / "duckie-truth.csv")
    assert db.read_log(FIXTURES / "duckie-truth.csv", kind="truth").truth["x"][0] == want["x"][0]


def _cut_bag(tmp):
    (tmp / "cut.bag").write_bytes((FIXTURES / "duckie.bag").read_bytes()[:5000])
    return db.read_log(tmp / "cut.bag")


def _junk_csv(tmp, **kwargs):
    (tmp / "junk.csv").write_text("a,b,c\n1,2,3\n")
    return db.read_log(tmp / "junk.csv", **kwargs)


@pytest.mark.parametrize(
    "exception,match,call",
    [
        pytest.param(OSError, "missing.bag", lambda tmp: db.read_log(tmp / "missing.bag"), id="a missing file"),
        pytest.param(ValueError, "cut.bag", _cut_bag, id="a cut bag"),
        pytest.param(ValueError, "junk.csv", _junk_csv, id="a CSV of no known kind"),
        pytest.param(ValueError, "unknown kind", lambda tmp: _junk_csv(tmp, kind="video"), id="an unknown kind"),
    ],
)
def test_read_log_refuses_what_it_cannot_read_naming_the_file(exception, match, call, tmp_path):
    refused(exception, match, call, tmp_path)


@pytest.mark.parametrize("scenario,model", [("circle", "kinematic"), ("square-ccw", "dynamic")])
def test_simulate_equals_the_command(scenario, model, tmp_path):
    cli("simulate", "--scenario", scenario, "--model", model, "--out", "s", cwd=tmp_path)
    run = db.simulate(db.Robot(), scenario, model=model)
    truth = columns(tmp_path / "s" / "truth.csv")
    assert len(run["truth"]["x"]) == len(truth["x"])
    assert np.allclose(run["truth"]["t"], truth["t"], atol=1e-9)
    for k in ("x", "y", "theta"):
        assert np.allclose(run["truth"][k], truth[k], rtol=1e-12, atol=1e-12), (scenario, k)
    enc = columns(tmp_path / "s" / "encoders.csv")
    assert np.array_equal(run["encoders"]["ticks"], enc["ticks"])
    assert np.array_equal(run["encoders"]["wheel"], enc["wheel"])
    imu = columns(tmp_path / "s" / "imu.csv")
    assert np.allclose(run["imu"]["gyro_z"], imu["gyro_z"], rtol=1e-12, atol=1e-15)


def test_the_kinematic_circle_keeps_its_distance_from_the_centre():
    # Every truth sample on the way round as far from the centre, v/ω, left
    # of the start, to 0.1 mm (the path speeds up and slows down keeping its
    # shape; a command held over each step lags the ramps by micrometres).
    run = db.simulate(db.Robot(), "circle", model="kinematic")
    tr = run["truth"]
    mid = len(tr["v"]) // 2
    radius = tr["v"][mid] / tr["omega"][mid]
    assert 0.1 < radius < 2.0
    moving = tr["v"] > 0.01
    assert moving.sum() > 1000
    assert np.allclose(np.hypot(tr["x"], tr["y"] - radius)[moving], radius, rtol=0, atol=1e-4)


def test_commands_as_arrays_of_equal_duties_drive_straight():
    # Both wheels at duty 0.5 for 2 s.
    run = db.simulate(db.Robot(), commands=([0.0, 2.0], [0.5, 0.5], [0.5, 0.5]), model="kinematic")
    assert abs(run["truth"]["y"][-1]) < 1e-12 and run["truth"]["x"][-1] > 0.5


@pytest.mark.parametrize(
    "match,kwargs",
    [
        pytest.param("scenario= takes one of straight", {"scenario": "loop-the-loop"}, id="an unknown scenario"),
        pytest.param("max_steps", {"scenario": "circle", "dt": 1e-9, "duration": 1e6}, id="too many steps"),
        pytest.param("dt= takes a number above 0 and at most 3600 s, got -1", {"scenario": "circle", "dt": -1.0}, id="a negative step"),
    ],
)
def test_simulate_refuses_bad_arguments(match, kwargs):
    refused(ValueError, match, lambda: db.simulate(db.Robot(), **kwargs))


def test_a_run_too_big_for_memory_or_shorter_than_its_step_is_refused_at_once():
    # Before any work.
    r = db.Robot()
    t0 = clock.perf_counter()
    with pytest.raises(ValueError, match="more than the limit of 2.0 GB: lower truth_rate=, or lower encoder_rate=, or lower duration=, or raise max_memory="):
        db.simulate(r, "straight", model="kinematic", duration=1e8, dt=1.0)
    with pytest.raises(ValueError, match="longer than the run"):
        db.simulate(r, "straight", dt=10.0)
    assert clock.perf_counter() - t0 < 1.0


def batch_robots():
    """The nominal robot between two whose left wheel is 1 % smaller and larger."""
    base = db.Robot()
    robots = []
    for f in (0.99, 1.0, 1.01):
        r = base.copy()
        r.wheel_radius_left = base.wheel_radius_left * f
        robots.append(r)
    return robots


BATCH_COMMANDS = ([0.0, 1.0], [0.4, 0.5], [0.5, 0.4])


def test_each_robot_of_a_batch_ends_where_the_simulator_takes_it_alone():
    robots = batch_robots()
    out = db.simulate_batch(robots, BATCH_COMMANDS, duration=2.0, dt=0.01)
    assert out["x"].shape == (3,)
    for i, r in enumerate(robots):
        run = db.simulate(r, commands=BATCH_COMMANDS, model="kinematic", integrator="euler", dt=0.01, duration=2.0, truth_rate=1000.0)
        tr = run["truth"]
        assert math.isclose(out["x"][i], tr["x"][-1], rel_tol=1e-9, abs_tol=1e-12), i
        assert math.isclose(out["theta"][i], tr["theta"][-1], rel_tol=1e-9, abs_tol=1e-12), i


def test_robots_of_different_wheels_in_a_batch_end_apart():
    # The middle robot, nominal, drives a symmetric S: the others veer off.
    out = db.simulate_batch(batch_robots(), BATCH_COMMANDS, duration=2.0, dt=0.01)
    assert out["y"][0] != out["y"][2]


def test_a_noisy_batch_repeats_for_the_same_seed():
    robots = batch_robots() * 100
    noisy = db.simulate_batch(robots, BATCH_COMMANDS, duration=2.0, slip_noise=0.01, seed=5)
    again = db.simulate_batch(robots, BATCH_COMMANDS, duration=2.0, slip_noise=0.01, seed=5)
    assert np.array_equal(noisy["x"], again["x"])


def test_a_noisy_batchs_results_do_not_depend_on_its_size():
    # Each robot is seeded by its index.
    robots = batch_robots()
    big = db.simulate_batch(robots * 100, BATCH_COMMANDS, duration=2.0, slip_noise=0.01, seed=5)
    small = db.simulate_batch(robots, BATCH_COMMANDS, duration=2.0, slip_noise=0.01, seed=5)
    assert np.array_equal(big["x"][:3], small["x"])


STRAIGHT = ([0.0, 1.0], [0.5, 0.5], [0.5, 0.5])


@pytest.mark.parametrize(
    "exception,match,robots,commands,kwargs",
    [
        pytest.param(ValueError, "give steps or duration", None, BATCH_COMMANDS, {}, id="neither steps nor duration"),
        pytest.param(TypeError, "robots must be duckiebot.Robot objects, got str", ["DB21M"], BATCH_COMMANDS, {"steps": 10}, id="a robot by name"),
        # The batch is checked as the single run is.
        pytest.param(ValueError, "tolerance", None, STRAIGHT, {"steps": 10, "tolerance": -1.0}, id="a negative tolerance"),
        pytest.param(ValueError, "^dt= takes a number above 0 and at most 3600 s, got 1e308$", None, STRAIGHT, {"steps": 10, "dt": 1e308}, id="a huge step"),
        pytest.param(ValueError, "^dt= takes a number above 0 and at most 3600 s, got 0$", None, STRAIGHT, {"duration": 1.0, "dt": 0.0}, id="a zero step"),
        pytest.param(ValueError, "steps= takes a whole number", None, STRAIGHT, {"steps": -1}, id="negative steps"),
        pytest.param(ValueError, "seed= takes a whole number", None, STRAIGHT, {"steps": 10, "seed": -1}, id="a negative seed"),
        pytest.param(ValueError, "does not come after the previous", None, ([0.0, 1.0, 0.5], [0.5] * 3, [0.5] * 3), {"steps": 10}, id="commands going back in time"),
        pytest.param(ValueError, "robot-steps", "1000 robots", STRAIGHT, {"steps": 10**9}, id="too much work"),
    ],
)
def test_simulate_batch_refuses_bad_arguments(exception, match, robots, commands, kwargs):
    if robots is None:
        robots = [db.Robot()]
    elif robots == "1000 robots":
        robots = [db.Robot()] * 1000
    refused(exception, match, lambda: db.simulate_batch(robots, commands, **kwargs))


def test_a_robot_can_be_changed_while_another_thread_simulates_with_it():
    r = db.Robot()
    worker = threading.Thread(target=lambda: db.simulate_batch([r] * 2000, STRAIGHT, steps=20_000))
    worker.start()
    clock.sleep(0.05)
    r.baseline = 0.11
    worker.join()
    assert r.baseline == 0.11


def test_the_readme_python_examples_run(capsys):
    # Every ```python block of python/README.md, in order, in one namespace.
    text = (ROOT / "python" / "README.md").read_text()
    blocks = [b.split("```", 1)[0] for b in text.split("```python\n")[1:]]
    assert len(blocks) >= 2
    ns = {}
    for b in blocks:
        exec(compile(b, "README.md", "exec"), ns)
    out = capsys.readouterr().out.split()
    assert len(out) >= 4


def _keywords(x, key="a", retries=0):
    return (x, key, retries)


def test_map_runs_hands_every_keyword_to_the_function():
    # (On a cluster too: test_fleet.py.)
    assert fleet.map_runs(_keywords, [1], key="b", retries=3) == [(1, "b", 3)]


# --- Calibration -------------------------------------------------------------


def close(a, b, rel=1e-10):
    return math.isclose(a, b, rel_tol=rel, abs_tol=1e-15)


@pytest.fixture(scope="module")
def square(tmp_path_factory):
    """A counter-clockwise square of a robot with a smaller left wheel
    (0.0315 m) and a wider baseline (0.103 m), quadrature encoders: its
    folder (encoders.csv, truth.csv, imu.csv)."""
    d = tmp_path_factory.mktemp("square")
    cli("simulate", "--scenario", "square-ccw", "--quadrature", "--wheel-radius-left", "0.0315", "--baseline", "0.103", "--out", "s", cwd=d)
    return d / "s"


LEAST_SQUARES_KEYS = ["baseline", "marker_x", "marker_y", "wheel_radius_left", "wheel_radius_right", "wheel_ratio"]


def test_least_squares_calibration_equals_the_command(square, tmp_path):
    s = square
    want = json.loads(cli("calibrate", "--json", "least-squares", "--encoders", s / "encoders.csv", "--truth", s / "truth.csv", "--time-offset", "0", cwd=tmp_path).stdout)
    got = db.calibrate.least_squares(s / "encoders.csv", s / "truth.csv", time_offset=0.0)
    assert got.method == want["method"]
    assert sorted(got.estimates) == LEAST_SQUARES_KEYS
    for key, e in got.estimates.items():
        w = want["estimates"][key]
        assert close(e.value, w["value"]) and close(e.stderr, w["stderr"]), key


def test_least_squares_calibration_finds_the_imperfect_robot_within_its_uncertainty(square):
    got = db.calibrate.least_squares(square / "encoders.csv", square / "truth.csv", time_offset=0.0)
    assert abs(got["wheel_radius_left"].value - 0.0315) < 4 * got["wheel_radius_left"].stderr + 1e-6
    assert abs(got["baseline"].value - 0.103) < 4 * got["baseline"].stderr + 1e-5
    assert got.robot.wheel_radius_left == got["wheel_radius_left"].value


def test_least_squares_calibration_of_arrays_equals_that_of_files(square):
    s = square
    got = db.calibrate.least_squares(s / "encoders.csv", s / "truth.csv", time_offset=0.0)
    log = db.read_log(s / "encoders.csv")
    truth = np.genfromtxt(s / "truth.csv", delimiter=",", names=True)
    arrays = db.calibrate.least_squares(
        {"t": log.encoders["t"], "wheel": log.encoders["wheel"], "ticks": log.encoders["ticks"]},
        {"t": truth["t"], "x": truth["x"], "y": truth["y"], "theta": truth["theta"]},
        time_offset=0.0,
    )
    assert sorted(arrays.estimates) == LEAST_SQUARES_KEYS
    for key, e in arrays.estimates.items():
        assert close(e.value, got[key].value, 1e-9), key


def test_gyro_calibration_equals_the_command(square, tmp_path):
    s = square
    want = json.loads(cli("calibrate", "--json", "gyro", "--encoders", s / "encoders.csv", "--imu", s / "imu.csv", cwd=tmp_path).stdout)
    got = db.calibrate.gyro(s / "encoders.csv", s / "imu.csv")
    assert sorted(got.estimates) == ["gyro_bias", "gyro_scale_error"]
    for key, e in got.estimates.items():
        assert close(e.value, want["estimates"][key]["value"]), key


def test_umbmark_calibration_equals_the_command(tmp_path):
    # The return errors of 5 runs each way.
    errors = tmp_path / "errors.csv"
    errors.write_text("direction,x,y\n" + "".join(f"{d},{x},{y}\n" for d, x, y in [("cw", 0.05, -0.02), ("ccw", -0.04, 0.03)] * 5))
    want = json.loads(cli("calibrate", "--json", "umbmark", "--errors", errors, "--side", "4", cwd=tmp_path).stdout)
    got = db.calibrate.umbmark(["cw", "ccw"] * 5, [0.05, -0.04] * 5, [-0.02, 0.03] * 5, 4.0)
    assert sorted(got.estimates) == ["baseline", "e_b", "e_d", "wheel_radius_left", "wheel_radius_right"]
    for key, e in got.estimates.items():
        assert close(e.value, want["estimates"][key]["value"]), key


def test_motor_calibration_equals_the_command(tmp_path):
    cli("simulate", "--scenario", "motor-step", "--out", "ms", cwd=tmp_path)
    want = json.loads(cli("calibrate", "--json", "motor", "--log", tmp_path / "ms" / "motor.csv", cwd=tmp_path).stdout)
    got = db.calibrate.motor(tmp_path / "ms" / "motor.csv")
    assert sorted(got.estimates) == ["dead_band", "intercept", "slope", "time_constant"]
    for key, e in got.estimates.items():
        assert close(e.value, want["estimates"][key]["value"]), key


def test_two_step_calibration_equals_the_command(tmp_path):
    cli("simulate", "--scenario", "straight", "--quadrature", "--wheel-radius-left", "0.0314", "--out", "st", cwd=tmp_path)
    cli("simulate", "--scenario", "spin", "--quadrature", "--baseline", "0.104", "--out", "sp", cwd=tmp_path)
    st, sp = columns(tmp_path / "st" / "truth.csv"), columns(tmp_path / "sp" / "truth.csv")
    distance, drift, angle = float(st["x"][-1]), float(st["y"][-1]), float(sp["theta"][-1])
    want = json.loads(cli("calibrate", "--json", "two-step", "--straight", "st/encoders.csv", "--distance", repr(distance),
                          "--drift", repr(drift), "--spin", "sp/encoders.csv", "--angle", repr(angle), cwd=tmp_path).stdout)
    got = db.calibrate.two_step(tmp_path / "st" / "encoders.csv", tmp_path / "sp" / "encoders.csv", distance, angle, drift=drift)
    assert got.estimates
    assert sorted(got.estimates) == ["baseline", "wheel_radius_left", "wheel_radius_right"]
    for key, e in got.estimates.items():
        assert close(e.value, want["estimates"][key]["value"]), key


def test_gain_trim_calibration_equals_the_command(tmp_path):
    want = json.loads(cli("calibrate", "--json", "gain-trim", "--speed", "0.3", "--duration", "5", "--x", "1.4", "--y", "0.05", cwd=tmp_path).stdout)
    got = db.calibrate.gain_trim(0.3, 5.0, 1.4, 0.05)
    assert sorted(got.estimates) == ["gain", "trim"]
    for key, e in got.estimates.items():
        assert close(e.value, want["estimates"][key]["value"]), key


def test_drifting_left_is_a_negative_trim():
    # The right wheel turns further.
    assert db.calibrate.gain_trim(0.3, 5.0, 1.4, 0.05)["trim"].value < 0


@pytest.mark.parametrize(
    "exception,match,call",
    [
        pytest.param(OSError, "nowhere.csv", lambda: db.calibrate.least_squares("nowhere.csv", "truth.csv"), id="a missing file"),
        pytest.param(ValueError, "missing column 'x'",
                     lambda: db.calibrate.least_squares({"t": [0.0, 1.0], "left": [0, 1], "right": [0, 1]}, {"t": [0.0, 1.0], "y": [0, 0]}),
                     id="a truth without x"),
        pytest.param(ValueError, "truth:1: field 't'",
                     lambda: db.calibrate.least_squares({"t": [0.0, 1.0], "left": [0, 1], "right": [0, 1]}, {"t": [0.0, 0.0], "x": [0, 1], "y": [0, 0]}),
                     id="a truth time that does not advance"),
        # (Indexed past the end, they would be a panic, not an exception.)
        pytest.param(ValueError, "t, left and right differ in length \\(3, 2, 3\\)",
                     lambda: db.calibrate.least_squares({"t": [0.0, 1.0, 2.0], "left": [0, 1], "right": [0, 1, 2]},
                                                        {"t": [0.0, 1.0, 2.0], "x": [0.0] * 3, "y": [0.0] * 3}),
                     id="columns of different lengths"),
        pytest.param(TypeError, "encoders must be a path, a dict of arrays or a duckiebot.Log, got int",
                     lambda: db.calibrate.least_squares(42, "truth.csv"), id="encoders of the wrong type"),
        pytest.param(ValueError, "runs:1: direction 'up'", lambda: db.calibrate.umbmark(["cw", "up"], [0.1, 0.1], [0.1, 0.1], 4.0),
                     id="an unknown direction"),
    ],
)
def test_calibration_refuses_bad_input_naming_what_is_wrong(exception, match, call):
    refused(exception, match, call)


def test_calibration_messages_name_this_packages_keywords_not_the_commands_flags():
    # A run that stands still: no clock offset to be found.
    with pytest.raises(ValueError, match="give time_offset=, or raise max_offset=") as e:
        db.calibrate.least_squares({"t": np.arange(100) / 30.0, "left": np.zeros(100), "right": np.zeros(100)},
                                   {"t": np.arange(100) / 30.0, "x": np.zeros(100), "y": np.zeros(100)})
    assert "--" not in str(e.value), e.value


@pytest.mark.parametrize(
    "match,make",
    [
        pytest.param("v0 moves at 1e308 m/s", lambda d: d.initialize(c0=(np.eye(3), np.array([[0, 0, 1e308], [0, 0, 0], [0, 0, 0]])), t0=0), id="a velocity of 1e308"),
        pytest.param("t0 = 1e300 s is beyond", lambda d: d.initialize(c0=(np.eye(3), np.zeros((3, 3))), t0=1e300), id="t0 of 1e300"),
        pytest.param("does not move a clock", lambda d: d.initialize(c0=(np.eye(3), np.zeros((3, 3))), t0=1e9).integrate(1e-9, db.gym.PWMCommands(0.5, 0.5)), id="a step too short for the clock"),
        pytest.param("dt must be a positive number", lambda d: d.initialize(c0=(np.eye(3), np.zeros((3, 3)))).integrate(float("inf"), db.gym.PWMCommands(0.5, 0.5)), id="an infinite step"),
        pytest.param("diverges", lambda d: d.initialize(c0=(np.eye(3), np.zeros((3, 3)))).integrate(30.0, db.gym.PWMCommands(1, 1)).integrate(30.0, db.gym.PWMCommands(1, 1)), id="a step the model diverges on"),
    ],
)
def test_a_state_or_step_no_duckiebot_takes_is_refused(match, make):
    """The drop-in refuses what would give NaN poses or a clock that stops."""
    with pytest.raises(ValueError, match=match):
        make(db.gym.get_DB18_nominal(0.15))


@pytest.mark.parametrize(
    "name,call",
    [
        pytest.param("simulate", lambda tmp: db.simulate(scenario="circle", duration=200000.0), id="a long simulation"),
        pytest.param("read_log", lambda tmp: db.read_log(tmp / "big.csv"), id="a large CSV log"),
    ],
)
def test_ctrl_c_stops_a_long_call_within_a_fraction_of_a_second(name, call, tmp_path):
    """A SIGINT 0.3 s into a call that would take many seconds raises
    KeyboardInterrupt within 0.5 s of the signal, not when the call ends."""
    import signal
    import threading

    if name == "read_log":
        with open(tmp_path / "big.csv", "w") as f:
            f.write("t,left,right\n")
            row = "".join(f"{k * 0.01:.2f},{k},{k}\n" for k in range(100_000))
            for _ in range(40):
                f.write(row)
    # Python's own Ctrl-C handler, whatever this process inherited (a
    # command started in the background by a non-interactive shell ignores
    # SIGINT, and Python then installs none).
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    timer = threading.Timer(0.3, lambda: signal.pthread_kill(threading.main_thread().ident, signal.SIGINT))
    start = clock.perf_counter()
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            call(tmp_path)
    finally:
        timer.cancel()
        signal.signal(signal.SIGINT, before)
    took = clock.perf_counter() - start
    assert took < 0.8, f"{name}: the interrupt took effect after {took:.2f} s"


def test_a_robots_calibration_folder_is_read_as_the_command_reads_it(tmp_path):
    """Robot.from_calibration_dir reads Duckietown's encoder and kinematics
    files (the command's --calibration-dir, the node's ~calibration_dir)."""
    for wheel in ("left", "right"):
        (tmp_path / "encoder" / wheel).mkdir(parents=True)
        (tmp_path / "encoder" / wheel / "bot.yaml").write_text("resolution: 270\n")
    (tmp_path / "kinematics").mkdir()
    (tmp_path / "kinematics" / "bot.yaml").write_text("baseline: 0.11\nradius: 0.0335\ngain: 1.0\ntrim: 0.0\n")
    r = db.Robot.from_calibration_dir(tmp_path, veh="bot")
    toml = r.to_toml()
    assert "ticks_per_revolution = 270" in toml, toml
    assert "wheel_radius_left = 0.0335" in toml, toml
    (tmp_path / "encoder" / "left" / "bot.yaml").write_text("resolution: 135\n")
    with pytest.raises(ValueError, match="the two encoders' resolutions differ, left 135"):
        db.Robot.from_calibration_dir(tmp_path, veh="bot")
    with pytest.raises(ValueError, match="not a robot name"):
        db.Robot.from_calibration_dir(tmp_path, veh="a b")


def test_a_log_prints_as_a_short_summary_and_the_package_shows_only_its_own_names():
    """repr(log) in a notebook: topics, counts and spans, not 80 000
    characters of arrays; dir(db) lists the package's names only."""
    log = db.read_log(FIXTURES / "duckie.bag")
    text = repr(log)
    assert len(text) < 1000, len(text)
    assert "encoders=300 rows 1700000000.000…1700000004.970 s" in text, text
    assert "'truth': '/mocap/duckie/pose'" in text, text
    names = dir(db)
    assert not {"Any", "np", "os", "Dict", "dataclass", "field"} & set(names), names
    assert {"read_log", "odometry", "Robot", "calibrate", "MAX_WHEEL_SPEED"} <= set(names), names
    assert all(hasattr(db, n) for n in names)


def test_wheels_given_by_name_are_the_wheels_given_by_number():
    t = np.array([0.0, 0.01, 1.0, 1.01])
    ticks = np.array([0, 0, 135, 140])
    by_number = db.odometry(t, wheel=[0, 1, 0, 1], ticks=ticks)
    by_name = db.odometry(t, wheel=np.array(["left", "right", "left", "right"]), ticks=ticks)
    assert np.array_equal(by_number["x"], by_name["x"]) and np.array_equal(by_number["theta"], by_name["theta"])
    assert by_name["theta"][-1] > 0.01  # the right wheel went 5 ticks further: a left turn
    with pytest.raises(ValueError, match="arrays:2: field 'wheel': expected 'left' or 'right', got 'Left'"):
        db.odometry(t, wheel=["left", "right", "Left", "right"], ticks=ticks)


def test_exact_stamps_give_the_commands_poses_to_the_bit(tmp_path):
    """t_ns (int64 nanoseconds) are counted as the command counts them:
    the same poses, bit for bit; epoch seconds in a float are not exact."""
    log = db.read_log(FIXTURES / "duckie.bag")
    e = log.encoders
    cli("odometry", FIXTURES / "duckie.bag", "--out", "o.csv", cwd=tmp_path)
    want = columns(tmp_path / "o.csv")
    got = db.odometry(t_ns=e["t_ns"], wheel=e["wheel"], ticks=e["ticks"])
    for k in ("x", "y", "theta"):
        assert np.array_equal(got[k], want[k]), k
    assert np.array_equal(got["t_ns"], e["t_ns"]) and got["t"].dtype == np.float64
    # As the log's own odometry gives them.
    assert np.array_equal(log.odometry()["x"], got["x"])
    with pytest.raises(ValueError, match="not both"):
        db.odometry(e["t"], t_ns=e["t_ns"], wheel=e["wheel"], ticks=e["ticks"])
    with pytest.raises(TypeError, match="t_ns must be a 1-D array of integers"):
        db.odometry(t_ns=e["t"], wheel=e["wheel"], ticks=e["ticks"])


def test_wheel_speeds_are_named_as_the_command_names_them():
    r = db.Robot()
    run = db.simulate(r, "circle", model="kinematic")
    assert {"wheel_speed_left", "wheel_speed_right"} <= set(run["truth"])
    v, w = db.forward(r, wheel_speed_left=9.0, wheel_speed_right=10.0)
    assert math.isclose(v, 0.0318 * 9.5, rel_tol=1e-12) and math.isclose(w, 0.0318 / 0.1, rel_tol=1e-12)


def test_compare_gives_the_errors_odometry_truth_prints(tmp_path):
    """The same numbers as the command for the same inputs: the clock
    offset found from the log, given, or not known (then as stamped)."""
    bag = FIXTURES / "duckie.bag"
    log = db.read_log(bag)
    est = log.odometry()
    for extra, kwargs in (([], {"log": bag}), (["--time-offset", "0.9"], {"time_offset": 0.9}), (["--time-offset", "0"], {})):
        want = json.loads(cli("odometry", bag, "--truth", bag, "--out", "o.csv", "--json", *extra, cwd=tmp_path).stdout)
        got = db.compare(est, bag, **kwargs)
        assert got["error"]["compared"] == want["error"]["compared"], extra
        for k in ("final", "rms", "max"):
            assert got["error"][k] == pytest.approx(want["error"][k], rel=1e-9), (extra, k)
        if kwargs:
            assert got["clock_offset"]["value"] == pytest.approx(want["clock_offset"]["value"], rel=1e-9)
        else:
            assert "give log= or time_offset=" in got["clock_offset"]["error"]
    # A Log's truth dict, too; and the fixture's drive within its geometry's
    # error (57 mm at the end, as the command says).
    got = db.compare(est, log, log=bag)
    assert 0.05 < got["error"]["final"] < 0.065
    with pytest.raises(ValueError, match="needs t_ns or t"):
        db.compare({"x": [0.0]}, bag)
