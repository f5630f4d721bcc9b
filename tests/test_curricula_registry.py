"""The registry: names, options from None / dict / dataclass, clear errors, tyro-ready options."""

from __future__ import annotations

import ast
import dataclasses
import inspect
import itertools
import textwrap

import pytest

from sonic_rgc.curricula.base import TaskSpace
from sonic_rgc.curricula.epopt import EPOpt, EPOptOptions
from sonic_rgc.curricula.joint import JointSampling
from sonic_rgc.curricula.registry import CURRICULA, make_curriculum, make_options
from sonic_rgc.curricula.rgc import RewardGuidedCurriculum, RgCOptions
from sonic_rgc.errors import ConfigError

SPACE = TaskSpace({"level": ["a", "b", "c"]})


def test_names_map_to_options_and_classes():
    assert sorted(CURRICULA) == ["epopt", "joint", "plr", "rgc", "tscl"]
    for name, curriculum_type in CURRICULA.items():
        curriculum = make_curriculum(name, SPACE, seed=1)
        assert isinstance(curriculum, curriculum_type) and curriculum.name == name
        assert isinstance(curriculum.options, curriculum_type.options_type)
        assert curriculum.next_round(0.0).train_tasks


def test_options_from_a_dict_or_a_dataclass():
    assert isinstance(make_curriculum("joint", SPACE, 0), JointSampling)
    epopt = make_curriculum("epopt", SPACE, 0, {"epsilon": 0.1, "batch_episodes": 10})
    assert isinstance(epopt, EPOpt) and epopt.options == EPOptOptions(epsilon=0.1, batch_episodes=10)
    rgc = make_curriculum("rgc", SPACE, 0, RgCOptions(episodes_per_round=3))
    assert isinstance(rgc, RewardGuidedCurriculum) and len(rgc.next_round(0.0).train_tasks) == 3


def test_unknown_name_lists_the_valid_ones():
    with pytest.raises(ConfigError, match=r"'alp'.*\['epopt', 'joint', 'plr', 'rgc', 'tscl'\]"):
        make_curriculum("alp", SPACE, 0)


def test_unknown_or_mistyped_options_are_refused():
    with pytest.raises(ConfigError, match=r"unknown option\(s\) \['K'\]"):
        make_options("rgc", {"K": 2})
    with pytest.raises(ConfigError, match="expected None, a dict or JointOptions"):
        make_options("joint", RgCOptions())
    with pytest.raises(ConfigError, match="epsilon"):
        make_options("rgc", {"epsilon": "0.1"})


@pytest.mark.parametrize(
    ("name", "options", "option"),
    [
        ("rgc", {"epsilon": 0.0}, "epsilon"),
        ("rgc", {"epsilon": 2.0}, "epsilon"),
        ("rgc", {"episodes_per_round": 0}, "episodes_per_round"),
        ("epopt", {"batch_episodes": 0}, "batch_episodes"),
        ("epopt", {"epsilon": 0.0}, "epsilon"),
        ("epopt", {"warmup_fraction": 2.0}, "warmup_fraction"),
        ("joint", {"episodes_per_round": -1}, "episodes_per_round"),
    ],
)
def test_bad_options_name_the_option(name, options, option):
    with pytest.raises(ConfigError, match=option):
        make_curriculum(name, SPACE, 0, options)


def test_empty_task_space_and_bad_seed():
    with pytest.raises(ConfigError, match="task space"):
        make_curriculum("rgc", TaskSpace({}), 0)
    with pytest.raises(ConfigError, match="seed"):
        make_curriculum("joint", SPACE, -3)


def _field_docstrings(options_type: type) -> dict[str, str]:
    """The string literal under each annotated field of the dataclass's source."""
    tree = ast.parse(textwrap.dedent(inspect.getsource(options_type)))
    body = tree.body[0].body
    docs = {}
    for stmt, following in itertools.pairwise(body):
        value = following.value if isinstance(following, ast.Expr) else None
        if (
            isinstance(stmt, ast.AnnAssign)
            and isinstance(value, ast.Constant)
            and isinstance(value.value, str)
        ):
            docs[stmt.target.id] = value.value
    return docs


def test_every_option_is_documented_and_parsed_by_tyro(capsys):
    tyro = pytest.importorskip("tyro")
    for options_type in (cls.options_type for cls in CURRICULA.values()):
        docs = _field_docstrings(options_type)
        assert sorted(docs) == sorted(f.name for f in dataclasses.fields(options_type))
        assert options_type() == tyro.cli(options_type, args=[])
        with pytest.raises(SystemExit):
            tyro.cli(options_type, args=["--help"])
        help_text = " ".join(capsys.readouterr().out.split())
        for doc in docs.values():
            assert " ".join(doc.split()[:4]) in help_text
    parsed = tyro.cli(RgCOptions, args=["--episodes-per-round", "3", "--eval-scope", "distribution"])
    assert parsed == RgCOptions(episodes_per_round=3, eval_scope="distribution")
