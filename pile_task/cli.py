"""The ``pile`` command: ``pile info``, ``pile demo`` and the subcommands of later stages.

Every subcommand is one entry of :data:`COMMANDS`: an argument dataclass and a main
function, both named as ``"module:attribute"`` strings so that nothing is imported until
that subcommand runs (``pile --help`` stays fast; importing ManiSkill takes seconds). The
main function takes the parsed dataclass and *returns* its results; library code never
prints. The CLI prints what comes back: a ``str`` as it is, a dict's ``"markdown"`` entry
when it has one, otherwise the command's ``render`` function's text, otherwise JSON.

Adding a subcommand (for example ``pile label``) is one entry::

    COMMANDS["label"] = Command(
        args="train.label:LabelArgs",      # a dataclass; tyro turns its fields into flags
        main="train.label:main",           # main(args) -> str | dict (with "markdown") | ...
        help="Self-label facets in simulation (the SVM training set).",
    )

or, from another module, :func:`register_command` with the same fields. The help line is
kept here so that ``pile --help`` lists every command without importing it.
"""

from __future__ import annotations

import dataclasses
import importlib
import json
import os
import subprocess
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tyro.conf import Positional

from pile_task.extras import MissingExtraError

__all__ = ["COMMANDS", "ChecksumArgs", "Command", "DemoArgs", "InfoArgs", "checksum", "demo", "info", "main",
           "register_command", "run"]


@dataclass(frozen=True)
class Command:
    """One ``pile`` subcommand, imported lazily.

    Attributes
    ----------
    args : str
        ``"module:Class"`` of the argument dataclass.
    main : str
        ``"module:function"``; called as ``main(args_instance)``, returns the results.
    help : str
        One line for ``pile --help``.
    render : str or None
        Optional ``"module:function"`` turning the results into text for the terminal.
    extra : str or None
        The optional extra the command needs (:data:`pile_task.extras.EXTRAS`), checked
        before its module is imported.
    """

    args: str
    main: str
    help: str
    render: str | None = None
    extra: str | None = None


def _resolve(ref: str) -> Any:
    module, _, attr = ref.partition(":")
    if not attr:
        raise ValueError(f"expected a reference 'module:attribute', got {ref!r}")
    return getattr(importlib.import_module(module), attr)


# ---- pile info -----------------------------------------------------------------------------
@dataclass
class InfoArgs:
    """Print package versions, the render device, the registered env and robot, and the
    graspable zone."""


#: Distributions whose versions ``pile info`` prints.
INFO_PACKAGES = ("pile-task", "mani-skill", "sapien", "torch", "numpy", "scipy", "scikit-learn",
                 "mplib", "gymnasium", "stable-baselines3", "sb3-contrib", "opencv-python",
                 "opencv-python-headless", "coacd", "trimesh")


def machine_facts() -> dict[str, str]:
    """What about this machine can change a result for the same seed: the CPU (PhysX and
    numpy take other float paths on other instruction sets), the BLAS numpy uses and its
    thread count, the Vulkan driver that renders the depth frames, the OS and libc."""
    import platform

    facts = {"cpu": platform.processor() or platform.machine()}
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    facts["cpu"] = line.split(":", 1)[1].strip()
                    break
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            flags = next((ln.split(":", 1)[1].split() for ln in f if ln.startswith("flags")), [])
        facts["cpu vector extensions"] = " ".join(x for x in ("sse4_2", "avx", "avx2", "fma",
                                                             "avx512f") if x in flags) or "-"
    except OSError:
        pass
    facts["cores"] = str(os.cpu_count())
    facts["os"] = f"{platform.system()} {platform.release()}"
    facts["libc"] = " ".join(platform.libc_ver()) or "-"
    try:
        # numpy's own, the one its matrix products run on: scipy and OpenCV bundle OpenBLAS
        # builds of their own, listed or not by what the process had imported so far
        import numpy
        from threadpoolctl import threadpool_info

        blas = [d for d in threadpool_info() if d.get("user_api") == "blas"]
        here = Path(numpy.__file__).resolve().parent
        own = [d for d in blas if "numpy" in Path(str(d.get("filepath", ""))).parent.name  # numpy.libs (wheels)
               or here in Path(str(d.get("filepath", ""))).resolve().parents]  # numpy/.dylibs (macOS)
        facts["BLAS"] = ", ".join(f"{d.get('internal_api')} {d.get('version') or '?'} "
                                  f"({d.get('num_threads')} thread(s), {d.get('architecture')})"
                                  for d in (own or blas)) or "-"  # a system BLAS (conda, distro): all
    except ImportError:
        facts["BLAS"] = "unknown (threadpoolctl missing)"
    try:
        out = subprocess.run(["vulkaninfo", "--summary"], capture_output=True, text=True,
                             timeout=20).stdout
        drv = [ln.split("=", 1)[1].strip() for ln in out.splitlines()
               if ln.strip().startswith(("driverName", "driverInfo", "deviceName"))]
        facts["Vulkan driver"] = "; ".join(drv) or "-"
    except (OSError, subprocess.SubprocessError):
        facts["Vulkan driver"] = _dpkg_version("mesa-vulkan-drivers")
    return facts


def _dpkg_version(pkg: str) -> str:
    try:
        out = subprocess.run(["dpkg-query", "-W", "-f=${Version}", pkg], capture_output=True,
                             text=True, timeout=10)
        return f"{pkg} {out.stdout.strip()}" if out.returncode == 0 else "-"
    except (OSError, subprocess.SubprocessError):
        return "-"


def _version(dist: str) -> str:
    from importlib import metadata

    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "not installed"


def render_device_report() -> dict[str, Any]:
    """Which device SAPIEN renders with here, and the Vulkan devices it sees.

    ManiSkill asks for CUDA rendering first and falls back to the CPU device (Vulkan through
    Mesa lavapipe/llvmpipe on a machine without a GPU); this repeats that choice.
    """
    import sapien

    summary = sapien.render.get_device_summary()
    vulkan, supported = [], []
    name = None
    for line in summary.splitlines():
        line = line.strip()
        if line.startswith("GPU:") or line.startswith("CPU:"):
            name = line.split(":", 1)[1].strip()
            vulkan.append(name)
        elif line.startswith("Supported:") and name is not None and line.split(":")[1].strip() == "1":
            supported.append(name)
    try:
        dev = sapien.Device("cuda")
        chosen = f"cuda ({dev.name})"
    except RuntimeError:
        chosen = "cpu"
    return {"device": chosen, "vulkan_devices": vulkan, "vulkan_supported": supported,
            "summary": summary.strip()}


def info(args: InfoArgs) -> str:
    """The ``pile info`` report as Markdown text."""
    lines = ["# pile info", "", "## Versions", ""]
    lines += [f"- {d}: {_version(d)}" for d in INFO_PACKAGES]
    lines.append(f"- python: {sys.version.split()[0]}")
    rd = render_device_report()
    lines += ["", "## This machine (what can change a result for the same seed)", ""]
    lines += [f"- {k}: {v}" for k, v in machine_facts().items()]
    lines += ["", "## Rendering", "",
              f"- render device: {rd['device']}",
              f"- Vulkan devices SAPIEN accepts: {', '.join(rd['vulkan_supported']) or 'none'}"
              + ("" if rd["vulkan_supported"] else
                 " (no rendering: run `make setup`, which installs Mesa lavapipe on Debian 12)")]
    from mani_skill.agents.registration import REGISTERED_AGENTS
    from mani_skill.utils.registration import REGISTERED_ENVS

    import pile_task.envs  # noqa: F401  (registers the env and the robot with ManiSkill)

    envs = sorted(k for k, v in REGISTERED_ENVS.items()
                  if getattr(v.cls, "__module__", "").startswith("pile_task"))
    robots = sorted(k for k, v in REGISTERED_AGENTS.items()
                    if getattr(v.agent_cls, "__module__", "").startswith("pile_task"))
    from pile_task.robot.kinematics import graspable_radii_cached
    from pile_task.robot.wam_bhand import WamBHand

    r_min, r_max = graspable_radii_cached()
    lines += ["", "## Registered", "",
              f"- envs: {', '.join(envs)}",
              f"- robots: {', '.join(robots)}",
              f"- robot URDF: {WamBHand.urdf_path}",
              f"- graspable zone (top-down grasps): {r_min:.3f} m <= r <= {r_max:.3f} m "
              "from the robot base (horizontal distance)",
              f"- package: {Path(pile_task.__file__).parent}"]
    return "\n".join(lines) + "\n"


# ---- pile demo -----------------------------------------------------------------------------
@dataclass
class DemoArgs:
    """A short random-action episode of PileClear-v1, recorded as a video: the quick check
    that the simulator, the renderer and the recorder work, with no model (pile demo is
    the pile-clearing episode)."""

    steps: int = 60
    """control steps (20 Hz) of random arm joint deltas and hand commands"""
    seed: int = 0
    """episode seed: the pile and the random actions"""
    out: Path = Path("runs/random_demo")
    """folder for the video (pile demo writes its episode to runs/demo)"""
    objects: str = "paper10"
    """object set name or a folder of meshes"""
    num_objects: int | None = None
    """objects in the pile (default: the whole set)"""


def demo(args: DemoArgs) -> dict:
    """Run the random-action episode and write ``<out>/*.mp4``.

    Returns
    -------
    dict
        ``video`` (path), ``steps``, ``counts`` (object counts at the end), ``markdown``.
    """
    if args.steps < 1:
        raise ValueError(f"expected steps >= 1, got {args.steps}")
    if not 0 <= args.seed < 2**32:  # numpy's seeding refuses it, after the env was built
        raise ValueError(f"expected seed in [0, 2**32), got {args.seed}")
    import gymnasium as gym
    import numpy as np
    from mani_skill.utils.wrappers import RecordEpisode

    import pile_task  # noqa: F401  (registers PileClear-v1)

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    before = {p: p.stat().st_mtime for p in out.glob("*.mp4")}
    env = gym.make("PileClear-v1", obs_mode="state", render_mode="rgb_array",
                   control_mode="pd_joint_delta_pos", objects=args.objects,
                   num_objects=args.num_objects, depth_noise=False)
    env = RecordEpisode(env, str(out), save_trajectory=False, save_video=True,
                        info_on_video=False, video_fps=20, max_steps_per_video=args.steps + 1)
    try:
        env.reset(seed=args.seed)
        env.action_space.seed(args.seed)
        rng = np.random.default_rng(args.seed)
        u = env.unwrapped
        for _ in range(args.steps):
            a = env.action_space.sample()
            # Hand: a slow random walk of the 4 commands instead of noise at every step.
            a[7:] = u.agent.hand_action(float(rng.uniform(0, 0.5)), tuple(rng.uniform(0, 1.5, 3)))
            env.step(a)
        counts = u.counts()
    finally:
        env.close()
    videos = sorted((p for p in out.glob("*.mp4") if before.get(p) != p.stat().st_mtime),
                    key=lambda p: p.stat().st_mtime)
    video = str(videos[-1]) if videos else None
    md = (f"Random-action episode of PileClear-v1: seed {args.seed}, {args.steps} control steps.\n"
          f"Objects at the end: {counts}\n"
          f"Video: {video or 'none written (no render device?)'}\n")
    return {"video": video, "steps": args.steps, "counts": counts, "markdown": md}


# ---- pile checksum -------------------------------------------------------------------------
@dataclass
class ChecksumArgs:
    """The SHA-256 of every file of a run folder, as one digest (what docs/experiments/ pages
    give for the logs of each experiment)."""

    folder: Positional[Path]
    """the run folder (every file under it counts, by its path relative to the folder)"""


def checksum(args: ChecksumArgs) -> str:
    """``pile checksum FOLDER``: :func:`pile_task.files.folder_sha256` and the number of files."""
    from pile_task.files import folder_sha256

    n = sum(1 for p in Path(args.folder).rglob("*") if p.is_file()) if Path(args.folder).is_dir() else 0
    return f"{folder_sha256(args.folder)}  {args.folder} ({n} files)\n"


# ---- the registry --------------------------------------------------------------------------
#: name -> :class:`Command`. Add later stages here (see the module docstring).
COMMANDS: dict[str, Command] = {
    "info": Command("pile_task.cli:InfoArgs", "pile_task.cli:info",
                    "Print versions, the render device, the registered env/robot and the graspable zone."),
    "demo": Command("eval.demo:DemoArgs", "eval.demo:main",
                    "One pile-clearing episode (default: the shipped SVM): Table III row, video, step pictures."),
    "checksum": Command("pile_task.cli:ChecksumArgs", "pile_task.cli:checksum",
                        "The SHA-256 of every file of a run folder, as one digest (docs/experiments pages)."),
    "random-demo": Command("pile_task.cli:DemoArgs", "pile_task.cli:demo",
                           "A short random-action PileClear-v1 episode with a video (no perception)."),
    "train-svm": Command("train.fit_svm:TrainSVMArgs", "train.fit_svm:main",
                         "Fit the five affordance SVMs on a labelled dataset; print Table II."),
    "eval": Command("eval.evaluate:EvalArgs", "eval.evaluate:main",
                    "Compare agents on paired seeded piles; write and print Table III.",
                    render="eval.report:summary_markdown"),
    "bank": Command("eval.suite:BankArgs", "eval.suite:bank_main",
                    "Build a tier's bank of settled piles (bank build), or restore and check one (bank verify)."),
    "suite": Command("eval.suite:SuiteArgs", "eval.suite:suite_main",
                     "List the benchmark's tiers: splits, pile counts, bank checksums (suite list)."),
    "compare": Command("eval.compare:CompareArgs", "eval.compare:main",
                       "Paired differences (bootstrap CIs, Wilcoxon) across finished runs on the same piles."),
    "learn": Command("eval.learn:LearnArgs", "eval.learn:main",
                     "Learning curve: the online SVM from a weak start over a pile sequence, against fixed models."),
    "operate": Command("eval.operate.server:OperateArgs", "eval.operate.server:main",
                       "The human operator as a local web page (or --label FRAMES: label affordances).",
                       extra="operate"),
    "kill-soak": Command("eval.kill_soak:KillSoakArgs", "eval.kill_soak:main",
                         "SIGKILL pile eval / label / train-rl at random moments, resume, compare with an "
                         "uninterrupted run."),
    "soak": Command("eval.soak:SoakArgs", "eval.soak:main",
                    "Build and settle many seeded piles: blow-ups, objects off the table, piles not at rest."),
    "label": Command("train.label:LabelArgs", "train.label:main",
                     "Self-label facets in simulation: the affordance dataset for train-svm."),
    "retrain": Command("train.retrain:RetrainArgs", "train.retrain:main",
                       "Update the SVMs from the outcomes logged by earlier runs."),
    "train-rl": Command("train.rl:TrainRLArgs", "train.rl:main",
                        "Train the RL agent that orders the ranked candidates."),
    "dataset": Command("train.offline_dataset:DatasetArgs", "train.offline_dataset:main",
                       "Write the decision-level episodes of pile eval --log-decisions runs as a Minari dataset "
                       "(dataset export).", extra="offline"),
    "grasp-bench": Command("eval.grasp_bench:GraspBenchArgs", "eval.grasp_bench:main",
                           "Grasp every object alone on the table: success per object kind and failure reasons.",
                           render="eval.grasp_bench:render"),
    "grasp-report": Command("eval.grasp_report:GraspReportArgs", "eval.grasp_report:main",
                            "Where the grasps of a pile eval run went: planning failures, success, failure kinds, "
                            "objects."),
    "perception-eval": Command("eval.perception_eval:PerceptionEvalArgs", "eval.perception_eval:main",
                               "Score facet perception against ground-truth segmentation."),
}


def register_command(name: str, args: str, main: str, help: str, render: str | None = None,
                     extra: str | None = None) -> None:
    """Add (or replace) a subcommand; the references are ``"module:attribute"`` strings and
    ``extra`` the optional extra it needs, if any."""
    for ref in (args, main) + ((render,) if render else ()):
        if ":" not in ref:
            raise ValueError(f"expected a reference 'module:attribute', got {ref!r}")
    COMMANDS[name] = Command(args=args, main=main, help=help, render=render, extra=extra)


def _stub(name: str, cmd: Command) -> type:
    """A field-less dataclass standing in for a command that is not selected: its docstring
    is the help line, so tyro lists it without importing the command's module."""
    return dataclasses.make_dataclass(f"_{name.replace('-', '_')}_stub", [],
                                      namespace={"__doc__": cmd.help})


def render_result(result: Any, cmd: Command | None = None) -> str:
    """The text the CLI prints for a main function's return value."""
    if result is None:
        return ""
    if isinstance(result, str):
        return result
    if cmd is not None and cmd.render:  # a command's own renderer says more than its markdown
        return str(_resolve(cmd.render)(result))
    if isinstance(result, dict) and isinstance(result.get("markdown"), str):
        return result["markdown"]
    return json.dumps(result, indent=2, default=str)


def main(argv: Sequence[str] | None = None) -> Any:
    """Parse ``argv`` (default ``sys.argv[1:]``), run the subcommand, print and return its
    results."""
    import tyro

    argv = list(sys.argv[1:] if argv is None else argv)
    chosen = next((a for a in argv if not a.startswith("-")), None)
    if chosen is None and argv in (["--version"], ["-V"]):
        from pile_task import __version__

        print(f"pile-task {__version__}")
        return __version__
    subcommands: dict[str, Callable[..., Any]] = {}
    for name, cmd in COMMANDS.items():
        if name == chosen:
            if cmd.extra is not None:
                from pile_task.extras import require_extra

                require_extra(cmd.extra, f"pile {name}")
            subcommands[name] = _resolve(cmd.args)
        else:
            subcommands[name] = _stub(name, cmd)
    parsed = tyro.extras.subcommand_cli_from_dict(
        subcommands, prog="pile", args=argv,
        description="pile-task: a Barrett WAM + BarrettHand clears a pile of objects "
                    "(ManiSkill 3 task PileClear-v1).")
    cmd = COMMANDS[chosen]
    result = _resolve(cmd.main)(parsed)
    text = render_result(result, cmd)
    if text:
        print(text.rstrip("\n"))
    return result


#: Errors a user's input or files cause (every check says "expected ..., got ..."), and the
#: "N units failed, rerun to resume" of a run: printed as one line, not as a traceback.
USER_ERRORS = (ValueError, OSError, RuntimeError, MissingExtraError)


def run(argv: Sequence[str] | None = None) -> None:
    """Console entry point of ``pile``: a user error ends the command with its message on
    stderr and exit status 1 (``PILE_TRACEBACK=1``: the whole traceback), Ctrl-C with status
    130; what a run had logged stays, and the same command resumes it."""
    argv = list(sys.argv[1:] if argv is None else argv)
    name = next((a for a in argv if not a.startswith("-")), "")
    from pile_task.runtime import limit_threads

    limit_threads(1)  # the units a command runs in this process compute as its workers' do
    try:
        main(argv)
    except KeyboardInterrupt:
        print(f"\npile {name}: interrupted; what was written is kept (a run of eval, label, learn, soak, "
              "grasp-bench or operate goes on where it stopped when the same command is run again; "
              "train-rl with --resume)", file=sys.stderr)
        raise SystemExit(130) from None
    except USER_ERRORS as e:
        if os.environ.get("PILE_TRACEBACK"):
            raise
        print(f"pile {name}: error: {type(e).__name__}: {e} (PILE_TRACEBACK=1 shows the traceback)",
              file=sys.stderr)
        raise SystemExit(1) from None


if __name__ == "__main__":
    run()
