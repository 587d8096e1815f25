"""What the record holds: plan acceleration, measured joints, the end effector in
every mode, the saturation metric, CSV / Parquet / MAT outputs that hold the same numbers, sweeps over
any key (a user controller's options, [target]) and one sweep case exported as a runnable config."""
import csv
import json
from pathlib import Path

import numpy as np
import pytest
import scipy.io

from spacerobot import sweep as sweepmod
from spacerobot.study import tables
from spacerobot.study.schema import ConfigError
from spacerobot.study.config import parse
from spacerobot.study.case import result_columns, run_case, timeseries_columns, timeseries_table
from spacerobot.study.run import main as run_main
from spacerobot.sweep.cli import main as sweep_main

pa = pytest.importorskip("pyarrow")  # in the test extra: its output is tested
import pyarrow.parquet as pq  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def read_csv(path):
    with open(path) as f:
        header = f.readline().strip().split(",")
    return header, np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


# ---------------------------------------------------------------- time-series columns
@pytest.mark.parametrize("engine", ["compiled", "python"])
def test_plan_acceleration_end_effector_and_measured_joints_are_recorded(engine):
    case = parse({"sim": {"T": 1.0, "engine": engine},
                  "sensor": {"q_noise_std": 1e-5, "qd_noise_std": 1e-4, "seed": 7}}).cases[0]
    run = run_case(case)
    res, robot = run.result, run.robot
    cols = result_columns(res, run.planner)
    table = timeseries_table(res, robot, run.planner)
    assert cols == timeseries_columns(3, parts=True, measured=True) and table.shape == (101, len(cols))
    col = {c: table[:, i] for i, c in enumerate(cols)}
    np.testing.assert_array_equal(np.column_stack([col[f"ddth{i}_d"] for i in (1, 2, 3)]), res.qdd_md)
    # the end effector against Robot's own kinematics, row by row
    for k in (0, 37, 100):
        np.testing.assert_array_equal([col["ee_x"][k], col["ee_y"][k]], robot.end_effector(res.q[k]))
        v = robot.end_effector_jacobian(res.q[k]) @ res.qd[k]
        np.testing.assert_allclose([col["ee_vx"][k], col["ee_vy"][k]], v, rtol=1e-13, atol=1e-16)
    # measured = plant + the noise drawn from the seed (what the law saw)
    nq, nqd = case.sensor.draw(case.sim.n_steps + 1)
    meas = np.column_stack([col[f"th{i}_meas"] for i in (1, 2, 3)])
    np.testing.assert_array_equal(meas, res.q[:, 3:] + nq)
    np.testing.assert_array_equal(np.column_stack([col[f"dth{i}_meas"] for i in (1, 2, 3)]), res.qd[:, 3:] + nqd)
    assert np.abs(meas - res.q[:, 3:]).max() > 1e-6  # the noise is really there


def test_no_measured_columns_without_noise():
    run = run_case(parse({"sim": {"T": 0.5}}).cases[0])
    cols = result_columns(run.result, run.planner)
    assert "th1_meas" not in cols and "ee_x" in cols and "ddth3_d" in cols


# ---------------------------------------------------------------- saturation
def test_saturation_fraction_counts_samples_at_u_max():
    """u_max = (50, 48) N m lies between the dead bands (35, 45) and the ADC's switching peaks (53, 50 N m,
    theory.md §9), so joints 1-2 sit at the bound most of the time (measured 0.91, 0.96 over 5 s); joint 3 never."""
    run = run_case(parse({"sim": {"T": 5.0}, "actuator": {"u_max": [50.0, 48.0, 1e3]}}).cases[0])
    u = run.result.u
    want = [(np.abs(u[:, j]) == lim).sum() / u.shape[0] for j, lim in enumerate((50.0, 48.0, 1e3))]
    assert run.summary["saturation_fraction"] == want
    assert 0 < want[0] < 1 and 0 < want[1] < 1 and want[2] == 0.0
    assert run_case(parse({"sim": {"T": 1.0}}).cases[0]).summary["saturation_fraction"] == [0.0, 0.0, 0.0]


# ---------------------------------------------------------------- formats
def test_run_formats_read_back_equal_to_the_csv(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text('[sim]\nT = 2.0\n[output]\nformats = ["csv", "parquet", "mat"]\nfigures = false\n'
                   '[cases.adc_on]\n[cases.adc-off.controller]\nadc = false\n')
    assert run_main([str(cfg), "--out", str(tmp_path / "out"), "--quiet"]) == 0, capsys.readouterr().err
    out = tmp_path / "out"
    mat = scipy.io.loadmat(out / "timeseries.mat", squeeze_me=False)
    for name, var in (("adc_on", "adc_on"), ("adc-off", "adc_off")):
        header, data = read_csv(out / f"timeseries_{name}.csv")
        par = pq.read_table(out / f"timeseries_{name}.parquet")
        assert par.column_names == header
        np.testing.assert_array_equal(np.column_stack([par.column(c).to_numpy() for c in header]), data)
        struct = mat[var][0, 0]
        assert list(struct.dtype.names) == header  # the same column names
        np.testing.assert_array_equal(np.column_stack([struct[c].ravel() for c in header]), data)


def test_formats_default_is_csv_and_bad_formats_are_one_line(tmp_path, capsys, monkeypatch):
    assert parse({}).cases[0].output.formats == ("csv",)
    with pytest.raises(ConfigError, match=r"^output\.formats: each must be one of csv, parquet, mat, got \"xlsx\""):
        parse({"output": {"formats": ["xlsx"]}})
    with pytest.raises(ConfigError, match=r"^output\.formats: \"csv\" is listed twice"):
        parse({"output": {"formats": ["csv", "csv"]}})
    monkeypatch.setattr(tables, "have_pyarrow", lambda: False)
    with pytest.raises(ConfigError, match=r"^output\.formats: 'parquet' needs pyarrow, which is not installed"):
        parse({"output": {"formats": ["parquet"]}})


def test_matlab_names():
    assert tables.matlab_name("adc_on") == "adc_on"
    assert tables.matlab_name("3f2a-b") == "case_3f2a_b"
    assert tables.unique_matlab_names(["a-b", "a_b", "a.b"]) == ["a_b", "a_b_2", "a_b_3"]
    assert len(tables.matlab_name("x" * 80)) == 63


# ---------------------------------------------------------------- sweeps
def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


USER = (
    "import numpy as np\n"
    "class PD:\n"
    "    def __init__(self, kp=400.0, kd=40.0):\n"
    "        self.kp, self.kd = kp, kd\n"
    "    def initial_state(self):\n"
    "        return np.zeros(3)\n"
    "    def __call__(self, t, q, qd, ref, z, h):\n"
    "        e, ed = q[3:] - ref.q_md, qd[3:] - ref.qd_md\n"
    "        return -self.kp * e - self.kd * ed - np.array([50.0, 50.0, 20.0]) * np.sign(ed + 2 * e), z\n"
)


@pytest.fixture(scope="module")
def user_sweep(tmp_path_factory):
    """A grid over a user controller's option and a Monte Carlo over another, every format, one kept series."""
    d = tmp_path_factory.mktemp("user_sweep")
    (d / "mine.py").write_text(USER)
    text = ('[sim]\nT = 2.0\n[controller]\ntype = "python"\nclass = "mine.py:PD"\noptions = {kd = 40.0}\n'
            '[output]\nformats = ["csv", "parquet", "mat"]\nfigures = false\n'
            '[sweep.grid]\n"controller.options.kp" = [100.0, 400.0]\n'
            '[sweep.monte_carlo]\nsamples = 2\nseed = 5\n'
            '[sweep.monte_carlo.vary."controller.options.kd"]\ndist = "uniform"\nlow = -0.2\nhigh = 0.2\nrelative = true\n')
    (d / "sweep.toml").write_text(text)
    sw = sweepmod.load_sweep(d / "sweep.toml")
    keep = sw.cases[1].id
    (d / "sweep.toml").write_text(text.replace("[sweep.grid]", f'[sweep]\nkeep_timeseries = ["{keep}"]\n[sweep.grid]'))
    code = sweep_main([str(d / "sweep.toml"), "--out", str(d / "out"), "--quiet"])
    assert code == 0
    return d, d / "out", keep


def test_a_user_controllers_options_are_sweep_keys(user_sweep):
    d, out, _ = user_sweep
    table = _rows(out / "results.csv")
    assert [float(r["controller.options.kp"]) for r in table] == [100.0, 100.0, 400.0, 400.0]
    kd = [float(r["controller.options.kd"]) for r in table]
    assert all(32.0 <= v <= 48.0 for v in kd) and kd[0] != kd[1] and kd[0] == kd[2]  # sample s is the same at every point
    err = {(r["controller.options.kp"], r["sample"]): float(r["max_abs_joint_error_1"]) for r in table}
    assert err[("100.0", "0")] != err[("400.0", "0")] and err[("100.0", "0")] != err[("100.0", "1")]


def test_sweep_formats_read_back_equal_to_the_csv(user_sweep):
    _, out, keep = user_sweep
    table = _rows(out / "results.csv")
    par = pq.read_table(out / "results.parquet").to_pylist()
    res = scipy.io.loadmat(out / "results.mat")["results"][0, 0]
    assert [r["case_id"] for r in par] == [r["case_id"] for r in table]
    for col in ("controller.options.kp", "controller.options.kd", "max_abs_joint_error_1", "base_attitude_max_deviation"):
        want = [float(r[col]) for r in table]  # repr in the CSV: exact
        assert [r[col] for r in par] == want
        assert res[tables.matlab_name(col)].ravel().tolist() == want
    assert [str(c[0]) for c in res["case_id"].ravel()] == [r["case_id"] for r in table]
    header, data = read_csv(out / "timeseries" / f"{keep}.csv")
    tp = pq.read_table(out / "timeseries" / f"{keep}.parquet")
    np.testing.assert_array_equal(np.column_stack([tp.column(c).to_numpy() for c in header]), data)
    st = scipy.io.loadmat(out / "timeseries" / f"{keep}.mat")[f"case_{keep}"][0, 0]
    np.testing.assert_array_equal(np.column_stack([st[c].ravel() for c in header]), data)


def test_options_of_a_builtin_law_are_refused(tmp_path):
    sw = tmp_path / "s.toml"
    sw.write_text('[sim]\nT = 1.0\n[sweep.grid]\n"controller.options.kp" = [1.0, 2.0]\n')
    with pytest.raises(ConfigError, match=r"sweep\.grid\.\"controller\.options\.kp\": controller\.options belong to a "
                                          r"python controller; the base's controller\.type is \"nftsm\""):
        sweepmod.load_sweep(sw)
    sw.write_text('[sim]\nT = 1.0\n[controller]\ntype = "python"\nclass = "mine.py:PD"\n[sweep.monte_carlo]\nsamples = 2\n'
                  'seed = 1\n[sweep.monte_carlo.vary."controller.options.kp"]\ndist = "normal"\nmean = 0\nstd = 0.1\n'
                  'relative = true\n')
    (tmp_path / "mine.py").write_text(USER)
    with pytest.raises(ConfigError, match=r"controller\.options\.kp\": the base sets no controller\.options\.kp to draw around"):
        sweepmod.load_sweep(sw)


def test_target_keys_are_sweep_keys(tmp_path):
    sw = tmp_path / "s.toml"
    sw.write_text(f'[sweep]\nbase = "{ROOT / "examples" / "capture.toml"}"\ncase = "adc_on"\n[sim]\nT = 31.0\n'
                  '[sweep.grid]\n"target.capture_time" = [28.0, 30.0]\n[sweep.monte_carlo]\nsamples = 2\nseed = 3\n'
                  '[sweep.monte_carlo.vary."target.center"]\ndist = "uniform"\nlow = -0.003\nhigh = 0.003\nrelative = true\n')
    s = sweepmod.load_sweep(sw)
    assert [c.case.target.capture_time for c in s.cases] == [28.0, 28.0, 30.0, 30.0]
    centers = {c.case.target.center for c in s.cases}
    assert len(centers) == 2 and all(abs(x - 1.34) <= 1.34 * 0.003 for x, _ in centers)


def test_one_case_exported_reruns_to_the_same_numbers_bit_for_bit(user_sweep, tmp_path, capsys):
    _, out, _ = user_sweep
    table = _rows(out / "results.csv")
    cid = table[3]["case_id"]
    cfg = tmp_path / "one.toml"
    assert sweep_main([str(out), "--case", cid, "--config", str(cfg), "--quiet"]) == 0
    assert run_main([str(cfg), "--out", str(tmp_path / "rerun"), "--quiet"]) == 0, capsys.readouterr().err
    s = json.loads((tmp_path / "rerun" / "summary.json").read_text())["cases"][cid]
    chunk = sweepmod.read_chunks(out)  # {id: summary} of every intact chunk
    want = chunk[cid]
    for d in (s, want):
        d.pop("sim_wall_s")
    assert s == want  # every metric, bit for bit (JSON floats are repr)
    assert float(table[3]["max_abs_joint_error_1"]) == s["max_abs_joint_error"][0]
    assert (tmp_path / "rerun" / f"timeseries_{cid}.csv").is_file()
    assert (tmp_path / "rerun" / f"joints_{cid}.png").is_file()  # figures on, though the sweep's base had them off


def test_export_never_overwrites_and_names_a_missing_id(user_sweep, tmp_path, capsys):
    _, out, _ = user_sweep
    cid = _rows(out / "results.csv")[0]["case_id"]
    cfg = tmp_path / "mine.toml"
    cfg.write_text("# the user's file\n")
    assert sweep_main([str(out), "--case", cid, "--config", str(cfg)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "exists; spacerobot never overwrites a file" in err
    assert cfg.read_text() == "# the user's file\n"
    assert sweep_main([str(out), "--case", "0123456789abcdef", "--config", str(tmp_path / "x.toml")]) == 2
    assert "has no case \"0123456789abcdef\"" in capsys.readouterr().err and not (tmp_path / "x.toml").exists()
    assert sweep_main([str(tmp_path), "--case", cid, "--config", str(tmp_path / "y.toml")]) == 2
    assert "not a sweep output directory" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:  # argparse usage error: exit 2, one line
        sweep_main([str(out), "--case", cid])
    assert exc.value.code == 2 and "--case and --config go together" in capsys.readouterr().err


def test_a_urdf_is_a_sweep_key(tmp_path):
    """Sweeping robot.urdf: each value gives the chain and its <limit>s (here a larger effort, so a larger u_max)."""
    text = (ROOT / "examples" / "four_link.urdf").read_text()
    (tmp_path / "a.urdf").write_text(text)
    (tmp_path / "b.urdf").write_text(text.replace('<mass value="30"/>', '<mass value="33"/>').replace('effort="50"', 'effort="9"'))
    base = (ROOT / "examples" / "four_link.toml").read_text().replace('"four_link.urdf"', '"a.urdf"').replace("T = 60.0", "T = 1.0")
    (tmp_path / "base.toml").write_text(base)
    (tmp_path / "s.toml").write_text('[sweep]\nbase = "base.toml"\ncase = "adc_on"\n[sweep.grid]\n"robot.urdf" = ["a.urdf", "b.urdf"]\n')
    s = sweepmod.load_sweep(tmp_path / "s.toml")
    a, b = (c.case for c in s.cases)
    assert a.robot.masses[1] == 30.0 and b.robot.masses[1] == 33.0
    assert a.actuator.u_max[3] == 50.0 and b.actuator.u_max[3] == 9.0
    assert tmp_path / "b.urdf" in s.files  # an input: the output directory may not hold it
    assert sweep_main([str(tmp_path / "s.toml"), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    table = _rows(tmp_path / "out" / "results.csv")
    assert [Path(r["robot.urdf"]).name for r in table] == ["a.urdf", "b.urdf"]
    assert float(table[1]["saturation_fraction_4"]) > 0 == float(table[0]["saturation_fraction_4"])
