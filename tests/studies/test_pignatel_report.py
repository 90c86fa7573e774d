"""The Pignatel page's table: `--skip-macro` reruns the micro cloud and keeps the macro rows of the earlier page."""
from segdrop.studies.laboratory_report import kept_macro_rows, pignatel_report

ROW = dict(cloud="pignatel_micro", model="Stokesian dynamics", dynamics="inertial", seconds=12.0, seeds=4,
           speed_ratio=0.5, Re_c=50.0, fallen=5.0, leaked=0.0, aspect=0.5, hole=0.3, leak_verdict="agrees",
           torus_verdict="–")


def test_skip_macro_keeps_the_earlier_pages_macro_rows_verbatim():
    earlier = pignatel_report([{**ROW, "cloud": "pignatel_macro", "model": "Stokes", "torus_verdict": "disagrees"},
                               {**ROW, "model": "Stokes"}], 60.0)
    kept = kept_macro_rows(earlier)
    assert len(kept) == 1 and kept[0].startswith("| macro | Stokes | inertial |")
    page = pignatel_report([ROW], 6.0, kept)
    table = [line for line in page.splitlines() if line.startswith("| m")]
    assert table == [kept[0], table[1]] and table[1].startswith("| micro | Stokesian dynamics | inertial | 5.00 |")
    assert "the macro rows are kept from the page's earlier build" in page
    assert "pignatel_{macro,micro}.yaml" in page  # the header's f-string still renders its braces
    assert "kept from" not in earlier
