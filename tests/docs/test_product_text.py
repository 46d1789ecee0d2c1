"""No sentence in the product dates itself or names a round of work or an issue
(tests/docs/product_text.py). The files of tests/docs/paths_to_clean.txt still do; each of
them must still need its entry, so that the list only shrinks."""
import pathlib

import pytest

import product_text as pt


def test_the_checker_finds_what_it_should_and_not_other_meanings():
    bad = ["measured in session 3", "the session-4 eval", "sessions 1-2", "late in the session",
           "(issue #8)", "issue 6's target", "the issue's 0.1 m", "see PR #12", "as of 2026-12-22",
           "on 13 December 2026", "Dec 13, 2026", "the S5 figures", "a round of work", "round 2 found"]
    good = ["the HEAP session log", "an HTTP session", "session.log", "a second round of loop search",
            "round(x, 2)", "round 0.5 up", "the issue is that", "Sec. 5", "S_x", "IS5", "LAS 1.4",
            "2026 trees", "step 3", "#include <vector>", "colour #333"]
    for text in bad:
        assert any(rx.search(text) for _, rx in pt.PATTERNS), text
    for text in good:
        assert not any(rx.search(text) for _, rx in pt.PATTERNS), text


def test_no_file_outside_the_list_names_a_round_of_work_or_a_date():
    listed = set(pt.paths_to_clean())
    found = {p: f for p in pt.scanned_files() if p not in listed and (f := pt.findings(p))}
    msg = ["{}:{}: {} ({!r}): {}".format(p, n, name, m, line[:120]) for p, f in found.items()
           for n, name, m, line in f]
    assert not found, "say why the code is as it is today; history goes in git:\n" + "\n".join(msg)


def test_every_listed_file_still_needs_cleaning():
    stale = [p for p in pt.paths_to_clean() if not (pt.ROOT / p).is_file() or not pt.findings(p)]
    assert not stale, "clean now (or gone): remove from {}: {}".format(pt.TO_CLEAN.name, stale)
