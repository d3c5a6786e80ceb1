"""Issue 13: a fleet's work on dask.distributed: a LocalCluster with worker
processes gives exactly the serial run's results (same seeds), and Robots
and calibrations travel there and back by pickle."""

import pickle

import pytest

import duckiebot as db
from duckiebot import fleet

distributed = pytest.importorskip("distributed")


def test_issue_13_monte_carlo_on_a_local_cluster_equals_the_serial_run(tmp_path):
    nominal = db.Robot()
    serial = fleet.monte_carlo_calibration(nominal, 4, first_seed=10)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None, local_directory=str(tmp_path)) as cluster:
        with distributed.Client(cluster) as client:
            assert len(client.scheduler_info()["workers"]) == 2
            on_cluster = fleet.monte_carlo_calibration(nominal, 4, first_seed=10, client=client)
            # Calibrations of logs on disk, sent as paths.
            paths = []
            for k in range(2):
                run = tmp_path / f"run{k}"
                sim = db.simulate(fleet.imperfect_robot(nominal, k), "square-ccw", seed=k, quadrature=True)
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
                paths.append((str(run / "encoders.csv"), str(run / "truth.csv")))
            remote = fleet.calibrate_logs(paths, client=client, time_offset=0.0)
            # Keywords that Client.map has too reach the function.
            kw = fleet.map_runs(lambda x, key="a", retries=0: (x, key, retries), [1, 2], client=client, key="b", retries=3)
            assert kw == [(1, "b", 3), (2, "b", 3)]
    assert on_cluster == serial
    assert [t["seed"] for t in serial] == [10, 11, 12, 13]
    # Each true value inside the estimate's 4σ, and the robots differ.
    for trial in serial:
        for key in ("wheel_radius_left", "wheel_radius_right", "baseline"):
            e = trial[key]
            assert abs(e["value"] - e["true"]) < 4 * e["stderr"] + 2e-6, (trial["seed"], key, e)
    assert len({t["baseline"]["true"] for t in serial}) == 4
    local = fleet.calibrate_logs(paths, time_offset=0.0)
    assert [c.estimates for c in remote] == [c.estimates for c in local]
    assert [c.robot for c in remote] == [c.robot for c in local]


def test_issue_13_results_pickle():
    cal = fleet.monte_carlo_calibration(db.Robot(), 1)[0]
    assert pickle.loads(pickle.dumps(cal)) == cal
    r = fleet.imperfect_robot(db.Robot(), 3)
    assert pickle.loads(pickle.dumps(r)) == r and r != db.Robot()
    c = db.calibrate.umbmark(["cw", "ccw"], [0.05, -0.04], [-0.02, 0.03], 4.0)
    assert pickle.loads(pickle.dumps(c)) == c
