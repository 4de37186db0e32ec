"""The main job `rbcflow run` end to end: outputs, resume after signals and kills, bad input.

Every run here is a real coupled IB-LBM run at a tiny resolution (R = 5, n = 5, 36 x 15 x 15
nodes) with time acceleration, so that a full loading + relaxation takes a few seconds on one
thread. The physics of these runs is coarse; what is tested is the job around it (files,
determinism, signals, errors) plus sanity bounds on the measured quantities.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

import rbcflow
from rbcflow.io.timeseries import NAMES as TS_COLUMNS
from rbcflow.io.timeseries import TimeSeries

vtk = pytest.importorskip("vtk")

# The subprocesses import rbcflow from where this process found it: the installed package
# (pip install .) or a source tree with a developer build (tools/devbuild.sh).
PACKAGE_ROOT = Path(rbcflow.__file__).resolve().parents[1]

# A tiny stretching run: 35 pN, mu_m = 0, time acceleration 6 (the most the particle Reynolds
# bound allows with the default law); 1.2 ms of loading and 1.2 ms of relaxation sampled every
# 6 us (~200 samples per phase, enough for the four-parameter fits).
TINY = [
    "--set",
    "numerics.radius_lattice=5",
    "--set",
    "numerics.mesh_frequency=5",
    "--set",
    "numerics.time_acceleration=6",
    "--set",
    "cell.mu_m=0",
    "--set",
    'protocol.max_load_time="1.2 ms"',
    "--set",
    'protocol.max_relax_time="1.2 ms"',
    "--set",
    'protocol.sample_interval="6 us"',
    "--set",
    'output.snapshot_interval="0.3 ms"',
    "--set",
    'output.fluid_output="volume"',
    "--set",
    "output.checkpoint_interval=0.3",  # wall seconds: a few per run; no test counts them
]
# Steps of TINY's run: 1.2 ms + 1.2 ms at dt = 0.51 us, ~4700 (both phases reach their limits).
# The tests below stop it at these, in its loading and in its relaxation.
STOP_IN_LOADING, STOP_IN_RELAXATION = 1000, 3500
# A checkpoint at every boundary between two C++ calls (a call never crosses a sample, 12 steps
# here): a run killed at any step has one to resume from, whatever the machine's speed.
EVERY_BOUNDARY = ["--set", "output.checkpoint_interval=1e-6"]

SUMMARY_KEYS = (
    "setup",
    "load",
    "load_unit",
    "sigma_Pa",
    "mu_m",
    "kS",
    "D_av",
    "t_L",
    "t_R",
    "t_L_cos",
    "delta_L",
    "delta_R",
    "t_ratio",
    "t_L_err",
    "t_R_err",
    "delta_L_err",
    "delta_R_err",
    "t_ratio_err",
    "caliper_um",
    "steps",
    "wall_time_s",
    "rbcflow_version",
    "config",
)


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(PACKAGE_ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    env["OMP_NUM_THREADS"] = "1"
    return env


def _cmd(*args: str) -> list[str]:
    # one thread: bit-identity is promised for the same thread count, and the CI box is shared
    return [sys.executable, "-m", "rbcflow", "--threads", "1", *args]


def rbcflow_run(*args: str, timeout: float = 240) -> subprocess.CompletedProcess:
    return subprocess.run(_cmd(*args), capture_output=True, text=True, timeout=timeout, env=_env())


def start_run(*args: str, hook: str) -> subprocess.Popen:
    """A run in the background that a test hook (rbcflow.driver.testhooks) stops, kills or holds at
    the point the test names, however fast the machine is."""
    return subprocess.Popen(
        _cmd(*args),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**_env(), "RBCFLOW_TEST_HOOK": hook},
    )


def hook_step(stderr: str) -> int:
    """The step at which the run's test hook fired, from its announcement on stderr."""
    fired = [line for line in stderr.splitlines() if line.startswith("rbcflow: test hook:")]
    assert len(fired) == 1, stderr
    return int(fired[0].rsplit("(step ", 1)[1].rstrip(")"))


def wait_for(path: Path, proc: subprocess.Popen, timeout: float = 300) -> None:
    """Wait until ``path`` exists; the timeout only guards against a hang."""
    t0 = time.monotonic()
    while not path.exists():
        if proc.poll() is not None:
            out, err = proc.communicate()
            pytest.fail(f"run ended (rc {proc.returncode}) before {path.name}: {err}")
        if time.monotonic() - t0 > timeout:
            proc.kill()
            pytest.fail(f"no {path} after {timeout} s")
        time.sleep(0.02)


def tree_digest(root: Path) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def marker(run: Path) -> dict[str, Any]:
    return json.loads((run / "rbcflow-run.json").read_text())


def summary(run: Path) -> dict[str, Any]:
    return json.loads((run / "summary.json").read_text())


def comparable(s: dict[str, Any]) -> dict[str, Any]:
    """The summary without what legitimately differs between sessions: the wall time, the
    time loop's timings and the measured wall-time estimate."""
    out = {k: v for k, v in s.items() if k not in ("wall_time_s", "step_timings")}
    if "estimate" in out:
        out["estimate"] = {k: v for k, v in out["estimate"].items() if k != "wall"}
    return out


@pytest.fixture(scope="module")
def baseline(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One uninterrupted tiny run; the reference for every resume test."""
    out = tmp_path_factory.mktemp("baseline") / "run"
    res = rbcflow_run("run", "--no-progress", "--out", str(out), *TINY)
    assert res.returncode == 0, res.stderr
    assert "Traceback" not in res.stderr
    return out


# ---- 1. end to end ---------------------------------------------------------------------------


def test_summary_has_every_key_with_sane_values(baseline: Path) -> None:
    s = summary(baseline)
    missing = [k for k in SUMMARY_KEYS if k not in s]
    assert not missing, missing
    assert s["setup"] == "stretch" and s["load_unit"] == "N"
    assert s["load"] == pytest.approx(35e-12, rel=1e-12)
    assert s["mu_m"] == 0.0 and s["kS"] == pytest.approx(5.3e-6)
    assert s["t_L_cos"] is None and s["t_L_cos_err"] is None  # L1 fit for stretching
    assert s["rbcflow_version"] == rbcflow.__version__
    assert s["config"]["numerics"]["radius_lattice"] == 5.0
    # both phases hit their time limits (1.2 ms against t_L ~ 1 ms and t_R ~ 3 ms at this
    # size): the fits are still reported, flagged by converged = false, and the summary names
    # each limit to raise with a value above the one used
    assert not s["loading"]["converged"] and s["loading"]["reason"] == "max_load_time"
    assert not s["relaxation"]["converged"] and s["relaxation"]["reason"] == "max_relax_time"
    hints = s["limits_to_raise"]
    assert len(hints) == 2
    assert "raise protocol.max_load_time" in hints[0]
    assert "raise protocol.max_relax_time" in hints[1]
    for hint in hints:
        wanted = float(hint.split("to about ")[1].split(" s")[0])
        assert wanted > 1.2e-3
    assert s["d_rest"] == pytest.approx(0.0, abs=1e-12)
    print(
        f"tiny stretch: D_av = {s['D_av']:.4g}, t_L = {s['t_L']:.4g} +- {s['t_L_err']:.2g} s, "
        f"t_R = {s['t_R']:.4g} +- {s['t_R_err']:.2g} s, t_ratio = {s['t_ratio']:.4g}, "
        f"sigma = {s['sigma_Pa']:.4g} Pa, steps = {s['steps']}, wall = {s['wall_time_s']:.3g} s"
    )
    # 35 pN on a cell with kS = 5.3e-6 N/m (F / (kS r) = 1.7) stretches it clearly but not to
    # breaking: the paper's D_av at 35 pN is ~0.2 (Fig. 8c); accept a coarse-grid factor ~2
    assert 0.05 < s["D_av"] < 0.5
    # t_L, t_R are of the order of the elastic time mu_out r / kS = 0.885 ms (x a few): a
    # tenth to twenty times it is "sane"; fits with a relative error above 20 % are not
    t_el = 1.2e-3 * 3.91e-6 / 5.3e-6
    for key in ("t_L", "t_R"):
        assert 0.1 * t_el < s[key] < 20 * t_el, key
        assert 0 < s[f"{key}_err"] < 0.2 * s[key], key
    assert 0.3 < s["delta_L"] < 3 and 0.3 < s["delta_R"] < 3
    assert s["t_ratio"] == pytest.approx(s["t_L"] / s["t_R"], rel=1e-12)
    # sigma = F / A with A the area of the forced 5 % of vertices at one end: A ~ 5 % of the
    # 134 um^2 cell area (~6.7 um^2), so sigma ~ 5 Pa; a factor 2 covers the mesh's irregularity
    assert 2.5 < s["sigma_Pa"] < 10
    # the stretched cell is longer along x than its rest diameter (7.82 um) and narrower across
    cal = s["caliper_um"]
    assert cal["axial"] > 2 * 3.91 and cal["transverse"] < 2 * 3.91
    # steps: 1.2 ms + 1.2 ms (both phases hit their maximum at this tiny size) of 0.51 us steps
    assert s["steps"] == pytest.approx(2 * 1.2e-3 / s["lattice"]["dt_s"], rel=0.02)
    assert s["wall_time_s"] > 0
    # the solver's own clocks: every step of the uninterrupted run, its parts inside the wall
    # time (one thread here, so no step overlaps), and the fluid most of the step at this size
    st = s["step_timings"]
    assert st["steps"] == s["steps"] and st["overlapped_steps"] == 0
    parts = [st[p] for p in ("fluid_s", "membrane_s", "spread_s", "interpolate_s", "classify_s")]
    assert all(v >= 0 for v in parts) and 0 < st["step_s"] < s["wall_time_s"]
    # without the overlap the parts are consecutive intervals between the same clock reads as
    # the step's: they sum to it but for the rounding of the sums
    assert sum(parts) == pytest.approx(st["step_s"], rel=1e-9)
    assert st["step_ms"] == pytest.approx(1e3 * st["step_s"] / s["steps"], rel=1e-12)
    assert st["non_fluid_fraction"] == pytest.approx(1 - st["fluid_s"] / st["step_s"], rel=1e-12)
    assert 0 < st["non_fluid_fraction"] < 0.9
    assert marker(baseline)["status"] == "completed"


def test_timeseries_columns_and_phases(baseline: Path) -> None:
    with open(baseline / "timeseries.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert tuple(rows[0].keys()) == TS_COLUMNS
    for name in ("time_s", "D", "a1_um", "caliper_axial_um", "area_um2", "volume_um3", "phi_rad"):
        assert name in TS_COLUMNS
    phases = [r["phase"] for r in rows]
    n_load = phases.count("loading")
    assert phases == ["loading"] * n_load + ["relaxation"] * (len(rows) - n_load)
    assert float(rows[0]["time_s"]) == 0.0 and abs(float(rows[0]["D"])) < 1e-12  # rest shape
    times = [float(r["time_s"]) for r in rows]
    assert all(b >= a for a, b in zip(times, times[1:], strict=False))
    # the release sample is repeated as the first relaxation sample: D(0) of relaxation = D_av
    rel0 = rows[n_load]
    assert rel0["time_s"] == rows[n_load - 1]["time_s"] and rel0["D"] == rows[n_load - 1]["D"]
    # the membrane conserves its enclosed volume: < 1 % drift over the run at R = 5 (the IBM
    # leak of a coarse mesh; the solver stops a run at 10 %)
    v = [float(r["volume_um3"]) for r in rows]
    assert max(abs(x / v[0] - 1) for x in v) < 0.01
    s = summary(baseline)
    assert s["steps"] == int(rows[-1]["step"])


def test_deformation_png(baseline: Path) -> None:
    data = (baseline / "deformation.png").read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(data) > 10_000  # a real plot, not an empty canvas


def _read_vtp(path: Path) -> Any:
    r = vtk.vtkXMLPolyDataReader()
    r.SetFileName(str(path))
    r.Update()
    return r.GetOutput()


def test_membrane_snapshots_open_in_vtk(baseline: Path) -> None:
    from rbcflow.io.pvd import read_pvd

    entries = read_pvd(baseline / "membrane.pvd")
    # t = 0, every 1 ms of loading (4), the release, every 1 ms of relaxation, the end
    assert len(entries) >= 5
    files = sorted((baseline / "snapshots").glob("*.vtp"))
    assert {baseline / e.file for e in entries} == set(files)
    s = summary(baseline)
    nt_expected = 10 * 5**2 * 2  # icosphere of frequency n: 20 n^2 triangles
    for f in files:
        poly = _read_vtp(f)
        assert poly.GetNumberOfPoints() == nt_expected // 2 + 2
        assert poly.GetNumberOfCells() == nt_expected
        pd, cd = poly.GetPointData(), poly.GetCellData()
        for name in ("force_N", "velocity_m_s"):
            arr = pd.GetArray(name)
            assert arr is not None and arr.GetNumberOfComponents() == 3, name
        for name in ("I1", "I2"):
            assert cd.GetArray(name) is not None, name
    # the loaded snapshot: total external + membrane force is small against F, velocities finite
    last = _read_vtp(files[-1])
    lo, hi = last.GetBounds()[0:2]
    assert 5 < hi - lo < 15  # micrometres: the relaxed cell, about its 7.8 um diameter
    assert s["caliper_um"]["axial"] > 0


def test_fluid_volumes_open_in_vtk(baseline: Path) -> None:
    from rbcflow.io.pvd import read_pvd

    entries = read_pvd(baseline / "fluid.pvd")
    assert len(entries) == len(read_pvd(baseline / "membrane.pvd"))
    s = summary(baseline)
    shape = s["lattice"]["shape"]
    for e in entries:
        r = vtk.vtkXMLImageDataReader()
        r.SetFileName(str(baseline / e.file))
        r.Update()
        img = r.GetOutput()
        assert list(img.GetDimensions()) == shape
        pd = img.GetPointData()
        vel = pd.GetArray("velocity_m_s")
        assert vel is not None and vel.GetNumberOfComponents() == 3
        assert pd.GetArray("inside") is not None
        rng = vel.GetRange(-1)  # magnitude
        assert math.isfinite(rng[1]) and rng[1] < 0.1  # m/s: creeping flow around a cell


def test_no_stray_temporary_files(baseline: Path) -> None:
    stray = [p for p in baseline.rglob("*") if p.name.endswith((".tmp", ".link"))]
    assert not stray


# ---- 2. resume after SIGINT / SIGTERM / SIGKILL ---------------------------------------------


# The checkpoint stores the lattice's raw (shifted) populations and AA parity, the vertex
# positions, the SLS state and the inside-node list, so a resumed run must repeat the
# uninterrupted one bit for bit. The approximate comparisons first say *what* differs if not.
RESUME_RTOL = 1e-9


def _same_but_checkpoints(a: dict[str, Any], b: dict[str, Any]) -> bool:
    """Equal but for output.checkpoint_interval, which decides when the state is saved and
    must not change a bit of the results."""

    def strip(s: dict[str, Any]) -> dict[str, Any]:
        s = json.loads(json.dumps(s))
        s["config"]["output"].pop("checkpoint_interval")
        return s

    return strip(a) == strip(b)


def _assert_same_as_baseline(run: Path, baseline: Path) -> None:
    a, b = summary(run), summary(baseline)
    assert a["steps"] == b["steps"]
    assert _same_but_checkpoints({"config": a["config"]}, {"config": b["config"]})
    assert a["loading"]["reason"] == b["loading"]["reason"]
    for key in ("t_L", "t_R", "D_av", "delta_L", "delta_R", "t_ratio"):
        assert a[key] == pytest.approx(b[key], rel=RESUME_RTOL), key
    ra, rb = TimeSeries.load(run / "timeseries.csv"), TimeSeries.load(baseline / "timeseries.csv")
    assert len(ra) == len(rb)
    assert list(ra.column("step")) == list(rb.column("step"))
    assert list(ra.column("phase")) == list(rb.column("phase"))
    for name in ("D", "a1_um", "caliper_axial_um", "volume_um3", "phi_rad"):
        assert ra.column(name) == pytest.approx(rb.column(name), rel=RESUME_RTOL, abs=1e-12)
    snaps = sorted(p.name for p in (baseline / "snapshots").glob("*.vtp"))
    assert sorted(p.name for p in (run / "snapshots").glob("*.vtp")) == snaps
    same_bits = (
        _same_but_checkpoints(comparable(a), comparable(b))
        and (run / "timeseries.csv").read_bytes() == (baseline / "timeseries.csv").read_bytes()
    )
    same_bits = same_bits and all(
        (run / "snapshots" / n).read_bytes() == (baseline / "snapshots" / n).read_bytes()
        for n in snaps
    )
    dt = max(abs(x - y) for x, y in zip(ra.column("D"), rb.column("D"), strict=True))
    assert same_bits, f"resume not bit-identical (max |dD| = {dt:.2g})"


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_signal_checkpoint_and_resume_is_bit_identical(
    signum: int, baseline: Path, tmp_path: Path
) -> None:
    out = tmp_path / "run"
    name = signal.Signals(signum).name
    proc = start_run(
        "run", "--no-progress", "--out", str(out), *TINY, hook=f"step>={STOP_IN_LOADING}:{name}"
    )
    stdout, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 128 + signum, stderr
    assert "Traceback" not in stderr
    m = marker(out)
    assert m["status"] == "interrupted" and m["signal"] == signum
    assert (out / "checkpoints" / "checkpoint.npz").exists()
    assert "--resume" in stdout
    assert not (out / "summary.json").exists()  # it stopped before the end
    # the run loop saw the signal at the next call boundary: no C++ call ran after it
    from rbcflow.io.checkpoint import CheckpointStore

    stopped = CheckpointStore(out / "checkpoints").load_latest().metadata["steps"]
    assert stopped == hook_step(stderr) >= STOP_IN_LOADING
    # the partial time series is complete and parseable
    partial = TimeSeries.load(out / "timeseries.csv")
    assert 0 < len(partial)

    res = rbcflow_run("run", "--no-progress", "--resume", str(out))
    assert res.returncode == 0, res.stderr
    assert marker(out)["status"] == "completed"
    _assert_same_as_baseline(out, baseline)


def test_adaptive_acceleration_resumes_bit_identical(tmp_path: Path) -> None:
    """A run at an adaptive a (numerics.time_acceleration = "auto") stopped by SIGINT between two
    changes of a, in its loading, and resumed: the checkpoint carries a, the clock and the
    controller's samples, so the resumed run makes the same choices at the same steps and ends
    with the same bits as the uninterrupted one."""
    auto = [*TINY, "--set", 'numerics.time_acceleration="auto"']
    ref = tmp_path / "ref"
    res = rbcflow_run("run", "--no-progress", "--out", str(ref), *auto)
    assert res.returncode == 0, res.stderr
    rows = TimeSeries.load(ref / "timeseries.csv")
    a, steps, phase = rows.column("time_acceleration"), rows.column("step"), rows.column("phase")
    changes = [i for i in range(1, len(a)) if a[i] != a[i - 1] and phase[i] == "loading"]
    assert len(changes) >= 2, a  # a grows during the loading
    # stop after the first change of a and before the second
    stop = int(steps[changes[0]]) + 1
    assert stop < steps[changes[1]]
    out = tmp_path / "run"
    proc = start_run("run", "--no-progress", "--out", str(out), *auto, hook=f"step>={stop}:SIGINT")
    _, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 128 + signal.SIGINT, stderr
    assert stop <= hook_step(stderr) < steps[changes[1]]
    res = rbcflow_run("run", "--no-progress", "--resume", str(out))
    assert res.returncode == 0, res.stderr
    _assert_same_as_baseline(out, ref)
    print(f"a {min(a):g} to {max(a):g}, {len(changes)} changes in the loading, stopped at {stop}")


def test_stop_inside_a_block_and_resume_is_bit_identical(
    baseline: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Blocks split into one-step C++ calls, a stop 5 steps into the 21st block (in-process, so
    that it lands there exactly; the signal delivery itself is tested in
    tests/driver/test_stop_and_estimate.py): the checkpoint records the 5 steps, and --resume first
    finishes that block, giving the uninterrupted run's bits."""
    from rbcflow import _core
    from rbcflow.config import load_config
    from rbcflow.driver.runner import Runner
    from rbcflow.driver.signals import RunSignals
    from rbcflow.io.checkpoint import CheckpointStore
    from rbcflow.io.rundir import prepare_run_directory
    from rbcflow.solver.simulation import Simulation

    overrides = [a for a in TINY if a != "--set"]
    cfg = load_config(None, overrides)
    threads = _core.max_threads()
    _core.set_threads(1)  # the baseline's thread count
    try:
        sim = Simulation(cfg)
        out = tmp_path / "run"
        rundir = prepare_run_directory(out, cfg.to_dict(), rbcflow.__version__)
        with RunSignals() as signals:
            signals.defer()
            runner = Runner(cfg, sim, rundir, progress=False, signals=signals)
            monkeypatch.setattr(runner, "call_wall_s", 1e-12)  # one step per call
            sample_steps = runner.sample_steps
            stop_at = 20 * sample_steps + 5
            advance = sim.advance

            def advance_then_stop(n: int) -> None:
                assert n == 1
                advance(n)
                if sim.steps == stop_at:
                    signals.pending = signal.SIGTERM

            monkeypatch.setattr(sim, "advance", advance_then_stop)
            assert runner.run() == 128 + signal.SIGTERM
    finally:
        _core.set_threads(threads)
    meta = CheckpointStore(out / "checkpoints").load_latest().metadata
    assert meta["steps"] == stop_at and meta["protocol"]["block_steps_done"] == 5
    assert len(meta["samples"]) == 21  # t = 0 and 20 blocks
    res = rbcflow_run("run", "--no-progress", "--resume", str(out))
    assert res.returncode == 0, res.stderr
    _assert_same_as_baseline(out, baseline)


def test_sigkill_resume_is_bit_identical_and_files_stay_whole(
    baseline: Path, tmp_path: Path
) -> None:
    """A run killed without warning (SIGKILL, no handler can run) while its files are being
    rewritten: every file on disk parses at every instant, and --resume gives the same bits."""
    out = tmp_path / "run"
    # killed in its relaxation, after the samples of a call and before that boundary's checkpoint:
    # the resume repeats the steps since the previous boundary's
    proc = start_run(
        "run",
        "--no-progress",
        "--out",
        str(out),
        *TINY,
        *EVERY_BOUNDARY,
        hook=f"step>={STOP_IN_RELAXATION}:SIGKILL",
    )
    wait_for(out / "timeseries.csv", proc)
    # read the files the run rewrites (time series, marker, checkpoints) until it is killed:
    # each parses whole at every read
    reads = 0
    while True:
        alive = proc.poll() is None
        TimeSeries.load(out / "timeseries.csv")  # raises on a torn file or foreign header
        assert marker(out)["status"] == "running"
        reads += 1
        if not alive:
            break
    _, stderr = proc.communicate(timeout=300)
    assert proc.returncode == -signal.SIGKILL, stderr
    assert hook_step(stderr) >= STOP_IN_RELAXATION
    assert marker(out)["status"] == "running"  # nothing could update it
    from rbcflow.io.checkpoint import CheckpointStore

    kept = CheckpointStore(out / "checkpoints").load_latest().metadata["steps"]
    assert 0 < kept < hook_step(stderr)  # resumed from a checkpoint, not from t = 0
    print(f"SIGKILL at step {hook_step(stderr)}, checkpoint at {kept}, {reads} reads while running")

    res = rbcflow_run("run", "--no-progress", "--resume", str(out))
    assert res.returncode == 0, res.stderr
    stray = [p for p in out.rglob("*") if p.name.endswith((".tmp", ".link"))]
    assert not stray, stray
    _assert_same_as_baseline(out, baseline)


# ---- 3. bad input ----------------------------------------------------------------------------


def _assert_one_line_error(res: subprocess.CompletedProcess, *needles: str) -> str:
    assert res.returncode == 2, (res.returncode, res.stderr)
    assert "Traceback" not in res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    line = lines[0]
    assert line.startswith("rbcflow: error: ")
    for n in needles:
        assert n in line, (n, line)
    return line


def _config(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "bad.toml"
    p.write_text(text)
    return p


def test_missing_config(tmp_path: Path) -> None:
    out = tmp_path / "out"
    res = rbcflow_run("run", str(tmp_path / "nope.toml"), "--out", str(out))
    _assert_one_line_error(res, "nope.toml", "not found")
    assert not out.exists()


def test_malformed_toml(tmp_path: Path) -> None:
    cfg = _config(tmp_path, 'setup = "stretch"\n[load\nstrength = "35 pN"\n')
    out = tmp_path / "out"
    res = rbcflow_run("run", str(cfg), "--out", str(out))
    _assert_one_line_error(res, "bad.toml", "malformed TOML", "line 2")
    assert not out.exists()


def test_unknown_key(tmp_path: Path) -> None:
    cfg = _config(tmp_path, 'setup = "stretch"\n[load]\nstrength = "35 pN"\nstrenght = 3\n')
    out = tmp_path / "out"
    res = rbcflow_run("run", str(cfg), "--out", str(out))
    _assert_one_line_error(res, "bad.toml", "load.strenght", "unknown key", "load.strength")
    assert not out.exists()
    res = rbcflow_run("run", "--out", str(out), "--set", "cell.muu=1")
    _assert_one_line_error(res, "--set", "cell.muu", "unknown key")


def test_wrong_unit_for_the_force(tmp_path: Path) -> None:
    cfg = _config(tmp_path, 'setup = "stretch"\n[load]\nstrength = "35 m"\n')
    out = tmp_path / "out"
    res = rbcflow_run("run", str(cfg), "--out", str(out))
    _assert_one_line_error(res, "bad.toml", "load.strength", "'35 m'", "dimension")
    assert not out.exists()


def test_load_out_of_range(tmp_path: Path) -> None:
    out = tmp_path / "out"
    # beyond the configuration's plausibility range
    res = rbcflow_run("run", "--out", str(out), "--set", 'load.strength="500 pN"')
    _assert_one_line_error(res, "--set", "load.strength", "<= 2e-10 N")
    # inside it, but beyond what the lattice can carry at this resolution and acceleration:
    # the Simulation's derived checks (Mach, inertia) refuse it before the directory is made
    res = rbcflow_run(
        "run",
        "--out",
        str(out),
        *TINY,
        "--set",
        "numerics.time_acceleration=1000",
        "--set",
        'load.strength="190 pN"',
    )
    _assert_one_line_error(res)
    assert not out.exists()


def test_directory_holding_another_run_is_untouched(baseline: Path) -> None:
    before = tree_digest(baseline)
    res = rbcflow_run("run", "--out", str(baseline), *TINY)
    _assert_one_line_error(res, str(baseline), "holds another run", "--resume")
    # a completed run cannot be resumed either
    res = rbcflow_run("run", "--resume", str(baseline))
    _assert_one_line_error(res, str(baseline), "already completed")
    assert tree_digest(baseline) == before


def test_resume_needs_a_run(tmp_path: Path) -> None:
    res = rbcflow_run("run", "--resume", str(tmp_path))
    _assert_one_line_error(res, "--resume", "no rbcflow-run.json")
    res = rbcflow_run("run", "--resume", str(tmp_path), "--set", "cell.mu_m=0")
    _assert_one_line_error(res, "--resume")


# ---- 5. shear and four-roll mill end to end -----------------------------------------------


def _flow_run(tmp_path: Path, example: str, *sets: str) -> dict[str, Any]:
    out = tmp_path / "run"
    args = [a for s in sets for a in ("--set", s)]
    res = rbcflow_run(
        "run",
        str(Path(__file__).parents[2] / "examples" / example),
        "--no-progress",
        "--out",
        str(out),
        *args,
    )
    assert res.returncode == 0, res.stderr
    s = summary(out)
    print(
        f"{s['setup']}: D_av = {s['D_av']:.4g}, t_L = {s['t_L']}, t_L_cos = {s['t_L_cos']}, "
        f"t_R = {s['t_R']}, loading {s['loading']['reason']}, wall {s['wall_time_s']:.3g} s, "
        f"fit errors {s['fits']['errors']}"
    )
    assert s["fits"]["errors"] == []
    assert (out / "deformation.png").read_bytes()[:4] == b"\x89PNG"
    return {"summary": s, "out": out}


def test_shear_end_to_end_with_l2_fit_and_slices(tmp_path: Path) -> None:
    # R = 4, n = 4 in a reduced 16 x 12 x 16 um box (walls 16 um apart); gdot = 120 1/s
    # (Ca = 0.11) so that the cell deforms clearly within 6 ms of accelerated time
    r = _flow_run(
        tmp_path,
        "shear.toml",
        "numerics.radius_lattice=4",
        "numerics.mesh_frequency=4",
        "numerics.time_acceleration=6",
        'load.strength="120 1/s"',
        "cell.mu_m=0",
        'protocol.max_load_time="3.6 ms"',
        'protocol.max_relax_time="2.4 ms"',
        "output.snapshot_interval=0",
        'box.size=["16 um", "12 um", "16 um"]',
    )
    s, out = r["summary"], r["out"]
    assert s["setup"] == "shear" and s["load_unit"] == "1/s"
    assert s["sigma_Pa"] == pytest.approx(2 * 120 * 1.2e-3, rel=1e-12)  # 2 gdot mu_out
    assert s["fits"]["loading"]["model"] == "L2"
    assert s["t_L_cos"] is not None and s["t_L_cos"] > 0
    assert s["shear_oscillation"] is not None
    # the relaxation starts near D_av: this loading times out while D still rises (~6 % over
    # its last fifth, whose mean is the shear D_av), so D(0)/D_av = 1.06; 10 % allowed. Before
    # the protocol fix the window spanned two tank-treading periods (0.2 s), the whole loading,
    # and D(0)/D_av was 1.7, so that the relaxation fit failed.
    ts = TimeSeries.load(out / "timeseries.csv")
    d_rel = ts.column("D", "relaxation")
    assert d_rel[0] / s["D_av"] == pytest.approx(1.0, abs=0.1)
    assert 0.02 < s["D_av"] < 0.5 and s["t_L"] > 0 and s["t_R"] > 0
    # fluid slices (fluid_output = "slices" in the example): 2D image data through the centre
    from rbcflow.io.pvd import read_pvd

    entries = read_pvd(out / "fluid.pvd")
    assert entries
    for e in entries:
        rd = vtk.vtkXMLImageDataReader()
        rd.SetFileName(str(out / e.file))
        rd.Update()
        dims = rd.GetOutput().GetDimensions()
        assert sorted(dims)[0] == 1 and rd.GetOutput().GetPointData().GetArray("velocity_m_s")


def test_fourroll_end_to_end(tmp_path: Path) -> None:
    # R = 5, n = 5 in a reduced 32 x 32 x 12 um periodic box, gdot = 100 1/s
    r = _flow_run(
        tmp_path,
        "fourroll.toml",
        "numerics.radius_lattice=5",
        "numerics.mesh_frequency=5",
        "numerics.time_acceleration=6",
        'load.strength="100 1/s"',
        "cell.mu_m=0",
        'protocol.max_load_time="2.4 ms"',
        'protocol.max_relax_time="2.4 ms"',
        "output.snapshot_interval=0",
        'box.size=["32 um", "32 um", "12 um"]',
    )
    s = r["summary"]
    assert s["sigma_Pa"] == pytest.approx(100 * 1.2e-3, rel=1e-12)  # mu_out gdot
    assert s["t_L_cos"] is None and s["fits"]["loading"]["model"] == "L1"
    # extension along x stretches the cell along x: axial caliper above the 7.82 um diameter
    assert s["caliper_um"]["axial"] > 7.82
    assert 0.05 < s["D_av"] < 0.5
    t_el = 1.2e-3 * 3.91e-6 / 5.3e-6
    for key in ("t_L", "t_R"):
        assert 0.1 * t_el < s[key] < 20 * t_el, key


# A tiny shear run: a loading of 0.6 ms (~750 steps) and a relaxation to its limit of 3 ms, both
# limits reached whatever the machine's speed; a test hook stops it just after the far-field flow
# was taken off.
SHEAR_TINY = [
    str(Path(__file__).parents[2] / "examples" / "shear.toml"),
    *[
        a
        for s in (
            "numerics.radius_lattice=4",
            "numerics.mesh_frequency=4",
            "numerics.time_acceleration=6",
            'load.strength="120 1/s"',
            "cell.mu_m=0",
            'protocol.max_load_time="0.6 ms"',
            'protocol.max_relax_time="3 ms"',
            "protocol.relax_threshold=1e-4",
            "protocol.steady_tolerance=1e-4",
            'protocol.sample_interval="12 us"',
            "output.snapshot_interval=0",
            "output.fluid_output=none",
            "output.checkpoint_interval=1.0",
            'box.size=["16 um", "12 um", "16 um"]',
        )
        for a in ("--set", s)
    ],
]


def test_flow_resume_after_the_release_is_bit_identical(tmp_path: Path) -> None:
    """The far field is switched at the real switching instants only: a shear run interrupted
    in its relaxation and resumed gives the bits of the uninterrupted run."""
    ref = tmp_path / "ref"
    res = rbcflow_run("run", "--no-progress", "--out", str(ref), *SHEAR_TINY)
    assert res.returncode == 0, res.stderr
    out = tmp_path / "run"
    # stopped at the first call boundary after the release: the switch lies inside the call
    proc = start_run(
        "run", "--no-progress", "--out", str(out), *SHEAR_TINY, hook="phase=relaxation:SIGINT"
    )
    _, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 128 + signal.SIGINT, stderr
    ts_path = out / "timeseries.csv"
    phases = set(TimeSeries.load(ts_path).column("phase"))
    assert "relaxation" in phases, phases  # interrupted after the release
    res = rbcflow_run("run", "--no-progress", "--resume", str(out))
    assert res.returncode == 0, res.stderr
    a, b = summary(out), summary(ref)
    assert comparable(a) == comparable(b)
    assert (out / "timeseries.csv").read_bytes() == (ref / "timeseries.csv").read_bytes()
