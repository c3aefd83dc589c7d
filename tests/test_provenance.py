"""Where a result came from (distsph.provenance): the commit a run records, and its fallbacks."""

import shutil
import subprocess

import pytest

from conftest import ROOT
from distsph import provenance


def test_commit_id_takes_DISTSPH_COMMIT_first(monkeypatch):
    monkeypatch.setenv("DISTSPH_COMMIT", " 1a2b3c4 ")
    assert provenance.commit_id() == "1a2b3c4"


def test_commit_id_outside_a_checkout_is_a_question_mark(monkeypatch, tmp_path):
    monkeypatch.delenv("DISTSPH_COMMIT", raising=False)
    monkeypatch.setenv("GIT_CEILING_DIRECTORIES", str(tmp_path.parent))  # git must not find a repository above
    assert provenance.commit_id(tmp_path) == "?"


@pytest.mark.skipif(shutil.which("git") is None or not (ROOT / ".git").exists(), reason="needs a git checkout")
def test_commit_id_of_the_checkout_is_gits(monkeypatch):
    monkeypatch.delenv("DISTSPH_COMMIT", raising=False)
    want = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                          cwd=ROOT).stdout.strip()
    assert provenance.commit_id() in (want, want + "-dirty") and want


@pytest.mark.skipif(shutil.which("git") is None, reason="needs git")
def test_commit_id_marks_a_changed_code_or_case_dirty_and_not_a_changed_doc(monkeypatch, tmp_path):
    monkeypatch.delenv("DISTSPH_COMMIT", raising=False)
    for name in ("distsph/solver.py", "cases/a.toml", "docs/note.md"):
        (tmp_path / name).parent.mkdir(exist_ok=True)
        (tmp_path / name).write_text("x = 1\n")
    git = ["git", "-c", "user.name=t", "-c", "user.email=t@t", "-c", "commit.gpgsign=false", "-C", str(tmp_path)]
    for args in (["init", "-q"], ["add", "."], ["commit", "-qm", "c"]):
        subprocess.run(git + args, check=True)
    head = subprocess.run(git + ["rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
    assert provenance.commit_id(tmp_path) == head
    (tmp_path / "docs/note.md").write_text("changed\n")
    (tmp_path / "distsph/new.py").write_text("untracked\n")
    assert provenance.commit_id(tmp_path) == head  # docs and untracked files are not the run's source
    for name in ("distsph/solver.py", "cases/a.toml"):
        (tmp_path / name).write_text("x = 2\n")
        assert provenance.commit_id(tmp_path) == head + "-dirty"
        subprocess.run(git + ["checkout", "-q", "--", name], check=True)


def test_a_restart_elsewhere_appends_and_the_table_lists_each_card_once():
    assert provenance.with_history(None, "a") == "a" and provenance.with_history("a", "a") == "a"
    assert provenance.with_history("a", "b") == "a, then b" == provenance.with_history("a, then b", "b")
    assert provenance.with_history("a, then b", "a") == "a, then b, then a"
    assert provenance.distinct_cards("NVIDIA H100,NVIDIA H100, then NVIDIA H200") == ["NVIDIA H100", "NVIDIA H200"]
