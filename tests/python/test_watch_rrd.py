"""Reads a .rrd streamed by `bridgebounds watch --rrd` with Rerun's own reader and checks that
it holds every judged run: per run the measured, lower, midpoint and upper series of its
sensors (/runs/<run>/<quantity>/<id>/...), its verdicts (/verdicts/<run>), and the samples
streamed live while it was recorded (/live/<run>/...).

    pip install "rerun-sdk[datafusion]==0.36.3"
    python3 tests/python/test_watch_rrd.py LIVE.rrd run1 run2

Runs detected in a growing record (`[record.detect]`) are streamed live as the record grows,
under the record's id: with `--live RECORD QUANTITY:SENSORS:SAMPLES ...` the live samples
are checked there instead, every sample of the record exactly once (SENSORS entities
/live/RECORD/QUANTITY/<id>, each holding SAMPLES samples), and none under the runs:

    python3 tests/python/test_watch_rrd.py LIVE.rrd first day-2 --live day deflection:7:4000

Exits 1 on any failure.
"""

import sys

import rerun.experimental as rx

failures = []


def check(cond, what):
    print(("  ok    " if cond else "  FAIL  ") + what)
    if not cond:
        failures.append(what)


def check_live_record(store, entities, record, specs):
    """Every sample of the record streamed live once, per quantity and sensor."""
    df = store.reader(index="time").to_pandas()
    for spec in specs:
        quantity, sensors, samples = spec.split(":")
        roots = sorted(e for e in entities if e.startswith(f"/live/{record}/{quantity}/"))
        check(len(roots) == int(sensors), f"live {record}: {len(roots)} {quantity} sensors, {sensors} expected")
        for root in roots:
            col = f"{root}:Scalars:scalars"
            n = len(df[col].dropna()) if col in df.columns else 0
            check(n == int(samples), f"{root}: {n} live samples, the record has {samples}")


def main(rrd_path, runs, live=None):
    reader = rx.RrdReader(rrd_path)
    recs = reader.recordings()
    check(len(recs) == 1 and recs[0].application_id == "bridgebounds", f"one bridgebounds recording ({recs})")
    store = reader.stream().collect()
    columns = [c.split("\n")[0].removeprefix("Column name: ") for c in map(str, store.schema())]
    entities = {c.split(":")[0] for c in columns}
    for run in runs:
        for part in ["measured", "lower", "midpoint", "upper"]:
            hits = [e for e in entities if e.startswith(f"/runs/{run}/") and e.endswith(f"/{part}")]
            check(len(hits) > 0, f"{run}: {len(hits)} sensors with {part}")
        check(any(e.startswith(f"/verdicts/{run}") for e in entities), f"{run}: verdicts")
        on_run = any(e.startswith(f"/live/{run}/") for e in entities)
        if live is None:
            check(on_run, f"{run}: live samples")
        else:
            check(not on_run, f"{run}: no live samples of its own (they are the record's)")
    if live is not None:
        check_live_record(store, entities, live[0], live[1:])
    if failures:
        print(f"{len(failures)} checks failed")
        sys.exit(1)
    print("all checks passed")


if __name__ == "__main__":
    args = sys.argv[2:]
    live = None
    if "--live" in args:
        i = args.index("--live")
        args, live = args[:i], args[i + 1 :]
    main(sys.argv[1], args, live)
