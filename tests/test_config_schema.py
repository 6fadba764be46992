"""Configs: the shipped groups compose, and the schema reports bad keys with their full path."""

import shutil

import pytest
from helpers import compose_cfg
from omegaconf import OmegaConf

from tbexp.errors import ConfigError
from tbexp.experiment.run.study import prepare, to_container
from tbexp.model.cases import conf_dir, load_case

PAPER_GRID_CASE2 = [0.7, 1.0, 1.2, 1.5, 3.3, 5.1, 6.9, 8.6, 9.6, 11.2]
PAPER_GRID_CASE3 = [1.9, 2.3, 2.5, 2.9, 3.3, 4.6, 6.2, 6.9, 8.6, 9.6]


@pytest.mark.parametrize("case", ["case1", "case2", "case3"])
def test_each_shipped_case_composes_and_validates(case, tmp_path):
    cfg = compose_cfg([f"case={case}"], runs_dir=tmp_path)
    study = prepare(cfg)
    assert study.case == case
    assert cfg.repeats == 8 and cfg.seed == 0


def test_paper_grids_are_the_papers():
    assert list(compose_cfg(["case=case2"]).case.angles_deg) == PAPER_GRID_CASE2
    assert list(compose_cfg(["case=case3"]).case.angles_deg) == PAPER_GRID_CASE3


def test_case1_grid_is_case2_grid_plus_identification_and_validation_angles():
    grid = list(compose_cfg(["case=case1"]).case.angles_deg)
    assert sorted(grid) == sorted(PAPER_GRID_CASE2 + [6.0, 15.0])


def test_case2_parameters_are_the_identified_ones():
    c = compose_cfg(["case=case2"]).case
    assert (c.omega0, c.viscous, c.friction) == (2.8247, 0.0056, 0.0056)
    assert c.barrier.enabled and c.barrier.clearance == 0.03 and c.barrier.restitution == 0.6


def test_misspelt_override_key_names_full_path():
    with pytest.raises(Exception) as err:
        compose_cfg(["case.barrier.restitutio=0.5"])
    assert "case.barrier.restitutio" in str(err.value)


def test_wrong_type_names_full_path():
    with pytest.raises(Exception) as err:
        compose_cfg(["case.omega0=fast"])
    assert "case.omega0" in str(err.value)


def _full_case_text(name: str) -> str:
    """A shipped case as one complete YAML (base and deltas composed), as a user would write it."""
    import yaml

    return yaml.safe_dump(load_case(name), sort_keys=False)


def _user_conf(tmp_path, case_text: str):
    conf = tmp_path / "conf"
    shutil.copytree(conf_dir(), conf)
    (conf / "case" / "mine.yaml").write_text(case_text)
    return conf


def test_misspelt_key_in_a_user_case_yaml_names_full_path(tmp_path):
    text = _full_case_text("case2").replace("restitution: 0.6", "restitutoin: 0.6")
    assert "restitutoin" in text
    conf = _user_conf(tmp_path, text)
    with pytest.raises(Exception) as err:
        compose_cfg(["case=mine"], config_dir=conf)
    msg = str(err.value)
    assert "restitutoin" in msg and "case.barrier" in msg


def _case_text_without(name: str, key: str) -> str:
    import yaml

    case = load_case(name)
    del case[key]
    return yaml.safe_dump(case, sort_keys=False)


def test_missing_value_in_a_user_case_yaml_is_reported_before_any_test(tmp_path):
    # angles_deg has no default (omega0, the model's, has one since it is stated once)
    conf = _user_conf(tmp_path, _case_text_without("case2", "angles_deg"))
    cfg = compose_cfg(["case=mine"], config_dir=conf)
    with pytest.raises(ConfigError) as err:  # one line naming the key (was omegaconf's MissingMandatoryValue)
        prepare(cfg)
    assert "case.angles_deg" in str(err.value) and "\n" not in str(err.value)


def test_a_user_case_without_the_identified_model_takes_the_apparatus_s(tmp_path):
    from tbexp.model import apparatus

    text = _case_text_without("case2", "omega0")
    conf = _user_conf(tmp_path, text)
    cfg = compose_cfg(["case=mine"], config_dir=conf)
    assert cfg.case.omega0 == apparatus.OMEGA0 == 2.8247 and cfg.case.viscous == apparatus.VISCOUS


def test_bad_physical_value_is_reported_by_name_before_any_test(tmp_path):
    cfg = compose_cfg(["case.barrier.restitution=1.5"], runs_dir=tmp_path)
    with pytest.raises(ValueError, match="restitution"):
        prepare(cfg)


def test_unknown_analyzer_parameter_names_its_path(tmp_path):
    cfg = compose_cfg(["+analyzers.params.envelope.min_heigth=0.02"], runs_dir=tmp_path)
    with pytest.raises(ValueError, match=r"analyzers\.params\.envelope.*min_heigth"):
        prepare(cfg)


def test_wrong_type_of_analyzer_parameter_is_reported(tmp_path):
    cfg = compose_cfg(["analyzers.params.envelope.left=7"], runs_dir=tmp_path)
    with pytest.raises(ValueError, match=r"analyzers\.params\.envelope\.left"):
        prepare(cfg)


def test_unknown_analyzer_is_reported(tmp_path):
    cfg = compose_cfg(["analyzers.run=[envelope,bandwith]"], runs_dir=tmp_path)
    with pytest.raises(ValueError, match="bandwith"):
        prepare(cfg)


def test_resolved_config_is_plain_data(tmp_path):
    c = to_container(compose_cfg([], runs_dir=tmp_path))
    assert OmegaConf.create(c).case.barrier.restitution == 0.6
    assert isinstance(c["case"]["angles_deg"], list)




def test_sweep_jobs_are_hydras_basic_sweeper_jobs():
    # sweep_jobs reimplements the private BasicSweeper.split_arguments through the public
    # Override API; where the private one exists, the two agree job for job
    from hydra.core.override_parser.overrides_parser import OverridesParser

    from tbexp.experiment.jobs.sweep import sweep_jobs

    parser = OverridesParser.create()
    for args in (["case=case1,case2,case3"], ["case=case2", "seed=0,1", "case.barrier.restitution=0.5,0.6,0.7"],
                 ["repeats=2", "+x=range(0,3)", "y=choice(a,b)"], ["a=1"]):
        jobs = sweep_jobs(parser.parse_overrides(args))
        try:
            from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
        except ImportError:  # a Hydra without it: the count of the product still holds
            continue
        ref = [job for batch in BasicSweeper.split_arguments(parser.parse_overrides(args), None) for job in batch]
        assert jobs == [list(j) for j in ref]
    assert sweep_jobs(parser.parse_overrides(["a=1,2", "b=x,y,z"]))[:2] == [["a=1", "b=x"], ["a=1", "b=y"]]


def test_sweep_jobs_refuse_an_interval_sweep_in_one_line():
    from hydra.core.override_parser.overrides_parser import OverridesParser

    from tbexp.errors import ConfigError
    from tbexp.experiment.jobs.sweep import sweep_jobs

    with pytest.raises(ConfigError, match=r"^x: interval sweep needs a sweeper"):
        sweep_jobs(OverridesParser.create().parse_overrides(["x=interval(0,1)"]))
