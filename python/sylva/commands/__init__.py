"""CLI verbs of ``sylva``: each module here defines ``register(subparsers)``, which adds
one verb (``sylva map``, ``sylva sim``, ...) with ``set_defaults(func=...)``. cli.py
discovers them, so a new verb is a new file."""
