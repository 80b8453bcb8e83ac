"""The Prefect server of ``quadgen services up``, with its Host header checked.

``python -m quadgen.ops.prefect_service --host 127.0.0.1 --port 4200 --allowed-host 127.0.0.1 ...``

This is what ``prefect server start`` runs in the foreground (Prefect's own
``create_app(final=True)`` under uvicorn, background services included), plus
Starlette's ``TrustedHostMiddleware``: a request whose ``Host`` header is not
one of ``--allowed-host`` gets 400 before it reaches the API. Prefect 3.9 has
a setting for CORS origins (``PREFECT_SERVER_CORS_ALLOWED_ORIGINS``) and for
CSRF tokens, but none for the Host header, and without a Host check a web
page can reach a server on 127.0.0.1 through DNS rebinding (its own domain
resolved to 127.0.0.1 is same-origin to the browser, so CORS does not apply).
Every other setting comes from the environment :mod:`quadgen.ops.services`
gives this process.
"""

from __future__ import annotations

import argparse
import sys

import uvicorn
from prefect.server.api.server import create_app
from starlette.middleware.trustedhost import TrustedHostMiddleware


def build_app(allowed_hosts: list[str]):
    """Prefect's server app (API, UI, background services) behind a Host header check."""
    app = create_app(final=True)
    app.add_middleware(TrustedHostMiddleware, allowed_hosts=allowed_hosts)
    return app


#: Host header values the temporary server of a ``quadgen run`` accepts (it binds 127.0.0.1 only)
LOOPBACK_HOSTS = ["127.0.0.1", "localhost"]


def temporary_app():
    """The temporary server of one ``quadgen run`` (uvicorn ``--factory``): Prefect's app, its UI and
    services off through the environment :mod:`quadgen.ops.prefect_server` sets, behind the same Host check."""
    from prefect.server.api.server import create_app
    from starlette.middleware.trustedhost import TrustedHostMiddleware

    app = create_app()
    app.add_middleware(TrustedHostMiddleware, allowed_hosts=LOOPBACK_HOSTS)
    return app


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m quadgen.ops.prefect_service", description=__doc__.splitlines()[0])
    parser.add_argument("--host", required=True)
    parser.add_argument("--port", type=int, required=True)
    parser.add_argument("--allowed-host", dest="allowed_hosts", action="append", required=True,
                        help="a Host header value (without port) to accept; repeatable")
    args = parser.parse_args(argv)

    app = build_app(args.allowed_hosts)
    # The line `services` tests and users look for, as `prefect server start` prints it.
    print(f"Check out the dashboard at http://{args.host}:{args.port}", flush=True)
    uvicorn.run(app, host=args.host, port=args.port, log_level="info")
    return 0


if __name__ == "__main__":
    sys.exit(main())
