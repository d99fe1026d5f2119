"""The command line: ``leuko COMMAND`` (the installed entry point, ``python3 -m dolfinx_leuko``).

``./leuko`` runs the same commands inside the environment it builds. Errors in the user's
input (scene files, ``--set`` values, names, options) end with one line on stderr,
``leuko: error: ...``, and exit status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import runpy
import sys
from pathlib import Path

from dolfinx_leuko import __version__
from dolfinx_leuko.log import logger
from dolfinx_leuko.params import ParameterError, table
from dolfinx_leuko.scene import SceneError, load_scene
from dolfinx_leuko.schema import KIND_NAMES

REPO = Path(__file__).resolve().parent.parent
BENCH_DIR = REPO / "benchmarks"
VERSION = f"dolfinx_leuko {__version__}"
# the subcommands, the same as ./leuko's
COMMANDS = ("run", "study", "bench", "report", "fit", "params", "test", "python", "mpirun",
            "shell", "env", "help")
# these take any arguments and hand them to a program of the environment
PASSTHROUGH = ("test", "python", "mpirun", "shell", "env")
ENV_ACTIONS = ("build", "rebuild", "path", "info")
DRY_RUN_HELP = ("validate the scene and print it, its parameters and derived numbers as JSON "
                "on stdout; writes no file (a run folder is left as it is)")


class UsageError(ValueError):
    """A command line that cannot be carried out."""


def _comm():
    from mpi4py import MPI

    return MPI.COMM_WORLD


def _rank() -> int:
    """This process's MPI rank, without starting MPI if it has not started."""
    if "mpi4py.MPI" in sys.modules:
        return _comm().rank
    for var in ("OMPI_COMM_WORLD_RANK", "PMIX_RANK", "PMI_RANK"):
        if os.environ.get(var, "").isdigit():
            return int(os.environ[var])
    return 0


def _launched_size() -> int | None:
    """The number of ranks mpirun started, None when not started by mpirun."""
    for var in ("OMPI_COMM_WORLD_SIZE", "PMI_SIZE"):
        if os.environ.get(var, "").isdigit():
            return int(os.environ[var])
    return None


def _err(msg: str) -> int:
    if _rank() == 0:
        print(f"leuko: error: {msg}", file=sys.stderr)
    return 2


class Parser(argparse.ArgumentParser):
    """argparse with its errors on one line, ``leuko: error: ...``, and exit status 2."""

    def error(self, message: str):
        """Print one line and exit with status 2."""
        message = re.sub(r"^argument (--?[\w-]+)(/--?[\w-]+)*: (?=')", r"\1 ", message)
        message = re.sub(r"^argument (--?[\w-]+)(/--?[\w-]+)*: ", r"\1: ", message)
        message = re.sub(r"^argument [\w-]+: ", "", message)
        _err(f"{message} (see {self.prog} --help)")
        sys.exit(2)


def _ranks(text: str) -> int:
    """An ``--np`` value: a positive whole number."""
    if not text.isdigit() or int(text) < 1:
        raise argparse.ArgumentTypeError(
            f"'{text}': expected a positive whole number of MPI ranks (1, 2, 3, ...)")
    return int(text)


def derived_numbers(scene) -> dict:
    """Numbers derived from a scene's parameters, reported by ``--dry-run``."""
    from dolfinx_leuko.physics.kinetics import rate_law_of
    from dolfinx_leuko.scaling import Scaling, reynolds_number

    p = scene.physical()
    s = Scaling.from_parameters(p)
    kind = rate_law_of(p).kind
    notes = {"slip": "K_ts < K_s: slip bond (breaks faster when stretched)",
             "ideal": "K_ts = K_s: ideal bond (off-rate independent of stretch)",
             "catch": "K_ts > K_s: catch bond (breaks slower when stretched); allowed"}
    return {
        "bond_kind": kind,
        "bond_kind_note": notes[kind],
        "initial_bond_density_cm2": s.density,
        "thermal_energy_erg": p.kBT,
        "reference_area_cm2": p.reference_area,
        "reynolds_number": reynolds_number(p),
        "levy_pressure_dyn_cm2": 3.0 * p.bending_stiffness / p.cell_radius**3,
        "bond_stiffness_per_area_dyn_cm3": p.bond_stiffness * s.density,
        "peeling_length_cm": (p.bending_stiffness / (p.bond_stiffness * s.density)) ** 0.25,
        "time_scale_s": s.time,
    }


def cmd_run(args) -> int:
    """Run one scene (or print what it would do with ``--dry-run``, writing nothing)."""
    from dolfinx_leuko import runners

    comm = _comm()
    scene_path = args.scene
    if args.resume is not None and scene_path is None:
        # the resolved scene the run wrote
        scene_path = Path(args.resume) / "scene_input.toml"
        if not scene_path.exists():
            raise UsageError(f"--resume {args.resume}: no scene_input.toml there (not an "
                             f"adhesion run folder)")
    scene = load_scene(scene_path, args.set)
    out = Path(args.out or (args.resume if args.resume else Path("results") / scene.name))
    if args.dry_run:
        # printed only: a dry run writes no file, so a finished run in ``out`` stays as it is
        report = {
            "scene": scene.model_dump(),
            "resolved": runners.validate(scene),
            "parameters": scene.physical().values,
            "derived": derived_numbers(scene),
            "runner": runners.describe(scene.kind),
            "output_folder": str(out),
            "dry_run": True,
        }
        if comm.rank == 0:
            print(json.dumps(report, indent=2, default=str))
        return 0
    summary = runners.run(scene, out, comm, resume=args.resume)
    # stopped by a signal (its checkpoint written): the shell's 128 + signal number
    return {"SIGINT": 130, "SIGTERM": 143}.get(summary.get("interrupted") or "", 0)


def cmd_study(args) -> int:
    """Run a study (a sweep of scenes on MPI sub-communicators)."""
    from dolfinx_leuko.study import run_study

    path = Path(args.study)
    out = Path(args.out or Path("results") / path.stem)
    rows = run_study(path, out, args.set, dry_run=args.dry_run, comm=_comm(), tiny=args.tiny)
    return 1 if any(r["error"] for r in rows) else 0


def cmd_bench(args, rest: list[str]) -> int:
    """Run a benchmark script from ``benchmarks/`` (``list`` shows them)."""
    names = sorted(p.stem.replace("_", "-") for p in BENCH_DIR.glob("*.py")
                   if not p.stem.startswith("_"))
    if args.name == "list":
        if _rank() == 0:
            print("\n".join(names) if names else "(no benchmarks)")
        return 0
    if args.name not in names:
        raise UsageError(f"unknown benchmark '{args.name}' (available: {', '.join(names)})")
    script = BENCH_DIR / (args.name.replace("-", "_") + ".py")
    argv = list(rest)
    if args.out:
        argv += ["--out", args.out]
    for s in args.set or []:
        argv += ["--set", s]
    sys.argv = [str(script), *argv]
    runpy.run_path(str(script), run_name="__main__")
    return 0


def cmd_params(args) -> int:
    """Print the parameter registry (key, unit, default, validated range, source).

    With ``--scene``: the keys of the scene kinds' tables (:func:`dolfinx_leuko.schema.table`).
    """
    if args.scene is not None:
        from dolfinx_leuko import schema

        if _rank() == 0:
            print(f"{'kind':12s} {'key':26s} {'default':>34s} {'unit':8s} {'validated range':30s} "
                  "meaning (a number is in the unit; a string may carry its own)")
            for r in schema.table():
                if args.scene in ("all", r["kind"]):
                    print(f"{r['kind']:12s} {r['key']:26s} {str(r['default']):>34s} "
                          f"{r['unit']:8s} {r['range']:30s} {r['description']}")
        return 0
    if _rank() == 0:
        for r in table():
            rng = f"[{r['low']:g}, {r['high']:g}]" if r["unit"] or r["low"] != -float("inf") else ""
            print(f"{r['key']:24s} {r['symbol']:10s} {str(r['default']):>14s} "
                  f"{r['unit']:10s} {rng:22s} {r['source']}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every subcommand."""
    ap = Parser(prog="leuko", allow_abbrev=False,
                description="dolfinx_leuko: a leukocyte adhering to the vessel wall in shear "
                            "flow (Dong et al. 1999). ./leuko COMMAND runs the same commands "
                            "in the environment it builds.")
    ap.add_argument("--version", action="version", version=VERSION)
    talk = Parser(add_help=False)  # -q/-v, after the command as before it
    talk.add_argument("-q", "--quiet", action="count", default=0,
                      help="only warnings and errors (no progress)")
    talk.add_argument("-v", "--verbose", action="count", default=0,
                      help="also the solvers' details (step cuts, Newton failures)")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND",
                            parser_class=Parser)
    np_help = "run on N MPI ranks (mpirun -n N)"

    run = sub.add_parser("run", parents=[talk], help="run a scene (default: the default scene)",
                         allow_abbrev=False)
    run.add_argument("scene", nargs="?", help="scene TOML file")
    run.add_argument("--np", type=_ranks, metavar="N", help=np_help)
    run.add_argument("--out", help="output folder (default results/<scene name>)")
    run.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                     help="override a scene value, e.g. parameters.wall_shear_stress=9")
    run.add_argument("--dry-run", action="store_true", help=DRY_RUN_HELP)
    run.add_argument("--resume", metavar="DIR",
                     help="continue the run in DIR from its last checkpoint")

    study = sub.add_parser("study", parents=[talk], allow_abbrev=False,
                           help="run a parameter study (a sweep of scenes)")
    study.add_argument("study", help="study TOML file")
    study.add_argument("--np", type=_ranks, metavar="N", help=np_help)
    study.add_argument("--out", help="output folder (default results/<study name>)")
    study.add_argument("--tiny", action="store_true",
                       help="only the first and last value of the first swept key and the "
                            "first of the others, the --set items over the swept values too "
                            "(a quick check)")
    study.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                       help="override a value of the base scene")
    study.add_argument("--dry-run", action="store_true",
                       help="list the scenes, run none; writes no file")

    # no -h of its own: `bench NAME --help` reaches the benchmark's options
    bench = sub.add_parser("bench", parents=[talk], help="run a benchmark ('list' shows them)",
                           allow_abbrev=False, add_help=False)
    bench.add_argument("name")
    bench.add_argument("--np", type=_ranks, metavar="N", help=np_help)
    bench.add_argument("--out")
    bench.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")

    report = sub.add_parser("report", parents=[talk], allow_abbrev=False,
                            help="the paper's numbers beside ours (Markdown, HTML)")
    report.add_argument("folders", nargs="+", help="run or study folders to read")
    report.add_argument("--out", default="results/report",
                        help="where report.md and report.html go (default results/report)")
    fit = sub.add_parser("fit", parents=[talk], allow_abbrev=False,
                         help="fit parameters to measured L_c(t) (and H_c/W_c(t))")
    fit.add_argument("data", help="CSV: t_s, contact_length_um and/or shape_ratio")
    fit.add_argument("--params", default="cytoplasm_viscosity,bending_stiffness",
                     help="parameters to fit (comma separated registry keys)")
    fit.add_argument("--start", help="start values (comma separated, CGS; default: the "
                                     "scene's)")
    fit.add_argument("--scene", help="the base scene (default: the default scene)")
    fit.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                     help="override a value of the base scene")
    fit.add_argument("--max-evaluations", type=int, default=40)
    fit.add_argument("--out", default="results/fit")
    params = sub.add_parser("params", help="the parameter registry: key, symbol, default, "
                                           "unit, validated range, source")
    params.add_argument("--scene", nargs="?", const="all", default=None, metavar="KIND",
                        choices=("all", *KIND_NAMES),
                        help="the keys of the scene tables instead (of one kind, or all): "
                             "kind, key, default, unit, validated range, meaning")
    # listed here for --help; main() hands their arguments on as they are
    sub.add_parser("test", add_help=False,
                   help="the test suite: serial, on 2 MPI ranks, then every demo (fast mode)")
    sub.add_parser("python", add_help=False, help="python3 of the environment")
    sub.add_parser("mpirun", add_help=False, help="mpirun of the environment")
    sub.add_parser("shell", add_help=False, help="a shell in the environment")
    sub.add_parser("env", add_help=False,
                   help="the environment: build, rebuild, path or info")
    sub.add_parser("help", help="this text")
    return ap


def cmd_fit(args) -> int:
    """Least squares over adhesion runs; writes fit.json and fit.png."""
    from dolfinx_leuko.fit import report_line, run_fit

    if not Path(args.data).is_file():
        raise UsageError(f"fit: no such data file: {args.data}")
    names = [n.strip() for n in args.params.split(",") if n.strip()]
    start = None
    if args.start:
        try:
            start = [float(v) for v in args.start.split(",")]
        except ValueError:
            raise UsageError(f"fit: --start {args.start!r}: numbers, comma separated") from None
        if len(start) != len(names):
            raise UsageError(f"fit: {len(start)} start values for {len(names)} parameters")
    res = run_fit(Path(args.data), names, Path(args.out), args.scene, start, args.set,
                  args.max_evaluations)
    if _comm().rank == 0:
        logger.info(f"fit after {res.evaluations} runs: {report_line(res)} -> {args.out}")
    return 0


def cmd_report(args) -> int:
    """Write the comparison report of the runs below the given folders."""
    from dolfinx_leuko.io.report import write

    missing = [f for f in args.folders if not Path(f).is_dir()]
    if missing:
        raise UsageError(f"report: no such folder: {', '.join(missing)}")
    if _comm().rank == 0:
        path = write(Path(args.out), [Path(f) for f in args.folders])
        logger.info(f"report -> {path} (and report.html)")
    return 0


def cmd_passthrough(command: str, rest: list[str]) -> int:
    """``test``, ``python``, ``mpirun``, ``shell``, ``env``: programs of this environment."""
    if command == "python":
        os.execv(sys.executable, [sys.executable, *rest])
    if command == "mpirun":
        os.execvp("mpirun", ["mpirun", *rest])
    if command == "shell":
        os.execvp("bash", ["bash", *(rest or ["-l"])])
    if command == "test":
        script = REPO / "tests" / "run_all.sh"
        if not script.is_file():
            raise UsageError(f"test: no test suite at {script} (it comes with the "
                             "repository, not with the installed package)")
        os.environ["LEUKO_REPO"] = str(REPO)
        os.chdir(REPO)
        os.execvp("sh", ["sh", str(script), *rest])
    action = rest[0] if rest else "build"
    if action not in ENV_ACTIONS or len(rest) > 1:
        raise UsageError(f"env {' '.join(rest)}: expected one of {', '.join(ENV_ACTIONS)}")
    if action == "path":
        print(sys.prefix)
        return 0
    missing = []
    versions = {"python": sys.version.split()[0], "dolfinx_leuko": __version__}
    for mod in ("dolfinx", "mpi4py", "petsc4py", "gmsh", "pint", "pydantic"):
        try:
            versions[mod] = getattr(__import__(mod), "__version__", "?")
        except ImportError:
            missing.append(mod)
    if action == "info":
        print(f"executable={sys.executable}")
        for k, v in versions.items():
            print(f"{k}={v}")
    if missing:
        print(f"leuko: {sys.executable} lacks {', '.join(missing)} (./leuko builds an "
              "environment that has them)", file=sys.stderr)
        return 1
    if action in ("build", "rebuild"):
        print(f"leuko: this python has every package: {sys.executable}")
    return 0


def _without_np(argv: list[str]) -> list[str]:
    out, skip = [], False
    for a in argv:
        if skip:
            skip = False
        elif a == "--np":
            skip = True
        elif not a.startswith("--np="):
            out.append(a)
    return out


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit status."""
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] in PASSTHROUGH:
        try:
            return cmd_passthrough(argv[0], argv[1:])
        except UsageError as e:
            return _err(str(e))
    ap = build_parser()
    args, rest = ap.parse_known_args(argv)
    if rest and args.command != "bench":
        ap.error(f"{args.command}: unrecognized arguments: {' '.join(rest)}")
    if args.command == "help":
        print(ap.format_help(), end="")
        return 0
    from dolfinx_leuko import log

    log.configure(getattr(args, "verbose", 0) - getattr(args, "quiet", 0))
    np_ = getattr(args, "np", None)
    if np_ is not None:
        size = _launched_size()
        if size is None and np_ > 1:
            # not under mpirun: start this command again on N ranks
            cmd = ["mpirun", "-n", str(np_), sys.executable, "-m", "dolfinx_leuko",
                   *_without_np(argv)]
            os.execvp("mpirun", cmd)
        if size is not None and size != np_:
            return _err(f"--np {np_}: this command already runs on {size} MPI "
                        f"rank{'' if size == 1 else 's'} (give --np or mpirun -n, not both)")
    try:
        if args.command == "run":
            return cmd_run(args)
        if args.command == "bench":
            return cmd_bench(args, rest)
        if args.command == "study":
            return cmd_study(args)
        if args.command == "params":
            return cmd_params(args)
        if args.command == "report":
            return cmd_report(args)
        if args.command == "fit":
            return cmd_fit(args)
        raise UsageError(f"'{args.command}' is not available in this version of dolfinx_leuko")
    except (SceneError, ParameterError, UsageError) as e:
        return _err(str(e))
    except Exception:
        # an unexpected error on some ranks only would leave the others waiting: abort all
        if "mpi4py.MPI" in sys.modules and _comm().size > 1:
            import traceback

            traceback.print_exc()
            sys.stderr.flush()
            _comm().Abort(1)
        raise
