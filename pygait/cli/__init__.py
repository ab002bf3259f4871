"""The ``pygait`` command (see DESIGN.md, "Command-line contract").

Each subcommand lives in its own module with ``register(subparsers)``; this module owns the
shared behaviour: one-line error messages and exit codes (0 ok, 2 bad input, 3 the
simulation ran but failed its task).
"""

from __future__ import annotations

import argparse
import os
import sys

from pygait.core.errors import INPUT_ERRORS

__all__ = ["main", "TaskFailed"]

EXIT_OK = 0
EXIT_BAD_INPUT = 2
EXIT_TASK_FAILED = 3


class TaskFailed(Exception):  # noqa: N818 (a status, not a programming error)
    """The computation ran but did not meet its task (exit code 3); JSON already written."""


class _Parser(argparse.ArgumentParser):
    """argparse with the contract's bad-input behaviour: one line naming the problem, exit
    code 2 (argparse's own prints its whole usage block first). The subcommands' parsers
    are of the same class (argparse makes them with the parent's)."""

    def error(self, message: str):
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {_one_line(message)} "
                                  f"(see '{self.prog} --help')\n")


def _parser() -> argparse.ArgumentParser:
    from pygait.cli import model as model_cmd

    parser = _Parser(
        prog="pygait",
        description="Predictive human gait simulation: a Pinocchio plant with penalty ground "
                    "contact, driven by end-point nonlinear MPC.",
        epilog="Run 'pygait COMMAND --help' for a command's options and examples.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for module in (model_cmd, *_optional_commands()):
        module.register(sub)
    return parser


def _optional_commands():
    """Subcommand modules beyond ``model`` (present as the project grows)."""
    import importlib

    for name in ("openloop", "identify", "walk", "animate", "plot", "study", "sweep", "diagnose",
                 "trial", "export", "info"):
        try:
            yield importlib.import_module(f"pygait.cli.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"pygait.cli.{name}":
                raise


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``pygait`` console script."""
    parser = _parser()
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        parser.print_help()
        return EXIT_BAD_INPUT
    try:
        return int(args.run(args) or EXIT_OK)
    except TaskFailed as exc:
        print(f"pygait {args.command}: {exc}", file=sys.stderr)
        return EXIT_TASK_FAILED
    except INPUT_ERRORS as exc:
        print(f"pygait {args.command}: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(f"pygait {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader of stdout went away (``pygait walk | head``): nothing left to say, and
        # Python must not complain again when it flushes stdout at exit
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141  # 128 + SIGPIPE, what a shell reports for a piped command


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
