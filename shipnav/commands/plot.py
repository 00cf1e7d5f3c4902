"""``shipnav plot LOG -o DIR``: the paper's Figs. 4-7 and Table I from one run's log."""

from __future__ import annotations

import argparse
from pathlib import Path

from shipnav.commands.info import add_allow_damaged, print_status


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("plot", help="the paper's figures (Figs. 4-7) and Table I from a run's log")
    p.add_argument("log", type=Path, help="a shipnav MCAP log (from `shipnav simulate`)")
    p.add_argument("-o", "--out", type=Path, required=True, help="directory for the PNGs and table1_stage_rms.md")
    add_allow_damaged(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from shipnav.commands._outputs import check_folder, owned
    from shipnav.evaluation.plots import write_paper_figures
    from shipnav.evaluation.series import load_series

    figures = ("fig4_trajectories.png", "fig5_relative_error.png", "fig6_tag_attitude.png", "fig7_tracking.png", "table1_stage_rms.md")
    check_folder(args.out, names=figures, option="-o")  # the figures are rewritten; a folder of one's name is in the way
    if args.log.resolve().parent == args.out.resolve() and args.log.name in figures:
        from shipnav.errors import UsageError

        raise UsageError(f"{args.log}: is the input and one of the outputs in {args.out}; the input is never modified")
    series = load_series(args.log, allow_damaged=args.allow_damaged)
    if series.extra.get("input_complete") == "false":
        print_status("plot", [f"damaged log: {series.extra.get('input_problems')}; used {series.extra.get('input_read_s')} s of log"])
    with owned([args.out]):
        result = write_paper_figures(series, args.out)
    for path in result.files:
        print(path)
    if result.table_markdown:
        print()
        print(result.table_markdown, end="")
    return 0
