#!/usr/bin/env python3
"""Renders docs/benchmarks.md from the records in docs/benchmarks/*.json.

The page is generated, never edited by hand: each record holds what one evaluation or
benchmark measured (its JSON output, the machine, the commit) and which of its numbers are
the capability's figures, with their targets. The record format is described in
docs/benchmarks/README.md; scripts/record_benchmark.py runs a record's command and writes
the measured part.

    scripts/render_benchmarks.py            # write docs/benchmarks.md
    scripts/render_benchmarks.py --check    # exit 1 if docs/benchmarks.md differs
"""
import argparse
import json
import math
import operator
import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
RECORDS = ROOT / "docs" / "benchmarks"
PAGE = ROOT / "docs" / "benchmarks.md"
OPS = {"<=": operator.le, "<": operator.lt, ">=": operator.ge, ">": operator.gt, "==": operator.eq}
REQUIRED = ("title", "command", "figures", "commit", "machine", "result")


class RecordError(ValueError):
    pass


def lookup(result, path, where):
    """The values at a dotted `path` of `result`: "a.b.0.c" (keys, and indices into lists) gives
    one value; a "*" part takes every item of a list (or value of an object) there and gives a
    list."""
    nodes = [result]
    for part in path.split("."):
        nxt = []
        for node in nodes:
            if part == "*":
                if isinstance(node, list):
                    nxt += node
                elif isinstance(node, dict):
                    nxt += list(node.values())
                else:
                    raise RecordError("{}: path {!r}: '*' on a {}".format(where, path, type(node).__name__))
            elif isinstance(node, list):
                try:
                    nxt.append(node[int(part)])
                except (ValueError, IndexError):
                    raise RecordError("{}: path {!r}: no list item {!r}".format(where, path, part)) from None
            elif isinstance(node, dict) and part in node:
                nxt.append(node[part])
            else:
                raise RecordError("{}: path {!r}: no key {!r} in the result".format(where, path, part))
        nodes = nxt
    return nodes if "*" in path.split(".") else nodes[0]


AGGREGATES = {"max": max, "min": min, "sum": sum, "count": len, "mean": lambda v: sum(v) / len(v)}


def figure_value(result, fig, where, key="path"):
    """A figure's number: the value at fig[key], or the aggregate fig["agg"] of the values a
    "*" path gives."""
    value = lookup(result, fig[key], where)
    if isinstance(value, list):
        agg = fig.get("agg")
        if agg not in AGGREGATES:
            raise RecordError("{}: {!r} gives a list: set \"agg\" to one of {}".format(where, fig[key], ", ".join(AGGREGATES)))
        numbers = [v for v in value if isinstance(v, (int, float)) and not isinstance(v, bool)]
        if len(numbers) + value.count(None) != len(value) or not numbers:  # nulls (empty rows) are skipped
            raise RecordError("{}: {!r} holds values that are not numbers".format(where, fig[key]))
        value = AGGREGATES[agg](numbers)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise RecordError("{}: {!r} is not a number: {!r}".format(where, fig[key], value))
    return value


def target_of(result, target, where):
    """(op, number) of a figure's target: {"op", "value"}, {"op", "path"[, "agg"]} to a number
    of the result, or {"path"} to a string of the result such as ">= 0.93" (evaluations that
    report their targets that way)."""
    op = target.get("op")
    if "path" in target:
        raw = lookup(result, target["path"], where)
        if isinstance(raw, str):
            parts = raw.split()
            try:
                op, goal = parts[0], float(parts[1])
            except (IndexError, ValueError):
                raise RecordError("{}: {!r} is not a target like '>= 0.93': {!r}".format(where, target["path"], raw)) from None
            if len(parts) != 2 or ("op" in target and target["op"] != op):
                raise RecordError("{}: {!r} is not a target like '>= 0.93': {!r}".format(where, target["path"], raw))
        else:
            goal = figure_value(result, target, where)
    elif isinstance(target.get("value"), (int, float)) and not isinstance(target.get("value"), bool):
        goal = target["value"]
    else:
        raise RecordError("{}: target needs a number \"value\" or a \"path\" into the result".format(where))
    if op not in OPS:
        raise RecordError("{}: target op must be one of {}".format(where, " ".join(OPS)))
    return op, goal


def load_record(path):
    try:
        record = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise RecordError("{}: not JSON ({})".format(path.name, exc)) from None
    missing = [k for k in REQUIRED if k not in record]
    if missing:
        raise RecordError("{}: missing {} (docs/benchmarks/README.md)".format(path.name, ", ".join(missing)))
    if not record["figures"]:
        raise RecordError("{}: no figures".format(path.name))
    rows = []
    for i, fig in enumerate(record["figures"]):
        where = "{} figure {} ({})".format(path.name, i, fig.get("name", "?"))
        for key in ("name", "path"):
            if key not in fig:
                raise RecordError("{}: missing {!r}".format(where, key))
        value = figure_value(record["result"], fig, where)
        target = fig.get("target")
        op = passed = goal = None
        if target is not None:
            op, goal = target_of(record["result"], target, where + " target")
            passed = math.isfinite(value) and OPS[op](value, goal)
        rows.append((fig, value, op, goal, passed))
    return record, rows


def fmt(value, fig):
    spec = fig.get("format", ".4g")
    if fig.get("percent"):
        return format(100.0 * value, spec) + " %"
    unit = fig.get("unit", "")
    return format(value, spec) + (" " + unit if unit else "")


def fmt_target(fig, op, goal):
    if goal is None:
        return "—"
    return op + " " + fmt(goal, fig)


def shown_command(record):
    """The command as a reader types it: the output file placeholder {json} as OUT.json."""
    return record["command"].replace("{json}", "OUT.json")


def machine_line(m):
    parts = [m.get("cpu", "unknown CPU")]
    if "cores" in m:
        parts.append("{} cores".format(m["cores"]))
    if "memory_gb" in m:
        parts.append("{:.0f} GB".format(m["memory_gb"]))
    if "os" in m:
        parts.append(m["os"])
    text = ", ".join(parts)
    load = m.get("load_average")
    if load:
        text += "; load average (1 min) {:.1f} at the start, {:.1f} at the end".format(load["start"][0], load["end"][0])
    return text


def render(records):
    out = ["# sylva benchmarks and evaluations", "",
           "Today's figure for each capability, once: what was measured, the target, whether it is",
           "met, the command that reproduces it, the machine and the commit it was measured at.",
           "This page is generated by `scripts/render_benchmarks.py` from the records in",
           "`docs/benchmarks/*.json` (format: `docs/benchmarks/README.md`); do not edit it. To",
           "measure again: `scripts/record_benchmark.py docs/benchmarks/NAME.json`, then",
           "`scripts/render_benchmarks.py`. Timings measured on a shared, loaded machine are noisy:",
           "each record states the load average. The history of the figures is in git.", "",
           "| capability | targets met | reproduce |", "|---|---|---|"]
    for name, (record, rows) in records:
        judged = [p for _, _, _, _, p in rows if p is not None]
        met = "{} of {}".format(sum(judged), len(judged)) if judged else "—"
        out.append("| [{}](#{}) | {} | `{}` |".format(record["title"], name, met, shown_command(record)))
    for name, (record, rows) in records:
        out += ["", '<a id="{}"></a>'.format(name), "", "## " + record["title"], ""]
        if record.get("description"):
            out += [record["description"], ""]
        out += ["| figure | value | target | met |", "|---|---|---|---|"]
        for fig, value, op, goal, passed in rows:
            met = "—" if passed is None else ("yes" if passed else "**no**")
            label = fig["name"] + (" ({})".format(fig["note"]) if fig.get("note") else "")
            out.append("| {} | {} | {} | {} |".format(label, fmt(value, fig), fmt_target(fig, op, goal), met))
        out += ["", "- command: `{}`".format(shown_command(record))]
        if record.get("form"):
            out.append("- form: " + record["form"])
        out.append("- machine: " + machine_line(record["machine"]))
        run = " in {:.0f} s".format(record["run_time_s"]) if "run_time_s" in record else ""
        out.append("- commit: `{}`{}".format(record["commit"], run))
    return "\n".join(out) + "\n"


def load_all(folder=RECORDS):
    records = []
    for path in sorted(folder.glob("*.json")):
        record, rows = load_record(path)
        records.append((path.stem, (record, rows)))
    if not records:
        raise RecordError("{}: no records".format(folder))
    records.sort(key=lambda r: (r[1][0].get("order", 100), r[0]))
    return records


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--check", action="store_true", help="fail if the page differs from the records")
    args = ap.parse_args(argv)
    try:
        text = render(load_all())
    except RecordError as exc:
        print("render_benchmarks: error: {}".format(exc), file=sys.stderr)
        return 2
    if args.check:
        if not PAGE.is_file() or PAGE.read_text(encoding="utf-8") != text:
            print("render_benchmarks: {} differs from docs/benchmarks/*.json: run scripts/render_benchmarks.py"
                  .format(PAGE.relative_to(ROOT)), file=sys.stderr)
            return 1
        return 0
    PAGE.write_text(text, encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
