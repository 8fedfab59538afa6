"""``u2dmarkov train``'s output folder after a kill: the two rules of docs/decisions.md, D15,
that no other test holds.

* On ``--resume`` the episode count comes from ``checkpoint.npz`` itself, which wins over a
  ``checkpoint.json`` that lags one checkpoint behind (a kill between the two writes).
* A new (not resumed) run into a folder deletes the folder's old ``checkpoint.json``
  before it trains, so an interrupted new run never leaves another run's metadata beside
  its own checkpoint.

All run the command in-process on a tiny case (2 UAVs on a 60 m cell, 5-cycle episodes).
"""
import json
import re
import shutil

import numpy as np
import pytest

from u2dmarkov.cli.main import main
from u2dmarkov.game.env import LatticeEnv

TINY = ["--n-uavs", "2", "--cell-radius", "60", "--max-cycles", "5", "--hidden", "0",
        "--quiet"]


def _interrupted(env, actions):
    """``LatticeEnv.step`` replaced: Ctrl-C in the middle of training."""
    raise KeyboardInterrupt


def _arrays(path):
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files if k != "meta"}


def test_resume_trusts_the_checkpoint_over_a_lagging_json(tmp_path, capsys):
    """A folder whose checkpoint.json still describes the periodic checkpoint before the
    last one (episode 2 of 4, no result yet) resumes from the 4 episodes in the npz: it
    refuses a total between the two counts, and continues exactly as the intact folder."""
    intact, lagging = tmp_path / "intact", tmp_path / "lagging"
    assert main(["train", "--algo", "dqn", "--episodes", "4", "--checkpoint-every", "2",
                 "--seed", "1", "--out", str(intact), *TINY]) == 0
    shutil.copytree(intact, lagging)
    meta = json.loads((lagging / "checkpoint.json").read_text())
    assert meta["checkpoint_episode"] == 4
    meta.update(checkpoint_episode=2, result=None)         # as written after episode 2
    (lagging / "checkpoint.json").write_text(json.dumps(meta))

    code = main(["train", "--resume", str(lagging / "checkpoint.npz"), "--episodes", "3",
                 "--out", str(lagging), "--quiet"])
    err = capsys.readouterr().err
    # the count is the npz's (4), not the lagging json's (2)
    assert code == 2 and re.search(r"below the 4 episodes .*already in the checkpoint", err), err

    for folder in (intact, lagging):
        assert main(["train", "--resume", str(folder / "checkpoint.npz"), "--episodes", "6",
                     "--out", str(folder), "--quiet"]) == 0, capsys.readouterr().err
    assert (intact / "returns.csv").read_bytes() == (lagging / "returns.csv").read_bytes()
    assert len((lagging / "returns.csv").read_text().splitlines()) == 1 + 6
    a, b = _arrays(intact / "checkpoint.npz"), _arrays(lagging / "checkpoint.npz")
    assert a.keys() == b.keys()
    for k in a:
        assert np.array_equal(a[k], b[k], equal_nan=True), k
    assert json.loads((lagging / "checkpoint.json").read_text())["checkpoint_episode"] == 6


def test_a_new_run_removes_the_folders_old_metadata_before_training(tmp_path, monkeypatch):
    """A first run leaves its checkpoint and metadata; a second, different run into the
    same folder is interrupted (Ctrl-C) in its first cycle, before any checkpoint of its
    own: the old checkpoint.json is gone, so the folder does not claim to hold the first
    run's state next to whatever the second run writes."""
    out = tmp_path / "run"
    assert main(["train", "--algo", "dqn", "--episodes", "2", "--seed", "1", "--out",
                 str(out), *TINY]) == 0
    assert (out / "checkpoint.json").exists()
    monkeypatch.setattr(LatticeEnv, "step", _interrupted)
    assert main(["train", "--algo", "dqn", "--episodes", "3", "--seed", "2", "--out",
                 str(out), *TINY]) == 130
    assert not (out / "checkpoint.json").exists()


@pytest.mark.parametrize("in_place", [True, False])
def test_resuming_keeps_the_metadata_it_resumes_from(tmp_path, monkeypatch, in_place):
    """The counterpart: a resume is not a new run.  Resumed in place and interrupted, the
    folder keeps its checkpoint.json (it still describes the checkpoint beside it); resumed
    into another folder, that folder's stale metadata is removed as for a new run."""
    src = tmp_path / "src"
    assert main(["train", "--algo", "dqn", "--episodes", "2", "--seed", "1", "--out",
                 str(src), *TINY]) == 0
    dst = src if in_place else tmp_path / "dst"
    if not in_place:
        shutil.copytree(src, dst)
    monkeypatch.setattr(LatticeEnv, "step", _interrupted)
    assert main(["train", "--resume", str(src / "checkpoint.npz"), "--episodes", "3",
                 "--out", str(dst), "--quiet"]) == 130
    assert (dst / "checkpoint.json").exists() == in_place
