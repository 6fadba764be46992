"""Identification from a test of a study, loaded exactly as the runner loads it."""

import pytest

from tbexp.cli.commands.identify import study_test
from tbexp.errors import ConfigError
from tbexp.identify import identify


def test_a_study_test_is_identified_with_the_papers_parameters():
    rec = study_test("case1/6deg/rep01", ["source.duration=60"])
    assert rec.meta["theta0_nominal_deg"] == 6.0 and rec.meta["differentiated"]
    ident = identify(rec)
    assert ident.omega0 == pytest.approx(2.8247, rel=5e-4)
    assert ident.friction == pytest.approx(0.0056, rel=0.05)
    assert ident.viscous == pytest.approx(0.0056, rel=0.05)


def test_an_unknown_study_test_names_what_exists():
    with pytest.raises(ConfigError, match="no test .case1/6deg/rep99.*case1/0.7deg/rep01"):
        study_test("case1/6deg/rep99", [])
