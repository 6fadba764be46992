"""Inverse design: objectives, the tbexp_optuna sweeper, a tiny study end to end, kill -9 resume."""

import math
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tbexp.design.objective import ObjectiveSpec, objective_values, product_at_energy

optuna = pytest.importorskip("optuna")


def row(e, p, n):
    return {"input_energy_mean": e, "tb_product_normalized_mean": p, "n_impacts_mean": n}


ROWS = [row(5e-3, 1.00, 0), row(8e-3, 1.02, 0), row(1.2e-2, 1.06, 0), row(2e-2, 0.5, 3), row(4e-2, 0.2, 6)]


def test_sub_impact_product_interpolates_in_log_energy():
    w = math.log(1e-2 / 8e-3) / math.log(1.2e-2 / 8e-3)
    assert product_at_energy(ROWS, 1e-2, impacting=False) == pytest.approx((1 - w) * 1.02 + w * 1.06, rel=1e-12)


def test_above_impact_product_needs_two_impacting_neighbours():
    w = math.log(3e-2 / 2e-2) / math.log(2)
    assert product_at_energy(ROWS, 3e-2, impacting=True) == pytest.approx((1 - w) * 0.5 + w * 0.2, rel=1e-12)
    # 1.5e-2 lies between a non-impacting and an impacting angle: no bracket on either side
    assert product_at_energy(ROWS, 1.5e-2, impacting=False) is None
    assert product_at_energy(ROWS, 1.5e-2, impacting=True) is None


def test_a_failed_test_between_two_angles_breaks_the_bracket():
    failed = {"input_energy_mean": 1.0e-2, "tb_product_normalized_mean": float("nan"), "n_impacts_mean": 1}
    assert product_at_energy(ROWS + [failed], 1.1e-2, impacting=False) is None
    assert product_at_energy(ROWS + [failed], 9e-3, impacting=False) is None


def test_a_test_at_the_target_energy_decides_alone():
    at = {"input_energy_mean": 1e-2 * (1 + 1e-9), "tb_product_normalized_mean": 1.03, "n_impacts_mean": 0}
    assert product_at_energy(ROWS + [at], 1e-2, impacting=False) == 1.03
    hit = {**at, "n_impacts_mean": 2}
    assert product_at_energy(ROWS + [hit], 1e-2, impacting=False) is None  # it impacts: penalty


def test_target_angles_release_at_the_target_energies():
    from tbexp.design.objective import target_angles
    from tbexp.model.cases import case_model, load_case

    spec = ObjectiveSpec(energy=1e-2, energy_above=3e-2)
    model = case_model("case3")
    for angle, e in zip(target_angles(load_case("case3"), spec), (1e-2, 3e-2), strict=False):
        assert model.input_energy(math.radians(angle)) == pytest.approx(e, rel=1e-6)


def test_penalties_when_the_target_is_out_of_reach():
    spec = ObjectiveSpec(kind="range", energy=1.5e-2, energy_above=1e-1)
    assert objective_values(ROWS, spec) == (0.0, 2.0)
    assert ObjectiveSpec(kind="range").directions == ("maximize", "minimize")


def test_stacks_behind_the_block_face_are_infeasible():
    spec = ObjectiveSpec(stack_setback=0.019)
    case = {"barrier": {"enabled": True, "clearance": 0.02}, "magnets": {"model": "dipole", "offset": 0.03}}
    assert spec.feasible(case)
    case["magnets"]["offset"] = 0.04
    assert not spec.feasible(case)


def test_bad_objective_keys_are_named():
    with pytest.raises(ValueError, match="objective.kind"):
        ObjectiveSpec(kind="best")
    with pytest.raises(ValueError, match="enrgy"):
        ObjectiveSpec.from_config({"enrgy": 1e-2})


def test_search_space_grammar_maps_to_optuna_distributions():
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from optuna.distributions import CategoricalDistribution, FloatDistribution, IntDistribution

    from tbexp.design.sweeper import distribution_from_override

    parse = OverridesParser.create().parse_override
    d = distribution_from_override(parse("a=interval(0.01, 0.05)"))
    assert d == FloatDistribution(0.01, 0.05)
    assert distribution_from_override(parse("a=tag(log, interval(1e-8, 1e-6))")) == FloatDistribution(1e-8, 1e-6, log=True)
    assert distribution_from_override(parse("a=choice(1, 2, 4)")) == CategoricalDistribution([1, 2, 4])
    assert distribution_from_override(parse("a=range(1, 5)")) == IntDistribution(1, 4)
    assert distribution_from_override(parse("a=3")) == "3"


def test_dead_owners_running_trial_is_requeued_once(tmp_path):
    from tbexp.design.sweeper import OWNER, RETRY_OF, STALE, remaining_trials, requeue_stale

    url = f"sqlite:///{tmp_path / 'o.db'}"
    study = optuna.create_study(storage=url, study_name="s", direction="maximize")
    dist = {"x": optuna.distributions.FloatDistribution(0, 1)}
    done = study.ask(dist)
    study.tell(done, 1.0)
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    t = study.ask(dist)
    t.set_user_attr(OWNER, f"{socket.gethostname()}:{dead.pid}")
    alive = study.ask(dist)
    alive.set_user_attr(OWNER, f"{socket.gethostname()}:{os.getpid()}")
    assert remaining_trials(study, 5) == 2
    assert requeue_stale(study, stale_after=3600) == 1
    assert requeue_stale(study, stale_after=3600) == 0  # a second worker finds nothing to do
    trials = study.get_trials(deepcopy=False)
    assert trials[t.number].state == optuna.trial.TrialState.FAIL and trials[t.number].user_attrs[STALE]
    waiting = [x for x in trials if x.state == optuna.trial.TrialState.WAITING]
    assert len(waiting) == 1 and waiting[0].user_attrs[RETRY_OF] == t.number
    assert remaining_trials(study, 5) == 3  # the stale trial does not count; the requeued one runs
    again = study.ask(dist)
    assert again.number == waiting[0].number and again.params == t.params


def tbexp_cmd(tmp_path: Path, n_trials: int, *extra: str) -> list[str]:
    exe = Path(sys.executable).with_name("tbexp")
    return [str(exe), "-m", "+experiment=optimize_case3", f"hydra.sweeper.n_trials={n_trials}",
            "hydra/launcher=basic", "hydra.sweeper.n_jobs=1", f"runs_dir={tmp_path / 'runs'}",
            f"hydra.sweep.dir={tmp_path / 'sweep'}", "source.duration=40", "case.angles_deg=[3.0,3.5,6.0,7.5]",
            "progress=false", "objective.energy_above=4e-2", *extra]


def completed(url: str, name: str = "optimize_case3"):
    study = optuna.load_study(study_name=name, storage=url)
    return study, [t for t in study.get_trials() if t.state == optuna.trial.TrialState.COMPLETE]


@pytest.mark.integration  # whole sweeps in worker processes, MLflow imported in each (docs/testing.md)
def test_tiny_study_runs_logs_and_returns_objectives(tmp_path):
    out = subprocess.run(tbexp_cmd(tmp_path, 3), cwd=tmp_path, capture_output=True, text=True, timeout=1200)
    assert out.returncode == 0, out.stderr[-3000:]
    study, done = completed(f"sqlite:///{tmp_path / 'runs' / 'optuna.db'}")
    assert len(done) == 3 and len(study.trials) == 3
    assert all(0.0 <= t.value <= 1.2 for t in done)
    from mlflow.tracking import MlflowClient

    client = MlflowClient(f"sqlite:///{tmp_path / 'runs' / 'mlflow.db'}")
    exp = client.get_experiment_by_name("tbexp-optimize")
    runs = client.search_runs([exp.experiment_id])
    trials = {r.data.tags["optuna.trial"]: r for r in runs if "optuna.trial" in r.data.tags}
    assert sorted(trials) == ["0", "1", "2"]
    for t in done:
        assert trials[str(t.number)].data.metrics["objective"] == pytest.approx(t.value, rel=1e-12)
    sweep = [r for r in runs if r.data.tags.get("tbexp.kind") == "sweep" or "optuna.best_trials" in r.data.tags]
    arts = {a.path for a in client.list_artifacts(sweep[0].info.run_id)}
    assert {"optuna_history.png", "optuna_importances.png", "best_trials_tb.png", "optuna_trials.csv"} <= arts


@pytest.mark.slow
def test_study_resumes_after_kill_9_without_losing_or_duplicating_trials(tmp_path):
    url = f"sqlite:///{tmp_path / 'runs' / 'optuna.db'}"
    proc = subprocess.Popen(tbexp_cmd(tmp_path, 4), cwd=tmp_path, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.time() + 600
        while time.time() < deadline:  # kill once a trial is done and the next one is running
            if (tmp_path / "runs" / "optuna.db").exists():
                try:
                    study, done = completed(url)
                    running = [t for t in study.get_trials() if t.state == optuna.trial.TrialState.RUNNING]
                    if done and running:
                        break
                except Exception:
                    pass
            assert proc.poll() is None, "the study ended before it could be killed"
            time.sleep(0.5)
        else:
            pytest.fail("no trial completed within 600 s")
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    killed = [t.number for t in completed(url)[0].get_trials() if t.state == optuna.trial.TrialState.RUNNING]
    assert killed
    out = subprocess.run(tbexp_cmd(tmp_path, 4), cwd=tmp_path, capture_output=True, text=True, timeout=1200)
    assert out.returncode == 0, out.stderr[-3000:]
    study, done = completed(url)
    assert len(done) == 4
    trials = study.get_trials()
    for k in killed:
        assert trials[k].state == optuna.trial.TrialState.FAIL and trials[k].user_attrs["tbexp.stale"]
        retries = [t for t in done if t.user_attrs.get("tbexp.retry_of") == k]
        assert len(retries) == 1 and retries[0].params == trials[k].params
    keys = [tuple(sorted(t.params.items())) for t in done]
    assert len(set(keys)) == len(keys)


def test_the_ask_lock_lets_one_worker_count_and_ask_at_a_time(tmp_path):
    import threading

    from tbexp.design.sweeper import ask_lock

    url = f"sqlite:///{tmp_path / 'optuna.db'}"
    order, held = [], threading.Event()

    def first():
        with ask_lock(url, "s"):
            held.set()
            time.sleep(2.0)  # the second worker asks meanwhile: it must wait
            order.append("first out")

    def second():
        held.wait(60)
        with ask_lock(url, "s"):
            order.append("second in")

    ts = [threading.Thread(target=first), threading.Thread(target=second)]
    for t in ts:
        t.start()
    for t in ts:
        t.join(120)
    assert order == ["first out", "second in"]
    assert (tmp_path / "optuna.db.ask.lock").exists()
