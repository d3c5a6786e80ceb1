"""Harness of the ROS 1 integration tests of `duckiebot-node` (test_node.py).

Each test session starts its own ROS master (`roscore -p <free port>`, with
ROS_HOME and ROS_LOG_DIR in a temporary folder), generates the Python class of
`duckietown_msgs/WheelEncoderStamped` from the node's own definition
(crates/duckiebot-ros/msg) with genpy, and joins the ROS graph itself as a
rospy node (`/ros_tests_*`): it publishes encoder and IMU streams and
subscribes the node's odometry. Bags are played and recorded with
`rosbag play` / `rosbag record` and read back with the rosbag Python API.

Environment:
  DUCKIEBOT_NODE  the node binary (the tests that need it are skipped, with
                  that reason, when it is not set; they fail when it is set to
                  a missing file)
  DUCKIEBOT       the offline CLI (default: target/release/duckiebot)

Run with Debian's Python, where the ROS packages are (scripts/rosenv.sh
installs them):  /usr/bin/python3 -m pytest -q tests/ros
"""
import math
import os
import signal
import socket
import subprocess
import sys
import threading
import time
import xmlrpc.client
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
MSG_DIR = REPO / "crates" / "duckiebot-ros" / "msg"
FIXTURES = REPO / "fixtures"

VEH = "duckie"
NODE_NAME = "duckiebot_odometry"
LEFT = f"/{VEH}/left_wheel_encoder_node/tick"
RIGHT = f"/{VEH}/right_wheel_encoder_node/tick"
IMU = f"/{VEH}/imu_node/imu_data"
ODOM = f"/{VEH}/{NODE_NAME}/odom"
TF = "/tf"
ODOM_FRAME = f"{VEH}/odom"
CHILD_FRAME = f"{VEH}/footprint"

# The DB21M's geometry (`duckiebot params`): one tick of one wheel.
WHEEL_RADIUS = 0.0318
TICKS_PER_REV = 135
TICK = 2 * math.pi * WHEEL_RADIUS / TICKS_PER_REV  # 1.48 mm

# Numbers the tests measure (latency, CPU), printed at the end of the run.
METRICS = {}


def pytest_configure(config):
    # rospy's own: queue_size=None (synchronous publishing, on purpose) and
    # threading's notifyAll.
    config.addinivalue_line("filterwarnings", "ignore:The publisher should be created:SyntaxWarning")
    config.addinivalue_line("filterwarnings", "ignore::DeprecationWarning")


def pytest_terminal_summary(terminalreporter):
    if METRICS:
        terminalreporter.section("duckiebot-node measurements")
        for key, value in METRICS.items():
            terminalreporter.write_line(f"{key}: {value}")


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_until(predicate, timeout, interval=0.05, what="condition"):
    """Polls predicate until it returns a true value (returned) or timeout s."""
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            raise TimeoutError(f"timed out after {timeout} s waiting for {what}")
        time.sleep(interval)


def kill_group(proc, sig=signal.SIGINT, timeout=5.0):
    """Sends sig to proc's process group, then SIGKILL if it is still there."""
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            pass
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            proc.wait(5)
    return proc.returncode


def end_pid(pid, name, sig, timeout=5.0):
    """Ends process pid, not a child of ours (re-parented), if it still is
    the `name` we started: sig, then SIGKILL."""

    def running():
        try:
            cmd = Path(f"/proc/{pid}/cmdline").read_bytes()
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            return False
        return name.encode() in cmd and state != "Z"

    for s in (sig, signal.SIGKILL):
        if not running():
            return
        try:
            os.kill(pid, s)
        except ProcessLookupError:
            return
        try:
            wait_until(lambda: not running(), timeout, what=f"{name} ({pid}) to end")
        except TimeoutError:
            continue


# ---------------------------------------------------------------------------
# The ROS master


class Master:
    """A roscore of our own on 127.0.0.1:port, logs in home/."""

    def __init__(self, home: Path, port=None):
        self.home = Path(home)
        self.home.mkdir(parents=True, exist_ok=True)
        self.port = port or free_port()
        self.uri = f"http://127.0.0.1:{self.port}"
        env = dict(os.environ)
        # Debian's ROS scripts run /usr/bin/python3; keep a pyenv or venv
        # python3 from shadowing it for anything started by name.
        env["PATH"] = "/usr/bin:/bin:" + env.get("PATH", "")
        env.update(
            ROS_MASTER_URI=self.uri,
            ROS_HOSTNAME="127.0.0.1",
            ROS_HOME=str(self.home),
            ROS_LOG_DIR=str(self.home / "log"),
            PYTHONUNBUFFERED="1",
        )
        env.pop("ROS_IP", None)
        env.pop("ROS_NAMESPACE", None)
        self.env = env
        self.proc = None
        self.children = []
        self.starts = 0

    def answers(self):
        try:
            return self.proxy().getPid("/ros_tests")[0] == 1
        except (OSError, xmlrpc.client.Error):
            return False

    def start(self, timeout=20.0):
        if self.answers():
            raise RuntimeError(f"a ROS master already answers at {self.uri}")
        self.starts += 1
        log = self.home / f"roscore-{self.starts}.log"
        with open(log, "wb") as out:
            self.proc = subprocess.Popen(
                ["roscore", "-p", str(self.port)],
                env=self.env,
                stdin=subprocess.DEVNULL,
                stdout=out,
                stderr=subprocess.STDOUT,
                start_new_session=True,
            )

        def up():
            if self.proc.poll() is not None:
                raise RuntimeError(f"roscore exited with {self.proc.returncode}: {log.read_text(errors='replace')[-2000:]}")
            # rosout registers right after the master: wait for it too, so
            # that nothing races roscore's own start-up.
            return self.answers() and "/rosout" in self.nodes()

        try:
            wait_until(up, timeout, 0.1, f"the ROS master at {self.uri}")
        except BaseException:
            kill_group(self.proc, signal.SIGKILL)
            raise
        # roslaunch starts rosmaster and rosout in sessions of their own:
        # what killing roscore's process group does not reach.
        self.children = [(self.proxy().getPid("/ros_tests")[2], "rosmaster")]
        try:
            rosout = xmlrpc.client.ServerProxy(self.lookup("/rosout"))
            self.children.append((rosout.getPid("/ros_tests")[2], "rosout"))
        except (OSError, xmlrpc.client.Error, TypeError):
            pass
        return self

    def stop(self, sig=signal.SIGINT):
        """Ends roscore (sig to its process group: SIGINT shuts it down,
        SIGKILL is a crash) and, by their pids, rosmaster and rosout."""
        if self.proc is None:
            return
        kill_group(self.proc, sig)
        for pid, name in self.children:
            end_pid(pid, name, signal.SIGKILL if sig == signal.SIGKILL else signal.SIGTERM)
        self.children = []
        self.proc = None
        wait_until(lambda: not self.answers(), 10, what=f"the master at {self.uri} to go")

    def proxy(self):
        return xmlrpc.client.ServerProxy(self.uri)

    def state(self):
        """(publishers, subscribers) as {topic: set(nodes)}."""
        code, msg, (pubs, subs, _srvs) = self.proxy().getSystemState("/ros_tests")
        assert code == 1, msg
        return ({t: set(n) for t, n in pubs}, {t: set(n) for t, n in subs})

    def nodes(self):
        try:
            pubs, subs = self.state()
        except (OSError, xmlrpc.client.Error):
            return set()
        return set().union(*pubs.values(), *subs.values())

    def lookup(self, name):
        """The node's XML-RPC URI, or None when the master does not know it."""
        code, _, uri = self.proxy().lookupNode("/ros_tests", name)
        return uri if code == 1 else None

    def topic_types(self):
        code, msg, types = self.proxy().getTopicTypes("/ros_tests")
        assert code == 1, msg
        return dict(types)


@pytest.fixture(scope="session")
def workdir(tmp_path_factory):
    return tmp_path_factory.mktemp("ros")


@pytest.fixture(scope="session")
def master(workdir):
    m = Master(workdir / "master").start()
    yield m
    m.stop()


# ---------------------------------------------------------------------------
# Messages

ENCODER_TYPE = "duckietown_msgs/WheelEncoderStamped"


def generate_messages(out: Path):
    """genpy-generates duckietown_msgs from the node's .msg files into out/
    (a folder for sys.path / PYTHONPATH); returns the WheelEncoderStamped
    class."""
    import genpy.generate_initpy
    import genpy.generator

    pkg = out / "duckietown_msgs"
    msg_out = pkg / "msg"
    msg_out.mkdir(parents=True, exist_ok=True)
    files = sorted(str(p) for p in (MSG_DIR / "duckietown_msgs" / "msg").glob("*.msg"))
    search = {"duckietown_msgs": [str(MSG_DIR / "duckietown_msgs" / "msg")]}
    # The standard packages: Debian's, and the node's copies as a fallback.
    for std in ("std_msgs", "geometry_msgs", "sensor_msgs", "nav_msgs"):
        search[std] = [d for d in (f"/usr/share/{std}/msg", str(MSG_DIR / std / "msg")) if os.path.isdir(d)]
    rc = genpy.generator.MsgGenerator().generate_messages("duckietown_msgs", files, str(msg_out), search)
    assert rc == 0, f"genpy failed ({rc}) on {files}"
    genpy.generate_initpy.write_modules(str(msg_out))
    (pkg / "__init__.py").write_text("")
    if str(out) not in sys.path:
        sys.path.insert(0, str(out))
    from duckietown_msgs.msg import WheelEncoderStamped

    return WheelEncoderStamped


@pytest.fixture(scope="session")
def msg_path(workdir):
    return workdir / "genmsg"


@pytest.fixture(scope="session")
def Encoder(msg_path):
    return generate_messages(msg_path)


def stamp_ns(stamp):
    return stamp.secs * 1_000_000_000 + stamp.nsecs


def to_time(ns):
    import rospy

    return rospy.Time(ns // 1_000_000_000, ns % 1_000_000_000)


def encoder_msg(Encoder, t_ns, data, seq=0, frame="", absolute=False):
    m = Encoder()
    m.header.seq = seq
    m.header.stamp = to_time(t_ns)
    m.header.frame_id = frame
    m.data = data
    m.resolution = TICKS_PER_REV
    m.type = Encoder.ENCODER_TYPE_ABSOLUTE if absolute else Encoder.ENCODER_TYPE_INCREMENTAL
    return m


def imu_msg(t_ns, gyro_z, seq=0):
    from sensor_msgs.msg import Imu

    m = Imu()
    m.header.seq = seq
    m.header.stamp = to_time(t_ns)
    m.header.frame_id = f"{VEH}/imu"
    m.orientation_covariance[0] = -1.0  # no orientation
    m.angular_velocity.z = gyro_z
    m.angular_velocity_covariance = [1e-6, 0, 0, 0, 1e-6, 0, 0, 0, 1e-6]
    m.linear_acceleration.z = 9.81
    return m


def int32(x):
    return (x + 2**31) % 2**32 - 2**31


# ---------------------------------------------------------------------------
# This process as a rospy node


class Client:
    """The test process on the ROS graph: publishers of encoder/IMU streams
    and a subscriber that keeps every odometry message the node publishes,
    with the wall time it came in (time.perf_counter())."""

    def __init__(self, master, Encoder):
        self.master = master
        self.Encoder = Encoder
        for key in ("ROS_MASTER_URI", "ROS_HOSTNAME", "ROS_HOME", "ROS_LOG_DIR"):
            os.environ[key] = master.env[key]
        import rospy
        from nav_msgs.msg import Odometry
        from sensor_msgs.msg import Imu
        from tf2_msgs.msg import TFMessage

        rospy.init_node("ros_tests", anonymous=True, disable_signals=True)
        self.rospy = rospy
        self.name = rospy.get_name()
        self.lock = threading.Lock()
        self.received = []  # (perf_counter, Odometry)
        # queue_size=None: publish() writes synchronously, nothing is dropped.
        self.pubs = {
            LEFT: rospy.Publisher(LEFT, Encoder, queue_size=None),
            RIGHT: rospy.Publisher(RIGHT, Encoder, queue_size=None),
            IMU: rospy.Publisher(IMU, Imu, queue_size=None),
        }
        self.sub = rospy.Subscriber(ODOM, Odometry, self._on_odom, queue_size=None, tcp_nodelay=True)
        # And every transform (rosbag record's queue can drop some).
        self.tf_received = []
        self.tf_sub = rospy.Subscriber(TF, TFMessage, self._on_tf, queue_size=None, tcp_nodelay=True)

    def _on_odom(self, msg):
        now = time.perf_counter()
        with self.lock:
            self.received.append((now, msg))

    def _on_tf(self, msg):
        with self.lock:
            self.tf_received.extend(tf_record(t) for t in msg.transforms)

    def clear(self):
        with self.lock:
            self.received = []
            self.tf_received = []

    def tf_outputs(self):
        with self.lock:
            return list(self.tf_received)

    def outputs(self):
        with self.lock:
            return list(self.received)

    def publish(self, topic, msg):
        self.pubs[topic].publish(msg)

    def wait_connected(self, node_name, topics, timeout=10.0):
        """Until node_name is connected to our publishers of topics and our
        odometry subscriber is connected to node_name."""
        uri = wait_until(lambda: self.master.lookup(node_name), timeout, what=f"{node_name} at the master")

        def ok():
            subs = all(self.pubs[t].impl is not None and self.pubs[t].impl.has_connection(node_name) for t in topics)
            return (
                subs
                and all(s.impl is not None and s.impl.has_connection(uri) for s in (self.sub, self.tf_sub))
            )

        wait_until(ok, timeout, what=f"connections between {self.name} and {node_name} on {topics} and {ODOM}")
        time.sleep(0.2)  # the TCPROS handshakes complete

    def wait_quiet(self, expected=None, quiet=1.5, timeout=30.0):
        """Waits until every stamp of expected (ns) has an output, or until no
        output has come for quiet s; returns the outputs."""
        deadline = time.monotonic() + timeout
        start = time.perf_counter()
        while time.monotonic() < deadline:
            outs = self.outputs()
            if expected is not None:
                got = {stamp_ns(m.header.stamp) for _, m in outs}
                if expected <= got:
                    time.sleep(0.2)  # anything that would follow them
                    return self.outputs()
            last = outs[-1][0] if outs else start
            if time.perf_counter() - last > quiet:
                return outs
            time.sleep(0.05)
        return self.outputs()


@pytest.fixture(scope="session")
def client(master, Encoder):
    c = Client(master, Encoder)
    yield c
    c.rospy.signal_shutdown("tests done")


# ---------------------------------------------------------------------------
# Binaries


@pytest.fixture(scope="session")
def node_exe():
    path = os.environ.get("DUCKIEBOT_NODE")
    if not path:
        pytest.skip("DUCKIEBOT_NODE is not set (the duckiebot-node binary, e.g. target/release/duckiebot-node)")
    if not (os.path.isfile(path) and os.access(path, os.X_OK)):
        pytest.fail(f"DUCKIEBOT_NODE={path} is not an executable file")
    return path


@pytest.fixture(scope="session")
def cli_exe():
    path = os.environ.get("DUCKIEBOT") or str(REPO / "target" / "release" / "duckiebot")
    if not (os.path.isfile(path) and os.access(path, os.X_OK)):
        pytest.fail(f"DUCKIEBOT={path} is not an executable file (the offline `duckiebot` command)")
    return path


# ---------------------------------------------------------------------------
# The node


class Node:
    """A running duckiebot-node: stdout and stderr to files in folder."""

    count = 0

    def __init__(self, exe, master, folder: Path, params=None, args=(), name=NODE_NAME):
        Node.count += 1
        self.master = master
        self.exe = exe
        self.base_name = name
        self.full_name = None
        params = dict(params or {})
        self.params = params
        self.cmd = [exe, f"__name:={name}", f"_veh:={VEH}"]
        self.cmd += [f"_{k}:={v}" for k, v in params.items()]
        self.cmd += list(args)
        self.stderr_path = Path(folder) / f"node-{Node.count}.stderr"
        self.stdout_path = Path(folder) / f"node-{Node.count}.stdout"
        with open(self.stderr_path, "wb") as err, open(self.stdout_path, "wb") as out:
            self.proc = subprocess.Popen(
                self.cmd, env=master.env, stdin=subprocess.DEVNULL, stdout=out, stderr=err, start_new_session=True
            )
        self.pid = self.proc.pid

    def alive(self):
        return self.proc.poll() is None

    def stderr(self):
        return self.stderr_path.read_text(errors="replace")

    def describe(self):
        state = "running" if self.alive() else f"exited with {self.proc.returncode}"
        return f"{' '.join(self.cmd)} ({state}); stderr:\n{self.stderr()[-3000:]}"

    def wait_ready(self, subscribes, publishes=(ODOM, TF), timeout=15.0):
        """Until the master lists the node's subscriptions and publications;
        returns the node's full name."""

        def ready():
            if not self.alive():
                raise AssertionError(f"the node died on start-up: {self.describe()}")
            try:
                pubs, subs = self.master.state()
            except (OSError, xmlrpc.client.Error):
                return None
            names = [n for n in set().union(*pubs.values(), *subs.values()) if n.rsplit("/", 1)[-1] == self.base_name]
            for n in names:
                if all(n in subs.get(t, ()) for t in subscribes) and all(n in pubs.get(t, ()) for t in publishes):
                    return n
            return None

        try:
            self.full_name = wait_until(ready, timeout, what="the node's subscriptions and publications")
        except TimeoutError as e:
            pubs, subs = self.master.state()
            raise AssertionError(
                f"{e}: wanted subscriptions {list(subscribes)} and publications {list(publishes)}; "
                f"master has publishers {pubs} subscribers {subs}; node: {self.describe()}"
            ) from None
        return self.full_name

    def stop(self, sig=signal.SIGINT, timeout=5.0):
        return kill_group(self.proc, sig, timeout)

    def cpu_seconds(self):
        """utime + stime of the whole process (all its threads), s."""
        fields = Path(f"/proc/{self.pid}/stat").read_text().rsplit(")", 1)[1].split()
        # fields[0] is the state (field 3): utime and stime are fields 14, 15.
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def assert_healthy(node, stopped=False):
    """No panic, and: still running, or (stopped=True, the test stopped it
    with SIGINT) exited with code 0."""
    if stopped:
        assert not node.alive() and node.proc.returncode == 0, f"the node, stopped, did not exit with 0: {node.describe()}"
    else:
        assert node.alive(), f"the node died: {node.describe()}"
    text = node.stderr()
    assert "panicked" not in text, f"the node panicked: {text[-3000:]}"


@pytest.fixture
def start_node(node_exe, master, client, tmp_path):
    """start_node(use_imu=False, **params) -> Node, ready and connected to
    this process's publishers and subscriber (odometry collector cleared)."""
    started = []

    def start(use_imu=False, connect=True, **params):
        params = {"use_imu": "true" if use_imu else "false", **params}
        node = Node(node_exe, master, tmp_path, params)
        started.append(node)
        topics = [LEFT, RIGHT] + ([IMU] if use_imu else [])
        name = node.wait_ready(topics)
        if connect:
            client.wait_connected(name, topics)
        client.clear()
        return node

    yield start
    for node in started:
        node.stop()


# ---------------------------------------------------------------------------
# Bags


def rosbag_play(master, bag, rate=1.0, delay=1.0, timeout=None):
    cmd = ["rosbag", "play", "-q", "-d", str(delay), "-r", str(rate), str(bag)]
    r = subprocess.run(cmd, env=master.env, stdin=subprocess.DEVNULL, capture_output=True, timeout=timeout or 600)
    text = (r.stdout + r.stderr).decode(errors="replace")
    assert r.returncode == 0, f"{' '.join(cmd)} failed ({r.returncode}): {text}"
    # It exits 0 even when it cannot read a chunk (ROSLZ4_DATA_ERROR ...).
    assert "[FATAL]" not in text and "[ERROR]" not in text, f"{' '.join(cmd)}: {text.strip()}"


class Recorder:
    """`rosbag record -O out topics`, connected to their publishers before
    start() returns; stop() closes the bag (SIGINT) and returns its path."""

    count = 0

    def __init__(self, master, out: Path, topics):
        Recorder.count += 1
        self.master = master
        self.out = Path(out)
        self.topics = list(topics)
        self.name = f"/ros_tests_record_{Recorder.count}"
        self.log = self.out.with_suffix(".log")
        with open(self.log, "wb") as log:
            self.proc = subprocess.Popen(
                ["rosbag", "record", "-O", str(self.out), f"__name:={self.name[1:]}", *self.topics],
                env=master.env,
                stdin=subprocess.DEVNULL,
                stdout=log,
                stderr=subprocess.STDOUT,
                start_new_session=True,
            )

    def start(self, publishers_of=(), timeout=15.0):
        """Waits until the recorder has subscribed, and is connected to a
        publisher of each topic in publishers_of."""

        def subscribed():
            assert self.proc.poll() is None, f"rosbag record exited: {self.log.read_text(errors='replace')}"
            _, subs = self.master.state()
            return all(self.name in subs.get(t, ()) for t in self.topics)

        wait_until(subscribed, timeout, what=f"{self.name} subscribing {self.topics}")

        def connected():
            uri = self.master.lookup(self.name)
            if not uri:
                return False
            code, _, conns = xmlrpc.client.ServerProxy(uri).getBusInfo("/ros_tests")
            inbound = {c[4] for c in conns if c[2] == "i" and c[5]}
            return all(t in inbound for t in publishers_of)

        wait_until(connected, timeout, what=f"{self.name} connected to the publishers of {list(publishers_of)}")
        return self

    def stop(self, timeout=30.0):
        rc = kill_group(self.proc, signal.SIGINT, timeout)
        # `rosbag record` (Python) returns before its `record` (C++) child
        # has closed the bag: it renames out.bag.active to out.bag then.
        active = Path(str(self.out) + ".active")
        try:
            wait_until(lambda: self.out.exists() and not active.exists(), timeout, what=f"{self.out} to be closed")
        except TimeoutError:
            raise AssertionError(f"rosbag record left {active} open (exit {rc})") from None
        assert self.out.exists(), f"rosbag record wrote no {self.out} (exit {rc}): {self.log.read_text(errors='replace')}"
        return self.out


def odom_record(msg):
    """The fields of a nav_msgs/Odometry that are compared, as a dict."""
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    return dict(
        stamp=stamp_ns(msg.header.stamp),
        frame=msg.header.frame_id,
        child=msg.child_frame_id,
        x=p.x,
        y=p.y,
        z=p.z,
        qx=q.x,
        qy=q.y,
        qz=q.z,
        qw=q.w,
        cov=tuple(msg.pose.covariance),
        vx=msg.twist.twist.linear.x,
        vy=msg.twist.twist.linear.y,
        wz=msg.twist.twist.angular.z,
        tcov=tuple(msg.twist.covariance),
    )


def tf_record(transform):
    t, r = transform.transform.translation, transform.transform.rotation
    return dict(
        stamp=stamp_ns(transform.header.stamp),
        frame=transform.header.frame_id,
        child=transform.child_frame_id,
        x=t.x,
        y=t.y,
        qz=r.z,
        qw=r.w,
    )


def read_bag(path, odom_topic, tf_topic=TF):
    """(odometry records, tf records) of a bag, in bag order."""
    import rosbag

    odom, tf = [], []
    with rosbag.Bag(str(path)) as bag:
        for topic, msg, _t in bag.read_messages(topics=[odom_topic, tf_topic]):
            if topic == odom_topic:
                odom.append(odom_record(msg))
            else:
                tf.extend(tf_record(tr) for tr in msg.transforms)
    return odom, tf


def encoder_stamps(path, topics=(LEFT, RIGHT)):
    """Header stamps (ns) of a bag's encoder messages, in bag order."""
    import rosbag

    with rosbag.Bag(str(path)) as bag:
        return [stamp_ns(m.header.stamp) for _, m, _ in bag.read_messages(topics=list(topics))]


def write_encoder_bag(path, Encoder, events, imu=()):
    """A ROS 1 bag of encoder events (t_ns, 'left'|'right', data), at record
    time = header stamp, and IMU samples (t_ns, gyro_z)."""
    import rosbag

    topic = {"left": LEFT, "right": RIGHT}
    rows = [(t, 0, w, d) for t, w, d in events] + [(t, 1, "imu", g) for t, g in imu]
    rows.sort(key=lambda r: (r[0], r[1]))
    seq = {"left": 0, "right": 0, "imu": 0}
    with rosbag.Bag(str(path), "w") as bag:
        for t, _, w, d in rows:
            if w == "imu":
                bag.write(IMU, imu_msg(t, d, seq[w]), to_time(t))
            else:
                bag.write(topic[w], encoder_msg(Encoder, t, d, seq[w]), to_time(t))
            seq[w] += 1
    return path


def offline(cli, bag, out, gyro=False, covariance="1e-5,1e-5"):
    """`duckiebot odometry BAG [--gyro] --covariance .. --out out.bag`: its
    odometry and tf records."""
    cmd = [cli, "odometry", str(bag), "--covariance", covariance, "--veh", VEH, "--out", str(out)]
    if gyro:
        cmd.append("--gyro")
    r = subprocess.run(cmd, capture_output=True, timeout=300)
    assert r.returncode == 0, f"{' '.join(cmd)} failed: {r.stderr.decode(errors='replace')}"
    # The node's own topic and frames: one convention offline and live.
    return read_bag(out, ODOM)


# ---------------------------------------------------------------------------
# Checks

FIELDS = ("x", "y", "qz", "qw", "cov", "vx", "wz", "tcov")


def _key(r):
    return tuple(r[f] for f in FIELDS)


def _diff(a, b):
    if isinstance(a, tuple):
        return max(_diff(x, y) for x, y in zip(a, b))
    d = abs(a - b)
    return d if math.isfinite(d) else math.inf


def compare_exact(got, ref, label=""):
    """got (node) against ref (offline), matched by header stamp: as many
    outputs at each stamp (one per encoder message: a left and a right
    message with the same stamp give two), and every compared field
    float-equal (==). Raises an AssertionError that gives the first
    differences and the largest one of each field."""
    from collections import defaultdict

    ref_by, got_by = defaultdict(list), defaultdict(list)
    for r in ref:
        ref_by[r["stamp"]].append(r)
    for g in got:
        got_by[g["stamp"]].append(g)
    problems = []
    if len(got) != len(ref):
        problems.append(f"{len(got)} outputs for {len(ref)} reference poses")
    missing = sorted(set(ref_by) - set(got_by))
    extra = sorted(set(got_by) - set(ref_by))
    if missing:
        problems.append(f"{len(missing)} reference stamps without output, e.g. {missing[:5]}")
    if extra:
        problems.append(f"{len(extra)} outputs at stamps the reference does not have, e.g. {extra[:5]}")
    counts = [s for s in set(ref_by) & set(got_by) if len(ref_by[s]) != len(got_by[s])]
    if counts:
        s = min(counts)
        problems.append(
            f"{len(counts)} stamps with another number of outputs than the reference, "
            f"e.g. stamp {s}: {len(got_by[s])} outputs, offline {len(ref_by[s])}"
        )
    worst, first, n_diff, n_common = {}, [], 0, 0
    for s in sorted(set(ref_by) & set(got_by)):
        for g, r in zip(sorted(got_by[s], key=_key), sorted(ref_by[s], key=_key)):
            n_common += 1
            differs = False
            for f in FIELDS:
                if g[f] != r[f]:
                    differs = True
                    d = _diff(g[f], r[f])
                    if f not in worst or d > worst[f][0]:
                        worst[f] = (d, s)
                    if len(first) < 6:
                        if isinstance(r[f], tuple):
                            i = max(range(len(r[f])), key=lambda i: _diff(g[f][i], r[f][i]))
                            first.append(f"stamp {s} {f}[{i}]: node {g[f][i]!r} offline {r[f][i]!r}")
                        else:
                            first.append(f"stamp {s} {f}: node {g[f]!r} offline {r[f]!r}")
            n_diff += differs
    if worst:
        problems.append(
            f"{n_diff} of {n_common} matched outputs differ; largest |difference| per field: "
            + ", ".join(f"{f} {d:.3g} (stamp {s})" for f, (d, s) in worst.items())
        )
        problems.extend(first)
    if problems:
        raise AssertionError(f"{label}: node vs offline:\n  " + "\n  ".join(problems))


def assert_finite(records, label=""):
    bad = []
    for r in records:
        values = [r[k] for k in ("x", "y", "z", "qx", "qy", "qz", "qw", "vx", "vy", "wz")] + list(r["cov"]) + list(r["tcov"])
        if not all(math.isfinite(v) for v in values):
            bad.append(r["stamp"])
    assert not bad, f"{label}: {len(bad)} outputs with NaN or infinity, e.g. at stamps {bad[:5]}"


def yaw(r):
    return 2 * math.atan2(r["qz"], r["qw"])


def angle_diff(a, b):
    return (a - b + math.pi) % (2 * math.pi) - math.pi


# ---------------------------------------------------------------------------
# A ROS client in a process of its own (for the master-restart test, where
# this process's rospy node stays on the session's master).

PUBSUB_SCRIPT = r'''
import os, sys, time
import rospy
from nav_msgs.msg import Odometry
from duckietown_msgs.msg import WheelEncoderStamped as Encoder
# argv: T0 (s, the stream's origin: counts = 3 ticks per 1/30 s since T0)
t0 = float(sys.argv[1])
rospy.init_node("ros_tests_pubsub", anonymous=True, disable_signals=True)
def on_odom(m):
    print("ODOM %d %d %.6f" % (m.header.stamp.secs, m.header.stamp.nsecs, time.time()), flush=True)
sub = rospy.Subscriber("@ODOM@", Odometry, on_odom, queue_size=None)
pubs = [rospy.Publisher(t, Encoder, queue_size=None) for t in ("@LEFT@", "@RIGHT@")]
print("READY %.6f" % time.time(), flush=True)
k = int((time.time() - t0) * 30) + 1
while not rospy.is_shutdown():
    t = t0 + k / 30.0
    delay = t - time.time()
    if delay > 0:
        time.sleep(delay)
    for i, p in enumerate(pubs):
        m = Encoder()
        ns = int(round(t * 1e9)) + 3_000_000 * i
        m.header.stamp = rospy.Time(ns // 1_000_000_000, ns % 1_000_000_000)
        m.data = 3 * k
        m.resolution = 135
        m.type = 1
        p.publish(m)
    k += 1
'''.replace("@ODOM@", ODOM).replace("@LEFT@", LEFT).replace("@RIGHT@", RIGHT)
