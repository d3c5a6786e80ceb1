"""The parity table (tests/parity.json) through the Python package: each
row's option given as its keyword, accepted or refused with the words the
command and the ROS node use, the option spelled ``keyword=``."""

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

import duckiebot as db

ROOT = Path(__file__).resolve().parents[2]
FIXTURES = ROOT / "fixtures"
TABLE = json.loads((ROOT / "tests" / "parity.json").read_text())
DUCKIEBOT = os.environ.get("DUCKIEBOT", str(ROOT / "target" / "release" / "duckiebot"))


def rows():
    jobs = TABLE["jobs"]
    return [r for r in TABLE["rows"] if "python" in r.get("fronts", jobs[r["job"]])]


def value(option, text):
    """The row's text as this package takes it."""
    if option in ("method", "pairing", "fusion", "model", "integrator"):
        return text
    if option in ("covariance", "slip", "marker"):
        a, b = text.split(",")
        return (float(a), float(b))
    if option in ("max_steps", "steps"):
        return int(text)
    return float(text)


LOG = db.read_log(FIXTURES / "duckie-encoders.csv")
IMU = db.read_log(FIXTURES / "duckie-imu.csv", kind="imu")
COMMANDS = ([0.0, 0.5, 1.0], [0.3, 0.5, 0.0], [0.5, 0.3, 0.0])


def run(job, kw):
    robot = db.Robot()
    e = LOG.encoders
    if job == "odometry":
        return db.odometry(e["t"], wheel=e["wheel"], ticks=e["ticks"], robot=robot, **kw)
    if job == "gyro_odometry":
        imu = (IMU.imu["t"], IMU.imu["gyro_z"])
        return db.odometry(e["t"], wheel=e["wheel"], ticks=e["ticks"], robot=robot, imu=imu, **kw)
    if job == "simulate":
        kw.setdefault("duration", 1.0)
        return db.simulate(robot, "circle", **kw)
    if job == "simulate_batch":
        if "steps" not in kw:
            kw.setdefault("duration", 1.0)
        return db.simulate_batch([robot, robot], COMMANDS, **kw)
    if job == "robot_geometry":
        # The simulated robot's geometry is the Robot's attribute here.
        (key, v), = kw.items()
        r = robot.copy()
        setattr(r, key, v)
        return db.simulate(r, "circle", duration=1.0)
    if job == "least_squares":
        return db.calibrate.least_squares(FIXTURES / "duckie-encoders.csv", FIXTURES / "duckie-truth.csv", robot=robot, **kw)
    if job == "report":
        return db.report(FIXTURES / "duckie-encoders.csv", truth=FIXTURES / "duckie-truth.csv", robot=robot, **kw)
    raise AssertionError(f"no call for the job {job}")


@pytest.mark.parametrize("row", rows(), ids=lambda r: f"{r['job']}-{r['option']}={r['value']}")
def test_every_option_of_the_parity_table_is_accepted_or_refused_as_it_says(row):
    kw = {k: value(k, v) for k, v in row.get("with", {}).items()}
    kw[row["option"]] = value(row["option"], row["value"])
    if row["accepted"]:
        run(row["job"], kw)
    else:
        expect = row["expect"].replace("{name}", row["option"] + "=")
        with pytest.raises(ValueError) as e:
            run(row["job"], kw)
        assert expect in str(e.value)


def test_the_parity_table_covers_every_front_end():
    jobs = TABLE["jobs"]
    for front in ("cli", "python", "node"):
        assert len([r for r in TABLE["rows"] if front in r.get("fronts", jobs[r["job"]])]) >= 20


def test_defaults_come_from_the_library():
    d = db._duckiebot.DEFAULTS
    assert (d["method"], d["pairing"], d["fusion"], d["max_gap"], d["dt"]) == ("exact", "interpolate", "ekf", 0.5, 0.005)
    assert db.MAX_WHEEL_SPEED == d["max_wheel_speed"] == 100.0


def test_epoch_command_stamps_are_simulated_over_their_own_span():
    # As the command simulates a commands file: from the first stamp.
    t0 = 1.7e9
    out = db.simulate(db.Robot(), commands=([t0, t0 + 1.0, t0 + 2.0], [0.4, 0.4, 0.0], [0.4, 0.4, 0.0]))
    assert out["origin"] == t0
    assert out["duration"] == 2.0
    assert out["truth"]["t"][-1] == pytest.approx(2.0)
    # Two seconds of driving at a duty of 0.4 moved it forward, not 10^11 steps.
    assert out["truth"]["x"][-1] > 0.1


def shape(doc):
    """A document's keys and nesting, without its values."""
    if isinstance(doc, dict):
        return {k: shape(v) for k, v in doc.items()}
    if isinstance(doc, list):
        return [shape(doc[0])] if doc else []
    return type(doc).__name__ if doc is not None else None


def cli_json(tmp_path, *args):
    p = subprocess.run([DUCKIEBOT, *map(str, args), "--json"], cwd=tmp_path, capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout)


def test_odometry_gives_the_commands_document(tmp_path):
    log = FIXTURES / "duckie-encoders.csv"
    want = cli_json(tmp_path, "odometry", log, "--out", "o.csv")
    # (Times from the first stamp, exactly, as the command counts them.)
    got = LOG.odometry(robot=db.Robot())
    doc = {k: got[k] for k in want}
    assert shape(doc) == shape(want)
    assert doc["rows"] == want["rows"] == 300
    assert doc["distance"] == pytest.approx(want["distance"], abs=1e-9)
    assert doc["final_pose"] == pytest.approx(want["final_pose"], abs=1e-9)
    assert doc["log"] == "arrays"


def test_gyro_odometry_gives_the_commands_document(tmp_path):
    want = cli_json(tmp_path, "odometry", FIXTURES / "duckie.bag", "--gyro", "--out", "f.csv")
    got = db.read_log(FIXTURES / "duckie.bag").odometry(gyro=True)
    assert shape({k: got[k] for k in want if k != "log"}) == shape({k: v for k, v in want.items() if k != "log"})
    assert got["gyro"]["imu_samples"] == want["gyro"]["imu_samples"] == 150
    assert got["gyro"]["bias"] == pytest.approx(want["gyro"]["bias"], abs=1e-12)


def test_a_calibration_gives_the_commands_document(tmp_path):
    want = cli_json(tmp_path, "calibrate", "gain-trim", "--speed", "0.3", "--duration", "5", "--x", "1.5", "--y", "-0.02")
    got = db.calibrate.gain_trim(speed=0.3, duration=5.0, x=1.5, y=-0.02)
    doc = dict(got.document)
    assert isinstance(doc.pop("robot"), db.Robot) and isinstance(want.pop("robot"), dict)
    assert shape(doc) == shape(want)
    assert doc["estimates"]["gain"]["value"] == pytest.approx(want["estimates"]["gain"]["value"], rel=1e-10)


def test_a_simulation_gives_the_commands_document(tmp_path):
    want = cli_json(tmp_path, "simulate", "--scenario", "circle", "--duration", "2", "--out", "sim")
    got = db.simulate(db.Robot(), "circle", duration=2.0)
    want.pop("files")
    assert shape({k: got[k] for k in want}) == shape(want)
    assert got["final_pose"] == pytest.approx(want["final_pose"], abs=1e-12)
    assert got["steps"] == want["steps"] == 400


def test_a_report_gives_the_commands_document(tmp_path):
    log, truth, imu = (FIXTURES / f for f in ("duckie-encoders.csv", "duckie-truth.csv", "duckie-imu.csv"))
    want = cli_json(tmp_path, "report", log, "--truth", truth, "--imu", imu, "--calibrate", "--out", "r")
    got = db.report(log, truth=truth, imu=imu, calibrate=True, out=tmp_path / "p")
    assert Path(got.pop("report")) == tmp_path / "p" / "report.html"
    assert shape({k: v for k, v in got.items() if k != "log"}) == shape({k: v for k, v in want.items() if k != "log"})
    assert [m["method"] for m in got["methods"]] == [m["method"] for m in want["methods"]]
    assert got["methods"][0]["rows"] == want["methods"][0]["rows"] == 300
    # (The command's JSON carries 12 significant digits.)
    assert got["clock_offset"] == pytest.approx(want["clock_offset"], rel=1e-11)
    for g, w in zip(got["methods"], want["methods"]):
        assert g["final_pose"] == pytest.approx(w["final_pose"], abs=1e-12)
    # The same page and pictures as the command's, but for the option's
    # name (time_offset= here, --time-offset there).
    # (The folders' records of what the tool wrote name the same files, with
    # their own inodes.)
    record = ".duckiebot-files.json"
    files = lambda d: sorted(json.loads((d / record).read_text())["files"])  # noqa: E731
    assert files(tmp_path / "p") == files(tmp_path / "r") == sorted(set(os.listdir(tmp_path / "r")) - {record})
    for name in sorted(set(os.listdir(tmp_path / "r")) - {record}):
        mine = (tmp_path / "p" / name).read_text()
        theirs = (tmp_path / "r" / name).read_text()
        assert mine.replace("<code>time_offset=</code>", "<code>--time-offset</code>") == theirs, name


def test_paired_counts_check_pairing_and_the_gap_as_the_command_does():
    t, n = np.arange(0, 1, 0.1), np.arange(10)
    with pytest.raises(ValueError, match="max_gap= takes a number from 0 to 60 s, got 100"):
        db.odometry(t, n, n, max_gap=100)
    with pytest.raises(ValueError, match="pairing= takes one of interpolate, hold, got 'zip'"):
        db.odometry(t, n, n, pairing="zip")


def test_commands_whose_stamps_repeat_are_refused_as_the_command_refuses_them():
    with pytest.raises(ValueError, match="commands:2: field 't': time 1.0 does not come after the previous row's 1.0"):
        db.simulate(db.Robot(), commands=([0.0, 1.0, 1.0, 2.0], [0.3] * 4, [0.3] * 4))
    with pytest.raises(ValueError, match="does not come after"):
        db.simulate_batch([db.Robot()], ([0.0, 1.0, 1.0], [0.3] * 3, [0.3] * 3), steps=10)


def test_a_batch_runs_epoch_stamped_commands_from_their_first_stamp():
    t0 = 1.7e9
    cmd = ([t0, t0 + 1.0], [0.3, 0.3], [0.3, 0.3])
    batch = db.simulate_batch([db.Robot()], cmd, duration=2.0)
    single = db.simulate(db.Robot(), commands=cmd, duration=2.0, model="kinematic", integrator="euler", dt=0.01)
    assert batch["x"][0] > 0.3
    assert batch["x"][0] == pytest.approx(single["final_pose"]["x"], abs=1e-9)


def test_an_imu_without_samples_is_refused():
    e = LOG.encoders
    with pytest.raises(ValueError, match="imu: no samples"):
        db.odometry(e["t"], wheel=e["wheel"], ticks=e["ticks"], imu=([], []))


def test_pairs_take_exactly_two_numbers():
    for bad in ((0.1, 0.2, 0.9), (0.1,), "12"):
        with pytest.raises(ValueError, match="slip= takes two numbers"):
            db.simulate(db.Robot(), "circle", duration=1.0, slip=bad)


def test_a_remedy_that_sets_a_value_is_python():
    with pytest.raises(ValueError, match='give integrator="dopri5"'):
        db.simulate(db.Robot(), "circle", duration=1.0, dt=0.2, model="dc-motor")


def test_calibrations_of_files_take_the_time_unit(tmp_path):
    # A log in milliseconds is refused with the remedy this function takes.
    log = tmp_path / "ms.csv"
    log.write_text("t,wheel,ticks\n" + "".join(f"{1000 + 33 * i},{'left' if i % 2 else 'right'},{i // 2}\n" for i in range(60)))
    with pytest.raises(ValueError, match='give time_unit="ms"'):
        db.calibrate.least_squares(log, FIXTURES / "duckie-truth.csv")
    with pytest.raises(ValueError) as e:
        db.calibrate.least_squares(log, FIXTURES / "duckie-truth.csv", time_unit="ms")
    assert "time_unit" not in str(e.value)


def test_a_robots_baseline_is_refused_as_the_command_refuses_it():
    r = db.Robot()
    with pytest.raises(ValueError, match="^baseline= takes a number from 0.002 to 20 m, got 0.001$"):
        r.baseline = 0.001
