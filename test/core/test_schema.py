"""The parameter schema: strict types, the dataclasses' defaults, the docs tables it makes, and the
normalised params file that rcl reads as simulate does."""
import copy
import dataclasses
from pathlib import Path

import pytest
import yaml

from nash_cl_ros.core.config import schema
from nash_cl_ros.core.config.params_file import list_problem, normalised, normalised_copy
from nash_cl_ros.core.config.schema import REQUIRED, find_key, with_tables
from nash_cl_ros.core.config.sections import (
    ExcitationSettings, ExtrapolationSpec, GameConfig, IdentifierSettings, ProbingSettings, RunSettings,
    load_params_file, read_params_file,
)
from nash_cl_ros.core.errors import ConfigError

from support.paths import TWO_PLAYER

ROOT = Path(__file__).resolve().parents[2]


def _edited(edit):
    shared, nodes = copy.deepcopy(read_params_file(TWO_PLAYER))
    edit(shared, nodes)
    return shared, nodes


@pytest.mark.parametrize("edit, parameter, message", [
    (lambda s, n: n["player_1"]["learner"].update(eta_a1=True), "player_1.learner.eta_a1", "must be a finite number, got True"),
    (lambda s, n: n["player_1"]["learner"].update(eta_a1="1.5"), "player_1.learner.eta_a1", "must be a finite number, got '1.5'"),
    (lambda s, n: s["run"].update(initial_state=["1", 2]), "run.initial_state", "must be a flat list of numbers"),
    (lambda s, n: s["run"].update(initial_state=[True, 2.0]), "run.initial_state", "must be a flat list of numbers"),
    (lambda s, n: s["run"].update(record_every=2.5), "run.record_every", "must be a positive integer, got 2.5"),
    (lambda s, n: s["run"].update(record_every="10"), "run.record_every", "must be a positive integer"),
    (lambda s, n: s["run"].update(mode=1), "run.mode", "must be one of lockstep, realtime"),
    (lambda s, n: s["game"].update(state_dim=[2]), "game.state_dim", "must be a positive integer"),
    (lambda s, n: s["game"].update(state_dim=True), "game.state_dim", "must be a positive integer"),
    (lambda s, n: s["game"].update(model=5), "game.model", "must be a string"),
    (lambda s, n: s["game"]["player_1"].update(Q=["1", 0, 0, 1]), "game.player_1.Q", "must be a flat list of numbers"),
    (lambda s, n: n["player_1"]["learner"]["extrapolation"].update(counts=[5, 2.5]), "player_1.learner.extrapolation.counts",
     "must be positive integers"),
    (lambda s, n: n["player_1"]["learner"].update(identifier={"enabled": 1}), "player_1.learner.identifier.enabled",
     "must be true or false"),
    (lambda s, n: n["player_1"]["learner"].update(identifier={"step_fraction": 2.0}), "player_1.learner.identifier.step_fraction",
     "must be below 2"),
    # a key set but not used by the kind (none) is still checked: a node declares every key it is given
    (lambda s, n: n["player_1"]["learner"]["extrapolation"].update(kind="none", low="wide"),
     "player_1.learner.extrapolation.low", "must be a flat list of numbers"),
])
def test_a_string_or_a_bool_where_a_number_belongs_is_refused(edit, parameter, message):
    with pytest.raises(ConfigError) as caught:
        GameConfig.from_sections(*_edited(edit))
    assert caught.value.parameter == parameter
    assert message in str(caught.value), str(caught.value)


def test_integral_decimals_count_as_integers_and_integers_as_numbers():
    config = GameConfig.from_sections(*_edited(lambda s, n: (
        s["run"].update(record_every=3.0, time_step=1 / 1000, initial_state=[1, -0.5]),
        n["player_1"]["learner"].update(eta_c1=1, gamma_initial=100),
        n["player_1"]["learner"]["extrapolation"].update(counts=[5.0, 5]),
    )))
    assert config.run.record_every == 3 and isinstance(config.run.record_every, int)
    assert config.run.initial_state == (1.0, -0.5)
    assert config.players[0].gains.eta_c1 == 1.0 and isinstance(config.players[0].gains.eta_c1, float)
    assert config.players[0].extrapolation.counts == (5, 5)


def _mixed_list_file(tmp_path) -> Path:
    """two_player.yaml as anyone writes it: integers beside decimals in lists."""
    text = TWO_PLAYER.read_text().replace("initial_state: [1.0, 1.0]", "initial_state: [1, -0.5]")
    assert "initial_state: [1, -0.5]" in text
    path = tmp_path / "mixed.yaml"
    path.write_text(text)
    return path


def test_a_list_mixing_integers_and_decimals_is_a_list_of_numbers_for_simulate_and_sweep(tmp_path):
    from nash_cl_ros.sweep.spec import SweepSpec, expand

    path = _mixed_list_file(tmp_path)
    assert load_params_file(path).run.initial_state == (1.0, -0.5)
    runs = expand(SweepSpec(str(path), {"learner.eta_a1": [5, 10.0]}))
    assert [run.config.run.initial_state for run in runs] == [(1.0, -0.5)] * 2
    assert [run.config.players[1].gains.eta_a1 for run in runs] == [5.0, 10.0]


def test_sweep_refuses_a_key_the_schema_does_not_have():
    from nash_cl_ros.sweep.spec import parse_set

    assert parse_set("player_2.learner.identifier.excitation.seed=1,2") == ("player_2.learner.identifier.excitation.seed", [1, 2])
    with pytest.raises(ConfigError, match=r"--set: 'learner.eta_a11': no such parameter"):
        parse_set("learner.eta_a11=1,2")


def test_the_normalised_copy_writes_every_number_of_a_double_key_as_a_decimal(tmp_path):
    path = _mixed_list_file(tmp_path)
    document = yaml.safe_load(path.read_text())
    document["/**/player_1"]["ros__parameters"]["learner"]["extrapolation"]["counts"] = [5, 5.0]
    assert list_problem(document) == ("run.initial_state: a list mixing integers and decimals; write every value "
                                      "with a decimal point, e.g. [1.0, -0.5]")
    document["/**"]["ros__parameters"]["game"]["my_model_gains"] = [1, 2.5]  # a user model's key
    normal = normalised(document)
    assert list_problem(normal) is None
    shared = normal["/**"]["ros__parameters"]
    assert shared["run"]["initial_state"] == [1.0, -0.5] and all(type(v) is float for v in shared["run"]["initial_state"])
    assert type(shared["run"]["record_every"]) is int  # an integer key stays an integer
    assert [type(v) for v in shared["game"]["player_1"]["Q"]] == [float] * 4
    assert shared["game"]["my_model_gains"] == [1.0, 2.5]
    learner = normal["/**/player_1"]["ros__parameters"]["learner"]
    assert learner["extrapolation"]["counts"] == [5, 5] and all(type(v) is int for v in learner["extrapolation"]["counts"])
    assert all(type(v) is float for v in learner["critic_initial"])
    # written and read back: what simulate reads from the original
    path.write_text(yaml.safe_dump(document))
    copied = normalised_copy(path, tmp_path)
    assert copied == str(tmp_path / "params.yaml")
    read_back, original = load_params_file(copied), load_params_file(path)
    assert (read_back.run, read_back.players, read_back.game.raw) == (original.run, original.players, original.game.raw)
    assert yaml.safe_load(Path(copied).read_text()) == normal
    # a file rcl reads as it is: handed over unchanged
    assert normalised_copy(TWO_PLAYER, tmp_path / "absent") == str(TWO_PLAYER)


def test_list_problem_names_other_mixtures_and_nested_lists():
    def problem(value):
        return list_problem({"/**": {"ros__parameters": {"run": {"initial_state": value}}}})

    assert problem([1.0, 2.0]) is None and problem([1, 2]) is None
    assert problem(["a", 1]) == "run.initial_state: a list mixing integers and strings; every item of a list must be of one type"
    assert problem([[1.0], [2.0]]).startswith("run.initial_state: must be a flat list")
    counts = {"/**/p": {"ros__parameters": {"learner": {"extrapolation": {"counts": [5, 5.0]}}}}}
    assert list_problem(counts) == ("learner.extrapolation.counts: a list mixing integers and decimals; write every "
                                    "value as a whole number")


@pytest.mark.parametrize("cls, section", [
    (RunSettings, schema.RUN), (ProbingSettings, schema.PROBING), (ExcitationSettings, schema.EXCITATION),
    (IdentifierSettings, schema.IDENTIFIER), (ExtrapolationSpec, schema.EXTRAPOLATION),
])
def test_every_dataclass_field_is_a_schema_key_with_the_schema_default(cls, section):
    for field in dataclasses.fields(cls):
        if field.name == "excitation":
            continue  # a section of its own
        key = section[field.name]
        if field.default is dataclasses.MISSING:
            assert key.default == REQUIRED, field.name
        elif field.name in ("control_rate", "learning_rate", "sample_period"):
            assert field.default is None and key.default == 0.0  # 0 in a file: the default rate (period), None here
        elif key.default not in (REQUIRED, None):
            assert field.default == key.default, field.name
    names = {f.name for f in dataclasses.fields(cls)}
    assert {key.name for key in section.keys} <= names, "a schema key no dataclass field holds"


def test_find_key_knows_every_section():
    assert find_key("run.initial_state").kind == "numbers"
    assert find_key("game.player_3.Q").kind == "numbers"
    assert find_key("learner.identifier.excitation.threshold").open_high
    assert find_key("learner.eta_c1").live and not find_key("learner.gamma_initial").live
    assert find_key("run.no_such_key") is None and find_key("robot_bridge.state_topic") is None


def test_the_docs_tables_are_what_the_schema_makes():
    page = (ROOT / "docs" / "configuration.md").read_text()
    for section in schema.SECTIONS:
        assert schema.TABLE_MARKER.format(section.path) in page, f"docs/configuration.md has no table of {section.path}"
    assert with_tables(page) == page, "docs/configuration.md differs from the schema: write it with schema.with_tables"
    assert "| `settle_tolerance` | 0.01 | > 0: " in page and "| `stack_size` | 30 | integer 1 … 10⁶: " in page
