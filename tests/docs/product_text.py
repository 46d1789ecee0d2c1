"""Finds sentences in the product that date themselves or name a round of work or an issue.

Comments and docs say why the code is as it is today; how it came to be is in the git log.
This scans the text files under cpp/, bindings/, python/, tests/, docs/ and README.md for:

- a numbered or relative work session ("session 3", "session-4 eval", "sessions 1-2",
  "this session", "late in the session");
- a numbered round of work ("round 2", "rounds of work");
- an issue or pull request ("issue 6", "issue #8", "PR #12", "the issue's target",
  "tracked per issue");
- a date of work (2026-12-13, "December 2026", "13 Dec 2026");
- a session shorthand ("S5").

Other meanings of these words are not matched: an HTTP, browser, CAN or Jupyter session, a
round() call or a second round of an algorithm (loop search rounds), "round 0.5 up".

Files listed in tests/docs/paths_to_clean.txt are known to still hold such text; they are
checked to still need it (so the list only shrinks), and every other file must be clean.

    python3 tests/docs/product_text.py            # every finding, grouped by file
    python3 tests/docs/product_text.py --counts   # findings per area (module or folder)
"""
import argparse
import os
import pathlib
import re
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[2]
SCANNED = ("cpp", "bindings", "python", "tests", "docs", "README.md")
TO_CLEAN = pathlib.Path(__file__).with_name("paths_to_clean.txt")
# This checker and its list name the words they look for.
EXEMPT = {"tests/docs/product_text.py", "tests/docs/paths_to_clean.txt", "tests/docs/test_product_text.py"}
BINARY_SUFFIXES = {".png", ".jpg", ".jpeg", ".gif", ".las", ".laz", ".tif", ".tiff", ".pcd", ".ply", ".bin",
                   ".npy", ".npz", ".so", ".a", ".o", ".pyc", ".ico", ".woff", ".woff2", ".gz", ".zip"}

_MONTHS = r"(?:jan|feb|mar|apr|may|jun|jul|aug|sep|sept|oct|nov|dec)[a-z]*"
# (name, regex): case-insensitive unless the name says otherwise.
PATTERNS = [
    ("session", re.compile(
        r"\bsessions?[-\s]+\d"
        r"|\b(?:this|earlier|previous|last|next|later|prior|current|same|past|future|first|second|third)"
        r"\s+(?:work\s+)?sessions?\b"
        r"|\b(?:late|early)\s+in\s+the\s+session\b"
        r"|\bsession\s+(?:figures|update|notes)\b", re.I)),
    ("round of work", re.compile(r"\brounds?\s+of\s+work\b|\bwork\s+rounds?\b|\brounds?[-\s]\d+\b(?![.\d])", re.I)),
    ("issue", re.compile(r"\b(?:issues?|PRs?|pull\s+requests?|tickets?|bugs?)\s*#\s*\d+"
                         r"|\bissues?\s+\d+\b"
                         r"|\b(?:the|this|that)\s+issue'?s\b"
                         r"|\bper\s+issue\b", re.I)),
    ("date", re.compile(r"\b20\d\d-[01]\d-[0-3]\d\b"
                        r"|\b" + _MONTHS + r"\s+\d{1,2},?\s+20\d\d\b"
                        r"|\b\d{1,2}\s+" + _MONTHS + r"\s+20\d\d\b"
                        r"|\b(?:january|february|march|april|june|july|august|september|october|november|december)"
                        r"\s+20\d\d\b", re.I)),
    ("session shorthand (S5)", re.compile(r"\bS[1-9]\d?\b(?![-_.]\w)")),
]


def scanned_files(root=ROOT):
    """Repository-relative paths of the text files to scan (git's view when available:
    tracked plus untracked files that are not ignored)."""
    try:
        out = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard", "--", *SCANNED],
                             cwd=root, capture_output=True, check=True).stdout
        paths = sorted({p for p in out.decode().split("\0") if p})
    except (OSError, subprocess.CalledProcessError):
        paths = []
        for top in SCANNED:
            base = root / top
            if base.is_file():
                paths.append(top)
            for dirpath, dirnames, filenames in os.walk(base):
                dirnames[:] = [d for d in dirnames if d != "__pycache__" and not d.endswith(".egg-info")]
                paths += [str((pathlib.Path(dirpath) / f).relative_to(root)) for f in filenames]
        paths.sort()
    return [p for p in paths if pathlib.PurePath(p).suffix.lower() not in BINARY_SUFFIXES
            and p not in EXEMPT and (root / p).is_file()]


def findings(path, root=ROOT):
    """(line number, pattern name, matched text, line) for every match in one file."""
    try:
        text = (root / path).read_text(encoding="utf-8")
    except UnicodeDecodeError:
        return []
    out = []
    for n, line in enumerate(text.splitlines(), 1):
        for name, rx in PATTERNS:
            for m in rx.finditer(line):
                out.append((n, name, m.group(0), line.strip()))
    return out


def paths_to_clean(path=TO_CLEAN):
    """The files still to clean (one repository-relative path a line; # comments)."""
    if not path.is_file():
        return []
    rows = [l.split("#", 1)[0].strip() for l in path.read_text(encoding="utf-8").splitlines()]
    return [r for r in rows if r]


def area(path):
    """The module a path belongs to (cpp/include/sylva/<m>, cpp/src/<m>, tests/cpp/<m>,
    bindings/bind_<m>*.cpp), else its folder, for the counts per owner."""
    parts = pathlib.PurePath(path).parts
    if parts[:3] == ("cpp", "include", "sylva") and len(parts) > 4:
        return parts[3]
    if parts[:2] == ("cpp", "src") and len(parts) > 3:
        return parts[2]
    if parts[:2] == ("tests", "cpp") and len(parts) > 3:
        return parts[2]
    if parts[0] == "bindings":
        m = re.match(r"bind_([a-z]+)", parts[-1])
        return m.group(1) if m else "bindings"
    return str(pathlib.PurePath(*parts[:-1])) if len(parts) > 1 else parts[0]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--counts", action="store_true", help="findings per area instead of every line")
    args = ap.parse_args(argv)
    found = {p: f for p in scanned_files() if (f := findings(p))}
    if args.counts:
        per_area = {}
        for p, f in found.items():
            per_area.setdefault(area(p), []).append((p, len(f)))
        for a, rows in sorted(per_area.items()):
            print("{}: {} findings in {} files".format(a, sum(n for _, n in rows), len(rows)))
            for p, n in rows:
                print("    {:4d}  {}".format(n, p))
        print("total: {} findings in {} files".format(sum(map(len, found.values())), len(found)))
    else:
        for p, f in found.items():
            for n, name, match, _ in f:
                print("{}:{}: {} ({!r})".format(p, n, name, match))
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main())
