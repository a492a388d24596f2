#!/usr/bin/env python3
"""Writes a 12-run, 14-sensor campaign from the bundled SYNTHETIC one, for sizing the Rerun
export (issue 14's target: the .rrd of a 12-run, 14-sensor campaign <= 50 MB).

    python3 scripts/make_campaign_12x14.py OUT_DIR [--runs 12]

Copies recordings/cypress-bayou (models, profile, manifest) to OUT_DIR and repeats its two
runs (run1 passes, run2 fails) until there are N runs, each 15 minutes after the previous
one: the TOA5 deflection files get their timestamps shifted, the strain CSV files (times
relative to the run start) are copied, and the manifest's [[run]] tables are written with
the new ids and start times. Deterministic; refuses an OUT_DIR that exists.
"""

import datetime as dt
import re
import shutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SRC = ROOT / "recordings" / "cypress-bayou"


def main(argv):
    if len(argv) < 1 or argv[0].startswith("-"):
        print(__doc__, file=sys.stderr)
        return 2
    out = Path(argv[0])
    n = 12
    if "--runs" in argv:
        n = int(argv[argv.index("--runs") + 1])
        if not 1 <= n <= 96:
            print("--runs must be 1 to 96", file=sys.stderr)
            return 2
    if out.exists():
        print(f"{out} exists: choose a new directory", file=sys.stderr)
        return 2
    shutil.copytree(SRC, out, ignore=shutil.ignore_patterns("raw"))
    (out / "raw").mkdir()
    text = (SRC / "campaign.toml").read_text()
    head, first_run = text.split("[[run]]", 1)[0], text.index("[[run]]")
    tail_at = text.index("[[road_profile]]")
    runs_text = text[first_run:tail_at]
    blocks = ["[[run]]" + b for b in runs_text.split("[[run]]")[1:]]
    t0 = dt.datetime(2026, 5, 3, 10, 15, 0)
    new_blocks = []
    for k in range(n):
        src = k % len(blocks)
        src_id = f"run{src + 1}"
        rid = f"run{k + 1}"
        start = t0 + dt.timedelta(minutes=15 * k)
        orig_start = t0 + dt.timedelta(minutes=15 * src)
        shift = start - orig_start
        b = blocks[src]
        b = b.replace(f'id = "{src_id}"', f'id = "{rid}"', 1)
        b = re.sub(r'start = "[^"]*"', f'start = "{start.strftime("%Y-%m-%dT%H:%M:%S")}-05:00"', b, count=1)
        b = b.replace(f"raw/{src_id}_", f"raw/{rid}_")
        new_blocks.append(b)
        toa5 = (SRC / "raw" / f"{src_id}_deflection.dat").read_text().splitlines(keepends=True)
        with open(out / "raw" / f"{rid}_deflection.dat", "w") as f:
            for line in toa5:
                m = re.match(r'"(\d{4}-\d\d-\d\d \d\d:\d\d:\d\d\.\d\d)"(.*)', line, re.S)
                if m:
                    t = dt.datetime.strptime(m.group(1), "%Y-%m-%d %H:%M:%S.%f") + shift
                    line = f'"{t.strftime("%Y-%m-%d %H:%M:%S.%f")[:-4]}"{m.group(2)}'
                f.write(line)
        shutil.copy(SRC / "raw" / f"{src_id}_strain.csv", out / "raw" / f"{rid}_strain.csv")
    (out / "campaign.toml").write_text(head + "".join(new_blocks) + text[tail_at:])
    print(f"wrote {out}: {n} runs x 14 sensors")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
