"""The environment benchmark runs end to end (a smoke test; the figures themselves are not asserted)."""

from __future__ import annotations

import pytest

from sonic_rgc.bench import envs as bench


@pytest.mark.slow
def test_bench_prints_every_figure(capsys: pytest.CaptureFixture[str]) -> None:
    bench.main(["--frames", "200", "--repeats", "1", "--worker-rounds", "20", "--workers", "1", "2"])
    out = capsys.readouterr().out
    for line in (
        "bare emulator (cpu):",
        "full wrapper stack (wall):",
        "wrapper overhead (cpu):",
        "without blind frames (cpu):",
        "1 subprocess worker(s):",
        "2 subprocess worker(s):",
        "speed-up of 2 workers over 1:",
    ):
        assert line in out
