"""A fleet's work on dask.distributed: a LocalCluster with worker processes
gives exactly the serial run's results (same seeds), and Robots and
calibrations travel there and back by pickle."""

import pickle

import pytest

import duckiebot as db
from duckiebot import fleet

distributed = pytest.importorskip("distributed")


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    """A client of a LocalCluster of two single-threaded worker processes."""
    local = tmp_path_factory.mktemp("dask")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None, local_directory=str(local)) as cluster:
        with distributed.Client(cluster) as client:
            yield client


@pytest.fixture(scope="module")
def serial():
    """Four Monte Carlo trials of the nominal robot, run here, from seed 10."""
    return fleet.monte_carlo_calibration(db.Robot(), 4, first_seed=10)


def write_run(run, sim):
    """A simulated run's encoders.csv and truth.csv in the folder run."""
    run.mkdir()
    enc, tr = sim["encoders"], sim["truth"]
    with open(run / "encoders.csv", "w") as f:
        f.write("t,wheel,ticks\n")
        for ns, w, c in zip(enc["t_ns"], enc["wheel"], enc["ticks"]):
            f.write(f"{int(ns) / 1e9!r},{'left' if w == 0 else 'right'},{c}\n")
    with open(run / "truth.csv", "w") as f:
        f.write("t,x,y,theta\n")
        for row in zip(tr["t"], tr["x"], tr["y"], tr["theta"]):
            f.write(",".join(repr(float(v)) for v in row) + "\n")
    return str(run / "encoders.csv"), str(run / "truth.csv")


def test_the_local_cluster_has_two_worker_processes(client):
    assert len(client.scheduler_info()["workers"]) == 2


def test_monte_carlo_on_a_local_cluster_equals_the_serial_run(client, serial):
    on_cluster = fleet.monte_carlo_calibration(db.Robot(), 4, first_seed=10, client=client)
    assert on_cluster == serial


def test_monte_carlo_trials_take_consecutive_seeds_and_different_robots(serial):
    assert [t["seed"] for t in serial] == [10, 11, 12, 13]
    assert len({t["baseline"]["true"] for t in serial}) == 4


def test_each_monte_carlo_trial_finds_its_robot_within_4_sigma(serial):
    for trial in serial:
        for key in ("wheel_radius_left", "wheel_radius_right", "baseline"):
            e = trial[key]
            assert abs(e["value"] - e["true"]) < 4 * e["stderr"] + 2e-6, (trial["seed"], key, e)


def test_logs_on_disk_calibrated_on_a_cluster_equal_those_calibrated_here(client, tmp_path):
    # Sent as paths.
    nominal = db.Robot()
    paths = []
    for k in range(2):
        sim = db.simulate(fleet.imperfect_robot(nominal, k), "square-ccw", seed=k, quadrature=True)
        paths.append(write_run(tmp_path / f"run{k}", sim))
    remote = fleet.calibrate_logs(paths, client=client, time_offset=0.0)
    local = fleet.calibrate_logs(paths, time_offset=0.0)
    assert [c.estimates for c in remote] == [c.estimates for c in local]
    assert [c.robot for c in remote] == [c.robot for c in local]


def test_map_runs_on_a_cluster_hands_every_keyword_to_the_function(client):
    # Keywords that Client.map has too (key=, retries=) reach the function.
    kw = fleet.map_runs(lambda x, key="a", retries=0: (x, key, retries), [1, 2], client=client, key="b", retries=3)
    assert kw == [(1, "b", 3), (2, "b", 3)]


def test_a_monte_carlo_trial_survives_pickling():
    cal = fleet.monte_carlo_calibration(db.Robot(), 1)[0]
    assert pickle.loads(pickle.dumps(cal)) == cal


def test_an_imperfect_robot_differs_from_the_nominal_and_survives_pickling():
    r = fleet.imperfect_robot(db.Robot(), 3)
    assert pickle.loads(pickle.dumps(r)) == r and r != db.Robot()


def test_a_calibration_survives_pickling():
    c = db.calibrate.umbmark(["cw", "ccw"], [0.05, -0.04], [-0.02, 0.03], 4.0)
    assert pickle.loads(pickle.dumps(c)) == c
