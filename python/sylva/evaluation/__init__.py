"""Evaluations behind ``sylva eval <what>``.

Each module here defines ``register(eval_subparsers)`` adding one sub-verb (planning,
detection, tracking, ...). The sub-verb accepts ``--json OUT`` and ``--quick`` (a run of
a few minutes at most), and its function returns a JSON-serialisable dict of figures
(after writing it to ``--json`` when given). ``sylva eval all`` runs every sub-verb with
``--quick``.
"""
