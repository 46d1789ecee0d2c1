"""Evaluations behind ``sylva eval <what>``: each module here defines
``register(eval_subparsers)`` adding one sub-verb (planning, detection, tracking, ...)
whose function writes figures as JSON (``--json OUT``)."""
