"""Run directories under faults: kill -9 and resume, two trainers on one directory, damaged files, a full disk.

Every case trains real PCRL-PPO on a small Fruit-Tree budget. The subprocess cases run ``pcrl
train`` as a user would; the damaged-file cases train in this process and damage the files
between a crash and the resume. What each case checks is that the run directory survives: no
file is ever half-written, a resumed run repeats the uninterrupted one record for record, and
every error names the file and says what happened.

The ten kill moments come from ``PCRL_FAULT_SEED`` (default 18); a failure message names the
seed and the moment, so that ``PCRL_FAULT_SEED=<seed> pytest tests/python/test_faults.py``
draws the same moments again.
"""

from __future__ import annotations

import csv
import errno
import hashlib
import json
import os
import re
import shutil
import signal
import struct
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch
from crashing import Crash, crashing_trainer

import pcrl
from pcrl import cli
from pcrl import io as pio
from pcrl.config import make_config
from pcrl.run import CheckpointFallbackWarning, ConfigMismatchError, train

#: The seed of the kill moments.
FAULT_SEED = int(os.environ.get("PCRL_FAULT_SEED", "18"))

#: The subprocess runs' settings: 16 rounds of 2 envs x 2 episodes, a checkpoint after every round.
RUN_ARGS = [
    "--seed",
    "3",
    "--reward-dim",
    "3",
    "--num-preference-samples",
    "32",
    "--episodes-per-preference",
    "2",
    "--num-envs",
    "2",
    "--timesteps-per-update",
    "8",
    "--hidden-units",
    "32",
    "--checkpoint-every",
    "1",
    "--eval-resolution",
    "0.25",
    "--no-progress",
    "--no-plots",
]
ROUNDS = 16
#: Best-agent selection every 4 rounds (it writes best.pt, best.json and best-eval.* between checkpoints).
SELECT = ["--select-every", "4"]

#: The name pattern of pcrl.io's temporary files (what a writer killed mid-write leaves behind).
TEMP_NAME = re.compile(r"^\..+\.[0-9a-f]{12}\.tmp$")


def _env() -> dict[str, str]:
    """The environment of a subprocess: the same import path as this test process."""
    return {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}


def _train_cmd(run_dir: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "pcrl", "train", "fruit-tree", "--run-dir", str(run_dir), *RUN_ARGS, *extra]


def _resume_cmd(run_dir: Path) -> list[str]:
    return [sys.executable, "-m", "pcrl", "train", "--resume", str(run_dir), "--no-plots"]


def _records(run_dir: Path) -> list[dict]:
    """metrics.jsonl without its wall times."""
    return [{k: v for k, v in r.items() if k not in ("wall_s", "train_wall_s")} for r in pio.read_metrics(run_dir)]


def _round_records(run_dir: Path) -> list[dict]:
    return [r for r in _records(run_dir) if "round" in r]


def _temporaries(run_dir: Path) -> list[str]:
    return sorted(entry.name for entry in run_dir.iterdir() if TEMP_NAME.match(entry.name))


def _same(a, b) -> bool:
    """Equality of nested checkpoint contents, tensors compared exactly."""
    if isinstance(a, torch.Tensor) or isinstance(b, torch.Tensor):
        return isinstance(a, torch.Tensor) and isinstance(b, torch.Tensor) and torch.equal(a, b)
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return a == b


def _assert_no_corrupt_file(run_dir: Path, context: str) -> None:
    """Every file of the run under its own name reads back whole (temporaries aside)."""
    for entry in sorted(run_dir.iterdir()):
        name = entry.name
        if TEMP_NAME.match(name) or name == pio.RunLock.FILE:
            continue
        try:
            if name.endswith(".pt"):
                pio.load_torch(entry)
            elif name.endswith(".json"):
                pio.read_json(entry)
            elif name == pio.METRICS_FILE:
                data = entry.read_bytes()
                assert not data or data.endswith(b"\n"), "its last line is unterminated"
                pio.read_metrics(run_dir)
            elif name.endswith(".csv"):
                rows = list(csv.reader(entry.read_text().splitlines()))
                assert rows and all(len(row) == len(rows[0]) for row in rows), "ragged rows"
        except (pio.RunFileError, AssertionError) as error:
            raise AssertionError(f"{context}: {name} is corrupt ({error})") from None


def _wait_for(predicate, proc: subprocess.Popen | None, timeout: float, what: str) -> None:
    """Polls ``predicate`` every 5 ms until it holds; fails if ``proc`` ends first or time runs out."""
    deadline = time.monotonic() + timeout
    while not predicate():
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f"the process ended (exit {proc.returncode}) before {what}")
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}")
        time.sleep(0.005)


def _round_count(run_dir: Path) -> int:
    """Round records in metrics.jsonl right now (a line being written is not counted)."""
    try:
        lines = (run_dir / pio.METRICS_FILE).read_bytes().splitlines()
    except FileNotFoundError:
        return 0
    return sum(1 for line in lines if line.startswith(b"{") and b'"round": ' in line and line.endswith(b"}"))


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> dict:
    """One uninterrupted subprocess run with selection, and the wall time of one of its rounds."""
    run = tmp_path_factory.mktemp("reference") / "run"
    out = subprocess.run(_train_cmd(run, *SELECT), capture_output=True, text=True, env=_env(), timeout=300)
    assert out.returncode == 0, out.stderr
    walls = [r["wall_s"] for r in pio.read_metrics(run) if "round" in r]
    assert len(walls) == ROUNDS
    return {"dir": run, "round_seconds": float(np.median(np.diff(walls)))}


def _assert_same_run(got: Path, want: Path, context: str, selection: bool = True) -> None:
    """The finished run ``got`` equals ``want``: records, evaluation, selection and weights."""
    if selection:
        assert _records(got) == _records(want), f"{context}: metrics.jsonl records differ"
    else:
        assert _round_records(got) == _round_records(want), f"{context}: the round records differ"
    assert pio.read_json(got / pio.EVAL_JSON) == pio.read_json(want / pio.EVAL_JSON), f"{context}: eval.json differs"
    assert (got / pio.EVAL_CSV).read_bytes() == (want / pio.EVAL_CSV).read_bytes(), f"{context}: eval.csv differs"
    # The weights (model.pt's config differs by select_every where the selection is left out).
    model, expected = (pio.load_torch(run / pio.MODEL_FILE) for run in (got, want))
    if not selection:
        model.pop("config"), expected.pop("config")
    assert _same(model, expected), f"{context}: model.pt differs"
    if selection:
        for name in (pio.BEST_JSON, "best-eval.json"):
            assert pio.read_json(got / name) == pio.read_json(want / name), f"{context}: {name} differs"
        assert _same(pio.load_torch(got / pio.BEST_MODEL_FILE), pio.load_torch(want / pio.BEST_MODEL_FILE)), context
        result, expected = pio.read_json(got / "result.json"), pio.read_json(want / "result.json")
        for key in ("metrics", "best", "total_steps", "total_updates"):
            assert result[key] == expected[key], f"{context}: result.json's {key} differs"
    assert _temporaries(got) == [], f"{context}: temporary files were left"


# ---- kill -9 at random moments, then --resume ---------------------------------------------


def test_kill_9_at_ten_random_moments_then_resume_repeats_the_run(reference, tmp_path):
    """Ten SIGKILLs, each a random fraction of a round after a random round record; then --resume to the end."""
    rng = np.random.default_rng(FAULT_SEED)
    # Ten distinct rounds, the last at least 3 rounds before the end, so that each kill lands before the run ends.
    targets = sorted(int(k) for k in rng.choice(np.arange(1, ROUNDS - 2), size=10, replace=False))
    fractions = [float(f) for f in rng.random(10)]
    run = tmp_path / "killed"
    for i, (target, fraction) in enumerate(zip(targets, fractions)):
        context = (
            f"PCRL_FAULT_SEED={FAULT_SEED}, kill {i + 1} of 10 ({fraction:.2f} of a round after round record {target})"
        )
        log = open(tmp_path / f"stderr-{i}.txt", "w")
        cmd = _train_cmd(run, *SELECT) if i == 0 else _resume_cmd(run)
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=log, env=_env())
        try:
            _wait_for(lambda k=target: _round_count(run) >= k, proc, 240, f"round record {target} ({context})")
            time.sleep(fraction * reference["round_seconds"])
            assert proc.poll() is None, f"{context}: the run ended before the kill"
            proc.send_signal(signal.SIGKILL)
            proc.wait(timeout=60)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
            log.close()
        assert proc.returncode == -signal.SIGKILL, f"{context}: exit {proc.returncode}"
        assert not (run / "result.json").exists(), f"{context}: the run had finished"
        _assert_no_corrupt_file(run, context)
    out = subprocess.run(_resume_cmd(run), capture_output=True, text=True, env=_env(), timeout=300)
    context = f"PCRL_FAULT_SEED={FAULT_SEED}, kill rounds {targets}"
    assert out.returncode == 0, f"{context}: the last resume failed: {out.stderr}"
    _assert_no_corrupt_file(run, context)
    _assert_same_run(run, reference["dir"], context)


# ---- two processes, one run directory --------------------------------------------------------


def _snapshot(run_dir: Path) -> dict[str, bytes]:
    return {entry.name: entry.read_bytes() for entry in sorted(run_dir.iterdir()) if entry.is_file()}


def test_a_second_trainer_is_refused_and_overwrites_nothing(reference, tmp_path):
    """While one `pcrl train` holds the run directory, train, --overwrite and --resume into it are all refused."""
    run = tmp_path / "shared"
    first = subprocess.Popen(
        _train_cmd(run, *SELECT), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=_env()
    )
    try:
        _wait_for(lambda: _round_count(run) >= 2, first, 240, "two rounds of the first trainer")
        # Paused, the first trainer keeps its lock and writes nothing: any change is the others' doing.
        first.send_signal(signal.SIGSTOP)
        before = _snapshot(run)
        others = [
            subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=_env())
            for cmd in (
                _train_cmd(run, *SELECT),
                _train_cmd(run, *SELECT, "--overwrite"),
                _resume_cmd(run),
                _train_cmd(run, "--seed", "4"),
            )
        ]
        for proc in others:
            _, err = proc.communicate(timeout=240)
            assert proc.returncode == 2, (proc.args, err)
            assert f"is in use by another pcrl process (pid {first.pid}); wait for it to finish or stop it" in err, err
        assert _snapshot(run) == before
        first.send_signal(signal.SIGCONT)
        _, err = first.communicate(timeout=300)
        assert first.returncode == 0, err
    finally:
        if first.poll() is None:
            first.send_signal(signal.SIGCONT)
            first.kill()
            first.wait()
    # The first trainer's run is exactly the uninterrupted one.
    _assert_same_run(run, reference["dir"], "the first trainer")


# ---- a full disk during a checkpoint write ----------------------------------------------------

#: Free bytes left when the disk fills: room for the metrics lines of a few rounds, not for a checkpoint (~94 KB).
ROOM = 40 * 1024


def _mount_prefix(probe_dir: Path) -> list[str] | None:
    """A command prefix that runs its command in a private mount namespace where tmpfs can be mounted, or None.

    Root with CAP_SYS_ADMIN needs only a mount namespace; anyone else (or root in a container without
    that capability) gets one inside a user namespace, where they may mount tmpfs when the kernel
    allows unprivileged user namespaces.
    """
    if shutil.which("unshare") is None:
        return None
    probe_dir.mkdir(exist_ok=True)
    for prefix in (
        ["unshare", "--mount", "--propagation", "private"],
        ["unshare", "--user", "--map-root-user", "--mount"],
    ):
        try:
            out = subprocess.run(
                [*prefix, "sh", "-c", f"mount -t tmpfs -o size=1m tmpfs '{probe_dir}'"], capture_output=True, timeout=30
            )
        except (OSError, subprocess.TimeoutExpired):
            continue
        if out.returncode == 0:
            return prefix
    return None


def _fill_during_a_checkpoint(run_dir: Path, out_json: Path, mode: str) -> None:
    """Trains into ``run_dir``; after its first checkpoint, leaves less room than a checkpoint needs; records all.

    ``mode`` "tmpfs": ``run_dir`` lies on a small tmpfs, filled up to ROOM free bytes (ENOSPC).
    ``mode`` "fsize": the trainer's file-size limit (RLIMIT_FSIZE) is set to ROOM (EFBIG), for
    machines where no tmpfs can be mounted. Then the space comes back and the run is resumed.
    """
    report: dict = {}
    proc = subprocess.Popen(
        _train_cmd(run_dir), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=_env()
    )
    try:
        _wait_for(lambda: (run_dir / pio.CHECKPOINT_FILE).exists(), proc, 240, "the first checkpoint")
        proc.send_signal(signal.SIGSTOP)
        newest = max(
            int(pio.load_torch(run_dir / name)["run"]["next_round"])
            for name in (pio.CHECKPOINT_FILE, pio.CHECKPOINT_PREV_FILE)
            if (run_dir / name).exists()
        )
        report["round_before"] = newest
        filler = run_dir.parent / "filler"
        if mode == "tmpfs":
            stat = os.statvfs(run_dir)
            with open(filler, "wb") as handle:
                handle.write(b"\0" * max(0, stat.f_bavail * stat.f_frsize - ROOM))
            stat = os.statvfs(run_dir)
            report["free_bytes"] = stat.f_bavail * stat.f_frsize
        else:
            import resource

            resource.prlimit(proc.pid, resource.RLIMIT_FSIZE, (ROOM, ROOM))
            report["free_bytes"] = ROOM
        proc.send_signal(signal.SIGCONT)
        _, err = proc.communicate(timeout=300)
        report["exit"], report["stderr"] = proc.returncode, err
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGCONT)
            proc.kill()
            proc.wait()
    report["temporaries"] = _temporaries(run_dir)
    report["round_after"] = int(pio.load_torch(run_dir / pio.CHECKPOINT_FILE)["run"]["next_round"])
    _assert_no_corrupt_file(run_dir, "after the failed write")
    # The space comes back: the run resumes from the checkpoint that survived.
    if mode == "tmpfs":
        (run_dir.parent / "filler").unlink()
    out = subprocess.run(_resume_cmd(run_dir), capture_output=True, text=True, env=_env(), timeout=300)
    report["resume_exit"], report["resume_stderr"] = out.returncode, out.stderr
    out_json.write_text(json.dumps(report))


def test_a_full_disk_during_a_checkpoint_write_keeps_the_last_checkpoint(reference, tmp_path):
    """The disk fills up between two checkpoints: the write fails with a clear error, nothing is lost."""
    prefix = _mount_prefix(tmp_path / "probe")
    mode = "tmpfs" if prefix is not None else "fsize"
    report_path = tmp_path / "report.json"
    if prefix is not None:
        # The tmpfs lives in the namespace of one child; the run is copied out before it ends.
        disk, kept = tmp_path / "disk", tmp_path / "kept"
        disk.mkdir()
        code = (
            f"import shutil, sys; sys.path.insert(0, {str(Path(__file__).parent)!r}); "
            f"from pathlib import Path; import test_faults as t; "
            f"t._fill_during_a_checkpoint(Path({str(disk / 'run')!r}), Path({str(report_path)!r}), 'tmpfs'); "
            f"shutil.copytree({str(disk / 'run')!r}, {str(kept)!r})"
        )
        script = f"mount -t tmpfs -o size=4m tmpfs '{disk}' && exec '{sys.executable}' -c \"{code}\""
        out = subprocess.run([*prefix, "sh", "-c", script], capture_output=True, text=True, env=_env(), timeout=600)
        assert out.returncode == 0, out.stderr
        run = kept
    else:
        run = tmp_path / "run"
        _fill_during_a_checkpoint(run, report_path, "fsize")
    report = json.loads(report_path.read_text())
    words = {
        "tmpfs": "no space left on device while writing it (ENOSPC)",
        "fsize": "file too large (a file-size limit is reached) while writing it (EFBIG)",
    }[mode]
    assert report["free_bytes"] < 94 * 1024, report
    # One line naming the checkpoint and what happened, exit code 2 (no traceback).
    assert report["exit"] == 2, report["stderr"]
    assert "Traceback" not in report["stderr"], report["stderr"]
    assert re.search(
        rf"pcrl train: error: \S+/checkpoint\.pt: {re.escape(words)}; the file on disk is unchanged; "
        r"resume the run with `pcrl train --resume \S+` once there is room",
        report["stderr"],
    ), report
    # The checkpoint before the failed write survived (none was lost, none is half-written), no temporary is left.
    assert report["round_after"] >= report["round_before"] >= 1, report
    assert report["temporaries"] == [], report
    # With the space back, --resume finishes the run as if nothing had happened.
    assert report["resume_exit"] == 0, report["resume_stderr"]
    _assert_same_run(run, reference["dir"], f"full disk ({mode})", selection=False)


# ---- damaged files: the in-process runs ------------------------------------------------------


def _small_config(**extra):
    """8 rounds of 2 envs x 2 episodes, a checkpoint after every round."""
    return make_config(
        env="fruit-tree",
        reward_dim=3,
        seed=5,
        num_preference_samples=16,
        episodes_per_preference=2,
        num_envs=2,
        timesteps_per_update=8,
        hidden_units=16,
        checkpoint_every=1,
        eval_resolution=0.5,
        progress=False,
        **extra,
    )


def _resume(run_dir: Path):
    return train(_small_config(), run_dir, resume=True, plots=False)


@pytest.fixture(scope="module")
def straight(tmp_path_factory) -> Path:
    """The uninterrupted in-process run."""
    run = tmp_path_factory.mktemp("straight") / "run"
    train(_small_config(), run, plots=False)
    return run


@pytest.fixture
def crashed(tmp_path) -> Path:
    """A run that died in round 5: checkpoint.pt after round 4 (next round 5), checkpoint.prev.pt after round 3."""
    run = tmp_path / "run"
    with pytest.raises(Crash):
        train(_small_config(), run, plots=False, trainer=crashing_trainer(5))
    assert pio.load_torch(run / pio.CHECKPOINT_FILE)["run"]["next_round"] == 5
    assert pio.load_torch(run / pio.CHECKPOINT_PREV_FILE)["run"]["next_round"] == 4
    return run


def _assert_resumed_equals(run: Path, straight: Path) -> None:
    assert _records(run) == _records(straight)
    assert pio.read_json(run / pio.EVAL_JSON) == pio.read_json(straight / pio.EVAL_JSON)
    assert _same(pio.load_torch(run / pio.MODEL_FILE), pio.load_torch(straight / pio.MODEL_FILE))


def _flip_a_bit_of_a_tensor(path: Path) -> None:
    """Flips one bit in the middle of the largest tensor's bytes inside a torch zip file."""
    with zipfile.ZipFile(path) as archive:
        info = max((i for i in archive.infolist() if "/data/" in i.filename), key=lambda i: i.file_size)
    data = bytearray(path.read_bytes())
    name_length, extra_length = struct.unpack_from("<HH", data, info.header_offset + 26)
    start = info.header_offset + 30 + name_length + extra_length
    data[start + info.file_size // 2] ^= 0x10
    path.write_bytes(bytes(data))


@pytest.mark.parametrize("damage", ["truncated", "one bit flipped"])
def test_a_damaged_checkpoint_falls_back_to_the_previous_one(damage, crashed, straight):
    path = crashed / pio.CHECKPOINT_FILE
    if damage == "truncated":
        path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
        message = r"checkpoint\.pt: truncated or corrupt, cannot be read"
    else:
        _flip_a_bit_of_a_tensor(path)
        # torch.load checks no checksum: on its own it returns the flipped weights as if they were good.
        assert isinstance(torch.load(path, weights_only=True), dict)
        message = r"checkpoint\.pt: corrupt, its part 'archive/data/\d+' does not match its checksum"
    with pytest.raises(pio.RunFileError, match=message):
        pio.load_torch(path)
    with pytest.warns(
        CheckpointFallbackWarning,
        match=message + r".*; resuming from \S+checkpoint\.prev\.pt instead "
        r"\(round 4\)",
    ):
        result = _resume(crashed)
    assert result.resumed
    _assert_resumed_equals(crashed, straight)


def test_a_checkpoint_of_an_older_pcrl_resumes_with_the_new_settings_defaults(crashed, straight):
    """A checkpoint written before settings were added (authors_code, ppo.similarity_term, ...) still resumes."""
    path = crashed / pio.CHECKPOINT_FILE
    state = pio.load_torch(path)
    for key in ("authors_code",):
        del state["config"][key]
    for key in ("similarity_term", "entropy_sign", "preference_sampling"):
        del state["config"]["ppo"][key]
    torch.save(state, path)
    result = _resume(crashed)
    assert result.resumed
    _assert_resumed_equals(crashed, straight)


def test_a_checkpoint_of_another_setting_still_stops_the_resume(crashed):
    path = crashed / pio.CHECKPOINT_FILE
    state = pio.load_torch(path)
    state["config"]["ppo"]["entropy_sign"] = -1
    torch.save(state, path)
    with pytest.raises(ConfigMismatchError, match=r"ppo\.entropy_sign \(-1 in checkpoint\.pt, 1 in config\.json\)"):
        _resume(crashed)


def test_no_good_checkpoint_is_an_error_naming_each_file(crashed):
    for name in (pio.CHECKPOINT_FILE, pio.CHECKPOINT_PREV_FILE):
        (crashed / name).write_bytes((crashed / name).read_bytes()[:1000])
    with pytest.raises(
        pio.RunFileError,
        match=r"no good checkpoint to resume from: \S+/checkpoint\.pt: truncated or "
        r"corrupt.*; \S+/checkpoint\.prev\.pt: truncated or corrupt.* "
        r"\(--overwrite starts the run again\)",
    ):
        _resume(crashed)


def test_a_kill_between_the_checkpoint_renames_resumes_and_clears_temporaries(crashed, straight):
    """What a kill leaves after checkpoint.pt became checkpoint.prev.pt and before the new one moved in."""
    os.replace(crashed / pio.CHECKPOINT_FILE, crashed / pio.CHECKPOINT_PREV_FILE)
    stale = crashed / ".checkpoint.pt.0123456789ab.tmp"
    stale.write_bytes(b"half a checkpoint")
    notes = crashed / "notes.tmp"
    notes.write_text("a file of the user's")
    # No warning (pytest turns one into an error): the newest complete checkpoint is the previous one.
    _resume(crashed)
    assert not stale.exists() and notes.exists()
    _assert_resumed_equals(crashed, straight)


def _probs(agent) -> np.ndarray:
    """The agent's action probabilities on a fixed batch of observations and preferences."""
    obs = np.stack([np.array([r, c], dtype=np.float64) for r in range(3) for c in range(2)])
    p = np.tile(np.array([0.2, 0.3, 0.5]), (len(obs), 1))
    return agent.action_probs(obs, p)


def test_pcrl_load_of_an_unfinished_run_falls_back_to_the_previous_checkpoint(crashed, tmp_path):
    # The agent of checkpoint.prev.pt alone (a kill between the two renames leaves just it): no warning.
    only_prev = tmp_path / "only-prev"
    shutil.copytree(crashed, only_prev)
    (only_prev / pio.CHECKPOINT_FILE).unlink()
    previous = _probs(pcrl.load(only_prev))
    newest = _probs(pcrl.load(crashed))
    assert not np.array_equal(previous, newest), "rounds 4 and 5 left the same weights: the test could not tell them"
    # A damaged checkpoint.pt: the same agent as checkpoint.prev.pt's, with a warning that says why.
    path = crashed / pio.CHECKPOINT_FILE
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    with pytest.warns(
        CheckpointFallbackWarning,
        match=r"checkpoint\.pt: truncated or corrupt.*; loading \S+checkpoint\.prev\.pt instead",
    ):
        fallback = _probs(pcrl.load(crashed))
    np.testing.assert_array_equal(fallback, previous)
    # Both damaged: an error naming each.
    prev = crashed / pio.CHECKPOINT_PREV_FILE
    prev.write_bytes(prev.read_bytes()[:1000])
    with pytest.raises(
        pio.RunFileError,
        match=r"no good model file: \S+/checkpoint\.pt: truncated.*; \S+/checkpoint\.prev\.pt: truncated",
    ):
        pcrl.load(crashed)


def _offsets(run: Path) -> tuple[int, int]:
    return tuple(
        int(pio.load_torch(run / name)["run"]["metrics_offset"])
        for name in (pio.CHECKPOINT_PREV_FILE, pio.CHECKPOINT_FILE)
    )


def test_a_truncated_metrics_log_falls_back_to_the_checkpoint_it_still_covers(crashed, straight):
    prev_offset, offset = _offsets(crashed)
    metrics = crashed / pio.METRICS_FILE
    # Cut inside the records that only checkpoint.pt continues.
    metrics.write_bytes(metrics.read_bytes()[: (prev_offset + offset) // 2])
    with pytest.warns(
        CheckpointFallbackWarning,
        match=rf"metrics\.jsonl: truncated or missing, checkpoint\.pt "
        rf"continues its first {offset} bytes; resuming from "
        r"\S+checkpoint\.prev\.pt instead \(round 4\)",
    ):
        _resume(crashed)
    _assert_resumed_equals(crashed, straight)


def _change_a_digit(data: bytes, before: int) -> bytes:
    # The last digit before ``before`` changed: the line stays valid JSON, its value is wrong.
    i = max(k for k in range(before) if chr(data[k]).isdigit())
    return data[:i] + str((int(chr(data[i])) + 1) % 10).encode() + data[i + 1 :]


@pytest.mark.parametrize("damage", ["cut before both checkpoints' records", "a digit changed in a record", "deleted"])
def test_a_metrics_log_neither_checkpoint_continues_is_an_error_naming_it(damage, crashed):
    prev_offset, _ = _offsets(crashed)
    metrics = crashed / pio.METRICS_FILE
    data = metrics.read_bytes()
    if damage == "deleted":
        metrics.unlink()
        message = r"metrics\.jsonl: truncated or missing"
    elif damage.startswith("cut"):
        metrics.write_bytes(data[: prev_offset // 2])
        message = r"metrics\.jsonl: truncated or missing"
    else:
        metrics.write_bytes(_change_a_digit(data, prev_offset // 2))
        assert len(pio.read_metrics(crashed)) == len(data.splitlines())  # still valid JSON, line for line
        message = r"metrics\.jsonl: its first \d+ bytes differ from the records checkpoint(\.prev)?\.pt continues"
    with pytest.raises(pio.RunFileError, match=rf"no good checkpoint to resume from: \S+/{message}.*; \S+/{message}"):
        _resume(crashed)


def test_a_metrics_log_is_never_padded_to_the_checkpoint_offset(tmp_path):
    log = pio.MetricsLog(tmp_path)
    log.write({"round": 0, "steps": 12})
    offset, digest = log.offset, log.digest
    log.close()
    assert digest == hashlib.sha256((tmp_path / pio.METRICS_FILE).read_bytes()).hexdigest()
    assert pio.metrics_digest(tmp_path, offset) == digest
    (tmp_path / pio.METRICS_FILE).write_bytes(b'{"ro')
    with pytest.raises(
        pio.RunFileError,
        match=rf"metrics\.jsonl: truncated, 4 bytes where the checkpoint expects "
        rf"{offset}",
    ):
        pio.MetricsLog(tmp_path, offset=offset)
    # Truncating to a larger size would have padded the file with NUL bytes.
    assert (tmp_path / pio.METRICS_FILE).read_bytes() == b'{"ro'
    assert pio.metrics_digest(tmp_path, offset) is None


def test_a_truncated_config_json_is_named(crashed, capsys):
    config = crashed / pio.CONFIG_FILE
    config.write_text(config.read_text()[:40])
    with pytest.raises(pio.RunFileError, match=r"config\.json: truncated or corrupt JSON"):
        _resume(crashed)
    assert cli.main(["train", "--resume", str(crashed), "--no-plots"]) == 2
    assert re.search(r"pcrl train: error: \S+/config\.json: truncated or corrupt JSON", capsys.readouterr().err)


def test_an_edited_config_json_is_caught_against_the_checkpoint(crashed, capsys):
    """A config.json changed after the run started (still valid) would resume with other settings."""
    config = crashed / pio.CONFIG_FILE
    data = json.loads(config.read_text())
    data["ppo"]["lr"] = 0.001
    config.write_text(json.dumps(data))
    assert cli.main(["train", "--resume", str(crashed), "--no-plots"]) == 2
    err = capsys.readouterr().err
    assert re.search(
        r"pcrl train: error: \S+/config\.json: differs from the settings checkpoint\.pt was written "
        r"with \(edited or corrupt\): ppo\.lr \(0\.0003 in checkpoint\.pt, 0\.001 in config\.json\)",
        err,
    )
    assert not (crashed / pio.EVAL_JSON).exists()


def test_a_corrupt_result_json_is_named(straight, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(straight, run)
    (run / "result.json").write_text('{"metrics": {"eval/hyper')
    with pytest.raises(pio.RunFileError, match=r"result\.json: truncated or corrupt JSON"):
        _resume(run)


# ---- loading runs no foreign code ------------------------------------------------------------


class _MakesDirectory:
    """Unpickled, it calls os.mkdir(path): a stand-in for any code a shared file could run."""

    def __init__(self, path: str):
        self.path = path

    def __reduce__(self):
        return (os.mkdir, (self.path,))


def test_a_checkpoint_carrying_a_pickled_callable_is_refused_on_resume(crashed, tmp_path, capsys):
    # The payload is live: an unrestricted torch.load runs it.
    probe = tmp_path / "probe-ran"
    torch.save({"hook": _MakesDirectory(str(probe))}, tmp_path / "probe.pt")
    torch.load(tmp_path / "probe.pt", weights_only=False)
    assert probe.is_dir()
    marker = tmp_path / "code-ran"
    path = crashed / pio.CHECKPOINT_FILE
    state = pio.load_torch(path)
    state["trainer"]["hook"] = _MakesDirectory(str(marker))
    torch.save(state, path)
    refused = r"checkpoint\.pt: refused to load, it holds objects other than tensors and plain data"
    with pytest.raises(pio.UnsafeRunFileError, match=refused):
        _resume(crashed)
    # Refused, not skipped: the good checkpoint.prev.pt is not used in its place.
    assert cli.main(["train", "--resume", str(crashed), "--no-plots"]) == 2
    assert re.search(rf"pcrl train: error: \S+/{refused}", capsys.readouterr().err)
    # pcrl.load of the unfinished run reads the same checkpoint.
    with pytest.raises(pio.UnsafeRunFileError, match=refused):
        pcrl.load(crashed)
    assert not marker.exists()
    assert not (crashed / pio.EVAL_JSON).exists()


# ---- pcrl.io's writes under a full disk --------------------------------------------------------


def test_a_write_that_finds_the_disk_full_keeps_both_versions(tmp_path, monkeypatch):
    path, prev = tmp_path / pio.CHECKPOINT_FILE, tmp_path / pio.CHECKPOINT_PREV_FILE
    pio.atomic_write_bytes(path, b"one", previous=prev)
    assert path.read_bytes() == b"one" and not prev.exists()
    pio.atomic_write_bytes(path, b"two", previous=prev)
    assert (path.read_bytes(), prev.read_bytes()) == (b"two", b"one")

    def fail(code):
        def fsync(fd):
            raise OSError(code, os.strerror(code))

        return fsync

    # The disk fills while the data is flushed: the error names the file, both versions stay.
    monkeypatch.setattr(os, "fsync", fail(errno.ENOSPC))
    with pytest.raises(
        pio.RunWriteError,
        match=r"checkpoint\.pt: no space left on device while writing it "
        r"\(ENOSPC\); the file on disk is unchanged",
    ) as info:
        pio.atomic_write_bytes(path, b"three", previous=prev)
    assert info.value.errno == errno.ENOSPC and isinstance(info.value, OSError)
    assert (path.read_bytes(), prev.read_bytes()) == (b"two", b"one")
    assert sorted(entry.name for entry in tmp_path.iterdir()) == sorted([pio.CHECKPOINT_FILE, pio.CHECKPOINT_PREV_FILE])
    # Other I/O errors pass through as they are.
    monkeypatch.setattr(os, "fsync", fail(errno.EIO))
    with pytest.raises(OSError) as info:
        pio.atomic_write_bytes(path, b"three", previous=prev)
    assert info.value.errno == errno.EIO and not isinstance(info.value, pio.RunWriteError)
    assert path.read_bytes() == b"two"
