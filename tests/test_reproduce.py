"""``python3 -m analysis``: --only, --quick, default folders, missing modules."""
import pytest

from analysis import __main__ as repro_cli
from analysis import registry


def run(argv, capsys):
    """``python3 -m analysis`` with ``argv`` -> (status, stdout, stderr)."""
    try:
        code = repro_cli.main(argv)
    except SystemExit as exc:
        code = exc.code
    out = capsys.readouterr()
    return code, out.out, out.err


def test_reproduce_only_and_report(tmp_path, capsys, monkeypatch):
    """reproduce --only runs the chosen analysis and writes REPORT.md with its timing."""
    calls = []

    def fake_main(out_dir=None, quick=False, seed=0):
        calls.append((out_dir, quick, seed))
        from analysis.common import Verdict
        return [Verdict("c", "holds", {"x": 1.0})]

    entry = registry.Analysis("fake", "analysis.fake_does_not_exist", "a fake")
    monkeypatch.setattr(registry, "ANALYSES", registry.ANALYSES + (entry,))
    monkeypatch.setattr(registry.Analysis, "load",
                        lambda self: fake_main if self.name == "fake" else None)
    code, out, _ = run(["--only", "fake", "--quick", "--seed", "4",
                        "--out", str(tmp_path)], capsys)
    assert code == 0 and calls == [(str(tmp_path), True, 4)]
    report = (tmp_path / "REPORT.md").read_text()
    assert "| c | **holds** | x = 1 |" in report and "| fake |" in report


def test_quick_reproduce_never_overwrites_the_full_figures(tmp_path, capsys, monkeypatch):
    """Without --out, --quick writes to FIGURES_DIR/quick and a full run to FIGURES_DIR."""
    import analysis.common as common

    calls = []

    def fake_main(out_dir=None, quick=False, seed=0):
        calls.append(out_dir)
        from analysis.common import Verdict
        return [Verdict("c", "holds", {})]

    entry = registry.Analysis("fake", "analysis.fake_does_not_exist", "a fake")
    monkeypatch.setattr(registry, "ANALYSES", registry.ANALYSES + (entry,))
    monkeypatch.setattr(registry.Analysis, "load",
                        lambda self: fake_main if self.name == "fake" else None)
    monkeypatch.setattr(common, "FIGURES_DIR", tmp_path)
    assert run(["--only", "fake", "--quick"], capsys)[0] == 0
    assert run(["--only", "fake"], capsys)[0] == 0
    assert calls == [str(tmp_path / "quick"), str(tmp_path)]
    assert (tmp_path / "quick" / "REPORT.md").exists() and (tmp_path / "REPORT.md").exists()


def test_reproduce_missing_module_is_reported(tmp_path, capsys, monkeypatch):
    entry = registry.Analysis("ghost", "analysis.ghost_module_xyz", "missing")
    monkeypatch.setattr(registry, "ANALYSES", (entry,))
    code, out, err = run(["--only", "ghost", "--out", str(tmp_path)], capsys)
    assert code == 1
    assert "not available" in out and "Traceback" not in err
    assert "ghost" in (tmp_path / "REPORT.md").read_text()


def test_help_and_list(capsys):
    code, out, _ = run(["--help"], capsys)
    assert code == 0 and "python3 -m analysis" in out
    code, out, _ = run(["--list"], capsys)
    assert code == 0 and all(name in out for name in registry.names())


def test_unknown_analysis_is_one_line_exit_2(capsys):
    code, _, err = run(["--only", "no_such_analysis"], capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_registry_select_order_and_learning():
    assert [a.name for a in registry.select(["switching_map", "fig9_maps"])] == \
        ["fig9_maps", "switching_map"]
    assert not any(a.learning for a in registry.select())
    assert any(a.learning for a in registry.select(with_learning=True))
