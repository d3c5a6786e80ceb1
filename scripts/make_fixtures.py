#!/usr/bin/env python3
"""Writes the ROS 1 bag and MCAP fixtures (encoders, commands, truth, IMU) of
crates/duckiebot-io/tests with
independent writers (the pure-Python `rosbags` and `mcap` packages), and the
CSV files that `duckiebot logs export` must produce from them, computed here.
Every file holds the same messages: the bags as ROS 1, the MCAP files once
each as ROS 1, ROS 2 (CDR) and JSON encodings.

    pip install rosbags==0.11.9 mcap==1.6.0 lz4
    python3 scripts/make_fixtures.py fixtures/

The messages are one drive of a DB21M simulated here, independently of
the project's own simulator (see `drive` and `data`).

The test suite reads the committed outputs; it does not need Python.
"""
import math
import sys
from pathlib import Path

from rosbags.rosbag1 import Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

DUCKIETOWN = {
    "duckietown_msgs/msg/WheelEncoderStamped": "std_msgs/Header header\nint32 data\nuint16 resolution\nuint8 type\n",
    "duckietown_msgs/msg/WheelsCmdStamped": "std_msgs/Header header\nfloat32 vel_left\nfloat32 vel_right\n",
    "duckietown_msgs/msg/Twist2DStamped": "std_msgs/Header header\nfloat32 v\nfloat32 omega\n",
}

ROBOT = "duckie"
LEFT = f"/{ROBOT}/left_wheel_encoder_node/tick"
RIGHT = f"/{ROBOT}/right_wheel_encoder_node/tick"
CMD = f"/{ROBOT}/wheels_driver_node/wheels_cmd"
TRUTH = "/mocap/duckie/pose"
IMU = f"/{ROBOT}/imu_node/data"
START = 1_700_000_000  # s, header stamps start here


def store():
    ts = get_typestore(Stores.ROS1_NOETIC)
    types = {}
    for name, text in DUCKIETOWN.items():
        types.update(get_types_from_msg(text, name))
    ts.register(types)
    return ts


def header(ts, seq, t_ns, frame=""):
    Header = ts.types["std_msgs/msg/Header"]
    Time = ts.types["builtin_interfaces/msg/Time"]
    return Header(seq=seq, stamp=Time(sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000), frame_id=frame)


def write(path: Path, compression=None):
    ts = store()
    Enc = ts.types["duckietown_msgs/msg/WheelEncoderStamped"]
    Cmd = ts.types["duckietown_msgs/msg/WheelsCmdStamped"]
    PoseStamped = ts.types["geometry_msgs/msg/PoseStamped"]
    Pose = ts.types["geometry_msgs/msg/Pose"]
    Point = ts.types["geometry_msgs/msg/Point"]
    Quaternion = ts.types["geometry_msgs/msg/Quaternion"]
    events, cmds, truth, imu = data()
    w = Writer(path)
    if compression:
        w.set_compression(compression)
        if compression == Writer.CompressionFormat.LZ4:
            # ROS's own roslz4 reads only frames as it writes them: with a
            # content checksum and without the content size, which the
            # writer's lz4 call gives by default (no checksum, a size).
            import lz4.frame

            w.compressor = lambda x: lz4.frame.compress(x, compression_level=0, store_size=False, content_checksum=True, block_linked=False)
    with w:
        c_left = w.add_connection(LEFT, Enc.__msgtype__, typestore=ts)
        c_right = w.add_connection(RIGHT, Enc.__msgtype__, typestore=ts)
        c_cmd = w.add_connection(CMD, Cmd.__msgtype__, typestore=ts)
        c_truth = w.add_connection(TRUTH, PoseStamped.__msgtype__, typestore=ts)
        Imu = ts.types["sensor_msgs/msg/Imu"]
        c_imu = w.add_connection(IMU, Imu.__msgtype__, typestore=ts)
        rows = []
        for i, (t, gz, accel) in enumerate(imu):
            msg = imu_msg(ts, header(ts, i, t, "imu"), gz, accel)
            rows.append((t + 1_500_000, c_imu, ts.serialize_ros1(msg, Imu.__msgtype__)))
        for i, (t, wheel, count) in enumerate(events):
            msg = Enc(header=header(ts, i, t), data=count, resolution=135, type=1)
            rows.append((t + 1_500_000, c_left if wheel == "left" else c_right, ts.serialize_ros1(msg, Enc.__msgtype__)))
        for i, (t, l, r) in enumerate(cmds):
            msg = Cmd(header=header(ts, i, t), vel_left=l, vel_right=r)
            rows.append((t + 1_500_000, c_cmd, ts.serialize_ros1(msg, Cmd.__msgtype__)))
        for i, (t, x, y, yaw) in enumerate(truth):
            pose = Pose(position=Point(x=x, y=y, z=0.0), orientation=Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)))
            msg = PoseStamped(header=header(ts, i, t, "world"), pose=pose)
            rows.append((t + 1_500_000, c_truth, ts.serialize_ros1(msg, PoseStamped.__msgtype__)))
        for t, c, payload in sorted(rows, key=lambda r: r[0]):
            w.write(c, t, payload)
    return events, cmds, truth, imu


def imu_msg(ts, hdr, gz, accel):
    """A sensor_msgs/Imu without orientation (its covariance says so)."""
    import numpy as np
    P = ts.types
    V = P["geometry_msgs/msg/Vector3"]
    absent = np.array([-1.0] + [0.0] * 8, dtype=np.float64)
    zero = np.zeros(9, dtype=np.float64)
    return P["sensor_msgs/msg/Imu"](
        header=hdr,
        orientation=P["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
        orientation_covariance=absent,
        angular_velocity=V(x=0.0, y=0.0, z=gz),
        angular_velocity_covariance=zero,
        linear_acceleration=V(x=accel[0], y=accel[1], z=accel[2]),
        linear_acceleration_covariance=zero,
    )


def imu_json(t, gz, accel):
    stamp = {"sec": t // 1_000_000_000, "nanosec": t % 1_000_000_000}
    return {"header": {"stamp": stamp, "frame_id": "imu"},
            "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
            "orientation_covariance": [-1.0] + [0.0] * 8,
            "angular_velocity": {"x": 0.0, "y": 0.0, "z": gz},
            "linear_acceleration": {"x": accel[0], "y": accel[1], "z": accel[2]}}


# A DB21M as one really is (MODEL.md §4, §8, §10): 135-tick encoders, but
# not the preset's nominal wheels of 0.0318 m, 0.100 m apart: its right tyre
# is 0.6 % smaller and the tyres touch the floor 0.102 m apart, so the
# preset's odometry drifts and a calibration has something to find. Its
# motors reach 0.6 m/s at full duty, the driver's PWM floor making the
# steady speed affine in the duty, 0.2 s to settle; the IMU polled at 30 Hz.
RADIUS_LEFT, RADIUS_RIGHT, BASELINE, TICKS = 0.0318, 0.0316, 0.102, 135
RADIUS = 0.0318  # the motors' full-duty speed is the nominal wheel's
FULL_SPEED, TAU = 0.6 / RADIUS, 0.2  # rad/s at duty 1, s
IMU_BIAS = 0.01  # rad/s
# The drive, as the joystick gave it (duty left, right, from t s): away
# straight, a left curve, a right curve, straight again, then stop.
DRIVE = ((0.0, 0.30, 0.30), (0.5, 0.20, 0.45), (2.0, 0.45, 0.22), (3.5, 0.35, 0.35), (4.2, 0.0, 0.0))
SECONDS = 5.0


def wheel_speed(u):
    """The motor's steady speed for duty u, rad/s: 0 in the dead band, else
    the PWM level 60 + 195|u| of 255 on the full-duty speed."""
    if abs(u) <= 0.01:
        return 0.0
    return math.copysign(FULL_SPEED * (60 + 195 * min(abs(u), 1.0)) / 255, u)


def duty(t):
    return [(l, r) for t0, l, r in DRIVE if t0 <= t + 1e-12][-1]


def drive(step_ns=100_000):
    """The robot's motion every 0.1 ms from rest: the wheel angles (rad), the
    pose and the yaw rate and acceleration of the body, by the exact
    first-order response of each wheel to its duty and the midpoint rule
    for the pose (an error far below a micrometre)."""
    dt = step_ns * 1e-9
    decay = math.exp(-dt / TAU)
    wl = wr = pl = pr = x = y = th = 0.0
    out = []
    for i in range(int(round(SECONDS / dt)) + 1):
        t = i * dt
        v, om = (RADIUS_LEFT * wl + RADIUS_RIGHT * wr) / 2, (RADIUS_RIGHT * wr - RADIUS_LEFT * wl) / BASELINE
        ul, ur = duty(t)
        tl, tr = wheel_speed(ul), wheel_speed(ur)
        acc = (RADIUS_LEFT * (tl - wl) + RADIUS_RIGHT * (tr - wr)) / (2 * TAU)
        out.append((i * step_ns, pl, pr, x, y, th, v, om, acc))
        nwl, nwr = tl + (wl - tl) * decay, tr + (wr - tr) * decay
        # wheel angles: the exact integral of the exponential approach
        pl += tl * dt + (wl - tl) * TAU * (1 - decay)
        pr += tr * dt + (wr - tr) * TAU * (1 - decay)
        v2, om2 = (RADIUS_LEFT * nwl + RADIUS_RIGHT * nwr) / 2, (RADIUS_RIGHT * nwr - RADIUS_LEFT * nwl) / BASELINE
        vm, omm = (v + v2) / 2, (om + om2) / 2
        x += vm * math.cos(th + omm * dt / 2) * dt
        y += vm * math.sin(th + omm * dt / 2) * dt
        th += omm * dt
        wl, wr = nwl, nwr
    return out


def data():
    """The messages of one simulated drive of a DB21M, as plain numbers
    (stamps in ns). Encoders: 30 Hz each, the right 3 ms after the left, the
    count the floor of the wheel's angle in ticks. Commands: the duties at
    10 Hz. Motion capture: the pose at 100 Hz on a clock 0.9 s ahead of the
    robot's. IMU: 30 Hz, 10 ms after the left encoder, the body's yaw rate
    plus a bias of 0.01 rad/s and a little seeded noise (σ 0.002 rad/s), the
    accelerometer the body's own. The recorder stamps every message 1.5 ms
    after its header."""
    import random

    rng = random.Random(21)
    motion = drive()

    def at(t_ns):  # the motion at t_ns, linear between the 0.1 ms steps
        i, f = divmod(t_ns, 100_000)
        a, b = motion[i], motion[min(i + 1, len(motion) - 1)]
        return tuple(p + (q - p) * f / 100_000 for p, q in zip(a, b))

    t0 = START * 1_000_000_000
    events, cmds, truth, imu = [], [], [], []
    per_tick = 2 * math.pi / TICKS
    for k in range(150):
        for wheel, offset_ns in (("left", 0), ("right", 3_000_000)):
            s = k * 33_333_333 + offset_ns
            _, pl, pr, *_ = at(s)
            events.append((t0 + s, wheel, math.floor((pl if wheel == "left" else pr) / per_tick)))
    for k in range(50):
        cmds.append((t0 + k * 100_000_000, *duty(k * 0.1)))
    for k in range(500):
        s = k * 10_000_000
        _, _, _, x, y, th, *_ = at(s)
        truth.append((t0 + s + 900_000_000, x, y, math.atan2(math.sin(th), math.cos(th))))
    for k in range(150):
        s = k * 33_333_333 + 10_000_000
        *_, v, om, acc = at(s)
        gz = om + IMU_BIAS + rng.gauss(0.0, 0.002)
        accel = (acc + rng.gauss(0.0, 0.02), v * om + rng.gauss(0.0, 0.02), 9.81 + rng.gauss(0.0, 0.02))
        imu.append((t0 + s, gz, accel))
    return events, cmds, truth, imu


def write_mcap(path: Path, encoding: str):
    """One MCAP file with the messages in `encoding`: ros1, cdr or json."""
    import json
    from mcap.writer import CompressionType, Writer as McapWriter

    events, cmds, truth, imu = data()
    ros2 = encoding == "cdr"
    ts = get_typestore(Stores.ROS2_HUMBLE if ros2 else Stores.ROS1_NOETIC)
    types = {}
    for name, text in DUCKIETOWN.items():
        types.update(get_types_from_msg(text, name))
    ts.register(types)
    Time = ts.types["builtin_interfaces/msg/Time"]
    Header = ts.types["std_msgs/msg/Header"]

    def hdr(seq, t, frame=""):
        stamp = Time(sec=t // 1_000_000_000, nanosec=t % 1_000_000_000)
        return Header(stamp=stamp, frame_id=frame) if ros2 else Header(seq=seq, stamp=stamp, frame_id=frame)

    def name(full):  # ROS 1 names have no /msg/
        return full if ros2 else full.replace("/msg/", "/")

    with open(path, "wb") as f:
        w = McapWriter(f, compression=CompressionType.ZSTD)
        w.start(profile="ros2" if ros2 else ("ros1" if encoding == "ros1" else ""), library="make_fixtures.py")
        channels = {}
        for topic, msgtype in ((LEFT, "duckietown_msgs/msg/WheelEncoderStamped"), (RIGHT, "duckietown_msgs/msg/WheelEncoderStamped"),
                               (CMD, "duckietown_msgs/msg/WheelsCmdStamped"), (TRUTH, "geometry_msgs/msg/PoseStamped"),
                               (IMU, "sensor_msgs/msg/Imu")):
            if encoding == "json":
                schema = w.register_schema(name=name(msgtype), encoding="jsonschema", data=b"{}")
            else:
                schema = w.register_schema(name=name(msgtype), encoding="ros2msg" if ros2 else "ros1msg", data=b"")
            channels[topic] = w.register_channel(topic=topic, message_encoding=encoding, schema_id=schema)
        rows = []

        def ser(msg, msgtype, as_json):
            if encoding == "json":
                return json.dumps(as_json).encode()
            return bytes(ts.serialize_cdr(msg, msgtype) if ros2 else ts.serialize_ros1(msg, msgtype))

        Enc = ts.types["duckietown_msgs/msg/WheelEncoderStamped"]
        Cmd = ts.types["duckietown_msgs/msg/WheelsCmdStamped"]
        P = ts.types
        for i, (t, wheel, count) in enumerate(events):
            stamp = {"sec": t // 1_000_000_000, "nanosec": t % 1_000_000_000}
            msg = Enc(header=hdr(i, t), data=count, resolution=135, type=1)
            rows.append((t + 1_500_000, channels[LEFT if wheel == "left" else RIGHT],
                         ser(msg, Enc.__msgtype__, {"header": {"stamp": stamp, "frame_id": ""}, "data": count, "resolution": 135, "type": 1})))
        for i, (t, l, r) in enumerate(cmds):
            import struct
            l32, r32 = (struct.unpack("<f", struct.pack("<f", v))[0] for v in (l, r))
            stamp = {"sec": t // 1_000_000_000, "nanosec": t % 1_000_000_000}
            msg = Cmd(header=hdr(i, t), vel_left=l, vel_right=r)
            rows.append((t + 1_500_000, channels[CMD], ser(msg, Cmd.__msgtype__, {"header": {"stamp": stamp, "frame_id": ""}, "vel_left": l32, "vel_right": r32})))
        for i, (t, x, y, yaw) in enumerate(truth):
            stamp = {"sec": t // 1_000_000_000, "nanosec": t % 1_000_000_000}
            qz, qw = math.sin(yaw / 2), math.cos(yaw / 2)
            pose = P["geometry_msgs/msg/Pose"](position=P["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
                                              orientation=P["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=qz, w=qw))
            msg = P["geometry_msgs/msg/PoseStamped"](header=hdr(i, t, "world"), pose=pose)
            as_json = {"header": {"stamp": stamp, "frame_id": "world"},
                       "pose": {"position": {"x": x, "y": y, "z": 0.0}, "orientation": {"x": 0.0, "y": 0.0, "z": qz, "w": qw}}}
            rows.append((t + 1_500_000, channels[TRUTH], ser(msg, "geometry_msgs/msg/PoseStamped", as_json)))
        for i, (t, gz, accel) in enumerate(imu):
            msg = imu_msg(ts, hdr(i, t, "imu"), gz, accel)
            rows.append((t + 1_500_000, channels[IMU], ser(msg, "sensor_msgs/msg/Imu", imu_json(t, gz, accel))))
        for t, c, payload in sorted(rows, key=lambda r: r[0]):
            w.add_message(channel_id=c, log_time=t, data=payload, publish_time=t)
        w.finish()


def seconds(t_ns):
    # The same text the exporter writes: the stamp's exact decimal seconds,
    # trailing zeros dropped (at least one fraction digit).
    sign = "-" if t_ns < 0 else ""
    sec, frac = divmod(abs(t_ns), 1_000_000_000)
    digits = f"{frac:09d}".rstrip("0") or "0"
    return f"{sign}{sec}.{digits}"


def main(out: Path):
    out.mkdir(parents=True, exist_ok=True)
    for old in out.glob("duckie*"):  # this script's own outputs: the bag writer will not overwrite
        old.unlink()
    events, cmds, truth, imu = write(out / "duckie.bag")  # the messages of data()
    write(out / "duckie-bz2.bag", Writer.CompressionFormat.BZ2)
    write(out / "duckie-lz4.bag", Writer.CompressionFormat.LZ4)
    for encoding in ("ros1", "cdr", "json"):
        write_mcap(out / f"duckie-{encoding}.mcap", encoding)
    with open(out / "duckie-encoders.csv", "w") as f:
        f.write("t,wheel,ticks\n")
        for t, wheel, count in sorted(events):
            f.write(f"{seconds(t)},{wheel},{count}\n")
    with open(out / "duckie-commands.csv", "w") as f:
        f.write("t,left,right\n")
        for t, l, r in cmds:
            # float32 on the wire
            import struct
            l32, r32 = (struct.unpack("<f", struct.pack("<f", v))[0] for v in (l, r))
            f.write(f"{seconds(t)},{l32!r},{r32!r}\n")
    with open(out / "duckie-truth.csv", "w") as f:
        f.write("t,x,y,theta\n")
        for t, x, y, yaw in truth:
            q_z, q_w = math.sin(yaw / 2), math.cos(yaw / 2)
            f.write(f"{seconds(t)},{x!r},{y!r},{math.atan2(2 * q_w * q_z, 1 - 2 * q_z * q_z)!r}\n")
    with open(out / "duckie-imu.csv", "w") as f:
        f.write("t,gyro_z,accel_x,accel_y,accel_z\n")
        for t, gz, (ax, ay, az) in imu:
            f.write(f"{seconds(t)},{gz!r},{ax!r},{ay!r},{az!r}\n")


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "fixtures"))
