"""Issue 15, classes 3 and 7 (outside the sweep): every size has a stated limit and is
refused before any work; failures of the system and odd inputs are one line; every error
line starts ``u2dmarkov: error:``; options a command would ignore are refused.

Refusals are shown to come before the work by making the work itself fail the test (a
monkeypatched environment, map or simulation), never by timing them.
"""
import errno
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from u2dmarkov import Params
from u2dmarkov.cli import main as cli

TINY = ["--n-uavs", "2", "--cell-radius", "60", "--max-cycles", "5", "--quiet"]
TIMEOUT = 300


def run(argv, capsys):
    try:
        code = cli.main(argv)
    except SystemExit as exc:
        code = exc.code
    out = capsys.readouterr()
    return code, out.out, out.err


def one_line(code, err, status, *fragments):
    lines = err.strip().splitlines()
    assert code == status and len(lines) == 1, (code, err)
    assert lines[0].startswith("u2dmarkov: error: ") and "Traceback" not in err, err
    for f in fragments:
        assert f in lines[0], (f, lines[0])
    return lines[0]


def _no_env(monkeypatch):
    from u2dmarkov.game import env

    monkeypatch.setattr(env.LatticeEnv, "__init__",
                        lambda *a, **k: pytest.fail("the environment was built"))


# --------------------------------------------------------------------------- class 3
@pytest.mark.parametrize("argv, fragment", [
    (["--algo", "dqn", "--episodes", "1", "--n-uavs", "100000"],
     "--n-uavs must be an integer in [1, 100] (TRAIN_MAX_UAVS"),
    (["--algo", "pg", "--episodes", "1", "--n-uavs", "101"], "TRAIN_MAX_UAVS"),
    (["--algo", "dqn", "--episodes", "1", "--n-uavs", "2", "--max-cycles", "1000000000"],
     "--max-cycles must be an integer in [1, 1000] (TRAIN_MAX_CYCLES"),
    (["--algo", "iql", "--episodes", "1000000000", "--n-uavs", "2"],
     "--episodes must be at most 50000000 environment steps for 2 UAVs (TRAIN_MAX_UAV_STEPS"),
    (["--algo", "vdn", "--budget", "60000000", "--n-uavs", "2"], "--budget must be at most"),
    (["--algo", "vi", "--episodes", "1000000", "--n-uavs", "2"],
     "--episodes must be an integer in [1, 1000] (SOLVE_MAX_ROUNDS"),
    (["--algo", "vi", "--episodes", "1", "--n-uavs", "2", "--max-cycles", "5000"],
     "TRAIN_MAX_CYCLES"),
])
def test_train_sizes_are_refused_before_the_environment(argv, fragment, tmp_path, capsys,
                                                       monkeypatch):
    _no_env(monkeypatch)
    out = tmp_path / "out"
    code, _, err = run(["train", *argv, "--out", str(out), "--quiet"], capsys)
    one_line(code, err, 2, fragment)
    assert not out.exists()


def test_train_library_bounds_the_same_sizes():
    from u2dmarkov.game.env import LatticeEnv
    from u2dmarkov.learn import training

    env = LatticeEnv.random(Params(n_uavs=2, cell_radius=60.0), seed=0, max_cycles=5)
    with pytest.raises(ValueError, match="budget must be at most 50000000"):
        training.train("iql", env, 10 ** 9, 0)
    env.max_cycles = 10 ** 6
    with pytest.raises(ValueError, match=r"env.max_cycles must be an integer in \[1, 1000\]"):
        training.train("iql", env, 10, 0)
    with pytest.raises(ValueError, match="max_rounds must be an integer in"):
        training.solve_exact(env, 10 ** 6)


@pytest.mark.parametrize("argv, fragment", [
    (["--n-uavs", "100000000"], "N - 1 = 99,999,999 other UAVs"),
    (["--n-uavs", "3", "--t-trans", "2000"], "MAP_MAX_WORK"),
    (["--n-uavs", "30", "--n-subchannels", "6", "--t-trans", "8", "--grid", "21"],
     "CHAIN_MAX_WORK"),
])
def test_map_sizes_are_refused_before_any_work(argv, fragment, tmp_path, capsys,
                                              monkeypatch):
    import u2dmarkov.markov.maps as maps

    monkeypatch.setattr(maps, "plane_map", lambda *a, **k: pytest.fail("the map was computed"))
    out = tmp_path / "out"
    code, _, err = run(["map", *argv, "--out", str(out), "--quiet"], capsys)
    one_line(code, err, 2, fragment)
    assert not out.exists()


def test_the_map_library_refuses_before_the_other_uavs(monkeypatch):
    import u2dmarkov.markov.maps as maps

    monkeypatch.setattr(maps, "_others", lambda *a, **k: pytest.fail("work was done"))
    for fn in (maps.plane_map, maps.line_map):
        with pytest.raises(ValueError, match="MAP_MAX_WORK"):
            fn(params=Params(n_uavs=10 ** 8), grid=5)


@pytest.mark.parametrize("n_others, k, t_t", [(0, 1, 3), (1, 1, 2), (2, 2, 3), (4, 2, 3),
                                             (5, 3, 2), (6, 2, 4), (3, 1, 5)])
def test_the_map_work_counts_at_least_the_chains_branches(n_others, k, t_t):
    """map_work's count of the focal chain's branches bounds the kernel's own counter (it
    is what lets the work be refused before the chain runs): the kernel never refuses a
    budget of that many branches, on random hovering probabilities."""
    from u2dmarkov.markov.focal import focal_absorption_kernel
    from u2dmarkov.markov.mapwork import _hover_chain_size

    _, branches = _hover_chain_size(n_others, k, t_t, 10 ** 12)
    rng = np.random.default_rng(n_others * 100 + k * 10 + t_t)
    n = n_others + 1
    p = rng.uniform(0, 0.5, (2, 1, n))
    tu, tc = np.tile(p[0], (t_t, 1)), np.tile(p[1], (t_t, 1))
    b = 7
    fu = np.tile(rng.uniform(0, 0.5, (b, 1)), (1, t_t))
    fc = np.tile(rng.uniform(0, 0.5, (b, 1)), (1, t_t))
    focal_absorption_kernel(fu, fc, tu, tc, fu + fc, tu + tc, k, 0, max(branches, 1))
    if branches > 1:
        with pytest.raises(ValueError, match="max_work"):
            focal_absorption_kernel(fu, fc, tu, tc, np.ones_like(fu), np.zeros_like(tu), k,
                                    0, 0)


def test_monte_carlo_runs_are_bounded_before_any_draw(monkeypatch):
    from u2dmarkov.markov import simulate

    monkeypatch.setattr(simulate, "_protocol_runs", lambda *a, **k: pytest.fail("drawn"))
    monkeypatch.setattr(simulate, "_simulate_runs", lambda *a, **k: pytest.fail("drawn"))
    p = Params(n_uavs=2, n_subchannels=1)
    uav = [[-350, -150, 100], [200, 100, 100]]
    geo = (uav, uav, [[-350, -150, 0], [200, 100, 0]], [[50, -200, 0], [200, 100, 0]], p)
    with pytest.raises(ValueError, match=r"n_runs must be at most 1,250,000,000 for N = 2 "
                                         r"UAVs over 4 frames \(SIMULATE_MAX_DRAWS"):
        simulate.simulate_protocol(*geo, 10 ** 12, 0)
    with pytest.raises(ValueError, match="PROTOCOL_MAX_CHUNK_CELLS"):
        simulate.simulate_protocol(*geo, 10, 0, chunk=10 ** 12)
    with pytest.raises(ValueError, match="SIMULATE_MAX_DRAWS"):
        simulate.simulate_chain([[0.3, 0.6]], [[0.1, 0.2]], 1, 10 ** 12, 0)


# --------------------------------------------------------------------------- class 7
def _unshare_prefix(tmp_path):
    """A command prefix that runs in a private mount namespace where ``tmp_path / "small"``
    is a 256 kB tmpfs, or None where the system does not allow it."""
    mnt = tmp_path / "small"
    mnt.mkdir()
    if shutil.which("unshare") is None:
        return None
    for unshare in (["unshare", "-m"], ["unshare", "-r", "-m"]):
        probe = subprocess.run([*unshare, "sh", "-c", f"mount -t tmpfs -o size=256k tmpfs "
                                f"{mnt} && touch {mnt}/x"], capture_output=True)
        if probe.returncode == 0:
            return [*unshare, "sh", "-c", f'mount -t tmpfs -o size=256k tmpfs {mnt} && '
                    f'exec "$@"', "sh"]
    return None


def test_a_full_disk_during_train_is_one_line(tmp_path):
    """The disk fills at the first checkpoint (a 256 kB tmpfs in a private mount
    namespace): one line naming the file, exit status 1, no temporary file left."""
    prefix = _unshare_prefix(tmp_path)
    if prefix is None:
        pytest.skip("no private mount namespace here (unshare -m and unshare -r -m refused): "
                    "cannot simulate a full disk")
    out = tmp_path / "small" / "out"
    r = subprocess.run([*prefix, sys.executable, "-m", "u2dmarkov",
                        "train", "--algo", "dqn", "--episodes", "3", "--hidden", "0",
                        "--checkpoint-every", "1", "--out", str(out), *TINY],
                       capture_output=True, text=True, timeout=TIMEOUT,
                       env=dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path)))
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 1 and len(lines) == 1, r.stderr
    assert lines[0].startswith("u2dmarkov: error: No space left on device [errno 28]")
    assert "checkpoint.npz" in lines[0] and "none was left half-written" in lines[0]


def test_a_full_disk_leaves_no_temporary_file(tmp_path):
    """The same, looking into the folder inside the namespace after the command failed."""
    prefix = _unshare_prefix(tmp_path)
    if prefix is None:
        pytest.skip("no private mount namespace here: cannot simulate a full disk")
    out = tmp_path / "small" / "out"
    script = (f"{sys.executable} -m u2dmarkov train --algo dqn --episodes 2 --hidden 0 "
              f"--checkpoint-every 1 --out {out} {' '.join(TINY)}; echo STATUS=$?; ls -a {out}")
    r = subprocess.run([*prefix, "sh", "-c", script], capture_output=True, text=True,
                       timeout=TIMEOUT, env=dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path)))
    assert "STATUS=1" in r.stdout, (r.stdout, r.stderr)
    listed = r.stdout.split("STATUS=1", 1)[1].split()
    assert not [n for n in listed if n.endswith(".tmp")], listed
    assert "checkpoint.npz" not in listed


@pytest.mark.parametrize("exc, fragment", [
    (MemoryError(), "out of memory (MemoryError)"),
    (RecursionError("maximum recursion depth exceeded"), "too deeply nested"),
    (OSError(errno.EACCES, "Permission denied", "/x/map.png"),
     "Permission denied [errno 13]: '/x/map.png'"),
])
def test_system_failures_are_one_line_exit_1(exc, fragment, tmp_path, capsys, monkeypatch):
    import u2dmarkov.markov.maps as maps

    def fail(*a, **k):
        raise exc
    monkeypatch.setattr(maps, "plane_map", fail)
    code, _, err = run(["map", "--grid", "5", "--out", str(tmp_path), "--quiet"], capsys)
    assert one_line(code, err, 1, fragment)


def test_file_names_fit_the_file_system(tmp_path, capsys):
    """--name of 300 characters, or of 120 two-byte characters, is refused before --out
    is touched; the longest stem allowed writes its files (and their temporary names)."""
    for name in ("a" * 300, "é" * 120):
        out = tmp_path / "o"
        code, _, err = run(["map", "--grid", "3", "--name", name, "--out", str(out), "--quiet"],
                           capsys)
        one_line(code, err, 2, "--name must be at most 227 bytes long")
        assert not out.exists()
    code, _, err = run(["switching", "--grid", "2", "--samples", "3", "--name", "b" * 231,
                        "--out", str(tmp_path / "s"), "--quiet"], capsys)
    one_line(code, err, 2, "--name must be at most 230 bytes")
    code, _, err = run(["map", "--grid", "3", "--n-uavs", "2", "--name", "a" * 227, "--out",
                        str(tmp_path / "m"), "--quiet"], capsys)
    assert code == 0, err
    assert sorted(p.name for p in (tmp_path / "m").iterdir()) == ["a" * 227 + ".csv.gz",
                                                                  "a" * 227 + ".png"]


def test_deeply_nested_json_is_one_line(capsys):
    deep = "[" * 5000 + "]" * 5000
    code, _, err = run(["chain", "--pu", deep, "--pc", "[[0.1]]"], capsys)
    assert one_line(code, err, 2, "chain: argument --pu", "nested more than 64 levels")
    code, _, err = run(["chain", "--pu", '{"a": 1, "a": 2}', "--pc", "[[0.1]]"], capsys)
    assert one_line(code, err, 2, "'a' appears twice")


def test_a_cell_too_large_to_compute_is_refused(tmp_path, capsys):
    out = tmp_path / "o"
    code, _, err = run(["map", "--cell-radius", "1e308", "--out", str(out), "--quiet"], capsys)
    one_line(code, err, 2, "Params.cell_radius must be in (0, 10000]")
    assert not out.exists()


@pytest.mark.parametrize("argv, command", [
    (["map", "--grid"], "map"), (["switching", "--samples", "x"], "switching"),
    (["chain", "--algorithm", "nope"], "chain"), (["train", "--seed"], "train"),
    (["sweep"], "sweep"), (["--nope"], None), (["nope"], None),
])
def test_argparse_errors_start_like_every_error(argv, command, capsys):
    code, _, err = run(argv, capsys)
    assert one_line(code, err, 2, *([f"u2dmarkov: error: {command}: "] if command else []))


# --------------------------------------------------------------------------- ignored options
@pytest.mark.parametrize("argv, fragment", [
    (["chain", "--pu", "[[0.3]]", "--pc", "[[0.1]]", "--n-uavs", "5"],
     "--n-uavs does not apply with --pu/--pc"),
    (["chain", "--pu", "[[0.3]]", "--pc", "[[0.1]]", "--r-th", "2"], "--r-th does not apply"),
    (["chain", "--matrix", "--t-trans", "5"], "--t-trans does not apply to the example of --matrix"),
    (["chain", "--uav", "0,0,100", "--dev", "0,10", "--n-uavs", "3"],
     "--n-uavs does not apply to the chain of a geometry"),
    (["chain", "--uav", "0,0,100", "--dev", "0,10", "--t-sense", "3"], "--t-sense does not apply"),
    (["map", "--discount", "0.5"], "--discount does not apply to the map"),
    (["map", "--n-uavs", "1", "--seed", "4"], "--seed does not apply with --n-uavs 1"),
    (["switching", "--device", "-350,-150", "--grid", "5"], "--grid does not apply with --device"),
    (["switching", "--device", "-350,-150", "--name", "x"], "--name does not apply with --device"),
    (["switching", "--device", "-350,-150", "--out", "somewhere"],
     "--out does not apply with --device"),
    (["switching", "--n-subchannels", "3"], "--n-subchannels does not apply to switching"),
    (["train", "--algo", "iql", "--episodes", "1", "--n-uavs", "1", "--device", "0,10",
      "--target", "10,0", "--topology-seed", "3"],
     "--topology-seed does not apply with --device/--target"),
])
def test_options_that_would_be_ignored_are_refused(argv, fragment, tmp_path, capsys,
                                                   monkeypatch):
    import u2dmarkov.markov.maps as maps

    monkeypatch.setattr(maps, "plane_map", lambda *a, **k: pytest.fail("work before check"))
    monkeypatch.setattr(maps, "switching_point", lambda *a, **k: pytest.fail("work"))
    _no_env(monkeypatch)
    code, _, err = run(argv, capsys)
    assert one_line(code, err, 2, fragment)


def test_the_refused_parameters_are_the_unread_ones():
    """What the options above call not applying is true: changing a refused parameter
    changes no result of the map, of a switching point or of the geometry's chain."""
    from u2dmarkov.cli.chain import _NOT_GEOMETRY
    from u2dmarkov.cli.common import LEARNING_FIELDS
    from u2dmarkov.cli.maps import _SWITCH_UNUSED
    from u2dmarkov.markov.maps import plane_map, switching_point
    from u2dmarkov.model.transmission import mode_probabilities

    other = {"n_uavs": 4, "n_subchannels": 1, "t_trans": 3, "t_sense": 3,
             "sensing_factor": 1e-3, "frame_s": 1.5, "discount": 0.8, "delta": 20.0,
             "h_min": 60.0, "h_max": 140.0, "h_start": 110.0, "v_max": 6.0}
    base = Params(n_uavs=3)
    m0 = plane_map(grid=5, params=base).df
    s0 = switching_point((-350, -150, 0), 100.0, base, 11, "exact")
    u = np.array([[-300.0, -100.0, 100.0], [100.0, 50.0, 100.0]])
    d = np.array([[-350.0, -150.0, 0.0], [150.0, 0.0, 0.0]])
    c0 = mode_probabilities(u, d, base)
    for f in LEARNING_FIELDS:
        assert plane_map(grid=5, params=base.replace(**{f: other[f]})).df.equals(m0), f
    for f in _SWITCH_UNUSED:
        assert switching_point((-350, -150, 0), 100.0, base.replace(**{f: other[f]}), 11,
                               "exact") == s0, f
    for f in _NOT_GEOMETRY:
        if f != "t_trans":
            c = mode_probabilities(u, d, base.replace(**{f: other[f]}))
            assert all(np.array_equal(a, b) for a, b in zip(c, c0)), f


def test_help_states_the_limits(capsys):
    """Each limit --help states is the library's constant (the parser imports none of
    them: it must stay light)."""
    from u2dmarkov.learn.training import (SOLVE_MAX_ROUNDS, TRAIN_MAX_CYCLES, TRAIN_MAX_UAVS,
                                          TRAIN_MAX_UAV_STEPS)
    from u2dmarkov.markov.mapwork import MAP_MAX_WORK
    from u2dmarkov.model.params import CELL_RADIUS_MAX
    from u2dmarkov.util.checks import NAME_MAX_BYTES, TEMP_NAME_EXTRA

    def help_of(cmd):
        return " ".join(run([cmd, "--help"], capsys)[1].split())

    train = help_of("train")
    assert f"at most {TRAIN_MAX_CYCLES}: u2dmarkov.learn.training.TRAIN_MAX_CYCLES" in train
    assert f"at most {SOLVE_MAX_ROUNDS})" in train
    assert TRAIN_MAX_UAV_STEPS == 10 ** 8 and "at most 10^8 UAV-steps" in train
    assert f"--n-uavs at most {TRAIN_MAX_UAVS}" in train
    assert f"in (0, {CELL_RADIUS_MAX:g}] m" in train
    map_help = help_of("map")
    assert f"at most {MAP_MAX_WORK:.0e}".replace("e+0", "e") in map_help
    assert "u2dmarkov.markov.mapwork.MAP_MAX_WORK" in map_help
    stem = NAME_MAX_BYTES - TEMP_NAME_EXTRA
    assert f"at most {stem - len('.csv.gz')} bytes" in map_help
    assert f"most {stem - len('.png')} bytes" in help_of("switching")


def test_a_scenario_file_with_a_repeated_key_is_refused(tmp_path, capsys):
    sc = tmp_path / "s.json"
    sc.write_text('{"grid": 5, "grid": 7}')
    code, _, err = run(["map", "--scenario", str(sc), "--out", str(tmp_path / "o")], capsys)
    assert one_line(code, err, 2, str(sc), "'grid' appears twice")
