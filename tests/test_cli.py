"""The ``pile`` command."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from pile_task import cli

REPO_ROOT = Path(__file__).resolve().parents[1]


def _pile(*args: str, timeout: float = 300, cwd: Path | None = None) -> subprocess.CompletedProcess:
    exe = shutil.which("pile", path=str(Path(sys.executable).parent))
    cmd = [exe, *args] if exe else [sys.executable, "-m", "pile_task.cli", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, cwd=cwd or REPO_ROOT,
                          env={**os.environ, "PYTHONHASHSEED": "0"})


def test_help_lists_subcommands() -> None:
    r = _pile("--help")
    assert r.returncode == 0, r.stderr
    for name in cli.COMMANDS:
        assert name in r.stdout


def test_info_prints_env_robot_and_versions() -> None:
    r = _pile("info")
    assert r.returncode == 0, r.stderr
    out = r.stdout
    assert "PileClear-v1" in out and "wam_bhand" in out
    for dist in ("mani-skill", "sapien", "torch", "numpy", "mplib"):
        assert f"- {dist}:" in out
    assert "render device:" in out and "graspable zone" in out
    for fact in ("- cpu:", "- BLAS:", "- Vulkan driver:", "- libc:"):
        assert fact in out  # the machine facts that can change a result


def test_unknown_subcommand_fails() -> None:
    r = _pile("no-such-command")
    assert r.returncode != 0


def test_help_imports_no_subcommand_module() -> None:
    """``pile --help`` builds stand-ins from the registry: no command module is imported."""
    code = ("import sys\nfrom pile_task import cli\ntry:\n    cli.main(['--help'])\n"
            "except SystemExit:\n    pass\n"
            "print(sorted(m for m in ('train.fit_svm', 'eval.evaluate') if m in sys.modules))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=REPO_ROOT)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().splitlines()[-1] == "[]"


def test_registered_commands_resolve() -> None:
    """Every entry of the registry names an importable dataclass and a callable."""
    import dataclasses

    for name, cmd in cli.COMMANDS.items():
        args_cls = cli._resolve(cmd.args)
        assert dataclasses.is_dataclass(args_cls), name
        assert callable(cli._resolve(cmd.main)), name
        if cmd.render:
            assert callable(cli._resolve(cmd.render)), name


def test_subcommand_help_shows_its_options() -> None:
    r = _pile("random-demo", "--help")
    assert r.returncode == 0, r.stderr
    assert "--steps" in r.stdout and "--seed" in r.stdout
    r = _pile("demo", "--help")
    assert r.returncode == 0, r.stderr
    assert "--agent" in r.stdout and "--action-cap" in r.stdout


def test_register_command_and_render(monkeypatch) -> None:
    monkeypatch.setattr(cli, "COMMANDS", dict(cli.COMMANDS))
    cli.register_command("echo", args="tests.test_cli:EchoArgs", main="tests.test_cli:echo_main",
                         help="Echo a word.")
    with pytest.raises(ValueError):
        cli.register_command("bad", args="no_colon", main="x:y", help="")
    assert cli.render_result("text") == "text"
    assert cli.render_result({"markdown": "# t", "x": 1}) == "# t"
    assert '"x": 1' in cli.render_result({"x": 1})
    assert cli.render_result(None) == ""
    # a command's renderer wins over the result's markdown (the grasp bench's time and path)
    gb = cli.COMMANDS["grasp-bench"]
    res = {"markdown": "| t |", "wall_s": 12.0, "paths": {"markdown": "out/grasp_bench.md"}}
    assert cli.render_result(res, gb) == "| t |\n\n(12 s; out/grasp_bench.md)"


def test_main_runs_a_registered_command(monkeypatch, capsys) -> None:
    monkeypatch.setattr(cli, "COMMANDS", dict(cli.COMMANDS))
    monkeypatch.syspath_prepend(str(REPO_ROOT))
    cli.register_command("echo", args="tests.test_cli:EchoArgs", main="tests.test_cli:echo_main",
                         help="Echo a word.")
    result = cli.main(["echo", "--word", "hello"])
    assert result == {"markdown": "said hello", "word": "hello"}
    assert capsys.readouterr().out.strip() == "said hello"


def test_demo_refuses_a_bad_seed_before_building_anything(tmp_path) -> None:
    from pile_task.cli import DemoArgs, demo

    with pytest.raises(ValueError, match="seed in"):
        demo(DemoArgs(seed=-1, out=str(tmp_path / "demo")))
    assert not (tmp_path / "demo").exists()


@pytest.mark.slow
def test_demo_writes_a_video(tmp_path) -> None:
    import sapien

    if "Supported: 1" not in sapien.render.get_device_summary():
        pytest.skip("no Vulkan device SAPIEN accepts (run `make setup`)")
    r = _pile("random-demo", "--steps", "3", "--num-objects", "3", "--out", str(tmp_path / "demo"))
    assert r.returncode == 0, r.stderr[-2000:]
    videos = list((tmp_path / "demo").glob("*.mp4"))
    assert videos and videos[0].stat().st_size > 1000
    assert "Video:" in r.stdout and str(videos[0]) in r.stdout


# ---- a toy command for the registry tests ---------------------------------------------------
from dataclasses import dataclass  # noqa: E402


@dataclass
class EchoArgs:
    """Echo a word."""

    word: str = "hi"


def echo_main(args: EchoArgs) -> dict:
    return {"markdown": f"said {args.word}", "word": args.word}


def test_user_errors_end_in_one_line_not_a_traceback(capsys, monkeypatch) -> None:
    """Every bad argument printed a 15-30 line traceback; Ctrl-C in pile operate, 30 more."""
    monkeypatch.delenv("PILE_TRACEBACK", raising=False)
    with pytest.raises(SystemExit) as e:
        cli.run(["compare", "--runs", "/nonexistent"])
    err = capsys.readouterr().err
    assert e.value.code == 1 and "Traceback" not in err
    assert err.startswith("pile compare: error: FileNotFoundError: expected a finished run folder")
    monkeypatch.setenv("PILE_TRACEBACK", "1")
    with pytest.raises(FileNotFoundError):  # asked for: the whole traceback
        cli.run(["compare", "--runs", "/nonexistent"])

    def interrupted(argv):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "main", interrupted)
    with pytest.raises(SystemExit) as e:
        cli.run(["eval"])
    assert e.value.code == 130 and "pile eval: interrupted" in capsys.readouterr().err
