"""agents.make, register and the lazy import of later agents."""

import sys
import textwrap

import numpy as np
import pytest

import agents
from agents import registry
from agents.baselines import AllRandomAgent, HeuristicAgent, RandomGraspAgent
from agents.oracle import OracleAgent
from agents.svm import AffordanceSVM, OnlineSVMAgent, SVMAgent, save_model
from pile_task.types import N_FEATURES


@pytest.fixture
def clean_registry(monkeypatch):
    monkeypatch.setattr(registry, "_FACTORIES", dict(registry._FACTORIES))
    monkeypatch.setattr(registry, "LAZY_MODULES", dict(registry.LAZY_MODULES))


@pytest.fixture
def model_file(tmp_path):
    rng = np.random.default_rng(0)
    X = rng.normal(size=(60, N_FEATURES))
    return save_model(AffordanceSVM().fit(X, (X[:, :5] > 0).astype(int)), tmp_path / "m.json")


@pytest.mark.parametrize(
    "name, cls",
    [("all_random", AllRandomAgent), ("random_grasp", RandomGraspAgent), ("heuristic", HeuristicAgent)],
)
def test_baselines_by_name(name, cls):
    agent = agents.make(name)
    assert type(agent) is cls and agent.name == name
    assert type(agents.make(name, model_path="ignored.json")) is cls


def test_seed_kwarg_reaches_random_agents():
    from pile_task.types import CandidateSet, Facet

    f = Facet(np.zeros((4, 4), bool), np.zeros((1, 3)), np.zeros(3), np.eye(3)[:2], np.ones(2), np.eye(3)[2])
    c = CandidateSet([f] * 5, np.zeros((5, N_FEATURES)), np.ones(5, bool))
    assert agents.make("all_random", seed=3).rank(c) == AllRandomAgent(seed=3).rank(c)


def test_a_name_that_is_not_a_string_is_refused():
    with pytest.raises(ValueError, match="expected an agent name"):
        agents.make(["svm"])  # was TypeError: unhashable type


def test_unknown_name_lists_the_known_ones():
    with pytest.raises(ValueError) as e:
        agents.make("genius")
    for name in ("all_random", "random_grasp", "heuristic", "svm", "svm_online", "oracle", "rl"):
        assert name in str(e.value)
    assert set(agents.known_agents()) == set(agents.available())


def test_svm_agents_from_a_model_file(model_file):
    svm = agents.make("svm", model_path=model_file)
    assert type(svm) is SVMAgent and svm.name == "svm"
    online = agents.make("svm_online", model_path=str(model_file), carry_over=True)
    assert type(online) is OnlineSVMAgent and online.carry_over


def test_refit_learner_by_name_takes_its_start_rows(model_file):
    from agents.svm import RefitSVMAgent

    rows = (np.zeros((2, N_FEATURES)), np.array([[1, 0, 1, 0, 1], [1, 1, 0, 1, 0]]))
    refit = agents.make("svm_online_refit", model_path=model_file, base_data=rows, carry_over=True)
    assert type(refit) is RefitSVMAgent and refit.base_X.shape == (2, N_FEATURES) and refit.carry_over
    assert "svm_online_refit" in registry.NEEDS_TRAINING_ROWS
    with pytest.raises(ValueError, match="base_data"):
        agents.make("svm_online_refit", model_path=model_file)


def test_missing_model_says_how_to_train(tmp_path):
    with pytest.raises(FileNotFoundError, match="pile train-svm"):
        agents.make("svm", model_path=tmp_path / "missing.json")
    with pytest.raises(FileNotFoundError, match="pile train-svm"):
        agents.make("svm_online", model_path=tmp_path / "missing.json")


def test_default_model_path_is_under_the_repository():
    from pathlib import Path

    root = Path(registry.__file__).resolve().parents[1]
    assert registry.DEFAULT_MODEL_PATH == root / "assets" / "models" / "svm_default.json"
    assert (root / "agents" / "registry.py").is_file()


def test_oracle_by_name(model_file, tmp_path):
    # without a model the oracle searches the heuristic's order, with one the SVM's
    oracle = agents.make("oracle", budget=3, model_path=tmp_path / "none.json")
    assert type(oracle) is OracleAgent and type(oracle.base) is HeuristicAgent and oracle.budget == 3
    assert type(agents.make("oracle", model_path=model_file).base) is SVMAgent
    assert agents.make("oracle", model_path=model_file).budget == 4
    on_svm = agents.make("oracle", base="svm", model_path=model_file)
    assert type(on_svm.base) is SVMAgent
    on_random = agents.make("oracle", base="random_grasp", base_kwargs={"seed": 2})
    assert type(on_random.base) is RandomGraspAgent


def test_register_more_agents(clean_registry):
    class Mine(HeuristicAgent):
        name = "mine"

    agents.register("mine", lambda **kw: Mine(**kw))
    assert type(agents.make("mine", pulls_after_grasps=True)) is Mine
    assert "mine" in agents.available()
    with pytest.raises(ValueError, match="already registered"):
        agents.register("mine", lambda **kw: Mine())
    agents.register("mine", lambda **kw: HeuristicAgent(), overwrite=True)
    assert type(agents.make("mine")) is HeuristicAgent
    agents.register("not_an_agent", lambda **kw: object())
    with pytest.raises(ValueError, match="return an Agent"):
        agents.make("not_an_agent")
    with pytest.raises(ValueError, match="callable"):
        agents.register("x", 3)


def test_lazy_module_registers_itself(clean_registry, tmp_path, monkeypatch):
    (tmp_path / "lazy_agent_mod.py").write_text(
        textwrap.dedent(
            """
            from agents import register
            from agents.baselines import RandomGraspAgent

            class Lazy(RandomGraspAgent):
                name = "lazy"

            register("lazy", lambda **kw: Lazy(**kw))
            """
        )
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "lazy_agent_mod", raising=False)
    registry.LAZY_MODULES["lazy"] = "lazy_agent_mod"
    assert "lazy" not in registry._FACTORIES
    assert agents.make("lazy", seed=1).name == "lazy"
    registry.LAZY_MODULES["ghost"] = "no_such_module_for_agents"
    with pytest.raises(ValueError, match="not installed"):
        agents.make("ghost")
