"""Files of a run (pcrl.io): atomic writes with the permissions of a plain open(), the metrics log."""

from __future__ import annotations

import json
import os
import stat
from pathlib import Path

import pytest

from pcrl import io as pio


@pytest.fixture
def umask():
    """Sets the process umask for one test and restores the previous one afterwards."""
    saved = os.umask(0o022)
    os.umask(saved)

    def set_umask(value: int) -> None:
        os.umask(value)

    yield set_umask
    os.umask(saved)


def _mode(path: Path) -> int:
    return stat.S_IMODE(os.stat(path).st_mode)


def _leftovers(directory: Path) -> list[str]:
    return sorted(name for name in os.listdir(directory) if name.endswith(".tmp"))


# Every writer of pcrl.io, each given a path.
WRITERS = {
    "bytes": lambda path: pio.atomic_write_bytes(path, b"\x00\x01"),
    "text": lambda path: pio.atomic_write_text(path, "HV 1.5\n"),
    "json": lambda path: pio.atomic_write_json(path, {"hv": 1.5}),
    "csv": lambda path: pio.atomic_write_csv(path, ["p0", "p1"], [[0.5, 0.5]]),
    "torch": lambda path: pio.atomic_torch_save(path, {"step": 3}),
}


@pytest.mark.parametrize("writer", sorted(WRITERS))
@pytest.mark.parametrize(("mask", "expected"), [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_written_files_get_the_mode_of_a_plain_open(tmp_path, umask, writer, mask, expected):
    umask(mask)
    path = tmp_path / f"result-{writer}"
    WRITERS[writer](path)
    with open(tmp_path / "plain", "w") as handle:
        handle.write("x")
    assert _mode(path) == expected
    assert _mode(path) == _mode(tmp_path / "plain")
    assert _leftovers(tmp_path) == []


def test_a_replaced_file_gets_the_mode_of_the_current_umask(tmp_path, umask):
    umask(0o077)
    path = tmp_path / "eval.json"
    pio.atomic_write_json(path, {"round": 1})
    assert _mode(path) == 0o600
    umask(0o022)
    pio.atomic_write_json(path, {"round": 2})
    assert _mode(path) == 0o644
    assert pio.read_json(path) == {"round": 2}


def test_atomic_write_replaces_the_content_and_creates_the_directory(tmp_path):
    path = tmp_path / "run" / "figures" / "out.bin"
    pio.atomic_write_bytes(path, b"first")
    pio.atomic_write_bytes(path, b"second, longer")
    assert path.read_bytes() == b"second, longer"
    assert _leftovers(path.parent) == []


def test_a_failed_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path):
    path = tmp_path / "eval.json"
    pio.atomic_write_text(path, "old\n")
    # Writing a str to the binary temporary file fails inside the try block.
    with pytest.raises(TypeError):
        pio.atomic_write_bytes(path, "not bytes")  # type: ignore[arg-type]
    assert path.read_text() == "old\n"
    assert _leftovers(tmp_path) == []


def test_the_temporary_file_lies_beside_the_target(tmp_path, monkeypatch):
    seen: list[tuple[str, str]] = []
    real_replace = os.replace

    def spy(src, dst):
        seen.append((str(src), str(dst)))
        assert os.path.exists(src) and Path(src).read_bytes() == b"payload"
        real_replace(src, dst)

    monkeypatch.setattr(pio.os, "replace", spy)
    pio.atomic_write_bytes(tmp_path / "model.pt", b"payload")
    assert len(seen) == 1
    src, dst = seen[0]
    assert Path(src).parent == tmp_path and Path(src).name.startswith(".model.pt.")
    assert dst == str(tmp_path / "model.pt")


def test_json_and_csv_round_trip(tmp_path):
    pio.atomic_write_json(tmp_path / "a.json", {"b": [1, 2], "a": 0.25})
    assert pio.read_json(tmp_path / "a.json") == {"a": 0.25, "b": [1, 2]}
    assert (tmp_path / "a.json").read_text().endswith("}\n")
    pio.atomic_write_csv(tmp_path / "a.csv", ["x", "y"], [[1, 2.5], [3, "z"]])
    assert (tmp_path / "a.csv").read_text() == "x,y\n1,2.5\n3,z\n"


def test_metrics_log_truncates_to_its_offset_on_resume(tmp_path, umask):
    umask(0o022)
    log = pio.MetricsLog(tmp_path)
    log.write({"round": 0, "hv": 1.0})
    offset = log.offset
    log.write({"round": 1, "hv": 2.0})
    log.close()
    assert _mode(tmp_path / pio.METRICS_FILE) == 0o644
    # A run resumed from the checkpoint taken after round 0 drops round 1 and goes on.
    log = pio.MetricsLog(tmp_path, offset=offset)
    log.write({"round": 1, "hv": 3.0})
    log.close()
    assert pio.read_metrics(tmp_path) == [{"hv": 1.0, "round": 0}, {"hv": 3.0, "round": 1}]
    lines = (tmp_path / pio.METRICS_FILE).read_text().splitlines()
    assert [json.loads(line)["hv"] for line in lines] == [1.0, 3.0]
