"""``u2dmarkov train``'s output folder after a kill: the two rules of docs/decisions.md, D15,
that no other test holds.

* On ``--resume`` the episode count comes from ``checkpoint.npz`` itself, which wins over a
  ``checkpoint.json`` that lags one checkpoint behind (a kill between the two writes).
* A new (not resumed) run into a folder deletes the folder's old ``checkpoint.json``
  before it trains, so an interrupted new run never leaves another run's metadata beside
  its own checkpoint.

Both run the command in-process on a tiny case (2 UAVs on a 60 m cell, 5-cycle episodes).
"""
import json
import shutil

import numpy as np
import pytest

from u2dmarkov import cli
from u2dmarkov.env import LatticeEnv

TINY = ["--n-uavs", "2", "--cell-radius", "60", "--max-cycles", "5", "--hidden", "0",
        "--quiet"]


def run(argv, capsys):
    try:
        code = cli.main(argv)
    except SystemExit as exc:
        code = exc.code
    out = capsys.readouterr()
    return code, out.out, out.err


def _arrays(path):
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files if k != "meta"}


def test_resume_trusts_the_checkpoint_over_a_lagging_json(tmp_path, capsys):
    """A folder whose checkpoint.json still describes the periodic checkpoint before the
    last one (episode 2 of 4, no result yet) resumes from the 4 episodes in the npz: it
    refuses a total between the two counts, and continues exactly as the intact folder."""
    intact, lagging = tmp_path / "intact", tmp_path / "lagging"
    assert run(["train", "--algo", "dqn", "--episodes", "4", "--checkpoint-every", "2",
                "--seed", "1", "--out", str(intact), *TINY], capsys)[0] == 0
    shutil.copytree(intact, lagging)
    meta = json.loads((lagging / "checkpoint.json").read_text())
    assert meta["checkpoint_episode"] == 4
    meta.update(checkpoint_episode=2, result=None)         # as written after episode 2
    (lagging / "checkpoint.json").write_text(json.dumps(meta))

    code, _, err = run(["train", "--resume", str(lagging / "checkpoint.npz"), "--episodes",
                        "3", "--out", str(lagging), "--quiet"], capsys)
    assert code == 2 and "below the 4 episodes already in the checkpoint" in err, err

    for folder in (intact, lagging):
        code, _, err = run(["train", "--resume", str(folder / "checkpoint.npz"),
                            "--episodes", "6", "--out", str(folder), "--quiet"], capsys)
        assert code == 0, err
    assert (intact / "returns.csv").read_bytes() == (lagging / "returns.csv").read_bytes()
    assert len((lagging / "returns.csv").read_text().splitlines()) == 1 + 6
    a, b = _arrays(intact / "checkpoint.npz"), _arrays(lagging / "checkpoint.npz")
    assert a.keys() == b.keys()
    for k in a:
        assert np.array_equal(a[k], b[k], equal_nan=True), k
    assert json.loads((lagging / "checkpoint.json").read_text())["checkpoint_episode"] == 6


def test_a_new_run_removes_the_folders_old_metadata_before_training(tmp_path, capsys,
                                                                     monkeypatch):
    """A first run leaves its checkpoint and metadata; a second, different run into the
    same folder is interrupted (Ctrl-C) in its first cycle, before any checkpoint of its
    own: the old checkpoint.json is gone, so the folder does not claim to hold the first
    run's state next to whatever the second run writes."""
    out = tmp_path / "run"
    assert run(["train", "--algo", "dqn", "--episodes", "2", "--seed", "1", "--out",
                str(out), *TINY], capsys)[0] == 0
    assert (out / "checkpoint.json").exists()

    def interrupted(self, actions):
        raise KeyboardInterrupt
    monkeypatch.setattr(LatticeEnv, "step", interrupted)
    code, _, _ = run(["train", "--algo", "dqn", "--episodes", "3", "--seed", "2", "--out",
                      str(out), *TINY], capsys)
    assert code == 130
    assert not (out / "checkpoint.json").exists()


@pytest.mark.parametrize("in_place", [True, False])
def test_resuming_keeps_the_metadata_it_resumes_from(tmp_path, capsys, monkeypatch,
                                                      in_place):
    """The counterpart: a resume is not a new run.  Resumed in place and interrupted, the
    folder keeps its checkpoint.json (it still describes the checkpoint beside it); resumed
    into another folder, that folder's stale metadata is removed as for a new run."""
    src = tmp_path / "src"
    assert run(["train", "--algo", "dqn", "--episodes", "2", "--seed", "1", "--out",
                str(src), *TINY], capsys)[0] == 0
    dst = src if in_place else tmp_path / "dst"
    if not in_place:
        shutil.copytree(src, dst)
    monkeypatch.setattr(LatticeEnv, "step", lambda self, actions: (_ for _ in ()).throw(
        KeyboardInterrupt))
    code, _, _ = run(["train", "--resume", str(src / "checkpoint.npz"), "--episodes", "3",
                      "--out", str(dst), "--quiet"], capsys)
    assert code == 130
    assert (dst / "checkpoint.json").exists() == in_place
