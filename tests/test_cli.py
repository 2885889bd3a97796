"""The command line as a new user meets it: every bad input is one message (the field, the value,
what is allowed) with exit code 2 and no traceback, before any work; ``--version``; help with
defaults, units and examples that work; the column table; ``lipmjax replay`` reproduces stored
rows; nothing but ``--json`` output on stdout."""

from __future__ import annotations

import json
import os
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
from tiny_sweep import TINY_WITH as TINY

from lipmjax.app import cli
from lipmjax.app import common as cli_common
from lipmjax.app.cli import main as cli_main
from lipmjax.runtime import envvars
from lipmjax.scenarios.config import ConfigError, load_config, parse_config

ROOT = Path(__file__).resolve().parents[1]



def _write(tmp_path: Path, body: str, name: str = "c.toml") -> Path:
    path = tmp_path / name
    path.write_text(body)
    return path


def _error(capsys) -> str:
    """The stderr of a refused command: one 'lipmjax: error:' line, no traceback."""
    err = capsys.readouterr().err
    assert "Traceback" not in err, err
    assert "lipmjax: error:" in err or "error:" in err, err
    return err


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("tiny")
    cfg = _write(tmp, TINY.format(extra=""))
    out = tmp / "out"
    # no figures: what these tests read is the tables (the report is tested in test_sweep.py)
    assert cli_main(["sweep", str(cfg), "--out", str(out), "--no-progress",
                     "--set", "plot.formats=[]"]) == 0
    return cfg, out


# ------------------------------------------------------------------ conventions

def test_version(capsys):
    with pytest.raises(SystemExit) as exit_:
        cli_main(["--version"])
    assert exit_.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith("lipmjax 0.") and "jax " in out and "python " in out


def test_help_shows_defaults_and_units(capsys):
    with pytest.raises(SystemExit):
        cli_main(["rollout", "--help"])
    text = capsys.readouterr().out
    for piece in ("[N]", "[s]", "[deg]", "(default: 5.0)", "(default: toward_swing)",
                  "examples:"):
        assert piece in text, piece
    with pytest.raises(SystemExit):
        cli_main(["sweep", "--help"])
    assert "sweep.horizon=4" in capsys.readouterr().out


def _examples(epilog: str) -> list[list[str]]:
    return [shlex.split(line)[1:] for line in epilog.splitlines()
            if line.strip().startswith("lipmjax ")]


def test_every_help_example_parses_and_its_set_values_are_accepted(monkeypatch, tmp_path):
    """The examples of every --help: they parse, rollout's --set / --plot pass the checks, and
    sweep's configs load with their --set overrides."""
    monkeypatch.chdir(ROOT)
    parser = cli._build_parser()
    from lipmjax.app.tune_cli import TUNE_EXAMPLES
    from lipmjax.scenarios.tune_config import load_tune_config

    examples = [cli.ROLLOUT_EXAMPLES, cli.SWEEP_EXAMPLES, cli.REPLAY_EXAMPLES,
                cli.FIGURES_EXAMPLES, TUNE_EXAMPLES]
    seen = 0
    for argv in (a for e in examples for a in _examples(e)):
        args = parser.parse_args(argv)
        seen += 1
        if args.command == "rollout":
            cli._rollout_params(args)
        elif args.command == "sweep":
            load_config(args.config, cli_common.parse_assignments(args.set))
        elif args.command == "tune":
            load_tune_config(args.config, cli_common.parse_assignments(args.set))
    assert seen >= 11


# --------------------------------------------------------------- environment variables

@pytest.mark.parametrize("env,message", [
    ({"LIPMJAX_CPU_DEVICES": "two"}, "LIPMJAX_CPU_DEVICES = 'two': must be an integer >= 1"),
    ({"LIPMJAX_CPU_DEVICES": "0"}, "LIPMJAX_CPU_DEVICES = '0': must be an integer >= 1"),
    ({"LIPMJAX_DISTRIBUTED": "yes"}, "LIPMJAX_DISTRIBUTED = 'yes': must be 0 or 1"),
    ({"LIPMJAX_FIGURE_WORKERS": "-1"}, "LIPMJAX_FIGURE_WORKERS = '-1': must be an integer >= 0"),
    ({"LIPMJAX_COORDINATOR": "localhost"}, "LIPMJAX_COORDINATOR = 'localhost': must be host:port"),
    ({"LIPMJAX_COORDINATOR": "h:1234"}, "LIPMJAX_NUM_PROCESSES is not set"),
    ({"LIPMJAX_COORDINATOR": "h:1234", "LIPMJAX_NUM_PROCESSES": "2",
      "LIPMJAX_PROCESS_ID": "2"}, "LIPMJAX_PROCESS_ID = '2': must be in [0, 2)"),
])
def test_bad_environment_variables(monkeypatch, capsys, env, message):
    for name, value in env.items():
        monkeypatch.setenv(name, value)
    assert cli_main(["rollout"]) == 2
    assert message in _error(capsys)


def test_unknown_lipmjax_variable_is_a_warning(monkeypatch, capsys):
    monkeypatch.setenv("LIPMJAX_CPU_DEVICE", "1")
    assert cli_main(["rollout", "--onset", "9"]) == 2  # fails fast, after the warning
    assert "did you mean LIPMJAX_CPU_DEVICES" in capsys.readouterr().err
    assert envvars.read("LIPMJAX_CPU_DEVICES", {"LIPMJAX_CPU_DEVICES": " 3 "}) == 3


# --------------------------------------------------------------------- files and folders

def test_out_that_is_a_file_or_not_writable(tmp_path, capsys, monkeypatch):
    cfg = _write(tmp_path, TINY.format(extra=""))
    afile = tmp_path / "afile"
    afile.write_text("x")
    assert cli_main(["sweep", str(cfg), "--out", str(afile)]) == 2
    assert f"--out '{afile}': is a file, not a folder" in _error(capsys)
    assert cli_main(["sweep", str(cfg), "--out", str(afile / "sub")]) == 2
    assert "is a file, not a folder" in _error(capsys)
    assert cli_main(["figures", str(afile)]) == 2
    assert f"figures OUTDIR '{afile}': is a file" in _error(capsys)
    assert cli_main(["figures", str(tmp_path / "f"), "--only", "fig3"]) == 2
    assert "unknown figure 'fig3'; allowed: fig2" in _error(capsys)
    # tests run as root, for whom every folder is writable: the permission check itself
    monkeypatch.setattr(cli_common.os, "access", lambda path, mode: False)
    assert cli_main(["sweep", str(cfg), "--out", str(tmp_path / "ro")]) == 2
    assert "is not writable" in _error(capsys)


def test_config_files_that_cannot_be_read(tmp_path, capsys):
    latin = tmp_path / "latin.toml"
    latin.write_bytes(TINY.format(extra="").encode().replace(b'"tiny"', b'"t\xefny"'))
    for path, message in [
        (latin, "not UTF-8 text: byte 0xef at line 3, column 10"),
        (tmp_path, "is a folder; give a TOML file"),
        (_write(tmp_path, "[sweep\nname = 1", "bad.toml"), "not valid TOML: "),
        (tmp_path / "missing.toml", "does not exist"),
    ]:
        assert cli_main(["sweep", str(path), "--out", str(tmp_path / "o")]) == 2
        err = _error(capsys)
        assert message in err and str(path) in err, err
    assert "line 1" in str(pytest.raises(ConfigError, load_config, tmp_path / "bad.toml").value)
    # the tuning command reads its configs the same way, and each command names the other's
    for path, message in [(latin, "not UTF-8 text: byte 0xef at line 3, column 10"),
                          (tmp_path / "missing.toml", "does not exist"),
                          (ROOT / "sweeps" / "default.toml", "a sweep config (it has a [sweep] "
                           "table, no [tune]): run `lipmjax sweep")]:
        assert cli_main(["tune", str(path), "--out", str(tmp_path / "o")]) == 2
        err = _error(capsys)
        assert message in err, err
    assert cli_main(["sweep", str(ROOT / "sweeps" / "tune_smoke.toml")]) == 2
    assert "a tuning config (it has a [tune] table, no [sweep]): run `lipmjax tune" in _error(capsys)


def test_rollout_plot_is_checked_before_the_simulation(tmp_path, capsys, monkeypatch):
    import jax

    def no_jit(*a, **k):  # the checks must come first: no compilation
        raise AssertionError("simulated before checking --plot")

    monkeypatch.setattr(jax, "jit", no_jit)
    base = ["rollout", "--magnitude", "10", "--duration", "0.1", "--onset", "2"]
    assert cli_main([*base, "--plot", str(tmp_path / "missing" / "loci.png")]) == 2
    assert "does not exist; create it first" in _error(capsys)
    assert cli_main([*base, "--plot", str(tmp_path / "loci.xyz")]) == 2
    err = _error(capsys)
    assert "extension '.xyz'" in err and ".png" in err and ".pdf" in err
    assert cli_main([*base, "--plot", str(tmp_path / "loci")]) == 2
    assert "no extension" in _error(capsys)


# ------------------------------------------------------------------- pushes and the horizon

def test_push_past_the_horizon_is_an_error(tmp_path, capsys):
    assert cli_main(["rollout", "--magnitude", "10", "--duration", "0.2", "--onset", "4.9",
                     "--horizon", "5"]) == 2
    err = _error(capsys)
    assert "--onset + --duration = 4.9 + 0.2 = 5.1 s" in err and "horizon, 5 s" in err
    cfg = _write(tmp_path, TINY.format(extra="").replace("onset = [2.0, 2.3]",
                                                        "onset = [2.0, 3.95]"))
    assert cli_main(["sweep", str(cfg), "--out", str(tmp_path / "o")]) == 2
    err = _error(capsys)
    assert "axes.onset value 3.95 + axes.duration value 0.1 = 4.05 s" in err
    assert "sweep.horizon = 4 s" in err
    assert not (tmp_path / "o").exists()


def test_phase_and_jitter_onsets_past_the_horizon_are_an_error():
    """Onset phases (resolved on the cycle) and jittered onsets are checked when resolved."""
    from lipmjax.scenarios.grid import resolve_onsets

    df = pd.DataFrame({"onset_phase": [0.0, 0.9], "duration": [0.1, 0.3],
                       "jitter_onset": [0.0, 0.0]})
    assert resolve_onsets(df, 2.0, 0.8, 3.1)["onset_applied"].max() == pytest.approx(2.72)
    with pytest.raises(ValueError, match=r"onset_phase 0.9 -> onset 2.72 s .* duration 0.3 s "
                                         r"= 3.02 s"):
        resolve_onsets(df, 2.0, 0.8, 3.0)
    df = pd.DataFrame({"onset": [2.8], "duration": [0.2], "jitter_onset": [0.01]})
    with pytest.raises(ValueError, match=r"\+ jitter \+0.01 s"):
        resolve_onsets(df, 0.0, 0.0, 3.0)


# --------------------------------------------------------------------------- plot slices

def test_plot_slice_must_be_a_grid_value(tmp_path):
    body = TINY.format(extra="").replace("duration = [0.1]", "duration = [0.1, 0.2]")
    off = body + '\n[plot]\nmaps = [ { x = "onset", y = "magnitude", where = { duration = 0.15 } } ]\n'
    with pytest.raises(ConfigError, match=r"plot.maps\[0\].where.duration = 0.15: not a value "
                                          r"of the grid; duration takes 0.1, 0.2"):
        load_config(_write(tmp_path, off))
    on = off.replace("0.15", "0.2")
    assert load_config(_write(tmp_path, on, "on.toml")).plot.maps[0].where == {"duration": 0.2}
    # a derived strength: magnitude = impulse / duration
    imp = on.replace("magnitude = [0.0, 20.0, 40.0, 60.0]", "impulse = [0.0, 3.0]").replace(
        'y = "magnitude"', 'y = "impulse"').replace("duration = 0.2", "magnitude = 15.0")
    load_config(_write(tmp_path, imp, "imp.toml"))
    with pytest.raises(ConfigError, match="magnitude takes 0, 15, 30"):
        load_config(_write(tmp_path, imp.replace("15.0", "16.0"), "imp2.toml"))


def test_shipped_configs_pass_every_check():
    """Every shipped config loads: the sweeps as sweep configs, the tuning runs (a [tune]
    table) as tuning configs."""
    import tomllib

    from lipmjax.scenarios.tune_config import load_tune_config

    kinds = {"sweep": 0, "tune": 0}
    for path in sorted((ROOT / "sweeps").glob("*.toml")):
        kind = "tune" if "tune" in tomllib.loads(path.read_text()) else "sweep"
        (load_tune_config if kind == "tune" else load_config)(path)
        kinds[kind] += 1
    assert kinds["sweep"] >= 9 and kinds["tune"] >= 3, kinds


def test_plotting_select_never_takes_the_nearest_value():
    from lipmjax.scenarios.slices import select

    df = pd.DataFrame({"duration": [0.1, 0.2, 0.30000000000000004], "fell": [True, False, True]})
    assert len(select(df, {"duration": 0.3})) == 1
    with pytest.raises(ValueError, match="duration = 0.15: no row holds it; duration takes"):
        select(df, {"duration": 0.15})


# ------------------------------------------------------------------ columns and units

def test_every_column_of_a_sweep_has_a_unit_and_the_docs_are_current(tiny_run):
    from lipmjax.io import columns

    _, out = tiny_run
    for table in (pd.read_parquet(out / "results.parquet"), pd.read_csv(out / "summary.csv")):
        for col in table.columns:
            assert columns.describe(col).unit, col
    assert columns.describe("proposed.k_p").unit == "1/s"
    with pytest.raises(KeyError, match="not documented"):
        columns.describe("nonsense")
    assert (ROOT / "docs" / "columns.md").read_text() == columns.markdown()
    from lipmjax.io.cells import COUNTS, SUMS  # the cells table's own columns

    for col in (*COUNTS, *(f"mean_{k}" for k in SUMS)):
        assert columns.describe(col).unit, col


def test_rollout_json_has_units_and_owns_stdout(capsys):
    assert cli_main(["rollout", "--method", "proposed", "--magnitude", "20", "--duration", "0.1",
                     "--onset", "1.03", "--json"]) == 0  # tests/test_core.py's rollout
    rec = json.loads(capsys.readouterr().out)  # the whole of stdout is the JSON
    assert rec["units"]["impulse"] == "N s" and rec["units"]["fall_time"] == "s"
    assert set(rec["units"]) == set(rec) - {"units"}


def test_mjx_import_prints_nothing_on_stdout():
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    res = subprocess.run([sys.executable, "-c", "import lipmjax.backends.mjx"], env=env, cwd=ROOT,
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert res.stdout == ""


# ----------------------------------------------------------------------- saved tables

def _damaged(tiny_run, tmp_path) -> Path:
    _, out = tiny_run
    bad = tmp_path / "bad"
    shutil.copytree(out, bad)
    data = (bad / "results.parquet").read_bytes()
    (bad / "results.parquet").write_bytes(data[: len(data) // 2])
    return bad


def test_truncated_results_table_is_a_message(tiny_run, tmp_path, capsys):
    bad = _damaged(tiny_run, tmp_path)
    for argv in (["plot", str(bad)], ["replay", str(bad), "--row", "0"],
                 ["gap", str(bad), str(tiny_run[1]), "--out", str(tmp_path / "g")]):
        assert cli_main(argv) == 2
        err = _error(capsys)
        assert "results.parquet' is unreadable" in err, err
        assert "rebuild it with `lipmjax sweep" in err
    (bad / "manifest.json").write_text("{")
    assert cli_main(["plot", str(bad)]) == 2
    assert "manifest.json' is not readable JSON" in _error(capsys)
    assert cli_main(["plot", str(tmp_path / "nowhere")]) == 2
    assert "does not exist; give the output folder of a finished sweep" in _error(capsys)


# ------------------------------------------------------------------------------ replay

def test_replay_equals_the_stored_rows(tiny_run, tmp_path, capsys):
    """A fallen and a standing row of each method: the same outcome, bit for bit."""
    _, out = tiny_run
    df = pd.read_parquet(out / "results.parquet")
    rows = []
    for method in ("previous", "proposed"):
        d = df[df["method"] == method]
        rows += [int(d.index[d["fell"]][0]), int(d.index[~d["fell"]][-1])]
    for i, row in enumerate(rows):
        argv = ["replay", str(out), "--row", str(row), "--json"]
        if i == 0:
            argv += ["--plot", str(tmp_path / "replay.png")]
        assert cli_main(argv) == 0
        rec = json.loads(capsys.readouterr().out)
        assert rec["equal"] is True and rec["differences"] == {}, rec
        stored = df.iloc[row]
        for col, value in rec["outcome"].items():
            want = stored[col]
            want = None if pd.isna(want) else (want.item() if hasattr(want, "item") else want)
            assert value == want, col
        assert rec["units"]["peak_icp_out"] == "m"
    assert (tmp_path / "replay.png").stat().st_size > 5000
    assert df.iloc[rows]["fell"].tolist() == [True, False, True, False]


def test_replay_where_selects_exactly_one_row(tiny_run, capsys):
    _, out = tiny_run
    df = pd.read_parquet(out / "results.parquet")
    assert cli_main(["replay", str(out), "--where", "method=proposed", "onset=2.3"]) == 2
    err = _error(capsys)
    assert "4 rows match, must be exactly one" in err and "magnitude takes 0, 20, 40, 60" in err
    assert cli_main(["replay", str(out), "--where", "onset=2.2"]) == 2
    assert "--where onset=2.2: no row holds it; onset takes 2, 2.3" in _error(capsys)
    assert cli_main(["replay", str(out), "--where", "onst=2.3"]) == 2
    assert "did you mean 'onset'" in _error(capsys)
    assert cli_main(["replay", str(out), "--where", "onset=late"]) == 2
    assert "onset is a number" in _error(capsys)
    assert cli_main(["replay", str(out), "--row", str(len(df))]) == 2
    assert f"holds rows 0..{len(df) - 1}" in _error(capsys)
    row = int(df.index[(df["method"] == "previous") & (df["magnitude"] == 40.0)
                       & (df["onset"] == 2.3)][0])
    assert cli_main(["replay", str(out), "--where", "method=previous", "magnitude=40",
                     "onset=2.3"]) == 0
    text = capsys.readouterr().out
    assert text.startswith(f"row {row} of ") and "equals the stored row" in text


def test_parse_config_of_a_stored_manifest(tiny_run):
    _, out = tiny_run
    manifest = json.loads((out / "manifest.json").read_text())
    assert parse_config(manifest["config"]).sweep.name == "tiny"


def test_docs_list_every_environment_variable():
    assert envvars.markdown_table() in (ROOT / "docs" / "sweeps.md").read_text()


def test_cpu_device_count_flag_is_left_alone_once_jax_has_started(monkeypatch):
    """The CLI called in a running program (a notebook, these tests) does not add the device
    count to XLA_FLAGS: it could no longer change the devices, but would change the persistent
    compilation cache's keys of later compilations and the environment of child processes."""
    import jax

    from lipmjax.runtime.xla_flags import use_all_cpu_cores

    jax.devices()
    # whatever an earlier CLI call of this process set before JAX started, without the count
    kept = " ".join(f for f in os.environ.get("XLA_FLAGS", "").split()
                    if "xla_force_host_platform_device_count" not in f)
    monkeypatch.setenv("XLA_FLAGS", kept)
    use_all_cpu_cores()
    assert os.environ.get("XLA_FLAGS") == kept


def test_ctrl_c_before_a_commands_own_handler_is_a_message(monkeypatch, capsys):
    """Ctrl-C while a command still imports (before its own handler, such as the sweep's
    resume hint): exit code 130 and one line, no traceback."""
    import lipmjax.app.sweep_cli as sweep_cli

    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(sweep_cli, "cmd_plot", interrupted)
    assert cli.main(["plot", "anywhere"]) == 130
    err = capsys.readouterr().err
    assert "lipmjax: interrupted" in err and "Traceback" not in err


# ------------------------------------------------------------------------ model gap

def _as_rigid(src: Path, dst: Path, shift: float = 0.0) -> Path:
    """A copy of a point-mass sweep folder labelled as its rigid-body twin (backend mjx), its
    magnitudes shifted by ``shift`` [N]: a gap pair without an MJX compilation."""
    shutil.copytree(src, dst)
    manifest = json.loads((dst / "manifest.json").read_text())
    manifest["config"]["sweep"]["backend"] = "mjx"
    (dst / "manifest.json").write_text(json.dumps(manifest))
    if shift:
        df = pd.read_parquet(dst / "results.parquet")
        df["magnitude"] += shift
        df.to_parquet(dst / "results.parquet", index=False)
    return dst


def test_gap_refuses_pairs_that_compare_nothing(tiny_run, tmp_path, capsys):
    """Two point-mass sweeps with shifted magnitude grids used to "agree on 86.9 %" under the
    title "identical pushes", the same sweep twice on 100 %: the gap now checks the backends
    (and their order) and every push column, row by row."""
    _, pm = tiny_run
    rigid = _as_rigid(pm, tmp_path / "rigid")
    shifted = _as_rigid(pm, tmp_path / "shifted", shift=5.0)
    twin = tmp_path / "twin"
    shutil.copytree(pm, twin)
    gap = str(tmp_path / "gap")
    for pair, msg in (((pm, pm), "are the same folder"),
                      ((rigid, pm), "swapped; give the point-mass sweep first"),
                      ((pm, twin), "holds backend 'point_mass', RIGID_DIR"),
                      ((pm, shifted), "the sweeps hold different pushes: magnitude = ")):
        assert cli_main(["gap", str(pair[0]), str(pair[1]), "--out", gap]) == 2, pair
        assert msg in _error(capsys)
    assert not (tmp_path / "gap" / "gap.parquet").exists()
    assert cli_main(["gap", str(pm), str(rigid), "--out", gap]) == 0
    out = capsys.readouterr().out
    assert f"point mass: {pm}; rigid body: {rigid}" in out and "agree on 100.0%" in out


def _with_rules(src: Path, dst: Path, rigid: bool) -> Path:
    """A copy of a point-mass sweep folder with ``landing.target`` as a swept axis: its rows
    once per rule (scenarios renumbered, as a sweep numbers them). ``rigid``: labelled as the
    rigid-body twin, every unpushed row of pedi2's rule marked fallen."""
    shutil.copytree(src, dst)
    manifest = json.loads((dst / "manifest.json").read_text())
    manifest["config"]["axes"]["landing.target"] = ["icp", "regulator_zmp"]
    if rigid:
        manifest["config"]["sweep"]["backend"] = "mjx"
    (dst / "manifest.json").write_text(json.dumps(manifest))
    df = pd.read_parquet(dst / "results.parquet")
    n = int(df["scenario"].max()) + 1
    both = pd.concat([df.assign(**{"landing.target": "icp"}),
                      df.assign(**{"landing.target": "regulator_zmp", "scenario": df["scenario"] + n})],
                     ignore_index=True)
    if rigid:
        both.loc[(both["landing.target"] == "regulator_zmp") & (both["magnitude"] == 0.0),
                 "fell"] = True
    both.to_parquet(dst / "results.parquet", index=False)
    return dst


def test_gap_per_landing_rule(tiny_run, tmp_path, capsys):
    """A swept axis that the gap maps do not plot (here landing.target) gets its own summary,
    maps and agreement lines per value, instead of an average over the rules; the two sweeps
    must hold the same rule row by row."""
    _, done = tiny_run
    pm = _with_rules(done, tmp_path / "pm", rigid=False)
    rigid = _with_rules(done, tmp_path / "rigid", rigid=True)
    out = tmp_path / "gap"
    assert cli_main(["gap", str(pm), str(rigid), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    summary = json.loads((out / "gap_summary.json").read_text())
    df = pd.read_parquet(done / "results.parquet")
    unpushed = int((df["magnitude"] == 0.0).sum()) // 2  # per method
    per_method = len(df) // 2
    flipped = int(((df["magnitude"] == 0.0) & ~df["fell"]).sum()) // 2
    assert flipped > 0 and unpushed > 0
    rules = {entry["where"]["landing.target"]: entry for entry in summary["groups"]}
    assert sorted(rules) == ["icp", "regulator_zmp"]
    for method in ("previous", "proposed"):
        assert rules["icp"][method]["agree"] == 1.0
        assert rules["icp"][method]["n"] == per_method
        assert rules["regulator_zmp"][method]["n"] == per_method
        assert rules["regulator_zmp"][method]["only point mass recovers"] == flipped
        assert rules["regulator_zmp"][method]["agree"] == pytest.approx(
            1 - flipped / per_method)
        assert summary[method]["n"] == 2 * per_method  # the whole sweep, as before
    assert "landing.target=regulator_zmp:  previous: labels agree on" in text
    assert "gap maps per value of landing.target (2 groups)" in text
    for rule in ("icp", "regulator_zmp"):  # one duration: the onset map only (impulse: as many values as magnitude)
        assert (out / f"gap_onset_impulse_landing.target{rule}.png").stat().st_size > 5000
    assert not (out / "gap_onset_impulse.png").exists()  # no map averaged over the rules
    assert (out / "agreement.png").stat().st_size > 5000
    assert "landing.target" in pd.read_parquet(out / "gap.parquet")
    # the rules swapped in the rigid-body table: not the same pushes
    table = pd.read_parquet(rigid / "results.parquet")
    table["landing.target"] = table["landing.target"].map(
        {"icp": "regulator_zmp", "regulator_zmp": "icp"})
    table.to_parquet(rigid / "results.parquet", index=False)
    assert cli_main(["gap", str(pm), str(rigid), "--out", str(tmp_path / "g2")]) == 2
    assert "the sweeps hold different pushes: landing.target = 'icp' in the point-mass table " \
        "and 'regulator_zmp' in the rigid-body table" in _error(capsys)


# ---------------------------------------------------------------------- report stage

def test_a_failed_report_leaves_stage_report_and_plot_redraws(tiny_run, tmp_path, capsys,
                                                             monkeypatch):
    """A figure that cannot be drawn after the work: exit 1 with a message and the redraw
    command, the manifest at stage 'report' (not 'finished'), summary.csv written;
    `lipmjax plot` redraws and finishes it."""
    from lipmjax.viz import figure_pool

    cfg, done = tiny_run
    out = tmp_path / "again"
    shutil.copytree(done, out)  # every chunk done: the re-run writes the tables and the report

    def broken(*args, **kwargs):
        raise ValueError("a figure that cannot be drawn")

    real = figure_pool.draw
    monkeypatch.setattr(figure_pool, "draw", broken)
    assert cli_main(["sweep", str(cfg), "--out", str(out), "--no-progress",
                     "--set", "plot.formats=[\"png\"]"]) == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err and "the report stage failed" in err
    assert f"redraw with `lipmjax plot {out}`" in err
    assert json.loads((out / "manifest.json").read_text())["stage"] == "report"
    assert (out / "summary.csv").exists()
    monkeypatch.setattr(figure_pool, "draw", real)
    assert cli_main(["plot", str(out)]) == 0
    assert json.loads((out / "manifest.json").read_text())["stage"] == "finished"
    assert list(out.glob("map_*.png"))
