"""The DDPG update benchmark: the function and its ``scripts/bench.py ddpg`` sub-command."""

from __future__ import annotations

import pytest
import torch

from sonic_rgc.bench import ddpg as bench
from sonic_rgc.cli import bench as bench_cli


def test_update_rates_times_both_paths_and_the_cli_prints_them(capsys: pytest.CaptureFixture[str]) -> None:
    threads = torch.get_num_threads()
    try:
        rates = bench.update_rates(blocks=2, block_updates=3)
        assert rates["agent"] > 0 and rates["reference"] > 0
        assert rates["ratio"] == pytest.approx(rates["agent"] / rates["reference"])
        bench_cli.main(["ddpg", "--threads", "1", "--blocks", "1", "--block-updates", "2"])
    finally:
        torch.set_num_threads(threads)
        torch.set_flush_denormal(False)  # the agent turned it on; a fresh process has it off
    out = capsys.readouterr().out
    assert "threads 1: DDPGAgent.update" in out and "x the reference" in out
    assert "ddpg" in bench_cli.SUITES
