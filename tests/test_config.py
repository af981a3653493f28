"""Configuration base: strict models, TOML loading, readable validation errors."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

import pydantic
import pytest
from pydantic import Field

from soilpen.config import StrictModel, load_model, load_toml, validate_model
from soilpen.errors import ConfigError


class Saturating(StrictModel):
    form: Literal["saturating"]
    sigma0_Pa: float = Field(default=1.0e4, ge=0)
    mu: float = Field(gt=0)
    sigma_max_Pa: float = Field(gt=0)


class Linear(StrictModel):
    form: Literal["linear"]
    mu: float = Field(gt=0)


class Soil(StrictModel):
    rho0_kg_m3: float = Field(gt=0)
    yield_curve: Annotated[Saturating | Linear, Field(discriminator="form")]
    nodes_Pa: tuple[tuple[float, float], ...] = ()


class Scenario(StrictModel):
    velocity_m_s: float = Field(gt=0)
    soil: Soil


GOOD = {
    "velocity_m_s": 335.0,
    "soil": {"rho0_kg_m3": 1720.0,
             "yield_curve": {"form": "saturating", "mu": 1.14, "sigma_max_Pa": 2.75e8}},
}


def _with(path: tuple[str, ...], value, base=GOOD):
    """A deep copy of ``base`` with ``value`` put at ``path``."""
    import copy

    data = copy.deepcopy(base)
    node = data
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    return data


def _message(data) -> str:
    with pytest.raises(ConfigError) as info:
        validate_model(Scenario, data, source="scenario.toml")
    return str(info.value)


def test_valid_data_gives_frozen_hashable_model():
    model = validate_model(Scenario, GOOD, source="scenario.toml")
    assert model.soil.yield_curve.mu == 1.14
    assert model.soil.yield_curve.sigma0_Pa == 1.0e4
    with pytest.raises(pydantic.ValidationError):
        model.velocity_m_s = 1.0
    assert hash(model) == hash(validate_model(Scenario, GOOD, source="x"))


def test_bound_violation_names_file_and_dotted_key_through_the_union_tag():
    msg = _message(_with(("soil", "yield_curve", "mu"), -1.0))
    assert msg.startswith("scenario.toml: soil.yield_curve.mu: Input should be greater than 0")
    assert "-1.0" in msg


def test_unknown_key_is_named():
    assert _message(_with(("soil", "foo"), 1)) == "scenario.toml: unknown key 'soil.foo'"
    assert _message(_with(("soil", "yield_curve", "sigma_max"), 1.0)) == (
        "scenario.toml: unknown key 'soil.yield_curve.sigma_max'")


def test_missing_key_is_named():
    data = _with(("soil",), {"yield_curve": {"form": "linear", "mu": 1.0}})
    assert _message(data) == "scenario.toml: missing key 'soil.rho0_kg_m3'"


def test_list_positions_and_several_errors_in_one_line():
    data = _with(("soil", "nodes_Pa"), [[0.0, 1.0e4], [1.0e6, "x"]])
    data["velocity_m_s"] = 0.0
    msg = _message(data)
    assert "\n" not in msg
    parts = msg.split("; ")
    assert len(parts) == 2
    assert parts[0].startswith("scenario.toml: velocity_m_s: Input should be greater than 0")
    assert parts[1].startswith("scenario.toml: soil.nodes_Pa[1][1]: Input should be a valid")


def test_nan_is_rejected():
    msg = _message(_with(("velocity_m_s",), float("nan")))
    assert msg.startswith("scenario.toml: velocity_m_s: Input should be a finite number")


def test_validator_message_has_no_pydantic_prefix():
    class Ordered(StrictModel):
        p_low_Pa: float
        p_high_Pa: float

        @pydantic.model_validator(mode="after")
        def _ordered(self):
            if self.p_high_Pa <= self.p_low_Pa:
                raise ValueError("p_high_Pa must exceed p_low_Pa")
            return self

    with pytest.raises(ConfigError) as info:
        validate_model(Ordered, {"p_low_Pa": 2.0, "p_high_Pa": 1.0}, source="a.toml")
    assert str(info.value) == "a.toml: p_high_Pa must exceed p_low_Pa"


def test_load_toml_and_load_model(tmp_path):
    path = tmp_path / "scenario.toml"
    path.write_text(
        "velocity_m_s = 335.0\n"
        "[soil]\n"
        "rho0_kg_m3 = 1720.0\n"
        "nodes_Pa = [[0.0, 1.0e4], [1.0e6, 1.0e6]]\n"
        "[soil.yield_curve]\n"
        "form = 'linear'\n"
        "mu = 1.14\n"
    )
    assert load_toml(path)["soil"]["yield_curve"] == {"form": "linear", "mu": 1.14}
    model = load_model(Scenario, path)
    assert model.soil.nodes_Pa == ((0.0, 1.0e4), (1.0e6, 1.0e6))


def test_load_model_names_the_file_on_unknown_key(tmp_path):
    path = tmp_path / "scenario.toml"
    path.write_text("velocity_m_s = 1.0\n[soil]\nfoo = 1\n")
    with pytest.raises(ConfigError, match=r"scenario\.toml: unknown key 'soil\.foo'"):
        load_model(Scenario, path)


def test_load_toml_missing_file(tmp_path):
    with pytest.raises(ConfigError, match=r"nope\.toml: no such file"):
        load_toml(tmp_path / "nope.toml")


def test_load_toml_folder(tmp_path):
    with pytest.raises(ConfigError, match="folder"):
        load_toml(tmp_path)


def test_load_toml_syntax_error_names_line_and_column(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("a = 1\nb = = 2\n")
    with pytest.raises(ConfigError) as info:
        load_toml(path)
    msg = str(info.value)
    assert msg.startswith(f"{path}: line 2, column 5: ")
    assert "(at line" not in msg


def test_load_toml_duplicate_key_and_unterminated_table(tmp_path):
    dup = tmp_path / "dup.toml"
    dup.write_text("a = 1\na = 2\n")
    with pytest.raises(ConfigError, match="line 2"):
        load_toml(dup)
    end = tmp_path / "end.toml"
    end.write_text("a = 1\n[soil")
    with pytest.raises(ConfigError, match=r"end\.toml: line 2"):
        load_toml(end)


def test_load_toml_not_utf8(tmp_path):
    path = tmp_path / "latin1.toml"
    path.write_bytes(b"a = 1\nname = '\xe9'\n")
    with pytest.raises(ConfigError, match="line 2: not UTF-8"):
        load_toml(path)


@pytest.mark.parametrize("example", sorted(
    (Path(__file__).resolve().parents[1] / "examples").glob("*.toml")), ids=lambda p: p.name)
def test_every_shipped_scenario_file_validates(example):
    """The scenario files in examples/ are what users copy: each must load and validate."""
    from soilpen.scenarios import load_config_file, scenario_names

    name, settings = load_config_file(example)
    assert name in scenario_names()
    assert settings is not None
