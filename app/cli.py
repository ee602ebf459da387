"""``mocdqn serve``: the dashboard's command, added to the ``mocdqn`` CLI through the ``mocdqn.commands``
entry point (the library does not import the dashboard)."""
from __future__ import annotations

from pydantic import ValidationError

from mocdqn.cli.args import CLIError

from .server import run
from .settings import Settings


def add_parser(sub) -> None:
    srv = sub.add_parser("serve", help="start the dashboard (HTTP API + viser 3-D view)")
    srv.add_argument("--host", default="127.0.0.1", help="interface to bind (default 127.0.0.1, loopback)")
    srv.add_argument("--port", type=int, default=8000, help="HTTP port (default 8000)")
    srv.add_argument("--viser-port", type=int, default=8081, help="viser port (default 8081; 0: any free port)")
    srv.add_argument("--checkpoints", default="runs", help="folder of user checkpoints and dashboard runs (default runs)")
    srv.set_defaults(run=cmd_serve)


def cmd_serve(args) -> int:
    try:
        settings = Settings(host=args.host, port=args.port, viser_port=args.viser_port, checkpoints_dir=args.checkpoints)
    except ValidationError as e:
        err = e.errors()[0]
        raise CLIError(f"{'.'.join(str(x) for x in err['loc'])}: {err['msg']}") from None
    return run(settings)
