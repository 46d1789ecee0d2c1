"""sylva.console: the operator's web console (``sylva console``; docs/console.md).

A pure-Python layer on the bindings: the server (sylva.console.server), what it does
(sylva.console.service.Console, on a sylva.console.stand.Stand), the mission in its own
process (sylva.console.mission_process), and a client for scripts (sylva.console.client).
It calls the library functions the CLI and the mission call; it holds no algorithm of its own.

From Python::

    from sylva.console import Console, Stand, serve
    console = Console(Stand("out/demo"))
    console.set_harvest([{"id": "d12"}, {"id": "d30"}])
    serve(console, port=8080)
"""
from .service import Console
from .stand import Stand, build_demo_stand, default_demo_folder
from .server import create_app, serve

__all__ = ["Console", "Stand", "build_demo_stand", "default_demo_folder", "create_app", "serve"]
