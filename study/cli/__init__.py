"""``auv-study``: the command line; the only place that prints, exits, or turns errors into text.

Every user error (a bad file, a bad value, an unknown name, an output that cannot be written)
ends in one line on standard error and exit status 2, before any long work starts; never a
traceback. Outputs are checked before the run and written atomically.

One module per command holds its ``add_parser(sub)`` (its arguments and help) and its
``run(args)``; :data:`COMMANDS` lists them in the order of ``--help``, so a new command is one
module and one line there. :mod:`study.cli._common` holds what the commands share.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from solvers import __version__
from solvers.errors import SolverPackageError
from study.cli import (
    analyse,
    bench,
    campaign,
    claims,
    compare,
    plot,
    report,
    sensitivity,
    simulate,
    solve,
    testset,
    verify,
)
from study.cli import list as list_  # the module's name is its command's (not the builtin)
from study.cli._common import EXIT_USAGE, _Parser, _pos_float
from study.errors import StudyError
from study.files import Terminated
from study.plugins import DEFAULT_IMPORT_TIMEOUT

# Nothing above imports numpy, numba, pandas or a solver: building the parser, --help and every
# argument check stay fast; each command imports what it needs inside its run().

_DESCRIPTION = """\
Constrained path following of an underactuated AUV in the vertical plane (Peng, Wang, Han 2019):
the closed loop and its baselines (ESO-based, PI, nonlinear MPC), python-control analyses, the
reference governor's problem (22) solved by a projection neural network, conic solvers,
generated code and an exact oracle, compared offline and in the loop, Monte Carlo campaigns
and sensitivity studies. `auv-study report` regenerates the whole study."""

# The commands in the order of --help: each module's add_parser(sub) and run(args).
COMMANDS = (
    list_,
    solve,
    bench,
    simulate,
    plot,
    analyse,
    compare,
    verify,
    campaign,
    claims,
    sensitivity,
    testset,
    report,
)


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="auv-study", description=_DESCRIPTION)
    parser.add_argument("--version", action="version", version=f"auv-study {__version__}")
    parser.add_argument(
        "--plugin",
        action="append",
        default=[],
        metavar="MODULE",
        help="import MODULE first (repeatable): it may register solvers by name; installed "
        "entry points of the group auv_governor_study.plugins are imported too",
    )
    parser.add_argument(
        "--import-timeout",
        type=_pos_float,
        metavar="S",
        help=f"limit of each --plugin module's import, tried first in a child process killed "
        f"at the limit (default {DEFAULT_IMPORT_TIMEOUT:g} s: a plugin importing the scientific "
        "stack takes seconds on a cold cache)",
    )
    sub = parser.add_subparsers(
        dest="command", metavar="COMMAND", required=True, parser_class=_Parser
    )
    for command in COMMANDS:
        p = command.add_parser(sub)
        # --plugin after the command too (`auv-study simulate --plugin M ...`): a plugin may
        # add a model family, whose scenarios the command's own arguments then name
        p.add_argument(
            "--plugin",
            action="append",
            default=[],
            dest="command_plugin",
            metavar="MODULE",
            help="import MODULE first (repeatable), as --plugin before the command",
        )
        p.add_argument(
            "--import-timeout",
            type=_pos_float,
            dest="command_import_timeout",
            metavar="S",
            help="as --import-timeout before the command",
        )
        p.set_defaults(_run=command.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``auv-study``; returns the exit status."""
    from study.cli import _common

    _common.ARGV[:] = [*(sys.argv[1:] if argv is None else argv)]  # `list` is a command here
    try:
        args = _parser().parse_args(argv)
    except SystemExit as exc:
        return int(exc.code or 0)
    try:
        from study.plugins import load_plugins

        limit = args.command_import_timeout or args.import_timeout or DEFAULT_IMPORT_TIMEOUT
        args.plugins = load_plugins([*args.plugin, *args.command_plugin], import_timeout=limit)
        return args._run(args)
    except (SolverPackageError, StudyError) as exc:
        for line in getattr(exc, "lines", None) or [str(exc)]:
            print(f"auv-study {args.command}: error: {line}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("auv-study: interrupted", file=sys.stderr)
        return 130
    except Terminated as exc:  # SIGTERM or SIGHUP while a folder was built: it is removed
        print(f"auv-study: terminated (signal {exc.signum})", file=sys.stderr)
        return 128 + exc.signum
