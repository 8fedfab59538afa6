"""Issue 15, classes 1 and 6: a resumed run keeps its checkpoint period, and a tampered
checkpoint is refused field by field -- one line, exit status 2, naming the file and the
field, before any work and before ``--out`` is touched.

Every case edits a real small checkpoint (a 2-UAV DQN run of the tiny case) the way a
person or a broken disk could: values of the ``.npz`` arrays, its JSON metadata, the
``checkpoint.json`` beside it, or the archive's own headers.
"""
import io
import json
import shutil
import zipfile

import numpy as np
import pytest

from u2dmarkov.cli import main as cli

TINY = ["--n-uavs", "2", "--cell-radius", "60", "--max-cycles", "5", "--quiet"]


def run(argv, capsys):
    try:
        code = cli.main(argv)
    except SystemExit as exc:
        code = exc.code
    out = capsys.readouterr()
    return code, out.out, out.err


# --------------------------------------------------------------------------- class 1
def _checkpoint_spy(monkeypatch):
    """The episodes at which ``u2dmarkov train`` writes a checkpoint (periodic or final)."""
    from u2dmarkov.learn import training

    seen, original = [], training.train

    def spy(*a, on_checkpoint=None, **k):
        def record(learner):
            seen.append(learner.episode)
            on_checkpoint(learner)
        return original(*a, on_checkpoint=record, **k)

    monkeypatch.setattr(training, "train", spy)
    return seen


def test_resume_keeps_the_checkpoint_period(tmp_path, capsys, monkeypatch):
    """A run resumed without --checkpoint-every checkpoints with the first run's period
    (before the fix: only at its end); a period given on resume replaces it, and is kept
    for the next resume."""
    seen = _checkpoint_spy(monkeypatch)
    out = str(tmp_path / "a")
    ckpt = str(tmp_path / "a" / "checkpoint.npz")
    code, _, err = run(["train", "--algo", "iql", "--episodes", "4", "--checkpoint-every", "2",
                        "--out", out, *TINY], capsys)
    assert code == 0, err
    assert seen == [2, 4, 4]                      # periodic at 2 and 4, then the final one
    meta = json.loads((tmp_path / "a" / "checkpoint.json").read_text())
    assert meta["version"] == 4 and meta["run"]["checkpoint_every"] == 2
    seen.clear()
    code, _, err = run(["train", "--resume", ckpt, "--episodes", "8", "--out", out,
                        "--quiet"], capsys)
    assert code == 0, err
    assert seen == [6, 8, 8]
    seen.clear()
    code, _, err = run(["train", "--resume", ckpt, "--episodes", "12", "--checkpoint-every",
                        "3", "--out", out, "--quiet"], capsys)
    assert code == 0, err
    assert seen == [9, 12, 12]
    assert json.loads((tmp_path / "a" / "checkpoint.json").read_text())["run"][
        "checkpoint_every"] == 3
    seen.clear()
    code, _, err = run(["train", "--resume", ckpt, "--episodes", "15", "--out", out,
                        "--quiet"], capsys)
    assert code == 0, err
    assert seen == [15, 15]


def test_a_version_3_checkpoint_json_still_resumes(tmp_path, capsys):
    """checkpoint.json of version 3 (no period, no identity in the npz) still resumes,
    without a period unless one is given."""
    out = tmp_path / "a"
    assert run(["train", "--algo", "iql", "--episodes", "2", "--out", str(out), *TINY],
               capsys)[0] == 0
    meta = json.loads((out / "checkpoint.json").read_text())
    meta["version"] = 3
    del meta["run"]["checkpoint_every"]
    (out / "checkpoint.json").write_text(json.dumps(meta))
    _edit_npz_meta(out / "checkpoint.npz", lambda m: m.pop("identity"))
    code, _, err = run(["train", "--resume", str(out / "checkpoint.npz"), "--episodes", "3",
                        "--out", str(tmp_path / "b"), "--quiet"], capsys)
    assert code == 0, err
    meta = json.loads((tmp_path / "b" / "checkpoint.json").read_text())
    assert meta["version"] == 4 and meta["run"]["checkpoint_every"] is None


# --------------------------------------------------------------------------- class 6
def _arrays(path):
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def _write_npz(path, arrays):
    with open(path, "wb") as f:
        np.savez(f, **arrays)


def _edit_npz_meta(path, edit):
    arrays = _arrays(path)
    meta = json.loads(arrays["meta"].tobytes())
    edit(meta)
    arrays["meta"] = np.frombuffer(json.dumps(meta).encode(), np.uint8)
    _write_npz(path, arrays)


def _edit_npz_array(key, edit):
    def apply(folder):
        path = folder / "checkpoint.npz"
        arrays = _arrays(path)
        arrays[key] = arrays[key].copy()
        edit(arrays[key])
        _write_npz(path, arrays)
    return apply


def _npz_meta(edit):
    return lambda folder: _edit_npz_meta(folder / "checkpoint.npz", edit)


def _json(edit):
    def apply(folder):
        path = folder / "checkpoint.json"
        meta = json.loads(path.read_text())
        edit(meta)
        path.write_text(json.dumps(meta))
    return apply


def _both(edit):
    def apply(folder):
        _npz_meta(edit)(folder)
        _json(edit)(folder)
    return apply


def _json_text(text):
    return lambda folder: (folder / "checkpoint.json").write_text(text)


def _npz_meta_bytes(data):
    def apply(folder):
        path = folder / "checkpoint.npz"
        arrays = _arrays(path)
        arrays["meta"] = np.frombuffer(data, np.uint8)
        _write_npz(path, arrays)
    return apply


def _huge_header(folder):
    """Replace one entry by a .npy whose header claims 10^12 floats (8 bytes of data)."""
    path = folder / "checkpoint.npz"
    arrays = _arrays(path)
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": "<f4", "fortran_order": False,
                                               "shape": (10 ** 12,)})
    buf.write(b"\0" * 8)
    with zipfile.ZipFile(path, "w") as zf:
        for key, arr in arrays.items():
            if key == "agent0.mem.reward":
                zf.writestr(key + ".npy", buf.getvalue())
            else:
                b = io.BytesIO()
                np.save(b, arr)
                zf.writestr(key + ".npy", b.getvalue())


def _repeated_key(folder):
    path = folder / "checkpoint.json"
    text = path.read_text()
    path.write_text(text.replace('"version": 4,', '"version": 4, "version": 4,', 1))


def _agent(k, key, value):
    return _npz_meta(lambda m: m["agents"][k].__setitem__(key, value))


def _rng(edit):
    return _npz_meta(lambda m: edit(m["agents"][0]["rng"]))


DEEP = "[" * 100_000 + "]" * 100_000

#: (case, edit of the folder, file named: "npz" or "json", fragment of the message)
CASES = [
    # the measured cases of the issue
    ("replay action 10^6", _edit_npz_array("agent0.mem.action", lambda a: a.__setitem__(3, 10 ** 6)),
     "npz", "'agent0.mem.action' holds 1000000 at index (3,), outside [0, 27)"),
    ("negative replay action", _edit_npz_array("agent1.mem.action", lambda a: a.__setitem__(0, -1)),
     "npz", "'agent1.mem.action' holds -1"),
    ("Adam v < 0", _edit_npz_array("agent0.opt.v", lambda a: a.__setitem__(3, -1.0)),
     "npz", "'agent0.opt.v' holds -1.0 at index (3,); it must be >= 0"),
    ("rng state -1", _rng(lambda r: r["state"].__setitem__("state", -1)),
     "npz", "'agent0.rng': state.state = -1 is not an integer in [0, 2^128)"),
    ("memory_size 10^12", _npz_meta(lambda m: m["config"].__setitem__("memory_size", 10 ** 12)),
     "npz", "'agent0.mem.obs' has shape (3000, 6), expected (1000000000000, 6)"),
    ("deeply nested checkpoint.json", _json_text(DEEP), "json", "nested more than 64"),
    ("checkpoint.json: another n_subchannels",
     _json(lambda m: m["params"].__setitem__("n_subchannels", 1)),
     "json", "params.n_subchannels = 1 differs from 2 in"),
    ("checkpoint.json: another topology seed",
     _json(lambda m: m["run"].__setitem__("topology_seed", 5)),
     "json", "run.topology_seed = 5 differs from 0 in"),
    # the same families, further
    ("memory_size 10^12 in both files",
     _both(lambda m: m["config"].__setitem__("memory_size", 10 ** 12)),
     "npz", "expected (1000000000000, 6)"),
    ("batch_size 10^9 in both files",
     _both(lambda m: m["config"].__setitem__("batch_size", 10 ** 9)),
     "npz", "batch_size = 1000000000 would need"),
    ("another hidden preset in the npz", _npz_meta(lambda m: m["config"].__setitem__("hidden", 5)),
     "npz", "'agent0.online' has shape (189,)"),
    ("obs_dim 10^12", _npz_meta(lambda m: m.__setitem__("obs_dim", 10 ** 12)),
     "npz", "'agent0.online' has shape (189,)"),
    ("a million agent names",
     _npz_meta(lambda m: m.__setitem__("agent_names", [f"u{i}" for i in range(10 ** 6)])),
     "npz", "'history.undiscounted' has shape"),
    ("repeated agent names", _npz_meta(lambda m: m.__setitem__("agent_names", ["a", "a"])),
     "npz", "'agent_names'"),
    ("deeply nested npz metadata", _npz_meta_bytes(DEEP.encode()), "npz", "nested more than 64"),
    ("npz metadata not JSON", _npz_meta_bytes(b"\xff\xfe{"), "npz", "not valid JSON"),
    ("repeated key in checkpoint.json", _repeated_key, "json", "'version' appears twice"),
    ("checkpoint.json: another seed", _json(lambda m: m["run"].__setitem__("seed", 7)),
     "json", "run.seed = 7 differs from 0 in"),
    ("checkpoint.json: another episode length",
     _json(lambda m: m["run"].__setitem__("max_cycles", 6)), "json", "run.max_cycles = 6"),
    ("checkpoint.json: another learning rate",
     _json(lambda m: m["config"].__setitem__("lr", 0.002)), "json", "config.lr = 0.002"),
    ("checkpoint.json: other devices and targets",
     _json(lambda m: m["run"].update(devices=[[1.0, 2.0, 0.0], [3.0, 4.0, 0.0]],
                                     targets=[[5.0, 2.0, 0.0], [3.0, 9.0, 0.0]])),
     "json", "run.devices = [[1.0, 2.0, 0.0], [3.0, 4.0, 0.0]] differs from None"),
    ("counter 10^30", _agent(0, "steps", 10 ** 30), "npz", "'agent0.steps' = 1000000"),
    ("negative counter", _agent(1, "updates", -2), "npz", "'agent1.updates' = -2"),
    ("optimiser steps differ from updates", _agent(0, "opt_t", 5), "npz",
     "agent0.opt_t = 5 differs from its updates = 0"),
    ("replay cursor not at its size", _agent(0, "position", 7), "npz",
     "agent0.mem.size=20, position=7"),
    ("replay size over the capacity", _agent(1, "size", 10 ** 6), "npz",
     "agent1.mem.size=1000000"),
    ("stored record with no next action",
     _edit_npz_array("agent0.mem.next_mask", lambda a: a.__setitem__(4, False)),
     "npz", "'agent0.mem.next_mask' has no available action at index (4,)"),
    ("rng inc even", _rng(lambda r: r["state"].__setitem__("inc", 2)), "npz", "is even"),
    ("rng extra field", _rng(lambda r: r.__setitem__("extra", 1)), "npz", "has the fields"),
    ("rng of another generator", _rng(lambda r: r.__setitem__("bit_generator", "MT19937")),
     "npz", "unknown bit generator 'MT19937'"),
    ("rng uinteger 2^40", _rng(lambda r: r.__setitem__("uinteger", 2 ** 40)), "npz",
     "uinteger = 1099511627776"),
    ("episode length 0", _edit_npz_array("history.lengths", lambda a: a.__setitem__(0, 0)),
     "npz", "'history.lengths' holds 0"),
    ("env_steps differs", _npz_meta(lambda m: m.__setitem__("env_steps", 21)), "npz",
     "env_steps = 21 differs"),
    ("NaN weight", _edit_npz_array("agent1.online", lambda a: a.__setitem__(0, np.nan)),
     "npz", "'agent1.online' holds 1 non-finite"),
    ("infinite observation in the replay",
     _edit_npz_array("agent0.mem.obs", lambda a: a.__setitem__((2, 1), np.inf)),
     "npz", "'agent0.mem.obs' holds 1 non-finite"),
    ("a header claiming 10^12 floats", _huge_header, "npz",
     "'agent0.mem.reward.npy' claims shape (1000000000000,)"),
    ("identity not an object", _npz_meta(lambda m: m.__setitem__("identity", 3)), "npz",
     "'identity' must be an object"),
    ("version 4 json beside an npz without identity", _npz_meta(lambda m: m.pop("identity")),
     "json", "carries no run identity"),
    ("json cut short", _json_text('{"format": "u2dmarkov.train", '), "json", "not valid JSON"),
]


@pytest.fixture(scope="module")
def small_checkpoint(tmp_path_factory):
    """A real checkpoint of a 2-UAV DQN (no hidden layer) after 4 episodes of 5 cycles."""
    folder = tmp_path_factory.mktemp("ckpt") / "run"
    code = cli.main(["train", "--algo", "dqn", "--episodes", "4", "--hidden", "0",
                     "--checkpoint-every", "2", "--out", str(folder), *TINY])
    assert code == 0
    return folder


@pytest.mark.parametrize("case, edit, where, fragment", CASES, ids=[c[0] for c in CASES])
def test_a_tampered_checkpoint_is_one_line_exit_2(case, edit, where, fragment,
                                                  small_checkpoint, tmp_path, capsys):
    folder = tmp_path / "run"
    shutil.copytree(small_checkpoint, folder)
    edit(folder)
    out = tmp_path / "out"
    code, _, err = run(["train", "--resume", str(folder / "checkpoint.npz"), "--episodes",
                        "8", "--out", str(out), "--quiet"], capsys)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1, err
    assert lines[0].startswith("u2dmarkov: error: ") and "Traceback" not in err
    named = folder / ("checkpoint.npz" if where == "npz" else "checkpoint.json")
    assert str(named) in lines[0], lines[0]
    assert fragment in lines[0], lines[0]
    assert not out.exists()                      # refused before --out was touched


def test_the_untampered_checkpoint_resumes(small_checkpoint, tmp_path, capsys):
    """The control of the cases above: the same copy, not edited, resumes."""
    folder = tmp_path / "run"
    shutil.copytree(small_checkpoint, folder)
    code, _, err = run(["train", "--resume", str(folder / "checkpoint.npz"), "--episodes",
                        "6", "--out", str(tmp_path / "out"), "--quiet"], capsys)
    assert code == 0, err


def test_the_library_refuses_them_too(small_checkpoint, tmp_path):
    """``Learner.load`` (what every caller uses) gives the same ValueError naming the file
    and the field; ``train`` refuses a resumed run trained on another identity."""
    from u2dmarkov import Params
    from u2dmarkov.game.env import LatticeEnv
    from u2dmarkov.learn.dqn import MultiAgentDQN
    from u2dmarkov.learn.training import train

    folder = tmp_path / "run"
    shutil.copytree(small_checkpoint, folder)
    path = folder / "checkpoint.npz"
    learner = MultiAgentDQN.load(path)
    assert learner.identity["run"]["topology_seed"] == 0
    assert learner.identity["params"]["n_subchannels"] == 2
    env = LatticeEnv.random(Params(n_uavs=2, cell_radius=60.0), seed=0, max_cycles=5)
    other = dict(learner.identity, params=dict(learner.identity["params"], n_subchannels=1))
    with pytest.raises(ValueError, match=r"another run: params.n_subchannels: 2 in the "
                                         r"checkpoint, 1 now"):
        train("dqn", env, 30, 0, resume_from=path, identity=other)
    _edit_npz_array("agent0.mem.action", lambda a: a.__setitem__(0, 27))(folder)
    with pytest.raises(ValueError, match=r"checkpoint '.*checkpoint.npz': array "
                                         r"'agent0.mem.action' holds 27"):
        MultiAgentDQN.load(path)
