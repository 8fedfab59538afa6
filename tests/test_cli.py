"""The ``u2dmarkov`` command as people run it: every subcommand runs, --help and --version
work and stay light, outputs are checked before the work, concurrent and interrupted runs
leave whole files, and every bad input is one line on stderr with exit status 2."""
import gzip
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pandas as pd
import pytest

from u2dmarkov.cli import chain as chain_cli, main as cli, maps as maps_cli
from u2dmarkov.util.files import TABLE_DIGITS

SUBCOMMANDS = list(cli.COMMANDS)
#: Subprocess tests wait at most this long [s] for a child (imports take ~1-2 s here).
TIMEOUT = 120
PNG_MAGIC, PNG_END = b"\x89PNG\r\n\x1a\n", b"IEND\xaeB`\x82"


def run(argv, capsys):
    """``cli.main(argv)`` -> (status, stdout, stderr); argparse's --help exits via SystemExit."""
    try:
        code = cli.main(argv)
    except SystemExit as exc:
        code = exc.code
    out = capsys.readouterr()
    return code, out.out, out.err


def command(*argv):
    """The ``u2dmarkov`` command line, as a subprocess argument list."""
    return [sys.executable, "-m", "u2dmarkov", *argv]


def assert_one_line_usage_error(code, err, *fragments):
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("u2dmarkov") and "error" in lines[0]
    assert "Traceback" not in err
    for f in fragments:
        assert f in lines[0], (f, lines[0])


def assert_whole_png(path):
    data = path.read_bytes()
    assert data.startswith(PNG_MAGIC) and data.endswith(PNG_END), path


def leftovers(folder):
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".tmp"))


# --------------------------------------------------------------------------- help, version
@pytest.mark.parametrize("cmd", [[]] + [[c] for c in SUBCOMMANDS])
def test_help_exits_0(cmd, capsys):
    code, out, _ = run(cmd + ["--help"], capsys)
    assert code == 0 and "usage: u2dmarkov" in out


def test_version(capsys):
    import u2dmarkov

    code, out, _ = run(["--version"], capsys)
    assert code == 0 and out.strip() == f"u2dmarkov {u2dmarkov.__version__}"


#: Modules the parser must not import: drawing and the learning stack.
#: What building the parser must not import: plotting, the learning stack (the game, the
#: learners, the runs, the results), the compiled kernels (numba) and the scientific stack
#: beyond NumPy; a name covers its submodules.
HEAVY = ("matplotlib", "torch", "numba", "scipy", "pandas", "gymnasium", "u2dmarkov.markov",
         "u2dmarkov.game", "u2dmarkov.learn", "u2dmarkov.runs", "u2dmarkov.results")


def test_building_the_parser_imports_nothing_heavy():
    """``u2dmarkov --help`` and ``u2dmarkov CMD --help`` import neither matplotlib nor the
    learning stack: checked in a fresh interpreter by inspecting ``sys.modules``."""
    code = ("import sys\nfrom u2dmarkov.cli import main as cli\nbad = {}\n"
            f"for argv in {[['--help']] + [[c, '--help'] for c in SUBCOMMANDS]!r}:\n"
            "    try:\n        cli.main(argv)\n    except SystemExit:\n        pass\n"
            f"    bad[' '.join(argv)] = sorted(m for m in sys.modules if any(m == h or "
            f"m.startswith(h + '.') for h in {HEAVY!r}))\n"
            "print('RESULT', __import__('json').dumps(bad))\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=TIMEOUT)
    assert r.returncode == 0, r.stderr
    bad = json.loads(r.stdout.split("RESULT", 1)[1])
    assert set(bad) == {"--help"} | {f"{c} --help" for c in SUBCOMMANDS}
    assert all(v == [] for v in bad.values()), bad


# --------------------------------------------------------------------------- map / switching
def test_map_writes_png_and_compact_table(tmp_path, capsys):
    code, out, _ = run(["map", "--grid", "9", "--n-uavs", "3", "--out", str(tmp_path),
                        "--name", "m", "--quiet", "--device", "-100,50"], capsys)
    assert code == 0
    assert_whole_png(tmp_path / "m.png")
    df = pd.read_csv(tmp_path / "m.csv.gz")                  # pandas reads it directly
    assert len(df) == 49 and "points in the cell" in out and "U2D" in out
    text = gzip.decompress((tmp_path / "m.csv.gz").read_bytes()).decode()
    digits = max(len(t.lstrip("-").replace(".", "").split("e")[0].lstrip("0"))
                 for line in text.splitlines()[1:] for t in line.split(",")
                 if t.replace(".", "").replace("-", "").replace("e", "").isdigit())
    assert digits <= TABLE_DIGITS
    assert leftovers(tmp_path) == []


def test_map_with_its_defaults_says_that_competition_makes_it_all_failure(tmp_path, capsys,
                                                                          monkeypatch):
    """With the map's defaults (N = 10, K = 2) every point is failure: ``map`` says so on
    stdout and over the figure's legend, naming --n-uavs 1 (the paper's Fig. 9(a)); a UAV
    alone gets no such note."""
    from u2dmarkov.results import plotting

    notes, save = [], plotting.save_figure

    def spy(fig, *args, **kwargs):
        legend = fig.legends[0]
        notes.append(legend.get_title().get_text())
        return save(fig, *args, **kwargs)

    monkeypatch.setattr(plotting, "save_figure", spy)
    code, out, _ = run(["map", "--grid", "9", "--out", str(tmp_path), "--quiet"], capsys)
    assert code == 0
    assert "failure   dominates 100.0 %" in out
    note = [line for line in out.splitlines() if line.startswith("note:")]
    assert len(note) == 1 and "failure everywhere" in note[0] and "--n-uavs 1" in note[0]
    assert "Fig. 9(a)" in note[0]
    assert "Failure everywhere" in notes[-1] and "n_uavs = 1" in notes[-1]
    code, out, _ = run(["map", "--grid", "9", "--n-uavs", "1", "--out", str(tmp_path),
                        "--quiet"], capsys)
    assert code == 0 and "note:" not in out and notes[-1] == ""


def test_map_scenario_toml_and_override(tmp_path, capsys):
    sc = tmp_path / "s.toml"
    sc.write_text('grid = 7\ndevice = [100, 0]\n[params]\nn_uavs = 2\nr_th = 1.5\n')
    code, out, _ = run(["map", "--scenario", str(sc), "--grid", "5", "--out", str(tmp_path),
                        "--quiet"], capsys)
    assert code == 0 and out.startswith("5x5 map")          # command line wins
    assert len(pd.read_csv(tmp_path / "map.csv.gz")) == 13   # 5x5 grid: 13 points in the disc


def test_switching_one_device(capsys):
    code, out, _ = run(["switching", "--device", "-350,-150", "--samples", "6"], capsys)
    assert code == 0 and "switching point at L_2D" in out


def test_switching_map(tmp_path, capsys):
    code, out, _ = run(["switching", "--grid", "3", "--samples", "5", "--out", str(tmp_path),
                        "--quiet"], capsys)
    assert code == 0 and len(pd.read_csv(tmp_path / "switching.csv")) > 0
    assert_whole_png(tmp_path / "switching.png")
    assert "devices" in out


# --------------------------------------------------------------------------- chain
def test_chain_given_pu_pc(capsys):
    code, out, _ = run(["chain", "--pu", "[[0.3, 0.6]]", "--pc", "[[0.1, 0.2]]",
                        "--n-subchannels", "1"], capsys)
    assert code == 0
    # the chain's doctest: only UAV 1 (the second) is served; p^u_ts = (0, 0.6), p_tf = (1, 0.2)
    rows = [l.split() for l in out.splitlines() if l.strip().startswith(("0 ", "1 "))]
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


# --------------------------------------------------------------------------- bad input
def _tiny_json(n_frames, n_uavs, value=0.1):
    return json.dumps([[value] * n_uavs] * n_frames)


def _random_json(n_frames, n_uavs, seed):
    """Per-frame probabilities in [0, 0.4) that change the ranking every frame (the case
    whose reachable pending sets grow like 2^(K t): v0.1.0 ran 9 s and 660 MB at 15 x 20)."""
    import numpy as np
    return json.dumps((np.random.default_rng(seed).random((n_frames, n_uavs)) * 0.4)
                      .round(3).tolist())


@pytest.mark.parametrize("argv, fragment", [
    (["map", "--rice-k-dbx", "3"], "unrecognized"),              # unknown Params field
    (["map", "--altitude", "-5", "--grid", "5"], "altitude"),     # negative altitude
    (["map", "--n-uavs", "0", "--grid", "5"], "n_uavs"),          # invalid Params value
    (["map", "--fading", "weird"], "invalid choice"),             # bad choice
    (["reproduce", "--quick"], "invalid choice"),                 # not a library command
    (["chain", "--pu", "[[0.9]]", "--pc", "[[0.5]]"], ""),        # PU + PC > 1
    (["chain", "--pu", "[[0.3"], "JSON"),                        # malformed JSON
    (["switching", "--device", "1,2,3,4"], "X,Y"),               # malformed point
    (["map", "--device", "nan,0"], "X,Y"),                       # not a finite point
    ([], "give a command"),                                      # no command
    # sizes beyond the stated limits
    # (the limit, and why it is there)
    (["map", "--grid", str(maps_cli.MAX_MAP_GRID + 1)],
     f"--grid must be an integer in [3, {maps_cli.MAX_MAP_GRID}] (786 000 points"),
    (["switching", "--grid", str(maps_cli.MAX_SWITCH_GRID + 1)],
     f"in [2, {maps_cli.MAX_SWITCH_GRID}] (31 000 devices"),
    (["switching", "--samples", str(maps_cli.MAX_SAMPLES + 1)],
     f"in [3, {maps_cli.MAX_SAMPLES}] (the scan only brackets"),
    (["chain", "--pu", _tiny_json(chain_cli.MAX_FRAMES + 1, 1), "--pc",
      _tiny_json(chain_cli.MAX_FRAMES + 1, 1)], f"at most {chain_cli.MAX_FRAMES}"),
    # a runaway chain: refused by the library's work budget (inner.CHAIN_MAX_WORK)
    (["chain", "--pu", _random_json(15, 20, 0), "--pc", _random_json(15, 20, 1)],
     "max_work"),
    (["chain", "--uav", "0,0,100", "--dev", "0,10", "--t-trans", "300"], "frames"),
    # devices and targets outside the cell
    (["map", "--device", "600,0"], "outside the cell"),
    (["map", "--target", "0,-501"], "outside the cell"),
    (["map", "--device", "300,0", "--cell-radius", "200"], "outside the cell"),
    (["switching", "--device", "-450,-300"], "outside the cell"),
    (["chain", "--uav", "0,0,100", "--dev", "700,0"], "outside the cell"),
    # --name cannot leave --out
    (["map", "--name", "../escape"], "--name"),
    (["map", "--name", "sub/x"], "--name"),
    (["map", "--name", ".."], "--name"),
    (["switching", "--name", "/abs"], "--name"),
])
def test_bad_arguments_one_line_exit_2(argv, fragment, tmp_path, capsys):
    one_device = argv[:1] == ["switching"] and "--device" in argv     # writes no file
    if argv and argv[0] in ("map", "switching") and "--out" not in argv and not one_device:
        argv = argv + ["--out", str(tmp_path / "o"), "--quiet"]
    code, _, err = run(argv, capsys)
    assert_one_line_usage_error(code, err, fragment)
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())


@pytest.mark.parametrize("content,suffix,needle", [
    ('{"grid": 5, "colour": "red"}', ".json", "unknown key"),
    ('{"grid": 5, "params": {"not_a_field": 1}}', ".json", "unknown Params field"),
    ('{"grid": 5,', ".json", "not valid JSON"),
    ('grid = = 5', ".toml", "not valid TOML"),
    ('{"grid": "many"}', ".json", ": grid must be an integer in [3, 1001], got 'many'"),
    ('{"name": "../up"}', ".json", ": name must be a file stem"),
    ('grid: 5', ".yaml", "must end in .json or .toml"),
    (b'{"grid": 5, "name": "caf\xe9"}', ".json", "is not UTF-8"),
    (b'\xff\xfegrid = 5', ".toml", "is not UTF-8"),
])
def test_bad_scenario_files(tmp_path, capsys, content, suffix, needle):
    sc = tmp_path / f"s{suffix}"
    if isinstance(content, bytes):
        sc.write_bytes(content)
    else:
        sc.write_text(content)
    code, _, err = run(["map", "--scenario", str(sc), "--out", str(tmp_path)], capsys)
    assert_one_line_usage_error(code, err, needle)
    if "UTF-8" in needle or needle.startswith(":"):
        assert str(sc) in err                                    # names the file


def test_bad_out_is_found_before_any_work(tmp_path, capsys, monkeypatch):
    """A file-shaped, uncreatable or unwritable --out, or an output name taken by a folder,
    is one line and exit 2 before the map is computed."""
    import u2dmarkov.markov.maps as maps

    monkeypatch.setattr(maps, "plane_map", lambda *a, **k: pytest.fail("work before check"))
    f = tmp_path / "a_file"
    f.write_text("x")
    cases = [(str(f), "is a file"), (str(f / "sub"), "cannot be created")]
    if os.path.isdir("/proc/self"):              # a folder nobody can create files in
        cases.append(("/proc/self", "not writable"))
    taken = tmp_path / "taken"
    (taken / "map.png").mkdir(parents=True)      # the PNG's name is a folder
    cases.append((str(taken), "not a regular file"))
    for out, needle in cases:
        code, _, err = run(["map", "--grid", "5", "--out", out, "--quiet"], capsys)
        assert_one_line_usage_error(code, err, "--out", needle)


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_read_only_out(tmp_path, capsys):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        code, _, err = run(["map", "--grid", "5", "--out", str(ro), "--quiet"], capsys)
        assert_one_line_usage_error(code, err, "not writable")
    finally:
        ro.chmod(0o755)


@pytest.mark.parametrize("argv", [["map", "--altitude", "-5"],
                                  ["chain", "--pu", "[[0.9]]", "--pc", "[[0.5]]"]])
def test_subprocess_bad_arguments(argv, tmp_path):
    r = subprocess.run(command(*argv), capture_output=True, text=True, timeout=TIMEOUT,
                       cwd=tmp_path)
    assert_one_line_usage_error(r.returncode, r.stderr)


def test_subprocess_chain_ok():
    r = subprocess.run(command("chain", "--matrix"), capture_output=True, text=True,
                       timeout=TIMEOUT)
    assert r.returncode == 0 and "(0,0,0) ->" in r.stdout


# --------------------------------------------------------------------------- pipes, signals
def test_broken_pipe_is_one_line_exit_2():
    """Output into a pipe whose reader has gone: one line on stderr, exit 2, no traceback
    (and no 'Exception ignored' at interpreter exit)."""
    read_end, write_end = os.pipe()
    os.close(read_end)                                    # the reader is gone already
    try:
        r = subprocess.run(command("chain", "--matrix"), stdout=write_end,
                           stderr=subprocess.PIPE, text=True, timeout=TIMEOUT)
    finally:
        os.close(write_end)
    assert_one_line_usage_error(r.returncode, r.stderr, "broken pipe")


def test_pipe_into_head_as_written_in_a_shell():
    """``u2dmarkov chain --matrix | head -1``: the first line arrives, nothing else is
    printed but at most the one-line error."""
    cmd = " ".join(f"'{c}'" for c in command("chain", "--matrix")) + " | head -1"
    r = subprocess.run(["bash", "-c", cmd], capture_output=True, text=True, timeout=TIMEOUT)
    assert r.stdout.startswith("inner chain: N = 3") and len(r.stdout.splitlines()) == 1
    assert "Traceback" not in r.stderr and "Exception ignored" not in r.stderr
    assert len(r.stderr.strip().splitlines()) <= 1


def _wait_for(proc, needle, timeout=TIMEOUT):
    """Read the child's stderr until ``needle`` appears (e.g. its progress bar)."""
    seen, t0 = b"", time.monotonic()
    while needle not in seen:
        chunk = os.read(proc.stderr.fileno(), 4096)
        if not chunk or time.monotonic() - t0 > timeout:
            raise AssertionError(f"never saw {needle!r}: {seen[-500:]!r}")
        seen += chunk
    return seen


def test_ctrl_c_exits_130_and_leaves_no_temp(tmp_path):
    out = tmp_path / "o"
    p = subprocess.Popen(command("map", "--grid", "401", "--out", str(out)),
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    _wait_for(p, b"mode probabilities")                   # the work (and its bar) has begun
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=TIMEOUT)
    assert p.returncode == 130, err
    assert err.decode().strip().splitlines()[-1] == "u2dmarkov: interrupted"
    assert b"Traceback" not in err
    assert leftovers(out) == []


def test_temps_of_a_killed_writer_are_removed_by_the_next_run(tmp_path):
    """kill -9 in the middle of a write leaves its temp file; the next command writing into
    that folder removes it (and leaves a live writer's temp file alone)."""
    out = tmp_path / "o"
    out.mkdir()
    writer = ("import sys, time\nfrom u2dmarkov.util.files import atomic_writer\n"
              "with atomic_writer(sys.argv[1]) as tmp:\n"
              "    tmp.write_bytes(b'half a file')\n    print('ready', flush=True)\n"
              "    time.sleep(600)\n")
    procs = [subprocess.Popen([sys.executable, "-c", writer, str(out / "map.png")],
                              stdout=subprocess.PIPE) for _ in range(2)]
    for p in procs:
        assert p.stdout.readline().strip() == b"ready"
    assert len(leftovers(out)) == 2
    procs[0].kill()                                       # SIGKILL: no cleanup possible
    procs[0].wait(timeout=TIMEOUT)
    live = [n for n in leftovers(out) if f".{procs[1].pid}." in n]
    r = subprocess.run(command("map", "--grid", "5", "--out", str(out), "--quiet"),
                       capture_output=True, text=True, timeout=TIMEOUT)
    assert r.returncode == 0, r.stderr
    assert leftovers(out) == live                          # the dead one's file is gone
    procs[1].kill()
    procs[1].wait(timeout=TIMEOUT)
    assert_whole_png(out / "map.png")


def test_concurrent_writers_leave_whole_files(tmp_path):
    """Three processes writing the same --out at once: every file is whole (last writer
    wins), no temp file is left."""
    out = tmp_path / "o"
    procs = [subprocess.Popen(command("map", "--grid", "41", "--n-uavs", "2", "--out",
                                      str(out), "--quiet", "--seed", str(k)),
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE)
             for k in range(3)]
    for p in procs:
        _, err = p.communicate(timeout=TIMEOUT)
        assert p.returncode == 0, err
    assert_whole_png(out / "map.png")
    df = pd.read_csv(out / "map.csv.gz")
    assert len(df) == 1257 and np.isfinite(df.u2d).all()    # 41x41 grid: 1257 in the disc
    assert leftovers(out) == []


def test_a_local_folder_named_analysis_does_not_matter(tmp_path):
    """The library never imports the reproduction layer: a folder ``analysis/`` (here one
    that fails on import) in the current directory changes nothing."""
    (tmp_path / "analysis").mkdir()
    (tmp_path / "analysis" / "__init__.py").write_text("raise ImportError('not ours')\n")
    r = subprocess.run(command("map", "--grid", "5", "--out", "o", "--quiet"), cwd=tmp_path,
                       capture_output=True, text=True, timeout=TIMEOUT)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "o" / "map.png").is_file()
