"""The ``twinplan`` command. Only ``main`` parses arguments and exits."""

from __future__ import annotations

import argparse
import logging
import signal
import sys

from planner import __version__, interrupt, systems
from planner.errors import ConfigError, Interrupted, TwinplanError

log = logging.getLogger(__name__)


def _versions() -> str:
    import casadi
    import mujoco

    return f"twinplan {__version__} (casadi {casadi.__version__}, mujoco {mujoco.__version__})"


def cmd_list(args: argparse.Namespace) -> int:
    registry = systems.load_all()
    if not registry:
        print("no systems registered")
    for name, system in sorted(registry.items()):
        print(f"{name:16s} {system.summary}  (tasks: {', '.join(system.tasks())})")
    return 0


def cmd_plan(args: argparse.Namespace) -> int:
    from planner.ocp.plan import Plan
    from validate.plan_run import run_plan

    system = systems.get(args.system)
    config = system.load_config(args.task, args.set)
    warm = Plan.load(args.warm_start) if args.warm_start else None
    if args.strict:
        from dataclasses import replace

        config = replace(config, solver=replace(config.solver, strict=True))
    pr = run_plan(system, config, args.out, args.run_id, warm)
    r = pr.outcome.result
    print(f"{pr.run.path}: {r.status.value} ({r.return_status}) after {r.iterations} iterations, "
          f"cost {r.cost:.6g}, {r.wall_s:.1f} s")
    if pr.exit_code:
        print(f"error: {pr.plan_path}: plan failed: IPOPT {r.return_status} "
              f"(worst constraint {r.worst_constraint or '-'}, violation "
              f"{r.constraint_violation:.2e})", file=sys.stderr)
    elif r.status.value == "acceptable":
        print(f"warning: {pr.plan_path}: solved only to the acceptable tolerances",
              file=sys.stderr)
    return pr.exit_code


def cmd_study(args: argparse.Namespace) -> int:
    import os

    from planner import study
    from validate.rundir import RunDir

    system = systems.get(args.system)
    if args.tasks < 1:
        raise ConfigError(f"--tasks {args.tasks}: need at least 1")
    system.load_config("large_rotation", args.set)  # bad overrides fail before any work
    run = RunDir(args.out, system.name, args.run_id)
    tty = sys.stderr.isatty()

    def progress(i, n):
        if tty:
            sys.stderr.write(f"\r  solved {i}/{n}")
            sys.stderr.flush()

    result = study.run_study(system.name, args.tasks, args.seed, args.jobs or os.cpu_count(),
                             extra=tuple(args.set), progress=progress)
    if tty:
        sys.stderr.write("\n")
    run.write_text("study.json", study.to_json(result, args.tasks, args.seed))
    md = study.markdown(result.table, args.tasks, args.seed)
    run.write_text("study.md", md)
    study.figure(result.table, run.partial("study.png"))
    run.publish("study.png")
    run.write_manifest(command="study", tasks=args.tasks, seed=args.seed, exit_code=0)
    print(md, end="")
    print(f"{run.path}: study.json, study.md, study.png")
    return 0


class _Parser(argparse.ArgumentParser):
    """Usage errors as one line and exit code 2."""

    def error(self, message: str):
        self.exit(2, f"error: {self.prog}: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="twinplan", description=__doc__)
    parser.add_argument("--version", action="version", version=_versions())
    parser.add_argument("--debug", action="store_true", help="show tracebacks")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    sub.add_parser("list", help="list the registered systems").set_defaults(func=cmd_list)

    p = sub.add_parser("plan", help="solve a task into a run directory")
    p.add_argument("system")
    p.add_argument("--task", required=True)
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config key, e.g. --set transcription.intervals=80")
    p.add_argument("--out", default="logs", help="output root (default: logs)")
    p.add_argument("--run-id", help="name of the run directory (default: time + random)")
    p.add_argument("--warm-start", metavar="PLAN", help="start from a saved plan.json")
    p.add_argument("--strict", action="store_true",
                   help="treat a solve to the acceptable tolerances only as a failure")
    p.set_defaults(func=cmd_plan)

    p = sub.add_parser("study", help="the chapter-4 study: representations x integrators")
    p.add_argument("system")
    p.add_argument("--tasks", type=int, default=20, help="number of random tasks")
    p.add_argument("--seed", type=int, default=0, help="root seed of the tasks")
    p.add_argument("--jobs", type=int, default=0, help="worker processes (default: all cores)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--out", default="logs")
    p.add_argument("--run-id")
    p.set_defaults(func=cmd_study)
    return parser


def _interrupted(signum, frame):
    """SIGINT → 130, SIGTERM → 143. A running solve is asked to stop (CasADi would swallow an
    exception raised inside IPOPT's callbacks); elsewhere the exception unwinds at once, and open
    outputs stay under their .partial names."""
    code = 143 if signum == signal.SIGTERM else 130
    interrupt.request_stop(code)
    raise Interrupted(f"interrupted by signal {signum}", code)


def main(argv: list[str] | None = None) -> int:
    signal.signal(signal.SIGTERM, _interrupted)
    signal.signal(signal.SIGINT, _interrupted)
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.debug else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    try:
        return args.func(args)
    except TwinplanError as e:
        if args.debug:
            raise
        print(f"error: {e}", file=sys.stderr)
        return e.exit_code
    except KeyboardInterrupt:
        return 130
    except Exception as e:  # an internal error: one line unless --debug
        if args.debug:
            raise
        print(f"error: internal: {type(e).__name__}: {' '.join(str(e).split())}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
