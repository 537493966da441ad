"""The ``drake-fxt`` command line: argument parsing only; each subcommand calls one function.

Exit codes: 0 success; 2 bad usage or bad config; 3 run stopped early
(``incomplete``: left the envelope, non-finite state, interrupted);
4 run ``failed`` (integrator error).
"""

from __future__ import annotations

import argparse
import dataclasses
import signal
import sys
import threading
from pathlib import Path

EXIT_OK, EXIT_USAGE, EXIT_INCOMPLETE, EXIT_FAILED = 0, 2, 3, 4


def _add_config(p: argparse.ArgumentParser, text: str) -> None:
    p.add_argument("--config", metavar="FILE", type=Path, default=None,
                   help=f"{text} (default: the shipped paper config)")


def _add_out_quiet(p: argparse.ArgumentParser, out_text: str, quiet_text: str) -> None:
    p.add_argument("--out", metavar="DIR", type=Path, default=None, help=out_text)
    p.add_argument("--quiet", action="store_true", help=quiet_text)


def _parser() -> argparse.ArgumentParser:
    from .config import IMPLEMENTATIONS

    p = argparse.ArgumentParser(
        prog="drake-fxt",
        description="The adaptive neural fixed-time sliding mode controller (with input "
                    "saturation and prescribed constraints) as Drake systems.",
        epilog="Exit codes: 0 ok, 2 bad usage/config, 3 run incomplete (or interrupted), "
               "4 run failed (compare: a controller raised).")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    s = sub.add_parser("simulate", help="run a scenario and write a run folder",
                       description="Run the scenario with Drake's Simulator and write "
                                   "trajectory.npz, metrics.json, config.yaml, manifest.json, "
                                   "fig01..fig12 PNGs and diagram.svg to the output folder.")
    _add_config(s, "YAML config; absent keys take the paper's defaults")
    _add_out_quiet(s, "output folder (default: runs/<config name>/)",
                   "no progress bar and no summary")

    v = sub.add_parser("verify", help="check the paper's Lyapunov inequalities and bounds",
                       description="Check the settling-time bounds T1-T3 (printed, corrected, "
                                   "tight, measured), the Lyapunov decrease (28), (37), (52) "
                                   "along the run and on sampled states (with a cvxpy LP for "
                                   "the best constants), the assumptions (|u - v| <= U, the "
                                   "RBF fit of f(Z)) and the fixed-time sweeps; write "
                                   "verification.json, verification.md and plots.")
    src = v.add_mutually_exclusive_group()
    src.add_argument("--run", metavar="DIR", type=Path, default=None,
                     help="an existing 'drake-fxt simulate' folder to check")
    src.add_argument("--config", metavar="FILE", type=Path, default=None,
                     help="simulate this config first (default: the paper config) into "
                          "runs/<config name>/, then check it")
    v.add_argument("--out", metavar="DIR", type=Path, default=None,
                   help="report folder (default: <run folder>/verification/)")
    v.add_argument("--samples", metavar="N", type=int, default=100_000,
                   help="number of sampled states per check (default: 100000)")
    v.add_argument("--sweep-points", metavar="K", type=int, default=2,
                   help="initial conditions per decade in the fixed-time sweeps (default: 2)")
    v.add_argument("--quiet", action="store_true", help="no progress bar")

    c = sub.add_parser("compare", help="run every controller on equal terms",
                       description="Run the paper's controller, its ablations and the "
                                   "baselines on the same arm, saturation, disturbance "
                                   "and trajectory; write comparison.csv, "
                                   "comparison.md, overlay plots and one run folder each.")
    _add_config(c, "YAML config")
    c.add_argument("--controllers", metavar="LIST", default=None,
                   help="comma-separated names (default: all of them): "
                        + ", ".join(_controller_names()))
    c.add_argument("--mismatch", action="store_true",
                   help="simulate the mismatched plant: link masses x1.1 and a 0.1 kg "
                        "payload at the tip; the controllers keep the nominal model")
    _add_out_quiet(c, "output folder (default: runs/compare/<config name>[_mismatch]/)",
                   "no progress output")

    sub.add_parser("config", help="print the default (paper) config as YAML",
                   description="Print the shipped paper config, to copy and edit.")

    d = sub.add_parser("diagram", help="export the closed-loop diagram (.dot and .svg)",
                       description="Write <name>.dot and <name>.svg of the closed-loop "
                                   "diagram built from the config.")
    _add_config(d, "YAML config")
    d.add_argument("--out", metavar="DIR", type=Path, default=Path("diagrams"),
                   help="output folder (default: diagrams/)")
    d.add_argument("--name", default="paper_closed_loop",
                   help="file stem (default: paper_closed_loop)")
    d.add_argument("--implementation", choices=("config", *IMPLEMENTATIONS, "all"),
                   default="config",
                   help="the paper controller's implementation to draw: the config's "
                        "(default), one of them, or all (then the files are "
                        "<name>_<implementation>)")
    return p


def _controller_names() -> tuple[str, ...]:
    from .compare import CONTROLLER_NAMES

    return CONTROLLER_NAMES


def _error(msg: str) -> int:
    print(f"drake-fxt: error: {msg}", file=sys.stderr)
    return EXIT_USAGE


def cmd_simulate(args: argparse.Namespace) -> int:
    """``drake-fxt simulate``."""
    from .config import ConfigError, config_name, load_config
    from .metrics import summary_lines
    from .outputs import run_and_write

    try:
        cfg = load_config(args.config)
    except ConfigError as e:
        return _error(str(e))
    out = args.out if args.out is not None else Path("runs") / config_name(args.config)
    try:
        res, metrics = run_and_write(cfg, out, progress=not args.quiet)
    except KeyboardInterrupt:
        print(f"drake-fxt: interrupted; see {out}/manifest.json", file=sys.stderr)
        return EXIT_INCOMPLETE
    except OSError as e:
        return _error(f"--out: cannot write {out}: {e}")
    if not args.quiet:
        print("\n".join(summary_lines(metrics)))
    print(f"run folder: {out}/ ({res.status})")
    if res.status == "incomplete":
        print(f"drake-fxt: run incomplete: {res.reason}", file=sys.stderr)
        return EXIT_INCOMPLETE
    if res.status == "failed":
        print(f"drake-fxt: run failed: {res.reason}", file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK


def cmd_verify(args: argparse.Namespace) -> int:
    """``drake-fxt verify``."""
    from .config import ConfigError, config_name, load_config
    from .outputs import read_run, run_and_write
    from .verification.report import verify

    if args.samples < 100:
        return _error(f"--samples: must be at least 100, got {args.samples}")
    if args.sweep_points < 1:
        return _error(f"--sweep-points: must be at least 1, got {args.sweep_points}")
    from .verification.report import check_verifiable

    if args.run is not None:
        try:
            res = read_run(args.run)
            check_verifiable(res.config)
        except (FileNotFoundError, ConfigError, ValueError) as e:
            return _error(f"--run: {e}")
        run_dir = args.run
    else:
        try:
            cfg = load_config(args.config)
            check_verifiable(cfg)
        except (ConfigError, ValueError) as e:
            return _error(str(e))
        run_dir = Path("runs") / config_name(args.config)
        try:
            res, _ = run_and_write(cfg, run_dir, progress=not args.quiet)
        except KeyboardInterrupt:
            print(f"drake-fxt: interrupted; see {run_dir}/manifest.json", file=sys.stderr)
            return EXIT_INCOMPLETE
        except OSError as e:
            return _error(f"cannot write {run_dir}: {e}")
    if res.status != "complete":
        print(f"drake-fxt: warning: the run is {res.status} ({res.reason}); checking the "
              f"{len(res.t)} samples it has", file=sys.stderr)
    out = args.out if args.out is not None else Path(run_dir) / "verification"
    try:
        verify(res, out, n_samples=args.samples, sweep_points=args.sweep_points)
    except OSError as e:
        return _error(f"--out: cannot write {out}: {e}")
    print(f"verification: {out}/verification.md")
    return EXIT_OK


def cmd_compare(args: argparse.Namespace) -> int:
    """``drake-fxt compare``."""
    from .compare import compare, variant, with_mismatch
    from .config import ConfigError, config_name, load_config

    try:
        cfg = load_config(args.config)
        names = ([x.strip() for x in args.controllers.split(",") if x.strip()]
                 if args.controllers else list(_controller_names()))
        if not names:
            raise ConfigError("--controllers: the list is empty")
        for name in names:
            variant(cfg, name)
    except ConfigError as e:
        return _error(str(e))
    tag = config_name(args.config) + ("_mismatch" if args.mismatch else "")
    if args.mismatch:
        cfg = with_mismatch(cfg)
    out = args.out if args.out is not None else Path("runs") / "compare" / tag
    title = f"Comparison: {tag} ({'mismatched' if args.mismatch else 'nominal'} plant)"
    try:
        rows = compare(cfg, names, out, title=title, progress=not args.quiet)
    except KeyboardInterrupt as e:
        print(f"drake-fxt: {e}", file=sys.stderr)
        return EXIT_INCOMPLETE
    except OSError as e:
        return _error(f"--out: cannot write {out}: {e}")
    print(f"comparison: {out}/comparison.md")
    bad = [r["controller"] for r in rows if r["status"] != "complete"]
    if bad:
        print(f"drake-fxt: not complete: {', '.join(bad)}", file=sys.stderr)
    # A controller that stops early is a result; one that raised is a failure of the run.
    return EXIT_FAILED if any(r["status"] == "failed" for r in rows) else EXIT_OK


def cmd_config(args: argparse.Namespace) -> int:
    """``drake-fxt config``."""
    from .config import paper_config_path

    sys.stdout.write(paper_config_path().read_text())
    return EXIT_OK


def cmd_diagram(args: argparse.Namespace) -> int:
    """``drake-fxt diagram``."""
    from .closed_loop import make_closed_loop
    from .config import ConfigError, load_config
    from .diagram import GraphvizMissingError, write_diagram

    try:
        cfg = load_config(args.config)
    except ConfigError as e:
        return _error(str(e))
    from .config import IMPLEMENTATIONS

    if args.implementation == "config":
        jobs = [(args.name, cfg)]
    else:
        impls = IMPLEMENTATIONS if args.implementation == "all" else (args.implementation,)
        jobs = [(f"{args.name}_{impl}" if args.implementation == "all" else args.name,
                 dataclasses.replace(cfg, controller=dataclasses.replace(
                     cfg.controller, implementation=impl))) for impl in impls]
    for name, job_cfg in jobs:
        loop = make_closed_loop(job_cfg, log=False)
        try:
            paths = write_diagram(loop.diagram, args.out / f"{name}.svg", args.out / f"{name}.dot")
        except GraphvizMissingError as e:
            return _error(str(e))
        for path in paths:
            print(path)
    return EXIT_OK


def _terminate_as_interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt(f"signal {signum}")


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``drake-fxt`` console script."""
    args = _parser().parse_args(argv)
    if threading.current_thread() is threading.main_thread():
        # SIGTERM (kill, timeout) ends a run like Ctrl-C: the folder is written, marked incomplete.
        signal.signal(signal.SIGTERM, _terminate_as_interrupt)
    return {"simulate": cmd_simulate, "verify": cmd_verify, "compare": cmd_compare,
            "config": cmd_config, "diagram": cmd_diagram}[
        args.command](args)


if __name__ == "__main__":
    sys.exit(main())
