"""`duckiebot odometry --out run.bag` read back by rosbags, an independent
ROS 1 bag library (its own reader, its own message definitions and MD5s),
against the CSV output of the same run."""

import csv
import math
import os
import subprocess
from pathlib import Path

import numpy as np
from rosbags.rosbag1 import Reader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

ROOT = Path(__file__).resolve().parents[2]
FIXTURES = ROOT / "fixtures"
DUCKIEBOT = os.environ.get("DUCKIEBOT", str(ROOT / "target" / "release" / "duckiebot"))


def run(*args, cwd, code=0):
    p = subprocess.run([DUCKIEBOT, *map(str, args)], cwd=cwd, capture_output=True, text=True)
    assert p.returncode == code, p.stderr
    return p


def typestore():
    ts = get_typestore(Stores.ROS1_NOETIC)
    # Not in rosbags' Noetic store: registered from its .msg text, so that
    # rosbags computes its definition and MD5 itself.
    ts.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms\n", "tf2_msgs/msg/TFMessage"))
    return ts


def rows(path):
    with open(path) as f:
        return [{k: (v if k == "t" else float(v)) for k, v in r.items()} for r in csv.DictReader(f)]


def stamp_text(stamp):
    """A header stamp as the CSV writes it: exact decimal seconds."""
    frac = f"{stamp.nanosec:09d}".rstrip("0") or "0"
    return f"{stamp.sec}.{frac}"


def read_bag(path, ts):
    """{topic: [(connection, time ns, message)]} and the connections."""
    out = {}
    with Reader(path) as r:
        conns = list(r.connections)
        for c, t, raw in r.messages():
            out.setdefault(c.topic, []).append((c, t, ts.deserialize_ros1(raw, c.msgtype)))
    return out, conns


def check_against_csv(bag, csv_rows, covariance, gyro=False):
    """covariance: whether the run estimates one (--covariance or --gyro);
    without, the CSV has no variance columns and the bag's covariance is
    zero (unknown). gyro: whether the gyro moved the headings (then the
    robot does not travel along its heading: the filter turns it)."""
    assert all(("var_x" in row) == covariance for row in csv_rows)
    ts = typestore()
    msgs, conns = read_bag(bag, ts)
    # Connections: the types, MD5s and full definitions rosbags derives.
    by_topic = {c.topic: c for c in conns}
    assert set(by_topic) == {"/duckiebot/duckiebot_odometry/odom", "/tf"}
    for topic, tp in (("/duckiebot/duckiebot_odometry/odom", "nav_msgs/msg/Odometry"), ("/tf", "tf2_msgs/msg/TFMessage")):
        c = by_topic[topic]
        definition, md5 = ts.generate_msgdef(tp)
        assert c.msgtype == tp
        assert c.digest == md5
        assert c.msgdef.data.strip() == definition.strip()
        assert c.msgcount == len(csv_rows)
    odom, tf = msgs["/duckiebot/duckiebot_odometry/odom"], msgs["/tf"]
    assert len(odom) == len(tf) == len(csv_rows)
    times = [t for _, t, _ in odom]
    for i, ((_, t, m), (_, t_tf, f), row) in enumerate(zip(odom, tf, csv_rows)):
        assert m.header.seq == i
        assert stamp_text(m.header.stamp) == row["t"]
        assert t == t_tf == m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
        assert (m.header.frame_id, m.child_frame_id) == ("duckiebot/odom", "duckiebot/footprint")
        p = m.pose.pose
        # The same doubles as the CSV's shortest round-trip text.
        assert (p.position.x, p.position.y, p.position.z) == (row["x"], row["y"], 0.0)
        q = p.orientation
        assert (q.x, q.y) == (0.0, 0.0)
        assert math.isclose(q.z**2 + q.w**2, 1.0, abs_tol=1e-15)
        # The quaternion's angle is the heading, modulo a turn.
        d = math.atan2(q.z, q.w) * 2 - row["theta"]
        assert abs(math.remainder(d, 2 * math.pi)) < 1e-12
        cov = m.pose.covariance.reshape(6, 6)
        if covariance:
            assert (cov[0, 0], cov[1, 1], cov[5, 5]) == (row["var_x"], row["var_y"], row["var_theta"])
            assert cov[0, 1] == cov[1, 0] and cov[0, 5] == cov[5, 0] and cov[1, 5] == cov[5, 1]
            # Nothing on z, roll and pitch.
            assert not cov[2:5, :].any() and not cov[:, 2:5].any()
        else:
            assert not cov.any()
        # The twist over the last 0.1 s: from the latest estimate at least
        # that old (or the first), done again here.
        tw = m.twist.twist
        assert (tw.linear.y, tw.linear.z, tw.angular.x, tw.angular.y) == (0, 0, 0, 0)
        older = [k for k in range(i) if t - times[k] >= 100_000_000]
        j = older[-1] if older else 0
        dt = (t - times[j]) * 1e-9
        tcov = m.twist.covariance.reshape(6, 6).copy()
        # Only the first estimate has no earlier one to take a twist from.
        assert (dt > 0) == (i > 0), (i, dt)
        if i > 0:
            turn = csv_rows[i]["theta"] - csv_rows[j]["theta"]
            assert math.isclose(tw.angular.z * dt, turn, rel_tol=1e-9, abs_tol=1e-12)
            dx, dy = row["x"] - csv_rows[j]["x"], row["y"] - csv_rows[j]["y"]
            # The step along the mean heading; the arc through both poses is
            # longer than that chord.
            mid = csv_rows[j]["theta"] + turn / 2
            chord = dx * math.cos(mid) + dy * math.sin(mid)
            arc = chord if abs(turn) < 1e-9 else chord * (turn / 2) / math.sin(turn / 2)
            assert math.isclose(tw.linear.x * dt, arc, rel_tol=1e-9, abs_tol=1e-12)
            # (Over a window of several steps of their own curvature, nearly
            # the whole displacement: the wheels' path follows its heading.)
            assert gyro or abs(chord) <= math.hypot(dx, dy) * (1 + 1e-12) and abs(chord) >= 0.99 * math.hypot(dx, dy)
            # The ticks' rounding over dt: var v = (m_l² + m_r²)/(24 dt²).
            m_tick = 2 * math.pi * 0.0318 / 135
            assert math.isclose(tcov[0, 0], 2 * m_tick**2 / 24 / dt**2, rel_tol=1e-9)
            assert math.isclose(tcov[5, 5], tcov[0, 0] / 0.05**2, rel_tol=1e-9)
            tcov[0, 0] = tcov[5, 5] = 0
        else:
            assert (tw.linear.x, tw.angular.z) == (0, 0)
        assert not tcov.any()
        tr = f.transforms
        assert len(tr) == 1
        tr = tr[0]
        assert (tr.header.frame_id, tr.child_frame_id) == ("duckiebot/odom", "duckiebot/footprint")
        assert tr.header.stamp == m.header.stamp
        assert (tr.transform.translation.x, tr.transform.translation.y) == (p.position.x, p.position.y)
        assert (tr.transform.rotation.z, tr.transform.rotation.w) == (q.z, q.w)
    if covariance:
        # A covariance that grew: a planar one, positive definite.
        assert csv_rows[-1]["var_x"] > 0 and csv_rows[-1]["var_theta"] > 0
        assert np.all(np.linalg.eigvalsh(cov[np.ix_([0, 1, 5], [0, 1, 5])]) > 0)


def test_an_odometry_bag_with_covariance_reads_back_in_rosbags_as_the_csv(tmp_path):
    bag = FIXTURES / "duckie.bag"
    run("odometry", bag, "--covariance", "0.01,0.01", "--out", "run.bag", cwd=tmp_path)
    run("odometry", bag, "--covariance", "0.01,0.01", "--out", "run.csv", cwd=tmp_path)
    check_against_csv(tmp_path / "run.bag", rows(tmp_path / "run.csv"), covariance=True)


def test_an_odometry_bag_without_covariance_has_a_zero_covariance(tmp_path):
    bag = FIXTURES / "duckie.bag"
    run("odometry", bag, "--out", "plain.bag", cwd=tmp_path)
    run("odometry", bag, "--out", "plain.csv", cwd=tmp_path)
    check_against_csv(tmp_path / "plain.bag", rows(tmp_path / "plain.csv"), covariance=False)


def test_a_gyro_aided_odometry_bag_reads_back_in_rosbags_as_the_csv(tmp_path):
    bag = FIXTURES / "duckie.bag"
    run("odometry", bag, "--gyro", "--out", "fused.bag", cwd=tmp_path)
    run("odometry", bag, "--gyro", "--out", "fused.csv", cwd=tmp_path)
    check_against_csv(tmp_path / "fused.bag", rows(tmp_path / "fused.csv"), covariance=True, gyro=True)


def test_a_long_odometry_bag_spans_many_chunks_and_reads_back_as_the_csv(tmp_path):
    # 200 s of a figure-eight: about 12 000 estimates, 11 MB, 14 chunks.
    run("simulate", "--scenario", "figure-eight", "--duration", "200", "--out", "sim", cwd=tmp_path)
    enc = tmp_path / "sim" / "encoders.csv"
    run("odometry", enc, "--covariance", "0.001,0.001", "--out", "long.bag", cwd=tmp_path)
    run("odometry", enc, "--covariance", "0.001,0.001", "--out", "long.csv", cwd=tmp_path)
    with Reader(tmp_path / "long.bag") as r:
        assert len(r.chunk_infos) > 5
    check_against_csv(tmp_path / "long.bag", rows(tmp_path / "long.csv"), covariance=True)


def test_a_bag_truth_with_two_poses_at_one_stamp_is_refused_by_every_command(tmp_path):
    """A pose topic repeating a stamp with another pose: odometry, calibrate
    and export refuse it alike (one rule of a truth's rows); recorded twice
    with the same pose, it is one row for all of them."""
    from rosbags.rosbag1 import Writer

    ts = typestore()
    Pose = ts.types["geometry_msgs/msg/PoseStamped"]
    Header, Time = ts.types["std_msgs/msg/Header"], ts.types["builtin_interfaces/msg/Time"]
    Point, Quat = ts.types["geometry_msgs/msg/Point"], ts.types["geometry_msgs/msg/Quaternion"]
    PoseT = ts.types["geometry_msgs/msg/Pose"]

    def pose(sec, x):
        return Pose(
            header=Header(seq=0, stamp=Time(sec=sec, nanosec=0), frame_id="world"),
            pose=PoseT(position=Point(x=x, y=0.0, z=0.0), orientation=Quat(x=0.0, y=0.0, z=0.0, w=1.0)),
        )

    def bag(name, poses):
        path = tmp_path / name
        with Writer(path) as w:
            c = w.add_connection("/mocap/duckie/pose", Pose.__msgtype__, typestore=ts)
            for k, (sec, x) in enumerate(poses):
                w.write(c, (1_700_000_000 + sec) * 10**9 + k, ts.serialize_ros1(pose(1_700_000_000 + sec, x), Pose.__msgtype__))
        return path

    enc = FIXTURES / "duckie-encoders.csv"
    conflicting = bag("conflicting.bag", [(0, 0.0), (1, 0.1), (1, 0.2), (2, 0.3)])
    for args in (
        ("odometry", enc, "--truth", conflicting),
        ("logs", "export", conflicting, "--out", "x"),
    ):
        p = run(*args, cwd=tmp_path, code=2)
        assert "two poses at the stamp" in p.stderr, (args, p.stderr)
    assert not (tmp_path / "x").exists()
    twice = bag("twice.bag", [(0, 0.0), (1, 0.1), (1, 0.1), (2, 0.3)])
    run("logs", "export", twice, "--out", "y", cwd=tmp_path)
    with open(tmp_path / "y" / "truth.csv") as f:
        assert len(f.read().splitlines()) == 1 + 4, "the export writes what the log holds"
    # Read back, the repeat is one row, as the bag's truth is to odometry.
    run("odometry", enc, "--truth", tmp_path / "y" / "truth.csv", cwd=tmp_path)
    run("odometry", enc, "--truth", twice, cwd=tmp_path)
