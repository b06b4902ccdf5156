"""The `nicol-app` command line: one sub-command group per room, user mistakes shown as one clear line."""

from __future__ import annotations

import sys

import typer
from rich.console import Console
from rich.markup import escape

from nicol.app.commands import register_commands
from nicol.config.errors import NicolError
from nicol.face import FaceError

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_INVALID = 2

app = typer.Typer(
    name="nicol-app",
    help="Write collaborative scenarios for NICOL and run them on the simulator or the real robot.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
)
register_commands(app)

_stderr = Console(stderr=True, highlight=False, emoji=False)


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; a user's mistake (bad file, bad value, missing device) ends with exit 2 and one line."""
    try:
        code = app(args=argv, standalone_mode=False)
    except (NicolError, FaceError) as error:
        _stderr.print(f"[bold red]error:[/] {escape(str(error))}", markup=True, soft_wrap=True)
        return EXIT_INVALID
    except typer.Exit as done:
        return int(done.exit_code)
    except typer.Abort:
        _stderr.print("aborted")
        return EXIT_FAILED
    except KeyboardInterrupt:
        _stderr.print("interrupted")
        return EXIT_FAILED
    except typer.TyperException as error:  # usage errors (unknown option, bad value) in non-standalone mode
        show = getattr(error, "show", None)
        if callable(show):
            show()
        else:
            _stderr.print(f"error: {escape(str(error))}")
        return EXIT_INVALID
    return code if isinstance(code, int) else EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
