"""Evaluations behind ``sylva eval <what>``.

Each module here defines ``register(eval_subparsers)`` adding one sub-verb (planning,
detection, tracking, ...). The sub-verb accepts ``--json OUT`` and ``--quick`` (a run of
a few minutes at most), and its function returns a JSON-serialisable dict of figures
(after writing it to ``--json`` when given). ``sylva eval all`` runs every sub-verb with
``--quick``.
"""

import json as _json
import sys as _sys


def emit_result(result, json_path, markdown):
    """Writes `result` to `json_path` (and the `markdown` table beside it as .md) when given,
    prints the table to stderr and the JSON to stdout; returns `result`."""
    text = _json.dumps(result, indent=2)
    if json_path:
        import os

        with open(json_path, "w") as f:
            f.write(text + "\n")
        with open(os.path.splitext(json_path)[0] + ".md", "w") as f:
            f.write(markdown)
    print(markdown, file=_sys.stderr)
    print(text)
    return result
