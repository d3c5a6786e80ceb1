"""duckiebot-node on a real ROS 1 graph (harness: conftest.py).

    python=$(scripts/rosenv.sh)
    DUCKIEBOT=$PWD/target/release/duckiebot \\
    DUCKIEBOT_NODE=$PWD/target/release/duckiebot-node \\
        "$python" -m pytest -q tests/ros

The node's poses must be the offline command's (`duckiebot odometry`), float
for float, whatever the playback rate and the bag's compression; the live
streams check what a robot's network does to it (gaps, a silent wheel,
counter resets and wraps, duplicates, late messages), its shutdown, a master
restart, its latency and its CPU use.
"""
import hashlib
import io
import math
import os
import signal
import struct
import subprocess
import threading
import time

import pytest

from conftest import (
    CHILD_FRAME,
    FIXTURES,
    IMU,
    LEFT,
    METRICS,
    NODE_NAME,
    ODOM,
    ODOM_FRAME,
    PUBSUB_SCRIPT,
    RIGHT,
    TF,
    TICK,
    TICKS_PER_REV,
    VEH,
    Master,
    Node,
    Recorder,
    angle_diff,
    assert_finite,
    assert_healthy,
    compare_exact,
    encoder_msg,
    encoder_stamps,
    imu_msg,
    int32,
    kill_group,
    odom_record,
    offline,
    read_bag,
    rosbag_play,
    stamp_ns,
    wait_until,
    write_encoder_bag,
    yaw,
)

S = 1_000_000_000  # ns per s
PERIOD = S // 30  # 30 Hz (33.333333 ms)
OFFSET = 3_000_000  # the right wheel's message 3 ms after the left's


# ---------------------------------------------------------------------------
# The message class (no node needed)


def test_encoder_message_class(Encoder, client):
    """The genpy class of WheelEncoderStamped: the md5 of the definition
    with its constants (computed here by ROS's rule), the wire format, and a
    round trip through a rospy subscriber."""
    import rosbag
    import rospy

    header_md5 = "2176decaecbce78abc3b96ef049fabed"  # std_msgs/Header
    text = (
        "uint8 ENCODER_TYPE_ABSOLUTE=0\nuint8 ENCODER_TYPE_INCREMENTAL=1\n"
        f"{header_md5} header\nint32 data\nuint16 resolution\nuint8 type"
    )
    assert Encoder._md5sum == hashlib.md5(text.encode()).hexdigest() == "141b74ec2cc3bde8c38b5e3bdb694d12"
    assert Encoder._type == "duckietown_msgs/WheelEncoderStamped"
    assert Encoder._has_header
    assert Encoder._full_text.startswith("Header header\nuint8 ENCODER_TYPE_ABSOLUTE=0\n")
    assert "MSG: std_msgs/Header" in Encoder._full_text
    assert (Encoder.ENCODER_TYPE_ABSOLUTE, Encoder.ENCODER_TYPE_INCREMENTAL) == (0, 1)

    m = encoder_msg(Encoder, 1_700_000_000 * S + 33_333_333, -2**31, seq=7, frame="duckie/left_wheel")
    buf = io.BytesIO()
    m.serialize(buf)
    frame = b"duckie/left_wheel"
    expected = struct.pack("<III", 7, 1_700_000_000, 33_333_333) + struct.pack("<I", len(frame)) + frame
    expected += struct.pack("<iHB", -2**31, 135, 1)
    assert buf.getvalue() == expected

    # The fixture bags' messages (written with the definition without the
    # constants: another md5, the same bytes) read with the class.
    with rosbag.Bag(str(FIXTURES / "duckie.bag")) as bag:
        for _topic, raw, _t in bag.read_messages(topics=[LEFT], raw=True):
            decoded = Encoder().deserialize(raw[1])
            assert decoded.resolution == 135 and decoded.type == 1
            break

    # Live: a rospy subscriber sees the type, md5 and bytes.
    got = []
    sub = rospy.Subscriber(LEFT, rospy.AnyMsg, got.append)
    try:
        wait_until(lambda: client.pubs[LEFT].get_num_connections() >= 1, 10, what="the AnyMsg subscriber")
        time.sleep(0.2)
        client.publish(LEFT, m)
        wait_until(lambda: got, 5, what="the encoder message")
    finally:
        sub.unregister()
    header = got[0]._connection_header
    assert header["type"] == Encoder._type and header["md5sum"] == Encoder._md5sum
    assert header["message_definition"] == Encoder._full_text
    # (rospy numbers header.seq itself.)
    assert got[0]._buff[4:] == expected[4:]


# ---------------------------------------------------------------------------
# Bags through the node against the offline command


@pytest.fixture(scope="session")
def short_bag(workdir):
    """The first 4 s of fixtures/duckie.bag (for the slow playback)."""
    import rosbag

    out = workdir / "duckie-4s.bag"
    with rosbag.Bag(str(FIXTURES / "duckie.bag")) as src, rosbag.Bag(str(out), "w") as dst:
        end = src.get_start_time() + 4.0
        for topic, raw, t in src.read_messages(raw=True):
            if t.to_sec() < end:
                dst.write(topic, raw, t, raw=True)
    return out


@pytest.fixture(scope="session")
def references(workdir, cli_exe, short_bag):
    """Offline odometry of the fixture (and its first 4 s), without and with
    the gyro: {(bag name, gyro): (odom, tf)}."""
    refs = {}
    for bag in (FIXTURES / "duckie.bag", short_bag):
        for gyro in (False, True):
            out = workdir / f"ref-{bag.stem}-{'gyro' if gyro else 'wheels'}.bag"
            refs[(bag.name, gyro)] = offline(cli_exe, bag, out, gyro=gyro)
    return refs


def stamps_bag(bag):
    """The bag to read bag's encoder stamps from: the compressed fixtures
    hold duckie.bag's messages (and ROS's roslz4 cannot read
    duckie-lz4.bag's LZ4 frames: see LZ4_FIXTURE)."""
    return FIXTURES / "duckie.bag" if bag.name in ("duckie-bz2.bag", "duckie-lz4.bag", "duckie-roslz4.bag") else bag


def play_through(master, client, bag, rate, out, node):
    """Plays bag through the running node, recording its odometry and tf
    with rosbag record, then stops the node (SIGINT: it publishes its last
    estimates, which wait for the other wheel's next message, and exits 0);
    returns (odom, tf) read back from the recording."""
    expected = set(encoder_stamps(stamps_bag(bag)))
    rec = Recorder(master, out, [ODOM, TF])
    try:
        rec.start(publishers_of=[ODOM, TF])
        client.clear()
        rosbag_play(master, bag, rate)
        time.sleep(0.5)
        rc = node.stop()
        assert rc == 0, f"the node exited with {rc}: {node.describe()}"
        client.wait_quiet(expected, quiet=1.0, timeout=30)
        time.sleep(0.3)
    except BaseException:
        kill_group(rec.proc, signal.SIGINT)
        raise
    odom, recorded_tf = read_bag(rec.stop(), ODOM)
    # The transforms as this process's subscriber got them (its queue is
    # unbounded; rosbag record's can drop some on a loaded machine).
    tf = client.tf_outputs()
    if len(recorded_tf) < len(tf):
        METRICS[f"rosbag record fell behind on /tf ({bag.name} at -r {rate})"] = f"it lacks {len(tf) - len(recorded_tf)} of {len(tf)}"
    return odom, tf, [odom_record(m) for _, m in client.outputs()]


def check_against_offline(played, ref, bag, label):
    """played: play_through's (recorded odometry, recorded tf, what this
    process's subscriber received); ref: the offline command's."""
    odom, tf, live = played
    ref_odom, ref_tf = ref
    stamps = encoder_stamps(stamps_bag(bag))
    last = max(stamps)
    assert len(stamps) == len(ref_odom), f"{label}: the offline command gave {len(ref_odom)} poses for {len(stamps)} messages"
    # After the log: the node's heartbeats (zero twist), not compared.
    live_regular = [o for o in live if o["stamp"] <= last]
    bag_regular = [o for o in odom if o["stamp"] <= last]
    assert_finite(live + odom, label)
    beats = [o for o in live + odom if o["stamp"] > last]
    assert all(o["vx"] == 0 and o["wz"] == 0 for o in beats), f"{label}: heartbeats with a non-zero twist"
    # What the node published, as this process's subscriber got it (its
    # queue is unbounded): one output per encoder message, the offline
    # numbers.
    compare_exact(live_regular, ref_odom, label)
    # One convention offline and live: the offline bag's frames are the node's.
    for recs, what in ((live_regular, "odometry"), (bag_regular, "recorded odometry"), (tf, "tf"), (ref_odom, "offline odometry"), (ref_tf, "offline tf")):
        frames = {(o["frame"], o["child"]) for o in recs}
        assert frames <= {(ODOM_FRAME, CHILD_FRAME)}, f"{label}: {what} frames {frames}"
    # What rosbag record got: the same. Its subscriber queue holds 100
    # messages: on a loaded machine it can fall behind and drop some, which
    # is only noted (the node did publish them: see above).
    recorded = {o["stamp"] for o in bag_regular}
    lost = len(live_regular) - len(bag_regular)
    if lost > 0:
        METRICS[f"rosbag record fell behind ({label})"] = f"it lacks {lost} of the {len(live_regular)} outputs"
        compare_exact(bag_regular, [r for r in ref_odom if r["stamp"] in recorded], label + " (rosbag record)")
    else:
        compare_exact(bag_regular, ref_odom, label + " (rosbag record)")
    # tf: a transform per output, with its pose.
    tf_regular = [t for t in tf if t["stamp"] <= last]
    assert tf_regular, f"{label}: nothing on /tf"
    assert len(tf_regular) == len(ref_tf), f"{label}: {len(tf_regular)} transforms on /tf, offline {len(ref_tf)}"
    poses = {(o["stamp"], o["x"], o["y"], o["qz"], o["qw"]) for o in ref_odom}
    off = [t for t in tf_regular if (t["stamp"], t["x"], t["y"], t["qz"], t["qw"]) not in poses]
    assert not off, f"{label}: {len(off)} transforms that are no offline pose, e.g. {off[:2]}"


# duckie-lz4.bag is written by the independent writer (framed as roslz4
# reads it); duckie-roslz4.bag by ROS's own rosbag.
PLAYS = [
    ("duckie.bag", 1),
    ("duckie-bz2.bag", 1),
    ("duckie-lz4.bag", 1),
    ("duckie-roslz4.bag", 1),
    ("duckie.bag", 10),
    ("duckie-4s.bag", 0.5),
]


@pytest.fixture(scope="session")
def roslz4_bag(workdir):
    """fixtures/duckie.bag LZ4-compressed by ROS's own rosbag (Python API)."""
    import rosbag

    out = workdir / "duckie-roslz4.bag"
    with rosbag.Bag(str(FIXTURES / "duckie.bag")) as src, rosbag.Bag(str(out), "w", compression="lz4") as dst:
        for topic, raw, t in src.read_messages(raw=True):
            dst.write(topic, raw, t, raw=True)
    return out


@pytest.mark.parametrize("name,rate", [pytest.param(*p, id=f"{p[0]}-r{p[1]}") if type(p) is tuple else p for p in PLAYS])
def test_bag_matches_offline(name, rate, start_node, master, client, references, short_bag, roslz4_bag, tmp_path):
    bag = {"duckie-4s.bag": short_bag, "duckie-roslz4.bag": roslz4_bag}.get(name, FIXTURES / name)
    node = start_node(use_imu=False)
    pubs, subs = master.state()
    assert node.full_name not in subs.get(IMU, ()), "with _use_imu:=false the node subscribes the IMU"
    played = play_through(master, client, bag, rate, tmp_path / "out.bag", node)
    ref = references[("duckie-4s.bag" if bag == short_bag else "duckie.bag", False)]
    check_against_offline(played, ref, bag, f"{name} at -r {rate}")
    assert_healthy(node, stopped=True)


GYRO_PLAYS = [("duckie.bag", 1), ("duckie.bag", 10), ("duckie-4s.bag", 0.5)]


@pytest.mark.parametrize("name,rate", GYRO_PLAYS, ids=[f"{n}-r{r}" for n, r in GYRO_PLAYS])
def test_bag_with_gyro_matches_offline(name, rate, start_node, master, client, references, short_bag, tmp_path):
    bag = short_bag if name == "duckie-4s.bag" else FIXTURES / name
    node = start_node(use_imu=True)
    played = play_through(master, client, bag, rate, tmp_path / "out.bag", node)
    check_against_offline(played, references[(bag.name, True)], bag, f"{name} at -r {rate} with the gyro")
    assert_healthy(node, stopped=True)


@pytest.fixture(scope="session")
def long_bag(workdir, cli_exe):
    """A 10-minute drive of the simulator written as a robot's bag
    (`duckiebot simulate --out long.bag`: encoder ticks, the IMU on today's
    topic imu_node/data, wheel commands, truth), and the offline odometry
    of that bag, wheels only and gyro-aided."""
    d = workdir / "long"
    d.mkdir()
    start = 1_700_000_000
    with open(d / "commands.csv", "w") as f:
        f.write("t,v,omega\n")
        for i in range(301):  # a new twist every 2 s, a reversal now and then
            v = -0.15 if i % 17 == 0 else 0.25 + 0.15 * math.sin(0.7 * i)
            f.write(f"{start + 2 * i},{v:.4f},{2.5 * math.sin(1.3 * i):.4f}\n")
    bag = d / "long.bag"
    r = subprocess.run(
        [cli_exe, "simulate", "--commands", str(d / "commands.csv"), "--input", "twist", "--veh", VEH, "--out", str(bag)],
        capture_output=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr.decode(errors="replace")
    stamps = encoder_stamps(bag)
    assert max(stamps) - min(stamps) > 599 * S and len(stamps) > 35_000
    return bag, {gyro: offline(cli_exe, bag, d / f"ref-{gyro}.bag", gyro=gyro) for gyro in (False, True)}


@pytest.mark.parametrize("gyro", [False, True], ids=["wheels", "gyro"])
def test_a_simulated_bag_played_at_20x_gives_the_offline_numbers(gyro, start_node, master, client, long_bag, tmp_path):
    """simulate → a bag → rosbag play → the node: the offline odometry of
    the same bag, to the bit, gyro-aided too (the IMU on imu_node/data)."""
    bag, ref = long_bag
    node = start_node(use_imu=gyro)
    played = play_through(master, client, bag, 20, tmp_path / "out.bag", node)
    check_against_offline(played, ref[gyro], bag, f"10-minute simulated bag at -r 20{' with the gyro' if gyro else ''}")
    assert_healthy(node, stopped=True)
    if gyro:
        said = node.describe()
        assert f"the IMU is on /{VEH}/imu_node/data" in said, said


# ---------------------------------------------------------------------------
# Live streams from this process


def now_base():
    """A stamp origin on the wall clock, whole seconds."""
    return (time.time_ns() // S) * S


def publish_events(client, Encoder, events, realtime, spacing=0.001, absolute=False):
    """events: [(t_ns, topic, data)] in publishing order. realtime: each at
    the wall time of its stamp (relative to the first); else spacing s
    apart; absolute: as an absolute encoder's (type ENCODER_TYPE_ABSOLUTE).
    Returns the perf_counter() time of each publish."""
    seq = {LEFT: 0, RIGHT: 0}
    times = []
    t0_stamp, t0_wall = events[0][0], time.perf_counter()
    for t, topic, data in events:
        if realtime:
            delay = t0_wall + (t - t0_stamp) / S - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
        msg = encoder_msg(Encoder, t, data, seq[topic], absolute=absolute)
        seq[topic] += 1
        times.append(time.perf_counter())
        client.publish(topic, msg)
        if not realtime and spacing:
            time.sleep(spacing)
    return times


def pairs(base, ks, left, right):
    """Events of both wheels at steps ks: counts left(k), right(k)."""
    out = []
    for k in ks:
        out.append((base + k * PERIOD, LEFT, left(k)))
        out.append((base + k * PERIOD + OFFSET, RIGHT, right(k)))
    return out


def records(outs):
    return [(t, odom_record(m)) for t, m in outs]


def by_stamp(recs):
    return sorted((r for _, r in recs), key=lambda r: r["stamp"])


def dist(a, b):
    return math.hypot(a["x"] - b["x"], a["y"] - b["y"])


def flush(node):
    """Stops the node (SIGINT): it publishes the estimates still waiting for
    the other wheel's next message (as at the end of a file) and exits 0."""
    rc = node.stop()
    assert rc == 0, f"the node exited with {rc}: {node.describe()}"


def check_one_per_message(regular, events, label):
    published = sorted({t for t, _, _ in events})
    got = sorted(r["stamp"] for r in regular)
    assert got == published, (
        f"{label}: {len(got)} outputs for {len(published)} encoder messages; "
        f"missing {sorted(set(published) - set(got))[:5]}, "
        f"extra or repeated {[s for s in got if got.count(s) > 1 or s not in published][:5]}"
    )


def test_gap_heartbeat_and_resume(start_node, client, Encoder):
    """2 s without either wheel: the node heart-beats (zero twist, held pose,
    growing covariance) and resumes where it was."""
    node = start_node(use_imu=False)
    base = now_base()
    # Driving (4 and 5 ticks a message) for 2 s, nothing for 2 s, then the
    # counts go on from where they were (the robot stood during the gap).
    before = pairs(base, range(0, 60), lambda k: 1000 + 4 * k, lambda k: 1000 + 5 * k)
    after = pairs(base, range(120, 180), lambda k: 1000 + 4 * (k - 61), lambda k: 1000 + 5 * (k - 61))
    events = before + after
    times = publish_events(client, Encoder, events, realtime=True)
    gap_start, gap_end, end = times[len(before) - 1], times[len(before)], times[-1]
    flush(node)
    outs = records(client.wait_quiet({t for t, _, _ in events}, quiet=1.0, timeout=10))
    published = {t for t, _, _ in events}
    regular = by_stamp((t, r) for t, r in outs if r["stamp"] in published)
    beats = [(t, r) for t, r in outs if r["stamp"] not in published]
    assert_finite([r for _, r in outs], "gap")
    check_one_per_message(regular, events, "gap")

    in_gap = [(t, r) for t, r in beats if gap_start < t < gap_end]
    while_driving = [(t, r) for t, r in beats if gap_end + 0.1 < t < end]
    assert len(in_gap) >= 2, f"{len(in_gap)} odometry messages during the 2 s gap (heartbeats expected after 0.5 s)"
    assert in_gap[-1][0] > gap_end - 1.0, (
        f"the heartbeats stop {gap_end - in_gap[-1][0]:.2f} s before the stream resumes"
    )
    assert not while_driving, f"{len(while_driving)} heartbeats while the stream runs, e.g. {while_driving[0][1]}"
    # The heartbeats carry the last estimate published before the gap (the
    # last one or two wait for the other wheel's next message).
    last = max(((t, r) for t, r in outs if r["stamp"] in published and t < in_gap[0][0]), key=lambda tr: tr[0])[1]
    trace = lambda r: r["cov"][0] + r["cov"][7] + r["cov"][35]  # noqa: E731
    previous = trace(last)
    for t, r in in_gap:
        assert (r["vx"], r["vy"], r["wz"]) == (0, 0, 0), f"a heartbeat with a twist: {r}"
        assert (r["frame"], r["child"]) == (ODOM_FRAME, CHILD_FRAME)
        assert abs(r["x"] - last["x"]) < 1e-12 and abs(r["y"] - last["y"]) < 1e-12, (
            f"heartbeat at ({r['x']}, {r['y']}), the last pose ({last['x']}, {last['y']})"
        )
        assert abs(angle_diff(yaw(r), yaw(last))) < 1e-12
        assert trace(r) >= previous, f"the covariance shrinks in the gap: {trace(r)} after {previous}"
        previous = trace(r)
    assert trace(in_gap[-1][1]) > trace(in_gap[0][1]), "the covariance does not grow in the gap"
    stamps = [r["stamp"] for _, r in in_gap]
    assert stamps == sorted(stamps) and stamps[0] > last["stamp"], f"heartbeat stamps {stamps}"
    METRICS["heartbeats in the 2 s gap"] = (
        f"{len(in_gap)}, the first {(in_gap[0][0] - gap_start) * 1000:.0f} ms after the last message, "
        f"stamps {(stamps[0] - last['stamp']) / 1e6:.0f} to {(stamps[-1] - last['stamp']) / 1e6:.0f} ms after its stamp; "
        f"position sd {math.sqrt(last['cov'][0]) * 1000:.2f} -> {math.sqrt(in_gap[-1][1]['cov'][0]) * 1000:.2f} mm"
    )

    # Continuity: no step bigger than a message's ticks, across the gap too.
    steps = [(dist(a, b), b["stamp"]) for a, b in zip(regular, regular[1:])]
    worst = max(steps)
    assert worst[0] <= 5 * TICK, f"a pose jump of {worst[0] * 1000:.2f} mm at stamp {worst[1]}"
    first_after = min((r for r in regular if r["stamp"] >= base + 120 * PERIOD), key=lambda r: r["stamp"])
    assert dist(first_after, last) <= 5 * TICK
    assert abs(angle_diff(yaw(first_after), yaw(last))) <= 5 * TICK / 0.1
    assert_healthy(node, stopped=True)


def test_gap_while_moving(start_node, client, Encoder, cli_exe, tmp_path):
    """2 s without messages while the robot drives straight on (a stalled
    link: the counts go on): the ticks of the gap are not lost, the pose
    after it is the offline command's (to a tick)."""
    node = start_node(use_imu=False)
    base = now_base()
    count = lambda k: 1000 + 4 * k  # noqa: E731
    events = pairs(base, range(0, 60), count, count) + pairs(base, range(120, 150), count, count)
    publish_events(client, Encoder, events, realtime=True)
    flush(node)
    outs = records(client.wait_quiet({t for t, _, _ in events}, quiet=1.0, timeout=10))
    published = {t for t, _, _ in events}
    regular = by_stamp((t, r) for t, r in outs if r["stamp"] in published)
    assert_finite([r for _, r in outs], "moving gap")
    check_one_per_message(regular, events, "moving gap")
    bag = write_encoder_bag(tmp_path / "gap.bag", Encoder, [(t, "left" if tp == LEFT else "right", d) for t, tp, d in events])
    ref, _ = offline(cli_exe, bag, tmp_path / "gap-ref.bag")
    end, ref_end = regular[-1], max(ref, key=lambda r: r["stamp"])
    assert dist(end, ref_end) <= TICK, (
        f"final pose ({end['x']:.4f}, {end['y']:.4f}) m, offline ({ref_end['x']:.4f}, {ref_end['y']:.4f}) m: "
        f"{(ref_end['x'] - end['x']) / TICK:.0f} ticks short (the gap's: {4 * (120 - 59)})"
    )
    assert_healthy(node, stopped=True)


def test_one_wheel_silent(start_node, client, Encoder):
    """The right wheel silent for 1 s: the left wheel's messages still give
    outputs as they come, with a moving pose."""
    node = start_node(use_imu=False)
    base = now_base()
    events = []
    for k in range(120):
        events.append((base + k * PERIOD, LEFT, 4 * k))
        if not 45 <= k < 75:
            events.append((base + k * PERIOD + OFFSET, RIGHT, 5 * k))
    times = publish_events(client, Encoder, events, realtime=True)
    resume = times[[i for i, (t, topic, _) in enumerate(events) if topic == RIGHT and t > base + 75 * PERIOD - S // 100][0]]
    flush(node)
    outs = records(client.wait_quiet({t for t, _, _ in events}, quiet=1.0, timeout=10))
    published = {t for t, _, _ in events}
    regular = by_stamp((t, r) for t, r in outs if r["stamp"] in published)
    assert_finite([r for _, r in outs], "silent wheel")
    check_one_per_message(regular, events, "silent wheel")
    window = {base + k * PERIOD for k in range(45, 75)}
    timely = [(t, r) for t, r in outs if r["stamp"] in window and t < resume]
    sent = {t: w for (t, topic, _), w in zip(events, times) if topic == LEFT}
    delays = sorted(((r["stamp"] - base) // PERIOD, round((t - sent[r["stamp"]]) * 1000)) for t, r in outs if r["stamp"] in window)
    # Each comes out, late by at most the merge's timeout (0.5 s) or the
    # pairing's max_gap (0.5 s): the ones within max_gap of the right
    # wheel's return wait for it, to be interpolated (as offline).
    assert len(timely) >= 10 and max(d for _, d in delays) < 700, (
        f"{len(timely)} of the 30 left-wheel messages of the right wheel's silence (k = 45..74) had an "
        f"output before the right wheel came back; (k, ms from publishing to output): {delays}"
    )
    seen = by_stamp(timely)
    frozen = [b["stamp"] for a, b in zip(seen, seen[1:]) if dist(a, b) == 0 and yaw(a) == yaw(b)]
    assert not frozen, f"the pose stands still while the left wheel turns, at stamps {frozen[:5]}"
    assert_healthy(node, stopped=True)


def test_counter_reset(start_node, client, Encoder):
    """Both counters jump from ~5000 back to 0 (an encoder node restart),
    published fast: no pose jump beyond a tick's travel."""
    node = start_node(use_imu=False)
    base = now_base()
    count = lambda k: 4950 + k if k < 60 else k - 60  # noqa: E731
    events = pairs(base, range(120), count, count)
    publish_events(client, Encoder, events, realtime=False)
    flush(node)
    outs = records(client.wait_quiet({t for t, _, _ in events}, quiet=1.0, timeout=10))
    published = {t for t, _, _ in events}
    regular = by_stamp((t, r) for t, r in outs if r["stamp"] in published)
    assert_finite([r for _, r in outs], "counter reset")
    check_one_per_message(regular, events, "counter reset")
    steps = [(dist(a, b), b["stamp"]) for a, b in zip(regular, regular[1:])]
    worst = max(steps)
    assert worst[0] <= 1.5e-3, (
        f"a pose jump of {worst[0] * 1000:.3f} mm at stamp {worst[1]} (the reset is at {base + 60 * PERIOD})"
    )
    # Straight ahead throughout: 119 ticks, less at most the one of the reset.
    end = regular[-1]
    assert 117 * TICK <= end["x"] <= 119 * TICK + 1e-9, f"final x {end['x']}, expected ~{118 * TICK}"
    # The reset's interval is lost on each wheel, at their own stamps: the
    # heading may be off by up to a tick of one wheel over the baseline.
    turn = TICK / 0.1
    assert abs(yaw(end)) <= turn and abs(end["y"]) <= end["x"] * math.sin(turn), (
        f"final pose ({end['x']}, {end['y']}, {yaw(end)}): off the straight line by more than a tick"
    )
    assert_healthy(node, stopped=True)


def test_absolute_encoders_are_unwrapped(start_node, client, Encoder):
    """Absolute encoders (positions modulo 135, through two wraps) drive
    straight ahead as the counts they stand for: no counter resets, no step
    back."""
    node = start_node(use_imu=False)
    base = now_base()
    events = pairs(base, range(120), lambda k: (3 * k) % TICKS_PER_REV, lambda k: (3 * k) % TICKS_PER_REV)
    publish_events(client, Encoder, events, realtime=False, absolute=True)
    flush(node)
    outs = records(client.wait_quiet({t for t, _, _ in events}, quiet=1.0, timeout=10))
    published = {t for t, _, _ in events}
    regular = by_stamp((t, r) for t, r in outs if r["stamp"] in published)
    check_one_per_message(regular, events, "absolute")
    back = [(b["stamp"], a["x"], b["x"]) for a, b in zip(regular, regular[1:]) if b["x"] < a["x"] - 1e-12]
    assert not back, f"x goes back at {back[:3]}"
    end = regular[-1]
    # 357 ticks straight ahead (the last right message pairs with the left
    # one before: a tick's difference at most).
    assert abs(end["x"] - 357 * TICK) <= TICK and abs(yaw(end)) <= TICK / 0.1, f"final pose {end}"
    assert "counter reset" not in node.stderr() and "absolute encoder" in node.stderr(), node.describe()
    assert_healthy(node, stopped=True)


def test_a_lone_stamp_is_left_out_and_no_real_message_with_it(start_node, client, Encoder):
    """The first left message stamped 1 ns after 1970 (a driver whose clock
    is not set yet), the rest now: that one is left out and said, every
    other message gives its estimate."""
    node = start_node(use_imu=False)
    base = now_base()
    events = pairs(base, range(60), lambda k: 4 * k, lambda k: 4 * k)
    events[0] = (1, events[0][1], events[0][2])
    publish_events(client, Encoder, events, realtime=False)
    flush(node)
    real = [e for e in events if e[0] != 1]
    outs = records(client.wait_quiet({t for t, _, _ in real}, quiet=1.0, timeout=10))
    published = {t for t, _, _ in real}
    regular = by_stamp((t, r) for t, r in outs if r["stamp"] in published)
    check_one_per_message(regular, real, "lone stamp")
    assert all(r["stamp"] != 1 for _, r in outs), "the lone stamp was published"
    assert "left out" in node.stderr(), node.describe()
    assert_healthy(node, stopped=True)


def test_int32_wrap(start_node, client, Encoder, cli_exe, tmp_path):
    """Counts crossing 2^31-1 -> -2^31 driving forward, published fast: the
    poses go on smoothly, and are the offline command's."""
    node = start_node(use_imu=False)
    base = now_base()
    events = pairs(base, range(60), lambda k: int32(2**31 - 61 + 3 * k), lambda k: int32(2**31 - 41 + 3 * k))
    assert any(d < 0 for _, _, d in events) and any(d > 0 for _, _, d in events)
    publish_events(client, Encoder, events, realtime=False)
    flush(node)
    outs = records(client.wait_quiet({t for t, _, _ in events}, quiet=1.0, timeout=10))
    published = {t for t, _, _ in events}
    regular = by_stamp((t, r) for t, r in outs if r["stamp"] in published)
    assert_finite([r for _, r in outs], "int32 wrap")
    check_one_per_message(regular, events, "int32 wrap")
    xs = [r["x"] for r in regular]
    back = [(b["stamp"], a["x"], b["x"]) for a, b in zip(regular, regular[1:]) if b["x"] < a["x"]]
    assert not back, f"x goes back at {back[:3]}"
    steps = [dist(a, b) for a, b in zip(regular, regular[1:])]
    assert max(steps) <= 3 * TICK, f"a step of {max(steps) * 1000:.3f} mm"
    assert xs[-1] >= 170 * TICK, f"final x {xs[-1]}, expected ~{177 * TICK}"
    bag = write_encoder_bag(tmp_path / "wrap.bag", Encoder, [(t, "left" if tp == LEFT else "right", d) for t, tp, d in events])
    ref, _ = offline(cli_exe, bag, tmp_path / "wrap-ref.bag")
    compare_exact(regular, ref, "int32 wrap")
    assert_healthy(node, stopped=True)


def test_duplicates_and_late_messages(start_node, client, Encoder, cli_exe, tmp_path):
    """Duplicated messages and messages older than the previous one on their
    topic, published fast: dropped (no output, no effect: the poses are the
    offline command's on the clean stream); the node goes on."""
    node = start_node(use_imu=False)
    base = now_base()
    clean = pairs(base, range(90), lambda k: 3 * k, lambda k: 4 * k)
    late = []
    events = []
    for e in clean:
        t, topic, data = e
        events.append(e)
        k = (t - base) // PERIOD
        if (k == 20 and topic == LEFT) or k == 40:
            events.append(e)  # the same message again
        if k == 60 and topic == RIGHT:
            late.append((base + 55 * PERIOD + OFFSET + 1_000_000, RIGHT, 4 * 30))
            events.append(late[-1])
        if k == 70 and topic == LEFT:
            late.append((base + 69 * PERIOD + 1_000_000, LEFT, 0))
            events.append(late[-1])
    publish_events(client, Encoder, events, realtime=False)
    # Still working after them.
    more = pairs(base, range(100, 110), lambda k: 3 * k, lambda k: 4 * k)
    publish_events(client, Encoder, more, realtime=False)
    flush(node)
    outs = records(client.wait_quiet({t for t, _, _ in clean + more}, quiet=1.0, timeout=10))
    assert_finite([r for _, r in outs], "duplicates")
    late_out = [r for _, r in outs if r["stamp"] in {t for t, _, _ in late}]
    assert not late_out, f"outputs for the late messages: {late_out}"
    published = {t for t, _, _ in clean + more}
    regular = by_stamp((t, r) for t, r in outs if r["stamp"] in published)
    # A duplicate is an estimate twice, as offline (a bag with the message
    # twice); the late ones are dropped.
    kept = [e for e in events if e not in late] + more
    bag = write_encoder_bag(tmp_path / "kept.bag", Encoder, [(t, "left" if tp == LEFT else "right", d) for t, tp, d in kept])
    ref, _ = offline(cli_exe, bag, tmp_path / "kept-ref.bag")
    compare_exact(regular, ref, "duplicates and late messages (against the stream without the late ones)")
    assert len(regular) == len(kept)
    assert_healthy(node, stopped=True)


def test_burst(start_node, client, Encoder, cli_exe, tmp_path):
    """150 pairs published back to back (what a stalled link delivers at
    once): every message has its output, the offline command's."""
    node = start_node(use_imu=False)
    base = now_base()
    events = pairs(base, range(150), lambda k: 4 * k, lambda k: 5 * k)
    publish_events(client, Encoder, events, realtime=False, spacing=0)
    time.sleep(1.0)
    flush(node)
    outs = client.wait_quiet({t for t, _, _ in events}, quiet=1.0, timeout=10)
    published = {t for t, _, _ in events}
    regular = [odom_record(m) for _, m in outs if stamp_ns(m.header.stamp) in published]
    bag = write_encoder_bag(tmp_path / "burst.bag", Encoder, [(t, "left" if tp == LEFT else "right", d) for t, tp, d in events])
    ref, _ = offline(cli_exe, bag, tmp_path / "burst-ref.bag")
    compare_exact(regular, ref, "a burst of 300 messages")
    assert_healthy(node, stopped=True)


# ---------------------------------------------------------------------------
# Shutdown and master restart


def test_sigint_exits_and_unregisters(start_node, master, client, Encoder):
    node = start_node(use_imu=True)
    base = now_base()
    events = pairs(base, range(30), lambda k: 3 * k, lambda k: 3 * k)
    publish_events(client, Encoder, events, realtime=False)
    client.wait_quiet({t for t, _, _ in events}, quiet=1.0, timeout=5)
    t0 = time.monotonic()
    os.kill(node.pid, signal.SIGINT)
    try:
        rc = node.proc.wait(2.0)
    except subprocess.TimeoutExpired:
        pytest.fail(f"the node still runs 2 s after SIGINT: {node.describe()}")
    took = time.monotonic() - t0
    METRICS["SIGINT to exit"] = f"{took * 1000:.0f} ms"
    assert rc == 0, f"exit code {rc} after SIGINT: {node.describe()}"
    assert node.full_name not in master.nodes(), f"{node.full_name} still registered: {master.state()}"
    assert master.lookup(node.full_name) is None
    assert "panicked" not in node.stderr()


def test_a_second_node_of_the_same_name_replaces_the_first(start_node, master, client):
    """ROS's rule: the newer registration wins and the older node goes
    (before, both re-registered every second, taking turns)."""
    first = start_node(use_imu=False)
    second = start_node(use_imu=False)
    try:
        rc = first.proc.wait(5.0)
    except subprocess.TimeoutExpired:
        pytest.fail(f"the first node still runs 5 s after the second registered: {first.describe()}")
    assert rc == 0, first.describe()
    time.sleep(2.5)  # (two of the nodes' once-a-second checks)
    assert second.alive(), second.describe()
    assert master.lookup(second.full_name) is not None
    assert_healthy(second)


def test_master_restart(node_exe, tmp_path, msg_path, Encoder):
    """roscore killed and started again on the same port, with a new
    publisher: the node subscribes and advertises again and publishes within
    ~5 s."""
    m = Master(tmp_path / "master").start()
    script = tmp_path / "pubsub.py"
    script.write_text(PUBSUB_SCRIPT)
    env = dict(m.env, PYTHONPATH=f"{msg_path}:{os.environ.get('PYTHONPATH', '')}")
    procs = []

    def pubsub(t0):
        p = subprocess.Popen(
            ["/usr/bin/python3", str(script), repr(t0)],
            env=env,
            stdout=subprocess.PIPE,
            stderr=open(tmp_path / f"pubsub-{len(procs)}.log", "wb"),
            start_new_session=True,
            text=True,
        )
        procs.append(p)
        lines = []

        def read():
            for line in p.stdout:
                lines.append((time.time(), line.split()))

        threading.Thread(target=read, daemon=True).start()
        return lines

    node = Node(node_exe, m, tmp_path, {"use_imu": "false"})
    try:
        node.wait_ready([LEFT, RIGHT])
        t0 = time.time()
        first = pubsub(t0)
        wait_until(lambda: any(w[0] == "ODOM" for _, w in first), 15, what="odometry before the restart")
        kill_group(procs[0], signal.SIGTERM)
        m.stop(signal.SIGKILL)
        time.sleep(0.5)
        m.start()
        up = time.time()
        second = pubsub(t0)
        try:
            got = wait_until(lambda: [t for t, w in second if w[0] == "ODOM"], 10, what="odometry after the restart")
        except TimeoutError:
            pubs, subs = m.state()
            pytest.fail(
                f"no odometry within 10 s of the new master; it has publishers {pubs}, subscribers {subs}; "
                f"node: {node.describe()}"
            )
        delay = got[0] - up
        METRICS["master restart to odometry"] = f"{delay:.2f} s"
        assert delay <= 5.5, f"odometry again {delay:.2f} s after the new master came up"
        pubs, subs = m.state()
        assert node.full_name in subs.get(LEFT, ()) and node.full_name in subs.get(RIGHT, ())
        assert node.full_name in pubs.get(ODOM, ()) and node.full_name in pubs.get(TF, ())
        assert_healthy(node)
    finally:
        for p in procs:
            kill_group(p, signal.SIGTERM)
        node.stop()
        m.stop()


# ---------------------------------------------------------------------------
# Latency and CPU


def percentile(values, p):
    values = sorted(values)
    return values[min(len(values) - 1, int(math.ceil(p / 100 * len(values))) - 1)]


def test_latency(start_node, client, Encoder, cli_exe, tmp_path):
    """300 pairs (left and right with the same stamp) at 30 Hz: wall time
    from publishing the second message of a pair to receiving the
    odometry for that stamp (both outputs), in this process."""
    node = start_node(use_imu=False)
    base = now_base()
    sent = {}
    wall0 = time.perf_counter()
    events = []
    for k in range(300):
        t = base + k * PERIOD
        delay = wall0 + k / 30 - time.perf_counter()
        if delay > 0:
            time.sleep(delay)
        client.publish(LEFT, encoder_msg(Encoder, t, 3 * k, k))
        sent[t] = time.perf_counter()
        client.publish(RIGHT, encoder_msg(Encoder, t, 4 * k, k))
        events += [(t, "left", 3 * k), (t, "right", 4 * k)]
    # (After the last pair: the node's heartbeats, at other stamps.)
    outs = [(t, m) for t, m in client.wait_quiet(set(sent), quiet=1.5, timeout=10) if stamp_ns(m.header.stamp) in sent]
    recv = {}
    for t, m in outs:
        recv.setdefault(stamp_ns(m.header.stamp), []).append(t)
    missing = [s for s in sent if s not in recv]
    assert not missing, f"{len(missing)} pairs without odometry"
    # The last pair waits for the node's timeout (nothing comes after it).
    lat_last = [(max(recv[s]) - sent[s]) * 1000 for s in sorted(sent)[:-1]]
    lat_first = [(min(recv[s]) - sent[s]) * 1000 for s in sorted(sent)[:-1]]
    p50, p95, worst = percentile(lat_last, 50), percentile(lat_last, 95), max(lat_last)
    METRICS["latency, pair published -> its odometry received (ms)"] = (
        f"p50 {p50:.2f}, p95 {p95:.2f}, max {worst:.2f} (first output of the pair: "
        f"p50 {percentile(lat_first, 50):.2f}, p95 {percentile(lat_first, 95):.2f})"
    )
    print(METRICS["latency, pair published -> its odometry received (ms)"])
    # The poses are the offline command's on the same stream (two outputs
    # per stamp, one per message).
    bag = write_encoder_bag(tmp_path / "pairs.bag", Encoder, events)
    ref, _ = offline(cli_exe, bag, tmp_path / "pairs-ref.bag")
    compare_exact([odom_record(m) for _, m in outs], ref, "same-stamp pairs")
    assert_healthy(node)
    assert p95 < 20, f"latency p95 {p95:.2f} ms (p50 {p50:.2f}, max {worst:.2f})"


def test_cpu(start_node, client, Encoder):
    """CPU of the node over 30 s of a 30 Hz pair stream and a 100 Hz IMU."""
    node = start_node(use_imu=True)
    base = now_base()
    schedule = [(base + k * PERIOD, "pair", k) for k in range(30 * 31)]
    schedule += [(base + j * (S // 100), "imu", j) for j in range(100 * 31)]
    schedule.sort()
    wall0 = time.perf_counter()
    cpu0 = wall_cpu0 = None
    for t, kind, i in schedule:
        delay = wall0 + (t - base) / S - time.perf_counter()
        if delay > 0:
            time.sleep(delay)
        if cpu0 is None and t - base >= S:  # measure from 1 s in
            cpu0, wall_cpu0 = node.cpu_seconds(), time.perf_counter()
        if kind == "pair":
            client.publish(LEFT, encoder_msg(Encoder, t, 3 * i, i))
            client.publish(RIGHT, encoder_msg(Encoder, t + OFFSET, 4 * i, i))
        else:
            client.publish(IMU, imu_msg(t, 0.45, i))
    cpu1, wall1 = node.cpu_seconds(), time.perf_counter()
    percent = 100 * (cpu1 - cpu0) / (wall1 - wall_cpu0)
    n = len(client.outputs())
    METRICS["CPU, 30 Hz pairs + 100 Hz IMU"] = f"{percent:.2f} % of one core over {wall1 - wall_cpu0:.1f} s ({n} outputs)"
    print(METRICS["CPU, 30 Hz pairs + 100 Hz IMU"])
    assert n >= 2 * 30 * 30, f"only {n} odometry messages for {2 * 30 * 31} encoder messages"
    assert_healthy(node)


def test_the_launch_file_starts_the_node_with_the_parameters_given(master, node_exe, tmp_path):
    """roslaunch of the package shipped (crates/duckiebot-ros/ros), the
    binary beside it as the Dockerfile puts it: the node runs in the
    robot's namespace, reads the arguments given as its parameters (here
    use_imu:=false: no IMU subscription) and keeps its defaults for the
    rest."""
    import shutil

    from conftest import REPO

    pkg = tmp_path / "pkgs" / "duckiebot_odometry"
    shutil.copytree(REPO / "crates" / "duckiebot-ros" / "ros" / "duckiebot_odometry", pkg)
    os.symlink(node_exe, pkg / "duckiebot-node")
    env = dict(master.env, ROS_PACKAGE_PATH=f"{tmp_path / 'pkgs'}:{master.env.get('ROS_PACKAGE_PATH', '/usr/share')}")
    log = open(tmp_path / "roslaunch.log", "wb")
    proc = subprocess.Popen(
        ["roslaunch", "duckiebot_odometry", "duckiebot_odometry.launch", f"veh:={VEH}", "use_imu:=false", "max_gap:=0.4"],
        env=env,
        stdin=subprocess.DEVNULL,
        stdout=log,
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )
    try:
        name = f"/{VEH}/{NODE_NAME}"
        wait_until(lambda: name in master.nodes(), 30, 0.2, f"{name} launched")
        pubs, subs = master.state()
        assert name in subs.get(LEFT, ()) and name in subs.get(RIGHT, ()), subs
        assert name not in subs.get(IMU, ()) and name not in subs.get(f"/{VEH}/imu_node/data", ()), subs
        assert name in pubs.get(ODOM, ()), pubs
        code, _, value = master.proxy().getParam("/ros_tests", f"{name}/max_gap")
        assert code == 1 and value == 0.4, value
        # Not given: not set, the node's default.
        code, _, _ = master.proxy().getParam("/ros_tests", f"{name}/method")
        assert code != 1
    finally:
        kill_group(proc, signal.SIGINT, timeout=15)
        log.close()
    said = (tmp_path / "roslaunch.log").read_text(errors="replace")
    assert "robot: the DB21M preset" in said, said[-3000:]
