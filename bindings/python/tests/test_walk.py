"""walk and plan: the summary, the columns, the files, and the CLI's bytes."""

import json
import subprocess

import numpy as np
import pytest

import stepwise

SHORT = "[walk]\nsteps = 4\nhorizon = 4\n"


@pytest.fixture(scope="module")
def short(tmp_path_factory):
    path = tmp_path_factory.mktemp("sc") / "short.toml"
    path.write_text(SHORT)
    return path


def test_walk_exposes_the_summary_and_the_step_columns(short):
    res = stepwise.walk(stepwise.Scenario.from_toml(short))
    assert set(res.summary) == {"scenario", "file", "seed", "steps", "horizon", "runs"}
    run = res.summary["runs"][0]
    assert run["controller"] == "unified"
    steps = res.steps
    n = len(steps["step"])
    assert n == run["steps_walked"] and n > 0
    assert steps["step"].dtype == np.int64 and steps["theta_st_rad"].dtype == np.float64
    assert list(steps["controller"]) == ["unified"] * n
    assert all(v.shape == (n,) for v in steps.values())
    traj = res.trajectory
    assert np.all(np.diff(traj["t_s"]) >= 0) and traj["theta_st_rad"].dtype == np.float64
    assert set(res.files) == {"steps.csv", "trajectory.csv", "plans.csv", "iterations.csv",
                              "timings.csv", "summary.json", "report.html"}


def test_walk_compare_runs_each_controller_in_order(short):
    names = ["unified", "unified-h1", "footholds-first", "footholds-first-lqr", "passive"]
    res = stepwise.walk(stepwise.Scenario.from_toml(short), controller=names)
    assert [r["controller"] for r in res.summary["runs"]] == names


def test_walk_writes_the_same_bytes_as_the_cli(cli, short, tmp_path):
    subprocess.run([cli, "walk", "--compare", "--quiet", "--scenario", str(short), "--out", str(tmp_path / "cli")],
                   check=True, capture_output=True)
    names = ["unified", "unified-h1", "footholds-first", "footholds-first-lqr", "passive"]
    res = stepwise.walk(stepwise.Scenario.from_toml(short), controller=names)
    res.write(tmp_path / "py")
    for name in res.files:
        if name == "timings.csv":  # wall times
            continue
        assert (tmp_path / "py" / name).read_bytes() == (tmp_path / "cli" / name).read_bytes(), name


def test_plan_writes_the_same_bytes_as_the_cli(cli, short, tmp_path):
    subprocess.run([cli, "plan", "--scenario", str(short), "--out", str(tmp_path / "cli")],
                   check=True, capture_output=True)
    p = stepwise.plan(stepwise.Scenario.from_toml(short))
    p.write(tmp_path / "py")
    assert set(p.files) == {"footholds.csv", "iterations.csv", "steps.csv", "plan.json"}
    for name in p.files:
        assert (tmp_path / "py" / name).read_bytes() == (tmp_path / "cli" / name).read_bytes(), name
    assert p.summary["iterations"] == len(p.iterations["iteration"])


def cli_json(cli, *args):
    return json.loads(subprocess.run([cli, *args, "--json"], check=True, capture_output=True, text=True).stdout)


@pytest.mark.parametrize("fast", [False, True])
def test_step_gives_the_cli_numbers_to_the_last_bit(cli, fast):
    x, u = [0.3, 1.4, 1.7], [0.01, 0.2, 1.0, 2.0, 0.1, 0.2]
    flags = ["--slope", "0.06"] + (["--fast"] if fast else [])
    want = cli_json(cli, "step", *flags, "--state", ",".join(map(repr, x)), "--controls", ",".join(map(repr, u)))
    r = stepwise.CompassGait(slope=0.06, fast=fast).step(x, u)
    assert r.x_next.tolist() == want["x_next"]
    assert r.q_minus.tolist() == want["q_minus"]
    assert (r.time, r.step_length, r.outcome) == (want["time"], want["step_length"], want["outcome"])


def test_fixed_point_and_jacobians_give_the_cli_numbers_to_the_last_bit(cli, walker):
    g = walker.passive_gait()
    want = cli_json(cli, "fixed-point")
    assert g.x_minus.tolist() == want["x_minus"] and g.period == want["period"]
    assert [[c.real, c.imag] for c in g.eigenvalues] == want["eigenvalues"]
    u = [0.0, 0.2, 0.0, 0.0, 0.0, 0.0]
    want = cli_json(cli, "linearize", "--method", "central", "--controls", ",".join(map(repr, u)))
    a, b = walker.linearize(g.section, u, method="central")
    assert a.tolist() == want["central"]["A"] and b.tolist() == want["central"]["B"]


def test_walk_releases_the_gil():
    """Another thread keeps running while the default scenario walks."""
    import threading
    import time

    sc = stepwise.Scenario.default()
    ticks = []
    done = threading.Event()

    def count():
        while not done.is_set():
            ticks.append(time.perf_counter())
            time.sleep(0.001)

    t = threading.Thread(target=count)
    t.start()
    time.sleep(0.01)
    start = time.perf_counter()
    while time.perf_counter() - start < 0.1:  # a few walks of ~0.03-0.1 s each
        stepwise.walk(sc)
    end = time.perf_counter()
    done.set()
    t.join()
    during = [x for x in ticks if start < x < end]
    # Held, the GIL would let the thread tick at most once or twice (the
    # interpreter's switch interval is 5 ms); released, about once a ms.
    assert len(during) >= 0.25 * (end - start) / 0.001, (end - start, len(during))
