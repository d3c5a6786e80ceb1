"""Issue 13: the Python package against the `duckiebot` command (the same
input gives the same numbers, to 1e-12) and against numbers checked by hand;
bad arguments raise Python exceptions with the command's messages."""

import csv
import json
import math
import os
import pickle
import subprocess
from pathlib import Path

import numpy as np
import pytest

import duckiebot as db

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


# --- Robot -----------------------------------------------------------------


def test_issue_13_robot_presets_toml_and_pickle(tmp_path):
    r = db.Robot.preset("db21m")
    assert (r.name, r.wheel_radius_left, r.baseline, r.ticks_per_revolution) == ("DB21M", 0.0318, 0.1, 135)
    assert db.Robot() == r and db.PRESETS == ["DB21M", "DB21J", "DB19", "DB18"]
    # The TOML the command prints.
    assert r.to_toml() == cli("params", cwd=tmp_path).stdout
    assert db.Robot.from_toml(r.to_toml()) == r
    r2 = r.copy()
    r2.wheel_radius_left = 0.0312
    r2.baseline = 0.104
    assert (r2.half_axle, r2 == r) == (0.052, False)
    r2.save(tmp_path / "r.toml")
    assert db.Robot.load(tmp_path / "r.toml").wheel_radius_left == 0.0312
    # Every digit survives pickling (Dask sends robots to workers).
    r2.wheel_radius_right = 0.1 / 3
    assert pickle.loads(pickle.dumps(r2)) == r2
    assert r2.to_dict()["wheel_radius_right"] == 0.1 / 3


def test_issue_13_robot_errors_are_python_exceptions(tmp_path):
    with pytest.raises(ValueError, match="unknown robot preset 'DB99': expected one of DB21M, DB21J, DB19, DB18"):
        db.Robot.preset("DB99")
    r = db.Robot()
    with pytest.raises(ValueError, match="wheel_radius_left"):
        r.wheel_radius_left = -0.03
    assert r.wheel_radius_left == 0.0318, "a refused value changes nothing"
    with pytest.raises(ValueError):
        r.wheel_radius_left = float("nan")
    with pytest.raises(OSError, match="nowhere.toml"):
        db.Robot.load(tmp_path / "nowhere.toml")
    (tmp_path / "bad.toml").write_text("wheel_radius_left = 'big'\n")
    with pytest.raises(ValueError, match="bad.toml"):
        db.Robot.load(tmp_path / "bad.toml")
    # Saving over a folder is refused, as the command refuses it.
    with pytest.raises(ValueError, match="is not a regular file"):
        r.save(tmp_path)


def test_issue_13_duckietown_yaml(tmp_path):
    (tmp_path / "cal.yaml").write_text("baseline: 0.104\ngain: 0.9\nk: 27.0\nlimit: 1.0\nradius: 0.0331\ntrim: 0.05\n")
    r = db.Robot.from_duckietown_yaml(tmp_path / "cal.yaml")
    assert (r.gain, r.trim, r.k) == (0.9, 0.05, 27.0)
    # The YAML's geometry sets the wheels (MODEL.md §8).
    assert math.isclose(r.baseline, 0.104) and math.isclose(r.wheel_radius_left, 0.0331)


# --- Kinematics ------------------------------------------------------------


def test_issue_13_kinematics_by_hand_and_against_the_command(tmp_path):
    r = db.Robot()
    # Both wheels at 10 rad/s: v = Rω, no turn; opposite: ω = 2Rφ̇/2L.
    v, w = db.forward(r, [10.0, 10.0], [10.0, -10.0])
    assert np.allclose(v, [0.318, 0.0], atol=1e-15) and np.allclose(w, [0.0, -6.36], atol=1e-12)
    assert db.forward(r, 1.0, 1.0) == (0.0318, 0.0)
    # inverse undoes forward.
    wl, wr = db.inverse(r, *db.forward(r, np.linspace(-5, 5, 11), np.linspace(3, -2, 11)))
    assert np.allclose(wl, np.linspace(-5, 5, 11), atol=1e-12) and np.allclose(wr, np.linspace(3, -2, 11), atol=1e-12)
    j = json.loads(cli("kinematics", "--json", "inverse", "--v", "0.3", "--omega", "1", cwd=tmp_path).stdout)
    dl, dr = db.duty_from_twist(r, 0.3, 1.0)
    assert math.isclose(dl, j["duty_left"], rel_tol=1e-11) and math.isclose(dr, j["duty_right"], rel_tol=1e-11)
    wl, wr = db.inverse(r, 0.3, 1.0)
    assert math.isclose(wl, j["wheel_speed_left"], rel_tol=1e-11) and math.isclose(wr, j["wheel_speed_right"], rel_tol=1e-11)
    j = json.loads(cli("kinematics", "--json", "forward", "--left", "0.5", "--right", "0.6", cwd=tmp_path).stdout)
    sl, sr = db.wheel_speeds_from_duty(r, 0.5, 0.6)
    assert (sl, sr) == (j["wheel_speed_left"], j["wheel_speed_right"])
    v, w = db.forward(r, sl, sr)
    assert math.isclose(v, j["v"], rel_tol=1e-11) and math.isclose(w, j["omega"], rel_tol=1e-11)
    # Shapes broadcast; a 2-D array keeps its shape.
    v, w = db.forward(r, np.ones((2, 3)), 2.0)
    assert v.shape == (2, 3)
    with pytest.raises(ValueError):
        db.forward(r, [1.0, 2.0], [1.0, 2.0, 3.0])


# --- Odometry --------------------------------------------------------------


def test_issue_13_odometry_of_events_equals_the_command(tmp_path):
    cli("simulate", "--scenario", "figure-eight", "--out", "s", cwd=tmp_path)
    enc = tmp_path / "s" / "encoders.csv"
    for method in db.METHODS:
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


def test_issue_13_odometry_of_paired_counts_by_hand_and_against_the_command(tmp_path):
    r = db.Robot()
    # One revolution of both wheels: 2πR straight ahead.
    p = db.odometry([0.0, 1.0], [0, 135], [0, 135], robot=r)
    assert math.isclose(p["x"][-1], 2 * math.pi * 0.0318, rel_tol=1e-12) and p["y"][-1] == 0.0
    # 67 ticks each way in place: θ = 2·67·(2πR/135)/2L.
    p = db.odometry([0.0, 1.0], [0, -67], [0, 67], robot=r)
    assert math.isclose(p["theta"][-1], 67 / 135 * 2 * math.pi * 0.0318 / 0.05, rel_tol=1e-12)
    rng = np.random.default_rng(3)
    t = np.arange(3000) / 30.0
    left = np.cumsum(rng.integers(0, 6, 3000))
    right = np.cumsum(rng.integers(0, 6, 3000))
    with open(tmp_path / "paired.csv", "w") as f:
        f.write("t,left,right\n")
        for row in zip(t, left, right):
            f.write(f"{float(row[0])!r},{row[1]},{row[2]}\n")
    cli("odometry", "paired.csv", "--out", "o.csv", cwd=tmp_path)
    want = columns(tmp_path / "o.csv")
    got = db.odometry(t, left, right, robot=r)
    for k in ("x", "y", "theta"):
        assert np.allclose(got[k], want[k], rtol=1e-12, atol=1e-12), k
    assert np.array_equal(got["t"], t)
    frame = db.odometry(t, left, right, robot=r, as_frame=True)
    assert list(frame.columns) == ["t", "x", "y", "theta"] and len(frame) == 3000
    # Floats that are whole counts are counts.
    assert np.array_equal(db.odometry(t, left.astype(float), right, robot=r)["x"], got["x"])


def test_issue_13_odometry_errors_name_the_sample():
    r = db.Robot()
    with pytest.raises(ValueError, match=r"arrays:2: field 't': time 0.5 is earlier than the previous row's 1.0"):
        db.odometry([0.0, 1.0, 0.5], [0, 1, 2], [0, 1, 2], robot=r)
    with pytest.raises(ValueError, match="arrays:1: field 't': NaN is not a time"):
        db.odometry([0.0, float("nan")], [0, 1], [0, 1], robot=r)
    with pytest.raises(ValueError, match="differ in length"):
        db.odometry([0.0, 1.0], [0, 1, 2], [0, 1], robot=r)
    with pytest.raises(ValueError, match="method= takes one of euler, euler-new-heading, midpoint, exact, got 'rk5'"):
        db.odometry([0.0, 1.0], [0, 1], [0, 1], robot=r, method="rk5")
    with pytest.raises(ValueError, match="arrays:1: field 'left': 1.5 is not a whole count"):
        db.odometry([0.0, 1.0], [0, 1.5], [0, 1], robot=r)
    with pytest.raises(ValueError, match="neither 0 \\(left\\) nor 1 \\(right\\)"):
        db.odometry([0.0, 1.0], wheel=[0, 2], ticks=[0, 1], robot=r)
    # A change of count no wheel can make: refused with its sample.
    with pytest.raises(ValueError, match="arrays:1"):
        db.odometry([0.0, 0.01], [0, 100000], [0, 0], robot=r)
    with pytest.raises(TypeError):
        db.odometry([0.0, 1.0], [0, 1], [0, 1], robot="DB21M")


# --- Logs and the simulator --------------------------------------------------


def test_issue_13_read_log_equals_the_commands_export(tmp_path):
    for name in ("duckie.bag", "duckie-lz4.bag", "duckie-ros1.mcap", "duckie-cdr.mcap", "duckie-json.mcap"):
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
    with pytest.raises(OSError, match="missing.bag"):
        db.read_log(tmp_path / "missing.bag")
    (tmp_path / "cut.bag").write_bytes((FIXTURES / "duckie.bag").read_bytes()[:5000])
    with pytest.raises(ValueError, match="cut.bag"):
        db.read_log(tmp_path / "cut.bag")


def test_issue_13_simulate_equals_the_command(tmp_path):
    for scenario, model in (("circle", "kinematic"), ("square-ccw", "dynamic")):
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
    # The kinematic model's circle: every truth sample as far from the
    # centre, v/ω, left of the start.
    run = db.simulate(db.Robot(), "circle", model="kinematic")
    tr = run["truth"]
    mid = len(tr["v"]) // 2
    radius = tr["v"][mid] / tr["omega"][mid]
    assert 0.1 < radius < 2.0
    assert np.allclose(np.hypot(tr["x"], tr["y"] - radius), radius, rtol=1e-9)
    # Commands as arrays: both wheels at duty 0.5 for 2 s go straight.
    run = db.simulate(db.Robot(), commands=([0.0, 2.0], [0.5, 0.5], [0.5, 0.5]), model="kinematic")
    assert abs(run["truth"]["y"][-1]) < 1e-12 and run["truth"]["x"][-1] > 0.5
    with pytest.raises(ValueError, match="scenario= takes one of straight"):
        db.simulate(db.Robot(), "loop-the-loop")
    with pytest.raises(ValueError, match="max_steps"):
        db.simulate(db.Robot(), "circle", dt=1e-9, duration=1e6)
    with pytest.raises(ValueError, match="dt= takes a number above 0 and at most 3600 s, got -1"):
        db.simulate(db.Robot(), "circle", dt=-1.0)


# --- Calibration -------------------------------------------------------------


def close(a, b, rel=1e-10):
    return math.isclose(a, b, rel_tol=rel, abs_tol=1e-15)


def test_issue_13_calibrations_equal_the_command(tmp_path):
    cli("simulate", "--scenario", "square-ccw", "--quadrature", "--wheel-radius-left", "0.0315", "--baseline", "0.103", "--out", "s", cwd=tmp_path)
    s = tmp_path / "s"
    want = json.loads(cli("calibrate", "--json", "least-squares", "--encoders", s / "encoders.csv", "--truth", s / "truth.csv", "--time-offset", "0", cwd=tmp_path).stdout)
    got = db.calibrate.least_squares(s / "encoders.csv", s / "truth.csv", time_offset=0.0)
    assert got.method == want["method"]
    for key, e in got.estimates.items():
        w = want["estimates"][key]
        assert close(e.value, w["value"]) and close(e.stderr, w["stderr"]), key
    # The imperfect robot found, within its uncertainty.
    assert abs(got["wheel_radius_left"].value - 0.0315) < 4 * got["wheel_radius_left"].stderr + 1e-6
    assert abs(got["baseline"].value - 0.103) < 4 * got["baseline"].stderr + 1e-5
    assert got.robot.wheel_radius_left == got["wheel_radius_left"].value
    # The same from arrays.
    log = db.read_log(s / "encoders.csv")
    truth = np.genfromtxt(s / "truth.csv", delimiter=",", names=True)
    arrays = db.calibrate.least_squares(
        {"t": log.encoders["t"], "wheel": log.encoders["wheel"], "ticks": log.encoders["ticks"]},
        {"t": truth["t"], "x": truth["x"], "y": truth["y"], "theta": truth["theta"]},
        time_offset=0.0,
    )
    for key, e in arrays.estimates.items():
        assert close(e.value, got[key].value, 1e-9), key
    # The gyro.
    want = json.loads(cli("calibrate", "--json", "gyro", "--encoders", s / "encoders.csv", "--imu", s / "imu.csv", cwd=tmp_path).stdout)
    got = db.calibrate.gyro(s / "encoders.csv", s / "imu.csv")
    for key, e in got.estimates.items():
        assert close(e.value, want["estimates"][key]["value"]), key
    # UMBmark: the return errors of 5 runs each way.
    errors = tmp_path / "errors.csv"
    errors.write_text("direction,x,y\n" + "".join(f"{d},{x},{y}\n" for d, x, y in [("cw", 0.05, -0.02), ("ccw", -0.04, 0.03)] * 5))
    want = json.loads(cli("calibrate", "--json", "umbmark", "--errors", errors, "--side", "4", cwd=tmp_path).stdout)
    got = db.calibrate.umbmark(["cw", "ccw"] * 5, [0.05, -0.04] * 5, [-0.02, 0.03] * 5, 4.0)
    for key, e in got.estimates.items():
        assert close(e.value, want["estimates"][key]["value"]), key
    # The motor.
    cli("simulate", "--scenario", "motor-step", "--out", "ms", cwd=tmp_path)
    want = json.loads(cli("calibrate", "--json", "motor", "--log", tmp_path / "ms" / "motor.csv", cwd=tmp_path).stdout)
    got = db.calibrate.motor(tmp_path / "ms" / "motor.csv")
    for key, e in got.estimates.items():
        assert close(e.value, want["estimates"][key]["value"]), key


def test_issue_13_calibration_errors():
    with pytest.raises(OSError, match="nowhere.csv"):
        db.calibrate.least_squares("nowhere.csv", "truth.csv")
    with pytest.raises(ValueError, match="missing column 'x'"):
        db.calibrate.least_squares({"t": [0.0, 1.0], "left": [0, 1], "right": [0, 1]}, {"t": [0.0, 1.0], "y": [0, 0]})
    with pytest.raises(ValueError, match="truth:1: field 't'"):
        db.calibrate.least_squares({"t": [0.0, 1.0], "left": [0, 1], "right": [0, 1]}, {"t": [0.0, 0.0], "x": [0, 0], "y": [0, 0]})
    with pytest.raises(TypeError):
        db.calibrate.least_squares(42, "truth.csv")


def test_issue_13_gyro_aided_odometry_equals_the_command(tmp_path):
    bag = FIXTURES / "duckie.bag"
    for fusion in ("ekf", "gyrodometry"):
        cli("odometry", bag, "--gyro", "--fusion", fusion, "--out", "f.csv", cwd=tmp_path)
        want = columns(tmp_path / "f.csv")
        got = db.read_log(bag).odometry(gyro=True, fusion=fusion)
        for k in ("x", "y", "theta", "var_x", "var_y", "var_theta", "gyro_bias"):
            assert np.allclose(got[k], want[k], rtol=1e-12, atol=1e-12), (fusion, k)
        assert np.array_equal(got["slip"], want["slip"].astype(bool))
        g = got["gyro"]
        assert g["imu_samples"] == 500 and any("after the encoder log" in w for w in g["warnings"])
    # The wheels say straight on while the gyro turns 0.5 rad: slip, found
    # and sized.
    r = db.Robot()
    t = np.arange(0, 4.0, 1 / 30)
    turning = (t > 2) & (t < 2.5)
    left = np.arange(len(t), dtype=np.int64)
    right = left.copy()
    ti = np.arange(0, 4.0, 0.01)
    gyro = np.where((ti > 2) & (ti < 2.5), 1.0, 0.0)
    out = db.odometry(t, left, right, robot=r, imu=(ti, gyro))
    assert out["slip"][turning].any() and not out["slip"][t < 1.8].any()
    slips = out["gyro"]["slips"]
    assert slips and abs(sum(s["turn"] for s in slips) - 0.5) < 0.05
    with pytest.raises(ValueError, match="imu:1: field 'gyro_z'"):
        db.odometry(t, left, right, robot=r, imu=([0.0, 0.01], [0.0, float("inf")]))
    with pytest.raises(ValueError, match="fusion= takes one of ekf, gyrodometry"):
        db.odometry(t, left, right, robot=r, imu=(ti, gyro), fusion="kalman")


def test_issue_13_long_work_releases_the_gil():
    # While odometry of 3·10⁶ samples runs in a thread, Python code in this
    # one keeps running: a counter advances during the call.
    import threading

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


def test_issue_13_batch_simulation():
    base = db.Robot()
    robots = []
    for f in (0.99, 1.0, 1.01):
        r = base.copy()
        r.wheel_radius_left = base.wheel_radius_left * f
        robots.append(r)
    commands = ([0.0, 1.0], [0.4, 0.5], [0.5, 0.4])
    out = db.simulate_batch(robots, commands, duration=2.0, dt=0.01)
    assert out["x"].shape == (3,)
    # Each robot alone, by the simulator, ends where the batch says.
    for i, r in enumerate(robots):
        run = db.simulate(r, commands=commands, model="kinematic", integrator="euler", dt=0.01, duration=2.0, truth_rate=1000.0)
        tr = run["truth"]
        assert math.isclose(out["x"][i], tr["x"][-1], rel_tol=1e-9, abs_tol=1e-12), i
        assert math.isclose(out["theta"][i], tr["theta"][-1], rel_tol=1e-9, abs_tol=1e-12), i
    # The middle robot, nominal, drives a symmetric S: the others veer off.
    assert out["y"][0] != out["y"][2]
    # Results do not depend on the batch's size (each robot seeded by index).
    noisy = db.simulate_batch(robots * 100, commands, duration=2.0, slip_noise=0.01, seed=5)
    again = db.simulate_batch(robots * 100, commands, duration=2.0, slip_noise=0.01, seed=5)
    assert np.array_equal(noisy["x"], again["x"])
    with pytest.raises(ValueError, match="give steps or duration"):
        db.simulate_batch(robots, commands)
    with pytest.raises(TypeError):
        db.simulate_batch(["DB21M"], commands, steps=10)


def test_issue_13_the_readme_examples_run(tmp_path, capsys):
    # Every ```python block of python/README.md, in order, in one namespace.
    text = (ROOT / "python" / "README.md").read_text()
    blocks = [b.split("```", 1)[0] for b in text.split("```python\n")[1:]]
    assert len(blocks) >= 2
    ns = {}
    for b in blocks:
        exec(compile(b, "README.md", "exec"), ns)
    out = capsys.readouterr().out.split()
    assert len(out) >= 4


def test_issue_13_from_an_adversarial_tester(tmp_path):
    import threading
    import time as clock

    r = db.Robot()
    # A run whose arrays would not fit is refused at once, before any work.
    t0 = clock.perf_counter()
    with pytest.raises(ValueError, match="more than the limit of 2.0 GB: lower truth_rate=, or lower encoder_rate=, or lower duration=, or raise max_memory="):
        db.simulate(r, "straight", model="kinematic", duration=1e8, dt=1.0)
    with pytest.raises(ValueError, match="longer than the run"):
        db.simulate(r, "straight", dt=10.0)
    assert clock.perf_counter() - t0 < 1.0
    # A FIFO is refused, not waited on.
    fifo = tmp_path / "f"
    os.mkfifo(fifo)
    for call in (lambda: db.read_log(fifo), lambda: db.Robot.load(fifo), lambda: db.Robot.from_duckietown_yaml(fifo), lambda: db.calibrate.motor(fifo), lambda: r.save(fifo)):
        with pytest.raises(ValueError, match="FIFO|not a regular file"):
            call()
    with pytest.raises(ValueError, match="not a regular file"):
        r.save("-")
    # Paths of the wrong type are TypeError.
    with pytest.raises(TypeError):
        db.read_log(None)
    with pytest.raises(TypeError):
        db.read_log(5)
    # Kinematics refuses what is not a number, as the command does.
    with pytest.raises(ValueError, match="arrays:0"):
        db.forward(r, float("nan"), 1.0)
    with pytest.raises(ValueError, match="arrays:1"):
        db.inverse(r, [0.1, float("inf")], [0.0, 0.0])
    # The result's times are a copy; an empty log is an error on every path.
    t = np.arange(3.0)
    out = db.odometry(t, [0, 1, 2], [0, 1, 2], robot=r)
    out["t"][0] = 99.0
    assert t[0] == 0.0
    with pytest.raises(ValueError, match="no rows"):
        db.odometry([], [], [], robot=r)
    with pytest.raises(ValueError, match="no rows"):
        db.odometry([], wheel=[], ticks=[], robot=r)
    with pytest.raises(TypeError):
        db.odometry(None, [0, 1], [0, 1], robot=r)
    # A float count of 2^63 does not wrap.
    with pytest.raises(ValueError, match="not a whole count"):
        db.odometry([0.0, 1.0], [0.0, 2.0**63], [0, 0], robot=r)
    with pytest.raises(ValueError, match="imu needs the keys"):
        db.odometry([0.0, 1.0], [0, 1], [0, 1], robot=r, imu={"t": [0.0]})
    # The batch is checked as the single run is.
    cmd = ([0.0, 1.0], [0.5, 0.5], [0.5, 0.5])
    for kwargs, match in (
        ({"steps": 10, "tolerance": -1.0}, "tolerance"),
        ({"steps": 10, "dt": 1e308}, "^dt= takes a number above 0 and at most 3600 s, got 1e308$"),
        ({"duration": 1.0, "dt": 0.0}, "^dt= takes a number above 0 and at most 3600 s, got 0$"),
        ({"steps": -1}, "steps= takes a whole number"),
        ({"steps": 10, "seed": -1}, "seed= takes a whole number"),
    ):
        with pytest.raises(ValueError, match=match):
            db.simulate_batch([r], cmd, **kwargs)
    with pytest.raises(ValueError, match="does not come after the previous"):
        db.simulate_batch([r], ([0.0, 1.0, 0.5], [0.5] * 3, [0.5] * 3), steps=10)
    with pytest.raises(ValueError, match="robot-steps"):
        db.simulate_batch([r] * 1000, cmd, steps=10**9)
    # A robot can be changed while another thread runs with it.
    worker = threading.Thread(target=lambda: db.simulate_batch([r] * 2000, cmd, steps=20_000))
    worker.start()
    clock.sleep(0.05)
    r2 = r
    r2.baseline = 0.11
    worker.join()
    assert r.baseline == 0.11
    # Messages name this package's arguments, not the command's flags.
    with pytest.raises(ValueError) as e:
        db.calibrate.least_squares({"t": np.arange(100) / 30.0, "left": np.zeros(100), "right": np.zeros(100)},
                                   {"t": np.arange(100) / 30.0, "x": np.zeros(100), "y": np.zeros(100)})
    assert "--" not in str(e.value), e.value
    with pytest.raises(ValueError, match="runs:1: direction 'up'"):
        db.calibrate.umbmark(["cw", "up"], [0.1, 0.1], [0.1, 0.1], 4.0)
    # map_runs hands every keyword to the function, on a cluster too.
    from duckiebot import fleet
    assert fleet.map_runs(_keywords, [1], key="b", retries=3) == [(1, "b", 3)]


def _keywords(x, key="a", retries=0):
    return (x, key, retries)


def test_issue_13_two_step_and_gain_trim_equal_the_command(tmp_path):
    cli("simulate", "--scenario", "straight", "--quadrature", "--wheel-radius-left", "0.0314", "--out", "st", cwd=tmp_path)
    cli("simulate", "--scenario", "spin", "--quadrature", "--baseline", "0.104", "--out", "sp", cwd=tmp_path)
    st, sp = columns(tmp_path / "st" / "truth.csv"), columns(tmp_path / "sp" / "truth.csv")
    distance, drift, angle = float(st["x"][-1]), float(st["y"][-1]), float(sp["theta"][-1])
    want = json.loads(cli("calibrate", "--json", "two-step", "--straight", "st/encoders.csv", "--distance", repr(distance),
                          "--drift", repr(drift), "--spin", "sp/encoders.csv", "--angle", repr(angle), cwd=tmp_path).stdout)
    got = db.calibrate.two_step(tmp_path / "st" / "encoders.csv", tmp_path / "sp" / "encoders.csv", distance, angle, drift=drift)
    assert got.estimates
    for key, e in got.estimates.items():
        assert close(e.value, want["estimates"][key]["value"]), key
    want = json.loads(cli("calibrate", "--json", "gain-trim", "--speed", "0.3", "--duration", "5", "--x", "1.4", "--y", "0.05", cwd=tmp_path).stdout)
    got = db.calibrate.gain_trim(0.3, 5.0, 1.4, 0.05)
    for key, e in got.estimates.items():
        assert close(e.value, want["estimates"][key]["value"]), key
    # Drifting left means the right wheel turns further: trim goes negative.
    assert got["trim"].value < 0


def test_issue_13_read_log_of_truth_and_imu_csv(tmp_path):
    truth = db.read_log(FIXTURES / "duckie-truth.csv")
    assert truth.format == "truth" and truth.encoders is None
    want = columns(FIXTURES / "duckie-truth.csv")
    assert np.array_equal(truth.truth["x"], want["x"]) and np.array_equal(truth.truth["theta"], want["theta"])
    imu = db.read_log(FIXTURES / "duckie-imu.csv")
    assert imu.format == "imu" and np.array_equal(imu.imu["gyro_z"], columns(FIXTURES / "duckie-imu.csv")["gyro_z"])
    assert db.read_log(FIXTURES / "duckie-truth.csv", kind="truth").truth["x"][0] == want["x"][0]
    (tmp_path / "junk.csv").write_text("a,b,c\n1,2,3\n")
    with pytest.raises(ValueError, match="junk.csv"):
        db.read_log(tmp_path / "junk.csv")
    with pytest.raises(ValueError, match="unknown kind"):
        db.read_log(tmp_path / "junk.csv", kind="video")


def test_issue_13_calibration_columns_of_different_lengths_are_refused():
    # (They were indexed past the end: a Rust panic, not an exception.)
    with pytest.raises(ValueError, match="t, left and right differ in length \\(3, 2, 3\\)"):
        db.calibrate.least_squares({"t": [0.0, 1.0, 2.0], "left": [0, 1], "right": [0, 1, 2]},
                                   {"t": [0.0, 1.0, 2.0], "x": [0.0] * 3, "y": [0.0] * 3})
