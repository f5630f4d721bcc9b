"""What a run records about its machine: the CPU model, versions and commit."""

from __future__ import annotations

from pathlib import Path

from sonic_rgc.train.metadata import cpu_model, package_versions, run_metadata


def test_the_cpu_model_comes_from_the_model_name_line(tmp_path: Path) -> None:
    cpuinfo = tmp_path / "cpuinfo"
    cpuinfo.write_text("processor\t: 0\nvendor_id\t: AuthenticAMD\nmodel name\t: AMD EPYC 7B13\n")
    assert cpu_model(cpuinfo) == "AMD EPYC 7B13"


def test_a_machine_without_cpuinfo_still_gets_a_cpu_name(tmp_path: Path) -> None:
    name = cpu_model(tmp_path / "missing")
    assert isinstance(name, str) and name


def test_run_metadata_records_the_cpu_and_keeps_the_callers_fields() -> None:
    metadata = run_metadata(backend="synthetic")
    assert metadata["cpu"] == cpu_model()
    assert metadata["cpu_count"] >= 1
    assert metadata["backend"] == "synthetic"
    assert set(package_versions()) <= set(metadata["packages"])
