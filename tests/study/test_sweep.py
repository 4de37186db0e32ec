"""`rbcflow sweep`: grid expansion, sigma conversion, up-front validation, the run loop (resume,
retry, SIGINT, a child killed with SIGKILL), the Dask path and the table.

Runs are the tiny stretching runs of test_runner.py (R = 5, n = 5, 1 ms + 1 ms at a = 6), a few
seconds each; every sweep here has two or three of them.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import rbcflow
from rbcflow.config import load_config
from rbcflow.errors import ConfigError
from rbcflow.solver.shapes import rbc_mesh
from rbcflow.study.spec import load_sweep, point_name
from rbcflow.study.table import NAMES

PACKAGE_ROOT = Path(rbcflow.__file__).resolve().parents[1]
EXAMPLES = Path(__file__).resolve().parents[2] / "examples"

TINY = {
    "setup": "stretch",
    "cell": {"mu_m": 0},
    "load": {"strength": "30 pN"},
    "numerics": {"radius_lattice": 5, "mesh_frequency": 5, "time_acceleration": 6},
    "protocol": {
        "max_load_time": "1 ms",
        "max_relax_time": "1 ms",
        "sample_interval": "6 us",
    },
    "output": {"snapshot_interval": "0.3 ms", "checkpoint_interval": 0},
}


def _toml(d: dict, extra: str = "") -> str:
    lines = [f'setup = "{d["setup"]}"']
    for sec, sub in d.items():
        if isinstance(sub, dict):
            lines.append(f"[{sec}]")
            lines += [f"{k} = {json.dumps(v)}" for k, v in sub.items()]
    return "\n".join(lines) + "\n" + extra


def _sweep_file(tmp: Path, extra: str) -> Path:
    f = tmp / "sweep.toml"
    f.write_text(_toml(TINY, extra))
    return f


def _cli(*args: str, timeout: float = 240) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=os.fspath(PACKAGE_ROOT))
    return subprocess.run(
        [sys.executable, "-m", "rbcflow", *args],
        capture_output=True,
        text=True,
        env=env,
        timeout=timeout,
    )


# ---- resolution, no runs ---------------------------------------------------------------------


def test_grid_expansion_names_and_points():
    spec = {
        **TINY,
        "grid": {"cell.mu_m": [0, "1.59e-7 N s/m"], "load": {"strength": ["20 pN", "35 pN"]}},
        "points": [{"load.strength": "10 pN", "name": "ten"}, {"sigma": "2 Pa"}],
    }
    sw = load_sweep(spec)
    names = [p.name for p in sw.points]
    assert len(names) == 6 and len(set(names)) == 6
    assert names[:4] == [
        "stretch__mu_m=0__strength=20pN",
        "stretch__mu_m=0__strength=35pN",
        "stretch__mu_m=1.59e-7Nsperm__strength=20pN",
        "stretch__mu_m=1.59e-7Nsperm__strength=35pN",
    ]
    assert names[4:] == ["ten", "stretch__sigma=2Pa"]
    strengths = [p.config["load"]["strength"] for p in sw.points[:4]]
    assert strengths == pytest.approx([20e-12, 35e-12, 20e-12, 35e-12])
    assert [p.config["cell"]["mu_m"] for p in sw.points[:4]] == [0, 0, 1.59e-7, 1.59e-7]
    # a name depends on the point's own values only, not on its place in the sweep
    assert point_name("shear", {"load.strength": "123 1/s"}) == "shear__strength=123_1pers"
    again = load_sweep({**spec, "points": spec["points"][::-1]})
    assert {p.name for p in again.points} == set(names)


def test_equal_configurations_run_once_under_the_first_name():
    # the default strength written out again, and the same point listed twice under two figures
    spec = {
        **TINY,
        "grid": {"load.strength": ["30 pN", "35 pN"]},
        "points": [{"load.strength": "30e-12 N", "name": "again"}, {"cell.mu_m": "0 N s/m"}],
    }
    sw = load_sweep(spec)
    names = [p.name for p in sw.points]
    print(names, [p.aliases for p in sw.points])
    assert names == ["stretch__strength=30pN", "stretch__strength=35pN"]
    assert sw.points[0].aliases == ("again", "stretch__mu_m=0Nsperm")
    assert sw.points[1].aliases == ()
    # the state file's round trip keeps them, and an older state without the field still reads
    d = sw.to_dict()
    assert type(sw).from_dict(d).points[0].aliases == sw.points[0].aliases
    del d["points"][0]["aliases"]
    assert type(sw).from_dict(d).points[0].aliases == ()


def test_dry_run_names_the_repeated_points(tmp_path):
    f = _sweep_file(tmp_path, '[grid]\n"load.strength" = ["30 pN", "30e-12 N"]\n')
    res = _cli("sweep", os.fspath(f), "--dry-run")
    assert res.returncode == 0, res.stderr
    assert "also listed as stretch__strength=30e-12N: runs once" in res.stdout
    assert "1 runs (listed 2 times: 1 repeats a point)" in res.stdout


def _forced_end_area(n: int) -> float:
    # by hand: a third of each triangle's area to each of its vertices, over the 5 % of the
    # vertices with the largest x
    m = rbc_mesh(n, 3.91e-6, (0.81e-6, 7.83e-6, -4.39e-6))
    x, t = np.asarray(m.points), np.asarray(m.triangles)
    area = 0.5 * np.linalg.norm(np.cross(x[t[:, 1]] - x[t[:, 0]], x[t[:, 2]] - x[t[:, 0]]), axis=1)
    per_vertex = np.zeros(len(x))
    for k in range(3):
        np.add.at(per_vertex, t[:, k], area / 3)
    top = np.argsort(x[:, 0])[-round(0.05 * len(x)) :]
    return float(per_vertex[top].sum())


def test_sigma_conversion_matches_the_definitions():
    mu_out = 1.2e-3
    spec = {
        "grid": {"sigma": [0.01, "0.1 Pa"]},
        # the sweep's inline tables apply on top of every base: these points name their setup
        "points": [
            {
                "base": os.fspath(EXAMPLES / f"{s}.toml"),
                "setup": s,
                "sigma": "0.05 Pa",
                "numerics.time_acceleration": 5,
            }
            for s in ("shear", "fourroll")
        ],
        **{k: v for k, v in TINY.items()},
    }
    sw = load_sweep(spec)
    stretch = [p for p in sw.points if p.setup == "stretch"]
    area = _forced_end_area(5)
    for p, sigma in zip(stretch, (0.01, 0.1), strict=True):
        assert p.load_given == "sigma" and p.sigma_given_Pa == pytest.approx(sigma)
        assert p.config["load"]["strength"] == pytest.approx(sigma * area, rel=1e-12)
        assert p.sigma_Pa == pytest.approx(sigma, rel=1e-12)  # what the solver will report
        assert "F = sigma * A" in p.conversion
    shear = sw.point("shear__setup=shear__time_acceleration=5__sigma=0.05Pa")
    assert shear.config["load"]["strength"] == pytest.approx(0.05 / (2 * mu_out), rel=1e-12)
    assert "2 mu_out" in shear.conversion
    four = sw.point("fourroll__setup=fourroll__time_acceleration=5__sigma=0.05Pa")
    assert four.config["load"]["strength"] == pytest.approx(0.05 / mu_out, rel=1e-12)
    assert four.sigma_Pa == pytest.approx(0.05)


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        # a bad value: the schema's range
        ('[[points]]\n"cell.mu_m" = "1 N s/m"\n', "cell.mu_m"),
        # fine for the schema, refused by the solver's derived checks (inertia guard)
        ('[[points]]\n"numerics.time_acceleration" = 1000\n', "time_acceleration"),
        # a sigma whose force is beyond the allowed range
        ("[[points]]\nsigma = 1e6\n", "gives load.strength"),
        ('[[points]]\n"cell.mu_mm" = 0\n', "unknown configuration key"),
        ('[grid]\n"load.strength" = "20 pN"\n', "non-empty list"),
    ],
)
def test_one_bad_point_refuses_the_whole_sweep(tmp_path, extra, needle):
    good = '[[points]]\n"load.strength" = "20 pN"\n'
    f = _sweep_file(tmp_path, good + extra)
    out = tmp_path / "out"
    r = _cli("sweep", os.fspath(f), "--out", os.fspath(out))
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr
    assert needle in r.stderr
    assert "point" in r.stderr or "grid" in r.stderr  # names the point
    assert not out.exists()  # nothing was made, nothing ran


def test_dry_run_lists_points_and_cost(tmp_path):
    f = _sweep_file(tmp_path, '[grid]\n"load.strength" = ["20 pN", "35 pN"]\n')
    r = _cli("sweep", os.fspath(f), "--dry-run")
    assert r.returncode == 0, r.stderr
    assert "stretch__strength=20pN: load 20 pN" in r.stdout
    assert "2 runs, estimated" in r.stdout and "core-hours" in r.stdout


@pytest.mark.parametrize("name", ["paper.toml", "paper-quick.toml"])
def test_paper_sweep_files_parse_and_validate(name):
    # every point gets the schema and the solver's derived checks (no lattice is allocated)
    sw = load_sweep(EXAMPLES / name)
    setups = {p.setup for p in sw.points}
    assert setups == {"stretch", "shear", "fourroll"}
    mus = {p.config["cell"]["mu_m"] for p in sw.points}
    assert {0.0, 0.64e-7, 1.59e-7, 3.18e-7} <= mus
    for s in setups:  # Fig. 5 stresses for every load
        got = {round(p.sigma_Pa, 6) for p in sw.points if p.setup == s and p.load_given == "sigma"}
        assert got == {0.001, 0.01, 0.1}
    assert len({p.config["cell"]["kS"] for p in sw.points}) == 3
    # each of the paper's values once: no two strengths of one setup within 1 % of each other
    for s in setups:
        values = sorted({p.config["load"]["strength"] for p in sw.points if p.setup == s})
        close = [(a, b) for a, b in zip(values[:-1], values[1:], strict=True) if b - a < 0.01 * b]
        assert not close, f"{s}: {close}"
    if name == "paper-quick.toml":
        assert sw.est_core_hours < 4.2  # ~2 h on 2 cores
        assert {p.config["numerics"]["radius_lattice"] for p in sw.points} == {5.0, 8.0}


# ---- running ---------------------------------------------------------------------------------


def _table(out: Path) -> pd.DataFrame:
    csv = pd.read_csv(out / "results.csv")
    pq = pd.read_parquet(out / "results.parquet")
    assert list(csv.columns) == list(NAMES) == list(pq.columns)
    return pq.set_index("point")


def test_sweep_runs_retries_a_failing_point_and_resumes_without_rewriting(tmp_path):
    f = _sweep_file(
        tmp_path,
        '[grid]\n"load.strength" = ["20 pN", "35 pN"]\n[[points]]\nname = "broken"\n'
        '"load.strength" = "10 pN"\n',
    )
    out = tmp_path / "out"
    out.mkdir()
    (out / "stray").write_text("x")
    r0 = _cli("sweep", os.fspath(f), "--out", os.fspath(out))
    assert r0.returncode == 2 and "holds no rbcflow sweep" in r0.stderr
    (out / "stray").unlink()
    from rbcflow.study.layout import prepare_sweep_dir

    prepare_sweep_dir(out, load_sweep(f))
    # made to fail on purpose: a file where the point's run directory must go
    (out / "points" / "broken").write_text("not a run directory")

    r = _cli("sweep", os.fspath(f), "--out", os.fspath(out), "--workers", "2", "--max-retries", "1")
    assert r.returncode == 1, r.stdout + r.stderr
    t = _table(out)
    ok = ["stretch__strength=20pN", "stretch__strength=35pN"]
    assert t.loc[ok, "status"].tolist() == ["done", "done"]
    assert t.loc["broken", "status"] == "failed"
    assert "exists and is not a directory" in t.loc["broken", "error"]
    assert t.loc["broken", "failures"] == 2 and t.loc["broken", "attempts"] == 2
    assert (t.loc[ok, "D_av"] > 0).all() and np.isfinite(t.loc[ok, "t_R"]).all()
    assert t.loc["stretch__strength=35pN", "D_av"] > t.loc["stretch__strength=20pN", "D_av"]
    assert t.loc[ok, "threads"].tolist() == [1, 1]
    summaries = {n: out / "points" / n / "summary.json" for n in ok}
    before = {n: (p.stat().st_mtime_ns, p.read_bytes()) for n, p in summaries.items()}

    # rerun: finished points untouched, the failed one out of retries (not run again)
    r2 = _cli("sweep", os.fspath(f), "--out", os.fspath(out), "--max-retries", "1")
    assert r2.returncode == 1
    assert "0 to run" in r2.stdout
    assert {n: (p.stat().st_mtime_ns, p.read_bytes()) for n, p in summaries.items()} == before
    # a larger retry budget tries the failed point again (and only it)
    (out / "points" / "broken").unlink()
    r3 = _cli("sweep", os.fspath(f), "--out", os.fspath(out), "--max-retries", "3")
    assert r3.returncode == 0, r3.stdout + r3.stderr
    t3 = _table(out)
    assert (t3["status"] == "done").all()
    assert {n: (p.stat().st_mtime_ns, p.read_bytes()) for n, p in summaries.items()} == before

    # a different sweep in the same DIR is refused
    g = _sweep_file(tmp_path, '[grid]\n"load.strength" = ["21 pN"]\n')
    r4 = _cli("sweep", os.fspath(g), "--out", os.fspath(out))
    assert r4.returncode == 2 and "holds a different sweep" in r4.stderr
    # a sweep that keeps every point of DIR's and adds one grows it: only the new point runs
    grown = _sweep_file(
        tmp_path,
        '[grid]\n"load.strength" = ["20 pN", "35 pN"]\n[[points]]\nname = "broken"\n'
        '"load.strength" = "10 pN"\n[[points]]\nname = "more"\n"load.strength" = "25 pN"\n',
    )
    r5 = _cli("sweep", os.fspath(grown), "--out", os.fspath(out))
    assert r5.returncode == 0, r5.stdout + r5.stderr
    assert "adds 1 point(s)" in r5.stdout and "1 to run" in r5.stdout
    t5 = _table(out)
    assert (t5["status"] == "done").all() and "more" in t5.index
    assert {n: (p.stat().st_mtime_ns, p.read_bytes()) for n, p in summaries.items()} == before


def test_an_adaptive_point_shows_the_acceleration_it_ran_at(tmp_path):
    """A point at numerics.time_acceleration = "auto" has no fixed a: the table leaves the
    setting empty and shows the smallest and largest a the run stepped at, and how often a
    changed; a fixed point shows its a three times and no change."""
    f = _sweep_file(tmp_path, '[[points]]\nname = "fixed"\n[[points]]\nname = "adaptive"\n'
                    '"numerics.time_acceleration" = "auto"\n')  # fmt: skip
    out = tmp_path / "out"
    dry = _cli("sweep", os.fspath(f), "--dry-run")
    assert dry.returncode == 0, dry.stderr
    r = _cli("sweep", os.fspath(f), "--out", os.fspath(out), "--workers", "1")
    assert r.returncode == 0, r.stdout + r.stderr
    t = _table(out)
    assert (t["status"] == "done").all()
    fixed, auto = t.loc["fixed"], t.loc["adaptive"]
    assert fixed["time_acceleration"] == fixed["acceleration_min"] == fixed["acceleration_max"] == 6
    assert fixed["acceleration_changes"] == 0
    assert pd.isna(auto["time_acceleration"])
    assert 1 <= auto["acceleration_min"] <= auto["acceleration_max"]
    assert auto["acceleration_changes"] >= (auto["acceleration_max"] > auto["acceleration_min"])
    s = json.loads((out / "points" / "adaptive" / "summary.json").read_text())
    assert s["config"]["numerics"]["time_acceleration"] == "auto"
    assert s["estimate"]["time_acceleration"].startswith("auto in [")


def _wait(cond, timeout: float = 300.0) -> None:
    """Wait until ``cond()``; the timeout only guards against a hang."""
    t0 = time.monotonic()
    while not cond():
        if time.monotonic() - t0 > timeout:
            raise AssertionError("timed out")
        time.sleep(0.02)


def _state(out: Path) -> dict:
    try:
        return json.loads((out / "sweep-state.json").read_text())
    except (OSError, ValueError):
        return {}


def _held(out: Path, name: str) -> bool:
    # the child is in its time loop, held by its test hook, and the sweep has recorded its pid
    pid = _state(out).get("points", {}).get(name, {}).get("pid")
    return bool(pid) and (out / "points" / name / ".test-held").is_file()


def test_sigint_stops_cleanly_and_a_killed_child_is_resumed(tmp_path):
    """Each child is held in its time loop by a test hook (rbcflow.driver.testhooks) until the test
    has signalled or killed it, so that no step of the test depends on how fast the runs are."""
    extra = '[grid]\n"load.strength" = ["20 pN", "35 pN"]\n'
    f = tmp_path / "sweep.toml"
    f.write_text(_toml(TINY, extra))
    out = tmp_path / "out"
    first, second = "stretch__strength=20pN", "stretch__strength=35pN"
    env = dict(os.environ, PYTHONPATH=os.fspath(PACKAGE_ROOT))
    cmd = [sys.executable, "-m", "rbcflow", "sweep", os.fspath(f), "--out", os.fspath(out)]

    # the first point's child is held at its first call boundary; SIGINT to the sweep is
    # forwarded to it, which ends the hold: it checkpoints and stops, the second never starts
    hook = {"RBCFLOW_TEST_HOOK": f"{first}|step>=1:hold"}
    proc = subprocess.Popen(
        [*cmd, "--workers", "1"], env={**env, **hook}, stdout=subprocess.PIPE, text=True
    )
    _wait(lambda: _held(out, first))
    proc.send_signal(signal.SIGINT)
    stdout, _ = proc.communicate(timeout=300)
    assert proc.returncode == 130, stdout
    t = _table(out)
    assert t.loc[first, "status"] == "interrupted"
    assert t.loc[second, "status"] == "pending"
    marker = json.loads((out / "points" / first / "rbcflow-run.json").read_text())
    assert marker["status"] == "interrupted"

    # rerun: the interrupted point resumes from its checkpoint; the other's child, held, is
    # killed with SIGKILL and released: the sweep retries it (its marker says "running"), and the
    # retry passes the hold
    hook = {"RBCFLOW_TEST_HOOK": f"{second}|step>=1:hold"}
    proc = subprocess.Popen(
        [*cmd, "--workers", "2"], env={**env, **hook}, stdout=subprocess.PIPE, text=True
    )
    _wait(lambda: _held(out, second))
    os.kill(_state(out)["points"][second]["pid"], signal.SIGKILL)
    (out / "points" / second / ".test-release").touch()
    stdout, _ = proc.communicate(timeout=300)
    assert proc.returncode == 0, stdout
    t = _table(out)
    assert (t["status"] == "done").all()
    st = _state(out)["points"]
    assert st[first]["last_action"] == "resume" and st[first]["failures"] == 0
    assert st[second]["failures"] == 1 and st[second]["attempts"] == 2
    assert st[second]["last_action"] == "resume"  # its marker said "running": killed
    log = (out / "logs" / f"{first}.log").read_text()
    assert "attempt 2 (resume)" in log and "SIGINT received" in log


def test_dask_local_cluster(tmp_path):
    distributed = pytest.importorskip("distributed")
    f = _sweep_file(tmp_path, '[grid]\n"load.strength" = ["20 pN", "35 pN"]\n')
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None
    ) as cluster:
        df = rbcflow.sweep(f, tmp_path / "out", scheduler=cluster.scheduler_address)
    assert df["status"].tolist() == ["done", "done"]
    assert df["D_av"].iloc[1] > df["D_av"].iloc[0] > 0
    state = _state(tmp_path / "out")
    assert state["sessions"][-1]["executor"] == "dask"
    assert df["host"].notna().all()


def test_bad_options(tmp_path):
    f = _sweep_file(tmp_path, '[grid]\n"load.strength" = ["20 pN"]\n')
    for args, needle in (
        (["--workers", "0"], "--workers"),
        (["--max-retries", "-1"], "--max-retries"),
        (["--threads-per-run", "0"], "--threads-per-run"),
    ):
        r = _cli("sweep", os.fspath(f), "--out", os.fspath(tmp_path / "o"), *args)
        assert r.returncode == 2 and needle in r.stderr and "Traceback" not in r.stderr
    r = _cli("sweep", os.fspath(f))
    assert r.returncode == 2 and "--out" in r.stderr
    with pytest.raises(ConfigError, match="cluster.kind"):
        load_sweep({**TINY, "grid": {"load.strength": ["20 pN"]}, "cluster": {"kind": "lsf"}})


def test_config_toml_round_trip():
    from rbcflow.config import parse_config, tomllib
    from rbcflow.study.layout import config_toml

    cfg = load_config(EXAMPLES / "shear.toml")
    again = parse_config(tomllib.loads(config_toml(cfg.to_dict())))
    assert again.to_dict() == cfg.to_dict()
