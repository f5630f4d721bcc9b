"""The learner benchmark's matmul probe sizes itself to the hardware."""

from __future__ import annotations

import pytest
import torch

from rainbow import bench


def test_matmul_probe_grows_to_the_largest_size_while_products_are_cheap() -> None:
    gflops, size = bench.matmul_gflops(torch.float32, sizes=(32, 64), grow_below_s=10.0, iters=2)
    assert size == 64 and gflops > 0


def test_matmul_probe_stops_at_the_first_size_that_is_already_slow() -> None:
    gflops, size = bench.matmul_gflops(torch.float32, sizes=(64, 128, 256), grow_below_s=0.0, iters=2)
    assert size == 64 and gflops > 0


def test_matmul_probe_needs_a_size() -> None:
    with pytest.raises(ValueError, match="at least one size"):
        bench.matmul_gflops(torch.float32, sizes=())
