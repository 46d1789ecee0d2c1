"""Mission reports: pictures (matplotlib, headless) and a self-contained HTML page.

``write_report(out_dir, data)`` writes ``report.html`` plus the PNG pictures next to it; the
folder can be copied anywhere (no external assets, only relative links)."""
from .html import write_report  # noqa: F401
from .pictures import (plot_arm, plot_detections, plot_paths, plot_timeline,  # noqa: F401
                       timeline_rows)
