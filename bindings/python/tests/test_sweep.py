"""sweep: the rows of `stepwise sweep`, its CSV to the byte, push limits, errors, the GIL."""

import csv
import io
import subprocess

import numpy as np
import pytest

import stepwise

# Two controllers on two leg lengths and a bad value (a setup-error row).
SPEC = """name = "py-small"
controllers = ["footholds-first-lqr", "passive"]
[set]
"walk.steps" = 4
"walk.horizon" = 4
[[cases]]
name = "leg"
[[cases.vary]]
"plant.l" = [0.98, 1.02, -1.0]
"""

# The passive walker's push limit, forward and backward, coarse.
PUSH = """name = "py-push"
controllers = ["passive"]
[set]
"walk.steps" = 8
[push_limit]
max = 4.0
tolerance = 0.5
"""


def typed(cell):
    """A CSV cell as the bindings type it: None, int, float, bool or str."""
    if cell == "":
        return None
    for kind in (int, float):
        try:
            return kind(cell)
        except ValueError:
            pass
    return {"true": True, "false": False}.get(cell, cell)


def cli_rows(cli, spec_path, out):
    subprocess.run([cli, "sweep", str(spec_path), "--out", str(out), "--quiet", "--jobs", "2"],
                   check=True, capture_output=True)
    data = (out / "sweep.csv").read_bytes()
    rows = [{k: typed(v) for k, v in r.items()} for r in csv.DictReader(io.StringIO(data.decode()))]
    return data, rows


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    path = tmp_path_factory.mktemp("sweep") / "small.toml"
    path.write_text(SPEC)
    return path


def test_the_rows_are_the_clis_csv(cli, small, tmp_path):
    data, rows = cli_rows(cli, small, tmp_path / "cli")
    res = stepwise.sweep(small, jobs=1)
    assert res.csv == data
    assert res.rows == rows
    assert len(rows) == 3 * 2
    assert [r["status"] for r in rows].count("setup-error") == 2
    assert rows[0]["plant.l"] == 0.98 and isinstance(rows[0]["steps_walked"], int)
    assert res.summary == (tmp_path / "cli" / "summary.md").read_text()


def test_any_number_of_threads_gives_the_same_rows(small):
    one = stepwise.sweep(stepwise.Sweep.from_toml(small), jobs=1)
    two = stepwise.sweep(stepwise.Sweep.from_toml(small), jobs=2)
    assert one.csv == two.csv


def test_columns_are_numpy_arrays_of_the_rows(small):
    res = stepwise.sweep(small)
    cols = res.columns
    assert cols["episode"].dtype == np.int64 and list(cols["episode"]) == list(range(6))
    assert cols["foothold_cost_sum"].dtype == np.float64
    assert list(cols["controller"]) == [r["controller"] for r in res.rows]


def test_a_spec_from_text_and_its_files(small, tmp_path):
    sw = stepwise.Sweep.from_str(SPEC, name="small.toml")
    assert (sw.name, sw.episodes, sw.keys, sw.push_limit) == ("py-small", 6, ["plant.l"], False)
    assert sw.controllers == ["footholds-first-lqr", "passive"]
    res = stepwise.sweep(sw)
    assert res.csv == stepwise.sweep(small).csv
    res.write(tmp_path / "out")
    for name in ["sweep.csv", "timings.csv", "summary.md", "report.html", "sweep.json"]:
        assert (tmp_path / "out" / name).read_bytes() == res.files[name], name


def test_push_limits_are_the_clis(cli, tmp_path):
    path = tmp_path / "push.toml"
    path.write_text(PUSH)
    data, rows = cli_rows(cli, path, tmp_path / "cli")
    res = stepwise.sweep(path)
    assert res.csv == data and res.rows == rows
    assert stepwise.Sweep.from_toml(path).push_limit
    assert [r["direction"] for r in res.rows] == ["forward", "backward"]
    for r in res.rows:
        assert 0.0 <= r["push_limit_N_s"] <= 4.0
        assert isinstance(r["reached_max"], bool) and r["walks"] >= 1


def test_bad_specs_raise_the_clis_message(tmp_path):
    with pytest.raises(stepwise.StepwiseError, match=r"plant\.leg"):
        stepwise.Sweep.from_str(SPEC.replace('"plant.l"', '"plant.leg"'))
    with pytest.raises(stepwise.StepwiseError, match="jobs = 0"):
        stepwise.sweep(stepwise.Sweep.from_str(SPEC), jobs=0)
    with pytest.raises(stepwise.StepwiseError, match="expected a Sweep"):
        stepwise.sweep(42)
    with pytest.raises(stepwise.StepwiseError, match="missing.toml"):
        stepwise.sweep(tmp_path / "missing.toml")


def test_sweep_releases_the_gil(small):
    """Another thread keeps running while the episodes run."""
    import threading
    import time

    sw = stepwise.Sweep.from_toml(small)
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
    while time.perf_counter() - start < 0.1:
        stepwise.sweep(sw, jobs=1)
    end = time.perf_counter()
    done.set()
    t.join()
    during = [x for x in ticks if start < x < end]
    assert len(during) >= 0.25 * (end - start) / 0.001, (end - start, len(during))
