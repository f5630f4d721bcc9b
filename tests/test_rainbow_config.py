"""RainbowConfig: presets, validation, documented fields."""

from __future__ import annotations

import dataclasses
import inspect

import pytest

from rainbow import PRESETS, RainbowConfig, RainbowError, get_preset


def test_contest_preset_matches_the_reference_values():
    c = get_preset("contest")
    assert (c.encoder, c.hidden_size, c.dueling, c.noisy, c.noisy_sigma0) == ("nature", 512, True, True, 0.5)
    assert (c.distributional, c.num_atoms, c.v_min, c.v_max, c.double_q) == (True, 51, -200.0, 200.0, True)
    assert (c.n_step, c.gamma, c.learning_rate, c.adam_eps, c.batch_size) == (3, 0.99, 1e-4, 1.5e-4, 32)
    assert (c.replay_capacity, c.priority_alpha, c.priority_beta, c.priority_beta_final) == (
        500_000,
        0.5,
        0.4,
        0.4,
    )
    assert c.priority_epsilon == 0.1
    assert (c.learning_starts_transitions, c.update_period_steps, c.target_update_steps) == (20_000, 1, 8_192)
    # anyrl had no random warm-up, treated a time-limit truncation as a terminal, and learned from
    # unscaled rewards: faithful by default, the departures are options.
    assert (c.random_warmup, c.bootstrap_on_truncation, c.reward_scale) == (False, False, 1.0)


def test_hessel_preset_anneals_beta_and_updates_every_four_steps():
    c = get_preset("hessel")
    assert (c.learning_rate, c.v_min, c.v_max, c.update_period_steps) == (6.25e-5, -10.0, 10.0, 4)
    assert (c.priority_beta, c.priority_beta_final, c.replay_capacity) == (0.4, 1.0, 1_000_000)


def test_cpu_preset_is_smaller_than_contest():
    cpu, contest = get_preset("cpu"), get_preset("contest")
    assert cpu.encoder == "small" and cpu.hidden_size < contest.hidden_size
    assert cpu.update_period_steps > contest.update_period_steps
    assert cpu.replay_capacity < contest.replay_capacity
    assert cpu.learning_starts_transitions < contest.learning_starts_transitions


def test_cpu_short_100k_is_cpu_short_at_a_replay_ratio_of_four():
    short, long_ = get_preset("cpu-short"), get_preset("cpu-short-100k")
    assert long_.batch_size / long_.update_period_steps == 4.0
    assert short.batch_size / short.update_period_steps == 16.0
    # the target network is synced every 1,000 updates in both
    assert long_.target_update_steps / long_.update_period_steps == 1_000
    assert short.target_update_steps / short.update_period_steps == 1_000
    assert long_.learning_starts_transitions == 5_000
    changed = {"update_period_steps", "target_update_steps", "learning_starts_transitions"}
    same = {k: v for k, v in vars(long_).items() if k not in changed}
    assert same == {k: v for k, v in vars(short).items() if k not in changed}


def test_unknown_preset_lists_valid_names():
    valid = "contest, cpu, cpu-short, cpu-short-100k, der, hessel"
    with pytest.raises(RainbowError, match=rf"unknown Rainbow preset 'atari'.*{valid}"):
        get_preset("atari")


@pytest.mark.parametrize("field", ["replay_capacity", "batch_size", "n_step", "target_update_steps"])
@pytest.mark.parametrize("value", [0, -3])
def test_non_positive_sizes_are_rejected_by_name(field, value):
    with pytest.raises(RainbowError, match=f"{field} must be a positive integer"):
        RainbowConfig(**{field: value})


def test_other_bad_values_are_rejected():
    with pytest.raises(RainbowError, match="v_min must be below v_max"):
        RainbowConfig(v_min=1.0, v_max=-1.0)
    with pytest.raises(RainbowError, match="gamma"):
        RainbowConfig(gamma=1.5)
    with pytest.raises(RainbowError, match="max_grad_norm"):
        RainbowConfig(max_grad_norm=0.0)
    with pytest.raises(RainbowError, match="replay_capacity"):
        get_preset("contest").replace(replay_capacity=0)


def test_every_field_is_documented():
    source = inspect.getsource(RainbowConfig)
    for f in dataclasses.fields(RainbowConfig):
        after = source.split(f"    {f.name}:", 1)[1].split("\n", 2)
        assert after[1].strip().startswith('"""'), f"field {f.name} has no docstring"


def test_presets_are_valid_configs():
    for name, preset in PRESETS.items():
        assert get_preset(name) is preset
        preset.validate()


def test_der_preset_has_data_efficient_rainbows_published_settings():
    der = get_preset("der")
    assert (der.encoder, der.hidden_size, der.noisy_sigma0, der.num_atoms) == ("der", 256, 0.1, 51)
    assert (der.v_min, der.v_max, der.n_step, der.gamma) == (-10.0, 10.0, 20, 0.99)
    assert (der.update_period_steps, der.batch_size, der.target_update_steps) == (1, 32, 2_000)
    assert (der.learning_rate, der.adam_eps, der.max_grad_norm) == (1e-4, 1.5e-4, 10.0)
    assert (der.learning_starts_transitions, der.random_warmup) == (1_600, False)
    assert der.replay_capacity == 100_000
    assert (der.priority_alpha, der.priority_beta, der.priority_beta_final) == (0.5, 0.4, 1.0)
    assert der.priority_beta_anneal_steps == 100_000 and der.noisy and der.dueling and der.double_q
