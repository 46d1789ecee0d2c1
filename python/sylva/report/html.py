"""The mission report as one HTML page with its pictures beside it (a self-contained folder)."""
import html
import json
import os
import time


def _table(rows, header):
    out = ["<table><tr>" + "".join("<th>{}</th>".format(html.escape(str(h))) for h in header) + "</tr>"]
    for r in rows:
        out.append("<tr>" + "".join("<td>{}</td>".format(html.escape(_fmt(v))) for v in r) + "</tr>")
    out.append("</table>")
    return "\n".join(out)


def _fmt(v):
    if isinstance(v, float):
        return "{:.2f}".format(v)
    return "" if v is None else str(v)


def write_report(out_dir, summary, pictures, events=(), title="sylva harvesting mission",
                 generator="sylva.report.write_report"):
    """Writes out_dir/report.html. `pictures` is a list of (file name in out_dir, caption);
    `summary` the summary.json content; `events` the mission log events (dicts);
    `generator` what made the report, shown in its "Generated ... by" line (the default names
    this function, for a user's script; `sylva demo` passes "sylva demo")."""
    if not isinstance(generator, str) or not generator.strip():
        raise ValueError("write_report: generator must be a non-empty text naming what made the report "
                         "(got {!r})".format(generator))
    os.makedirs(out_dir, exist_ok=True)
    parts = ["<!DOCTYPE html><html><head><meta charset='utf-8'><title>{}</title>".format(html.escape(title)),
             "<style>body{font-family:sans-serif;max-width:1100px;margin:2em auto;color:#222}"
             "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:3px 8px;font-size:13px}"
             "th{background:#eee}img{max-width:100%;border:1px solid #ddd}figure{margin:1.5em 0}"
             "figcaption{font-size:13px;color:#555}.ok{color:#080}.bad{color:#b00}pre{font-size:11px;"
             "background:#f6f6f6;padding:8px;overflow-x:auto}</style></head><body>",
             "<h1>{}</h1>".format(html.escape(title)),
             "<p>Generated {} by <code>{}</code>.</p>".format(time.strftime("%Y-%m-%d %H:%M:%S"),
                                                              html.escape(generator.strip()))]
    st = summary.get("mission_status", "?")
    cls = "ok" if st == "finished" else "bad"
    parts.append("<p>Mission status: <b class='{}'>{}</b> &mdash; trees selected {}, grabbed {} (blind {}), "
                 "skipped {}, pending {}.</p>".format(cls, html.escape(str(st)), summary.get("trees_selected"),
                                                     summary.get("trees_grabbed"), summary.get("trees_grabbed_blind"),
                                                     summary.get("trees_skipped"), summary.get("trees_pending")))
    if summary.get("not_started_reason"):
        parts.append("<p>Why the mission did not start: <b class='bad'>{}</b></p>".format(
            html.escape(str(summary["not_started_reason"]))))
    t = summary.get("times", {})
    parts.append(_table([[k, v] for k, v in t.items()], ["time", "value"]))
    trees = summary.get("trees", [])
    parts.append("<h2>Trees</h2>")
    parts.append(_table([[p["id"], p["x_m"], p["y_m"], p["status"], p["reason"], p["machine_time_s"],
                          p["compute_time_s"], p.get("machine_step_time_s"), p.get("sensor_time_s"),
                          ", ".join("{} {:.2f}".format(k, v) for k, v in sorted(
                              (p.get("compute_by_task_s") or {}).items(), key=lambda kv: -kv[1])[:3]),
                          p["plan_attempts"], p["drive_attempts"], p["arm_attempts"],
                          p["detected"], p["grasp_error_m"], p["detail"]] for p in trees],
                        ["tree", "x [m]", "y [m]", "status", "reason", "machine time [s]", "computing [s]",
                         "physics + estimator [s, wall]", "LiDAR simulation [s, wall]", "computing by task [s]", "plans",
                         "drives", "arm tries", "detected", "grasp error [m]", "detail"]))
    faults = summary.get("faults_injected", [])
    if faults:
        parts.append("<h2>Injected faults</h2>")
        parts.append(_table([[f["kind"], f["tree"], f.get("label", "")] for f in faults], ["fault", "tree", "what"]))
        parts.append(_table([[e["time_s"], e["kind"], "starts" if e["active"] else "ends", e["label"]]
                             for e in summary.get("fault_events", [])], ["time [s]", "fault", "", "label"]))
    parts.append("<h2>Pictures</h2>")
    for name, caption in pictures:
        if os.path.exists(os.path.join(out_dir, name)):
            parts.append("<figure><img src='{0}' alt='{1}'><figcaption>{1}</figcaption></figure>".format(
                html.escape(name), html.escape(caption)))
    failures = [e for e in events if e.get("event") in ("failed", "tree_skipped", "retry")]
    if failures:
        parts.append("<h2>What went wrong (from the mission log)</h2>")
        parts.append(_table([[e["t"], e["tree"], e["task"], e["event"], e["detail"]] for e in failures],
                            ["time [s]", "tree", "task", "event", "detail"]))
    parts.append("<h2>Files</h2><ul>")
    for f in sorted(os.listdir(out_dir)):
        if f != "report.html":
            parts.append("<li><a href='{0}'>{0}</a></li>".format(html.escape(f)))
    parts.append("</ul><h2>Summary (summary.json)</h2><pre>{}</pre>".format(
        html.escape(json.dumps({k: v for k, v in summary.items() if k != "parameters"}, indent=1, default=str)[:20000])))
    parts.append("</body></html>")
    path = os.path.join(out_dir, "report.html")
    with open(path, "w") as f:
        f.write("\n".join(parts))
    return path
