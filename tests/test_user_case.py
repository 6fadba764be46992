"""A user's own pendulum: a case file in the user's config folder, a base plus its deltas."""

from __future__ import annotations

from helpers import USER_CASE
from test_cli import tbexp


def test_a_case_in_the_users_config_dir_runs_with_its_own_deltas(tmp_path):
    conf = tmp_path / "myconf" / "case"
    conf.mkdir(parents=True)
    (conf / "mine.yaml").write_text(USER_CASE)
    out = tbexp("--config-dir", str(tmp_path / "myconf"), "case=mine", "repeats=1", "tracking=none",
                "figures.enabled=false", "--cfg", "job", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert "omega0: 2.391" in out.stdout and "length: 1.715" in out.stdout
    assert "viscous: 0.0056" in out.stdout  # from the shipped base
    run = tbexp("--config-dir", str(tmp_path / "myconf"), "case=mine", "repeats=1", "tracking=none",
                "figures.enabled=false", f"runs_dir={tmp_path / 'runs'}", cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    assert "mine: 1 tests (0 cached, 0 failed)" in run.stdout + run.stderr
    row = next(line for line in run.stdout.splitlines() if line.strip().startswith("9.30"))
    assert 0.5 < float(row.split()[-2].split("±")[0]) < 1.5  # the normalised T-B product, near the linear limit
