"""The ``u2dmarkov`` command: every subcommand runs, --help works, bad arguments exit 2."""
import json
import subprocess
import sys

import pytest

from u2dmarkov import cli

SUBCOMMANDS = list(cli.COMMANDS)


def run(argv, capsys):
    """``cli.main(argv)`` -> (status, stdout, stderr); argparse's --help exits via SystemExit."""
    try:
        code = cli.main(argv)
    except SystemExit as exc:
        code = exc.code
    out = capsys.readouterr()
    return code, out.out, out.err


def assert_one_line_usage_error(code, err):
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("u2dmarkov") and "error" in lines[0]
    assert "Traceback" not in err


@pytest.mark.parametrize("cmd", [[]] + [[c] for c in SUBCOMMANDS])
def test_help_exits_0(cmd, capsys):
    code, out, _ = run(cmd + ["--help"], capsys)
    assert code == 0 and "usage: u2dmarkov" in out


def test_map_writes_png_csv(tmp_path, capsys):
    code, out, _ = run(["map", "--grid", "9", "--n-uavs", "3", "--out", str(tmp_path),
                        "--name", "m", "--quiet", "--device", "-100,50"], capsys)
    assert code == 0
    assert (tmp_path / "m.png").exists() and (tmp_path / "m.csv").exists()
    assert "points in the cell" in out and "U2D" in out


def test_map_scenario_toml_and_override(tmp_path, capsys):
    sc = tmp_path / "s.toml"
    sc.write_text('grid = 7\ndevice = [100, 0]\n[params]\nn_uavs = 2\nr_th = 1.5\n')
    code, out, _ = run(["map", "--scenario", str(sc), "--grid", "5", "--out", str(tmp_path),
                        "--quiet"], capsys)
    assert code == 0 and out.startswith("5x5 map")          # command line wins
    import pandas as pd
    assert len(pd.read_csv(tmp_path / "map.csv")) == 13      # 5x5 grid: 13 points in the disc


def test_switching_one_device(capsys):
    code, out, _ = run(["switching", "--device", "-350,-150", "--samples", "6"], capsys)
    assert code == 0 and "switching point at L_2D" in out


def test_switching_map(tmp_path, capsys):
    code, out, _ = run(["switching", "--grid", "3", "--samples", "5", "--out", str(tmp_path),
                        "--quiet"], capsys)
    assert code == 0 and (tmp_path / "switching.csv").exists()
    assert "devices" in out


def test_chain_given_pu_pc(capsys):
    code, out, _ = run(["chain", "--pu", "[[0.3, 0.6]]", "--pc", "[[0.1, 0.2]]",
                        "--n-subchannels", "1"], capsys)
    assert code == 0
    # the chain's doctest: only UAV 2 is served; p^u_ts = (0, 0.6), p_tf = (1, 0.2)
    rows = [l.split() for l in out.splitlines() if l.strip().startswith(("1 ", "2 "))]
    assert rows[0][-3:] == ["0.000000", "0.000000", "1.000000"]
    assert rows[1][-3:] == ["0.600000", "0.200000", "0.200000"]


def test_chain_matrix_prints_labels(capsys):
    code, out, _ = run(["chain", "--matrix"], capsys)
    assert code == 0
    assert "(0,0,0) -> (0,0,0): 0.2, (0,1,0): 0.5, (0,2,0): 0.3" in out
    assert out.count("frame ") == 2


def test_chain_geometry(capsys):
    code, out, _ = run(["chain", "--uav", "-350,-150,100", "--dev", "-350,-150",
                        "--uav", "0,0,100", "--dev", "200,100"], capsys)
    assert code == 0 and "N = 2 UAVs" in out


@pytest.mark.parametrize("argv", [
    ["map", "--rice-k-dbx", "3"],                   # unknown Params field
    ["map", "--altitude", "-5", "--grid", "5"],      # negative altitude
    ["map", "--n-uavs", "0", "--grid", "5"],         # invalid Params value
    ["map", "--fading", "weird"],                    # bad choice
    ["reproduce", "--quick"],                        # not a library command any more
    ["chain", "--pu", "[[0.9]]", "--pc", "[[0.5]]"],  # PU + PC > 1
    ["chain", "--pu", "[[0.3"],                      # malformed JSON
    ["switching", "--device", "1,2,3,4"],           # malformed point
    [],                                             # no command
])
def test_bad_arguments_one_line_exit_2(argv, capsys):
    code, _, err = run(argv, capsys)
    assert_one_line_usage_error(code, err)


@pytest.mark.parametrize("content,suffix,needle", [
    ('{"grid": 5, "colour": "red"}', ".json", "unknown key"),
    ('{"grid": 5, "params": {"not_a_field": 1}}', ".json", "unknown Params field"),
    ('{"grid": 5,', ".json", "not valid JSON"),
    ('grid = = 5', ".toml", "not valid TOML"),
    ('{"grid": "many"}', ".json", "grid must be int"),
    ('grid: 5', ".yaml", "must end in .json or .toml"),
])
def test_bad_scenario_files(tmp_path, capsys, content, suffix, needle):
    sc = tmp_path / f"s{suffix}"
    sc.write_text(content)
    code, _, err = run(["map", "--scenario", str(sc), "--out", str(tmp_path)], capsys)
    assert_one_line_usage_error(code, err)
    assert needle in err


@pytest.mark.parametrize("argv", [["map", "--altitude", "-5"],
                                  ["chain", "--pu", "[[0.9]]", "--pc", "[[0.5]]"]])
def test_subprocess_bad_arguments(argv):
    r = subprocess.run([sys.executable, "-m", "u2dmarkov", *argv], capture_output=True,
                       text=True, timeout=120)
    assert_one_line_usage_error(r.returncode, r.stderr)


def test_subprocess_chain_ok():
    r = subprocess.run([sys.executable, "-m", "u2dmarkov", "chain", "--matrix"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "(0,0,0) ->" in r.stdout
