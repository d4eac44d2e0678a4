"""Registration: ``import pile_task`` is light, and ``gym.make`` builds the real task after it."""

import subprocess
import sys

import gymnasium as gym


def _run(code: str) -> str:
    return subprocess.run([sys.executable, "-c", code], check=True, capture_output=True,
                          text=True).stdout.strip()


def test_import_pile_task_keeps_maniskill_out():
    # pile --help and pile info --help must not pay for ManiSkill, SAPIEN and torch
    out = _run("import sys, pile_task, pile_task.cli; "
               "print(sorted(m for m in ('mani_skill', 'sapien', 'torch', 'cv2') if m in sys.modules))")
    assert out == "[]"


def test_cli_help_lists_commands_without_heavy_imports():
    out = _run("import sys, contextlib, io\n"
               "from pile_task.cli import main\n"
               "buf = io.StringIO()\n"
               "with contextlib.redirect_stdout(buf):\n"
               "    try:\n        main(['--help'])\n    except SystemExit:\n        pass\n"
               "print('eval' in buf.getvalue(), 'mani_skill' in sys.modules)")
    assert out == "True False"


def test_both_ids_registered_by_import():
    import pile_task  # noqa: F401

    assert "PileClear-v1" in gym.registry
    assert "PileClearDecision-v0" in gym.registry


def test_lazy_spec_gives_the_real_env_and_gives_way():
    out = _run("import warnings; warnings.simplefilter('error')\n"
               "import gymnasium as gym, pile_task\n"
               "env = gym.make('PileClear-v1', obs_mode='none')\n"
               "from mani_skill.utils.registration import REGISTERED_ENVS\n"
               "print(type(env.unwrapped).__name__, 'PileClear-v1' in REGISTERED_ENVS,\n"
               "      gym.spec('PileClear-v1').entry_point.__class__.__name__)\n"
               "env.close()")
    assert out.splitlines()[-1] == "PileClearEnv True partial"


def test_submodules_load_on_attribute_access():
    out = _run("import pile_task; print(pile_task.types.N_FEATURES)")
    assert out == "41"
