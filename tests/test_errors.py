"""The option checks: one message form, ``NAME must be ..., got VALUE``, and the value back in its type."""

from __future__ import annotations

import numpy as np
import pytest

from sonic_rgc.errors import (
    ConfigError,
    check_choice,
    check_fraction,
    check_non_negative_int,
    check_number,
    check_positive_int,
)


def test_good_values_come_back_converted() -> None:
    assert check_positive_int("n", np.int64(3)) == 3 and type(check_positive_int("n", np.int64(3))) is int
    assert check_non_negative_int("seed", 0) == 0
    assert check_number("eta", np.float32(0.5), minimum=0.0, inclusive=False) == 0.5
    assert check_fraction("epsilon", 0, allow_zero=True) == 0.0
    assert check_choice("--policy", "noisy", ("greedy", "noisy")) == "noisy"


@pytest.mark.parametrize(
    ("check", "message"),
    [
        (lambda: check_positive_int("--total-steps", 0), "--total-steps must be a positive integer, got 0"),
        (lambda: check_positive_int("window", True), "window must be a positive integer, got True"),
        (lambda: check_positive_int("window", 2.0), "window must be a positive integer, got 2.0"),
        (
            lambda: check_non_negative_int("--eval-max-steps", -1, note="0 = no cap"),
            "--eval-max-steps must be a non-negative integer (0 = no cap), got -1",
        ),
        (lambda: check_number("eta", 0.0, minimum=0.0, inclusive=False), "eta must be > 0.0, got 0.0"),
        (
            lambda: check_number("beta", float("inf"), minimum=0.0, inclusive=True),
            "beta must be a finite number >= 0.0, got inf",
        ),
        (lambda: check_fraction("epsilon", 1.5), "epsilon must be in (0, 1], got 1.5"),
        (lambda: check_fraction("alpha", "x", allow_zero=True), "alpha must be a number in [0, 1], got 'x'"),
        (
            lambda: check_choice("--policy", "best", ("greedy", "noisy")),
            "--policy must be one of greedy, noisy, got 'best'",
        ),
    ],
)
def test_bad_values_are_config_errors_naming_the_option(check, message: str) -> None:
    with pytest.raises(ConfigError) as caught:
        check()
    assert str(caught.value) == message
