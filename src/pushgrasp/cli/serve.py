"""`pushgrasp serve`: the policy over HTTP for a robot's control stack (docs/serve.md)."""

from __future__ import annotations

import os
import sys

from pushgrasp.cli.common import WEIGHTS_HELP, _parse_floats, _policy_kwargs
from pushgrasp.config import DEFAULT_THRESHOLD, WORKSPACE_BOUNDS, ConfigError


def read_token(path: str) -> str:
    """The token in `path` (one line, surrounding white space dropped), or ConfigError."""
    if not os.path.isfile(path):
        raise ConfigError(f"--token-file {path!r} does not exist")
    try:
        with open(path, encoding="utf-8") as f:
            token = f.read().strip()
    except (OSError, UnicodeDecodeError) as err:
        raise ConfigError(f"--token-file {path!r} cannot be read: {err}") from None
    if len(token) < 16 or any(c.isspace() for c in token) or not token.isprintable():
        raise ConfigError(f"--token-file {path!r} must hold one token of at least 16 printable "
                          f"characters without spaces")
    return token


def new_token_file() -> tuple[str, str]:
    """(token, path): a fresh token written to a new file only its owner can read (0600)."""
    import secrets
    import tempfile

    token = secrets.token_urlsafe(32)
    fd, path = tempfile.mkstemp(prefix="pushgrasp-serve-", suffix=".token")  # mode 0600
    os.fchmod(fd, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write(token + "\n")
    return token, path


def check_options(args) -> tuple:
    """Everything about the options that can be refused before any import or loading."""
    from pushgrasp.server import finite_positive, is_loopback

    if not is_loopback(args.host) and not args.token_file:
        raise ConfigError(f"--host {args.host} is not a loopback address: give --token-file "
                          f"(a token only you can read) to serve beyond this machine")
    if not 0 <= args.port <= 65535:
        raise ConfigError(f"--port must be within [0, 65535], got {args.port}")
    if args.max_body <= 0:
        raise ConfigError(f"--max-body must be a positive number of bytes, got {args.max_body}")
    finite_positive(args.timeout, "--timeout")
    if args.threads < 1:
        raise ConfigError(f"--threads must be ≥ 1, got {args.threads}")
    workspace = tuple(_parse_floats(args.workspace, "--workspace"))
    if len(workspace) != 4:
        raise ConfigError(f"--workspace takes XMIN,XMAX,YMIN,YMAX, got {args.workspace!r}")
    try:
        import fastapi  # noqa: F401
        import uvicorn  # noqa: F401
    except ImportError:
        raise ConfigError("pushgrasp serve needs FastAPI and uvicorn: "
                          "pip install -e \".[serve]\"") from None
    return workspace


def listen(host: str, port: int):
    """A listening socket on host:port (port 0: any free one), or ConfigError."""
    import socket

    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    # proto IPPROTO_TCP, not 0: asyncio sets TCP_NODELAY only on sockets that say TCP, and
    # without it each answer waits ~40 ms for the client's delayed ACK (Nagle)
    sock = socket.socket(family, socket.SOCK_STREAM, socket.IPPROTO_TCP)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((host, port))
    except OSError as err:
        sock.close()
        raise ConfigError(f"cannot listen on {host}:{port}: {err.strerror}") from None
    sock.listen(128)
    return sock


def cmd_serve(args) -> int:
    """Load the policy once and answer decisions over HTTP until SIGTERM / Ctrl-C."""
    workspace = check_options(args)  # before any import it checks for
    import signal

    import torch
    import uvicorn

    from pushgrasp.agents.registry import spec
    from pushgrasp.robot import load_policy
    from pushgrasp.server import PolicyService, build_app

    token = read_token(args.token_file) if args.token_file else None
    kwargs = _policy_kwargs(args)
    if "threshold" in kwargs:
        spec(args.policy).check({"threshold": kwargs["threshold"]})
    threshold = kwargs.pop("threshold", DEFAULT_THRESHOLD)
    torch.set_num_threads(args.threads)
    template = load_policy(args.policy, threshold=threshold, workspace=workspace, **kwargs)
    sock = listen(args.host, args.port)
    generated = None
    if token is None:
        token, generated = new_token_file()
    service = PolicyService(template, args.policy, threads=args.threads)
    app = build_app(service, token, args.max_body, args.timeout)
    host, port = sock.getsockname()[:2]
    shown = f"[{host}]" if ":" in host else host
    print(f"pushgrasp serve: policy {args.policy} on http://{shown}:{port} "
          f"(bearer token in {generated or args.token_file})", flush=True)

    class Server(uvicorn.Server):
        def handle_exit(self, sig, frame):
            app.state["ready"] = False  # /readyz answers 503 while in-flight requests finish
            super().handle_exit(sig, frame)
            captured = getattr(self, "_captured_signals", None)
            if sig == signal.SIGTERM and captured:  # a drained SIGTERM exits 0, not re-raised
                captured.remove(sig)

    config = uvicorn.Config(app, log_level="warning", access_log=False, lifespan="off",
                            timeout_keep_alive=int(max(1, args.timeout)),
                            timeout_graceful_shutdown=int(max(1, 2 * args.timeout)))
    try:
        Server(config).run(sockets=[sock])
    finally:
        sock.close()
        if generated:
            os.unlink(generated)
    print("pushgrasp serve: stopped", file=sys.stderr, flush=True)
    return 0


def add_commands(sub) -> None:
    from pushgrasp.agents.registry import names as policy_names
    from pushgrasp.robot import CAMERA_POLICY
    from pushgrasp.server import DEFAULT_MAX_BODY, DEFAULT_TIMEOUT

    p = sub.add_parser("serve", help="serve the policy over HTTP to a robot (docs/serve.md)")
    p.add_argument("--policy", default=CAMERA_POLICY, choices=policy_names(), metavar="NAME",
                   help=f"policy: {', '.join(policy_names())} (default %(default)s)")
    p.add_argument("--threshold", type=float,
                   help=f"push threshold τ of the full systems (default {DEFAULT_THRESHOLD:g})")
    p.add_argument("--weights", metavar="FILE.safetensors", help=WEIGHTS_HELP)
    p.add_argument("--workspace", default=",".join(f"{v:g}" for v in WORKSPACE_BOUNDS),
                   metavar="XMIN,XMAX,YMIN,YMAX",
                   help="workspace rectangle in the world frame, metres (default %(default)s)")
    p.add_argument("--host", default="127.0.0.1",
                   help="address to listen on (default %(default)s; any other needs "
                        "--token-file)")
    p.add_argument("--port", type=int, default=8765, help="port, 0 = any free one "
                                                          "(default %(default)s)")
    p.add_argument("--token-file", metavar="FILE",
                   help="file holding the bearer token (default: a new token in a new 0600 "
                        "file, whose path is printed)")
    p.add_argument("--max-body", type=int, default=DEFAULT_MAX_BODY, metavar="BYTES",
                   help="largest request body accepted, 413 above (default %(default)s)")
    p.add_argument("--timeout", type=float, default=DEFAULT_TIMEOUT, metavar="SECONDS",
                   help="time a client has to send a body (408 after), and the keep-alive "
                        "idle limit (default %(default)s)")
    p.add_argument("--threads", type=int, default=1,
                   help="torch threads per decision (default %(default)s: decisions run one at "
                        "a time, and on a busy machine more threads wait on each other)")
    p.set_defaults(func=cmd_serve)
