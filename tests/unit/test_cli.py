"""The `simt` command exposes every command group the README documents."""

from __future__ import annotations

import subprocess
import sys

import pytest

from simt.cli import COMMAND_MODULES, build_parser


def test_every_command_group_is_installed():
    import importlib

    for name in COMMAND_MODULES:
        importlib.import_module(f"simt.commands.{name}")


@pytest.mark.parametrize(
    "command",
    ["process", "synth", "evaluate", "calibrate", "locate", "db", "serve", "worker", "submit", "demo", "reap", "stop"],
)
def test_documented_commands_exist(command):
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    assert command in sub.choices  # type: ignore[attr-defined]


def test_process_requires_its_contract_flags():
    r = subprocess.run([sys.executable, "-m", "simt", "process", "x.mp4"], capture_output=True, text=True, check=False)
    assert r.returncode != 0
    assert "--scanlines" in r.stderr and "--out" in r.stderr


def test_submit_to_a_server_that_is_not_running_fails_clearly(tmp_path):
    video = tmp_path / "v.mp4"
    video.write_bytes(b"\x00\x00\x00\x18ftypmp42")
    scan = tmp_path / "s.json"
    scan.write_text('{"scanlines": [{"id": "a", "points": [[0, 0], [9, 9]]}]}')
    r = subprocess.run(
        [sys.executable, "-m", "simt", "submit", str(video), "--scanlines", str(scan), "--url", "http://127.0.0.1:9"],
        capture_output=True,
        text=True,
        check=False,
        timeout=60,
    )
    assert r.returncode == 2
    assert "simt submit:" in r.stderr
