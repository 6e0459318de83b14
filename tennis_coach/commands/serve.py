"""`tennis-coach serve`: the coach's web app on this machine (`tennis_coach.web`)."""

from __future__ import annotations

import argparse

from tennis_coach.errors import InputError


def run(args: argparse.Namespace) -> None:
    try:
        from tennis_coach.web.server import ServeOptions, serve
    except ImportError as error:
        raise InputError("serve", f"the web app needs its extra ({error.name} is missing): "
                                  "pip install -e \".[web]\"") from None
    serve(ServeOptions(args.data, args.port, args.host, args.workers, args.scheduler,
                       args.token, args.max_upload_mb, args.demo))
