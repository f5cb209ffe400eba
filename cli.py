"""Feasibility checker and planner for two robots carrying one object.

The cell file, the outputs and the exit statuses are the contract of docs/cell-format.md.

    python cli.py check CELL [CELL ...] [--json] [--junit FILE] [--no-repair] [--workers N]
    python cli.py plan CELL --out DIR [--no-repair] [--force]
    python cli.py verify CELL PROGRAM_CSV [--json]
    python cli.py sweep SWEEP.toml --out DIR [--workers N] [--scheduler ADDRESS] [--point-timeout S]

Exit status: 0 all go, 1 any no-go, 2 input error (the message names the file and the key),
3 an internal error (one line; ``--traceback`` prints the whole traceback instead), or a
``check --workers`` worker process that died.

Output folders are the tool's alone: ``plan --out DIR`` writes only into a DIR that does not
exist, is empty, or holds a previous plan's output (its ``.coordmotion`` marker lists the files);
``--force`` writes into any folder, replacing only the tool's own files there.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

EXIT_GO, EXIT_NO_GO, EXIT_INPUT, EXIT_BUG = 0, 1, 2, 3
#: The wall clock a cell's check is timed with (JUnit ``time``); one name, so a test can set it.
_clock = time.perf_counter


class InputError(Exception):
    """Bad input that is not a cell file (an unreadable program, an output path that is a file)."""


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="coordmotion", description=__doc__.split("\n\n")[0])
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--traceback", action="store_true",
                        help="on an internal error (exit 3), print the whole traceback, not one line")
    sub = p.add_subparsers(dest="command", required=True)
    c = sub.add_parser("check", parents=[common], help="go/no-go report for one or more cells")
    c.add_argument("cells", nargs="+", metavar="CELL")
    c.add_argument("--json", action="store_true", help="print the spec's JSON (a list for several cells)")
    c.add_argument("--junit", metavar="FILE", help="also write a JUnit XML file, one test case per cell")
    c.add_argument("--no-repair", action="store_true", help="the verdict of the raw generator alone")
    c.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    c.add_argument("--workers", default="1", metavar="N",
                   help="check the cells on a pool of N worker processes (1..64; default 1: in this process)")
    pl = sub.add_parser("plan", parents=[common], help="write program.csv, raw.csv, report.json (and more) into DIR")
    pl.add_argument("cell", metavar="CELL")
    pl.add_argument("--out", required=True, metavar="DIR",
                    help="a new or empty folder, or a previous plan's output folder")
    pl.add_argument("--force", action="store_true",
                    help="write into a folder that holds other files too; only this tool's files are replaced")
    pl.add_argument("--no-repair", action="store_true", help="no repair: program.csv only if the raw motion is feasible")
    pl.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    v = sub.add_parser("verify", parents=[common], help="check a joint program someone already has against a cell's limits")
    v.add_argument("cell", metavar="CELL")
    v.add_argument("program", metavar="PROGRAM_CSV")
    v.add_argument("--json", action="store_true")
    _sweep_parser(sub, common)
    return p


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    from coordmotion.planner.cell import CellError
    from coordmotion.planner.export import OutputFolderError

    try:
        if args.command == "check":
            return _check(args)
        if args.command == "plan":
            return _plan(args)
        if args.command == "sweep":
            return _sweep(args)
        return _verify(args)
    except (CellError, InputError, OutputFolderError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        if getattr(args, "json", False):
            _emit_json_error(args, str(exc))
        return EXIT_INPUT
    except KeyboardInterrupt:
        print("interrupted; nothing was written", file=sys.stderr)
        return 130
    except Exception as exc:  # a bug: one line, and a way to get the traceback
        if args.traceback:
            import traceback

            traceback.print_exc()
        else:
            print(f"internal error ({type(exc).__name__}: {exc}); please report it with the cell file "
                  f"(run again with --traceback for the details)", file=sys.stderr)
        return EXIT_BUG


def _emit_json_error(args, message: str) -> None:
    """With --json, an input error is still a JSON report on stdout (verdict "error"): one
    object, or one per cell when ``check`` was given several, so a script's json.load works."""
    from coordmotion.planner.report import error_dict

    cells = args.cells if args.command == "check" else [args.cell]
    data = [error_dict(path, message) for path in cells]
    try:
        _emit(json.dumps(data[0] if len(data) == 1 else data, indent=2, allow_nan=False))
    except InputError:  # stdout itself failed: the message is on stderr already
        pass


def _emit(text: str) -> None:
    """Print to stdout; a reader that left early (``| head``) does not change the exit status,
    a full or failing device is an input error (where the user sent the output)."""
    import os

    try:
        print(text, flush=True)
    except BrokenPipeError:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    except OSError as exc:
        # what is still buffered would fail again at exit: send it nowhere
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        raise InputError(f"standard output: cannot write the report there ({exc.strerror or exc})") from None


def _progress(args):
    if getattr(args, "quiet", False):
        return None
    return lambda line: print(line, file=sys.stderr, flush=True)


def _check(args) -> int:
    """Every valid cell is checked and reported, an invalid one reported as an error (contract
    1.1.4); the exit status is the worst: 3 a worker process died (--workers), else 2 any
    invalid, else 1 any no-go, else 0."""
    from coordmotion.planner.report import error_dict, to_dict, to_junit, to_text
    from coordmotion.planner.sweep.batch import check_batch, parse_workers

    workers = parse_workers(args.workers)  # like a bad --junit path: before any work
    if args.junit:  # a JUnit path that cannot work stops the batch before any work
        from coordmotion.planner.export import check_output_file

        check_output_file(args.junit)
    cases = check_batch(args.cells, repair=not args.no_repair, workers=workers, progress=_progress(args),
                        clock=_clock)
    if args.junit:  # before stdout: a file that cannot be written is an error with nothing printed
        from coordmotion.planner.export import write_file

        _writing(args.junit, lambda: write_file(args.junit, to_junit(cases)))
    for c in cases:  # the one-line message of each invalid cell, where people look for errors
        if c.plan is None:
            print(f"error: {c.error}", file=sys.stderr)
    if args.json:
        data = [to_dict(c.plan) if c.plan is not None else error_dict(c.path, c.error) for c in cases]
        _emit(json.dumps(data[0] if len(data) == 1 else data, indent=2, allow_nan=False))
    elif any(c.plan is not None for c in cases):
        _emit("\n\n".join(to_text(c.plan) for c in cases if c.plan is not None))
    return _worst(cases)


def _worst(cases) -> int:
    from coordmotion.planner.sweep.batch import WORKER_DIED

    if any(c.plan is None and c.error_type == WORKER_DIED for c in cases):
        return EXIT_BUG  # a cell without a verdict, and not for its own fault
    if any(c.plan is None for c in cases):
        return EXIT_INPUT
    return EXIT_GO if all(c.plan.go for c in cases) else EXIT_NO_GO


def _writing(path, write) -> None:
    """Run ``write``; an operating-system refusal is an input error naming the path."""
    from coordmotion.planner.cell import shown_path

    try:
        write()
    except OSError as exc:
        raise InputError(f"{shown_path(path)}: cannot write there ({exc.strerror or exc})") from None


def _plan(args) -> int:
    from pathlib import Path

    from coordmotion.planner.cell import load_cell, shown_path
    from coordmotion.planner.export import check_output_folder, plan_files, write_folder
    from coordmotion.planner.pipeline import plan
    from coordmotion.planner.report import to_text

    if not args.out.strip():
        raise InputError("--out: expected a folder name, got an empty one")
    out = Path(args.out)
    cell = load_cell(args.cell)
    check_output_folder(out, force=args.force)  # before the work; again when writing
    p = plan(cell, repair=not args.no_repair, progress=_progress(args))
    files = plan_files(p)
    _writing(out, lambda: write_folder(out, files, force=args.force))
    last = f"wrote {', '.join(sorted(files))} to {shown_path(out)}"
    if "program.csv" not in files:  # say it where a script or a person reads last
        last += " (NO-GO: the report and plots only; no program.csv and no AS programs)"
    _emit(to_text(p) + "\n" + last)
    return EXIT_GO if p.go else EXIT_NO_GO


def _verify(args) -> int:
    from coordmotion.planner.cell import load_cell, most_rows
    from coordmotion.planner.export import read_program_csv
    from coordmotion.planner.verify import ends_inside_a_row, verify_csv

    cell = load_cell(args.cell)
    try:
        t, joints = read_program_csv(args.program, max_rows=most_rows())
        cut_off = ends_inside_a_row(args.program)
    except (OSError, ValueError) as exc:
        raise InputError(str(exc)) from None
    result = verify_csv(cell, t, joints, cut_off=cut_off)
    if args.json:
        _emit(json.dumps(result.as_dict(), indent=2, allow_nan=False))
    else:
        _emit(result.text())
    return EXIT_GO if result.go else EXIT_NO_GO


# --- sweep: a grid of cells (planner/sweep, docs/sweep.md) ---------------------------------

def _sweep_parser(sub, common) -> None:
    s = sub.add_parser("sweep", parents=[common], help="check every point of a grid over a cell's keys; write results, map, best cell to DIR")
    s.add_argument("sweep", metavar="SWEEP.toml")
    s.add_argument("--out", required=True, metavar="DIR", help="new or empty folder, or this sweep's folder to resume")
    s.add_argument("--workers", type=int, metavar="N", help="worker processes (default: all cores; 0: in this process)")
    s.add_argument("--scheduler", metavar="ADDRESS", help="run on a Dask cluster at ADDRESS; 'local' starts a LocalCluster")
    s.add_argument("--point-timeout", type=float, metavar="S", help="stop a point after S seconds (an error row)")
    s.add_argument("--plot", metavar="X,Y", help="the two axis keys map.png shows (more than two axes)")
    s.add_argument("--quiet", action="store_true", help="no progress on stderr")


def _sweep(args) -> int:
    """Exit 0 when some point is go, 1 when none is (no layout works), 2 for bad input."""
    from coordmotion.planner.sweep import run_sweep

    try:
        outcome = run_sweep(args.sweep, args.out, workers=args.workers, scheduler=args.scheduler,
                            point_timeout=args.point_timeout, plot=args.plot, progress=not args.quiet)
    except KeyboardInterrupt:
        print(f"interrupted; the points done are kept in {args.out}: rerun the same command to go on",
              file=sys.stderr)
        return 130
    except OSError as exc:
        raise InputError(f"{args.out}: cannot write there ({exc.strerror or exc})") from None
    _emit(outcome.summary.rstrip("\n") + f"\nwrote results.csv, summary.txt, map.png to {args.out}")
    return EXIT_GO if outcome.best is not None else EXIT_NO_GO


if __name__ == "__main__":
    sys.exit(main())
