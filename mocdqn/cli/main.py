"""The ``mocdqn`` command line: one module per command, assembled here.

    mocdqn train ENV --utility SPEC --steps N --seed S --out DIR [--objectives 0,1,2] [--map NAME] [hyper-parameters]
    mocdqn evaluate DIR --episodes N [--json]
    mocdqn optimum ENV --utility SPEC [--objectives ...] [--map NAME] [--gamma G] [--json]
    mocdqn inspect DIR --state ... [--accrued ...] [--t T] [--utility SPEC] [--truth] [--json]
    mocdqn figure2 DIR --out PNG [--state ...] [--objectives 0,1]
    mocdqn demo [--out DIR]
    mocdqn export DIR OUT
    mocdqn reproduce EXPERIMENT [--quick] [--jobs N] [--out DIR] [--list] [--budget 2h]

Other installed packages add commands through the ``mocdqn.commands`` entry points (the dashboard
adds ``mocdqn serve``): each names a function ``add_parser(subparsers)``, so this library never
imports them. Bad input gets a one-line error naming the parameter and what is allowed, exit status 2.
"""
from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from importlib.metadata import entry_points

from ..algorithms import AlgorithmError
from ..core import SupportError
from ..envs import TaskError
from ..experiments.protocols import ReproduceError
from ..io.checkpoint import CheckpointError
from ..learn.config import ConfigError
from ..training import ResumeError
from ..utilities import UtilityError, describe_utilities
from . import demo, evaluate, export, figure2, inspect, optimum, reproduce, train
from .args import CLIError
from .codes import EXIT_INTERRUPTED, EXIT_USAGE

COMMANDS = (train, evaluate, optimum, inspect, figure2, demo, export, reproduce)
#: The errors a command reports in one line (exit status 2) rather than with a traceback.
KNOWN_ERRORS = (CLIError, AlgorithmError, CheckpointError, ConfigError, ReproduceError, ResumeError, TaskError,
                SupportError, UtilityError)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="mocdqn", description="Distributional multi-objective RL under ESR (MO-CDQN).",
                                     formatter_class=argparse.RawDescriptionHelpFormatter,
                                     epilog="utilities:\n" + describe_utilities())
    sub = parser.add_subparsers(dest="command", required=True)
    for command in COMMANDS:
        command.add_parser(sub)
    for plugin in entry_points(group="mocdqn.commands"):
        plugin.load()(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.run(args)
    except KNOWN_ERRORS as e:
        print(f"mocdqn {args.command}: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        # the reader went away (`mocdqn reproduce all --list | head`): stop quietly, as Unix tools do
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
