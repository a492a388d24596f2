"""Reads a .rrd written by `bridgebounds export` with Rerun's own reader and checks it
against the bounds MCAP it came from.

    pip install "rerun-sdk[datafusion]==0.36.3" "mcap==1.6.0"
    python3 tests/python/test_rrd_readback.py OUT.rrd campaign.bounds.mcap

Checks: one recording; for every run and sensor the entities
/runs/<run>/<quantity>/<id>/{measured,lower,midpoint,upper,best_fit} exist and, summed over the runs,
hold as many samples as the MCAP has messages on /sensor/<id>/<quantity> and
/bounds/<id>/<quantity>; measured values equal the MCAP's (converted to mm or µε); the
verdict log, the 3D scene per run and the road profile exist. Exits 1 on any failure.
"""

import json
import sys

import numpy as np
import rerun.experimental as rx
from mcap.reader import make_reader

failures = []


def check(cond, what):
    print(("  ok    " if cond else "  FAIL  ") + what)
    if not cond:
        failures.append(what)


def main(rrd_path, mcap_path):
    reader = rx.RrdReader(rrd_path)
    recs = reader.recordings()
    check(len(recs) == 1 and recs[0].application_id == "bridgebounds", f"one bridgebounds recording ({recs})")
    store = reader.stream().collect()
    columns = [c.split("\n")[0].removeprefix("Column name: ") for c in map(str, store.schema())]
    entities = {c.split(":")[0] for c in columns}
    df = store.reader(index="time").to_pandas()

    # The MCAP side: measured samples and bounds per sensor.
    measured, bounds, fits = {}, {}, {}
    with open(mcap_path, "rb") as f:
        r = make_reader(f, validate_crcs=True)
        for _schema, channel, message in r.iter_messages():
            topic = channel.topic
            if topic.startswith("/sensor/"):
                measured.setdefault(topic, []).append((message.log_time, json.loads(message.data)))
            elif topic.startswith("/bounds/"):
                bounds.setdefault(topic, []).append(message.log_time)
            elif topic.startswith("/fit/"):
                fits.setdefault(topic, []).append(message.log_time)
    check(len(measured) > 0, f"{len(measured)} sensor channels in the MCAP")

    runs = sorted({e.split("/")[2] for e in entities if e.startswith("/runs/")})
    check(len(runs) >= 1, f"runs in the recording: {runs}")
    for topic, msgs in sorted(measured.items()):
        _, _, sid, quantity = topic.split("/")
        roots = [f"/runs/{run}/{quantity}/{sid}" for run in runs if f"/runs/{run}/{quantity}/{sid}/measured" in entities]
        check(len(roots) == len(runs), f"{sid}: entity /runs/<run>/{quantity}/{sid}/measured for every run")
        scale = 1e3 if quantity == "deflection" else 1e6
        total = 0
        by_time = {}
        for root in roots:
            col = f"{root}/measured:Scalars:scalars"
            series = df[["time", col]].dropna()
            total += len(series)
            for t, v in zip(series["time"], series[col]):
                by_time[int(t.value if hasattr(t, "value") else t)] = float(np.asarray(v).ravel()[0])
        check(total == len(msgs), f"{sid}: {total} measured samples in the .rrd (all runs), {len(msgs)} messages in the MCAP")
        for t_ns, data in (msgs[0], msgs[len(msgs) // 2], msgs[-1]):
            v = data.get("value")
            if v is None:
                continue
            got = by_time.get(t_ns)
            check(got is not None and abs(got - v * scale) <= 1e-9 * max(1.0, abs(v * scale)), f"{sid}: value at {t_ns} ns: rrd {got} vs mcap {v * scale}")
        btopic = f"/bounds/{sid}/{quantity}"
        for part in ("lower", "midpoint", "upper"):
            n = 0
            for root in roots:
                c = f"{root}/{part}:Scalars:scalars"
                n += len(df[c].dropna()) if c in df.columns else 0
            check(n == len(bounds.get(btopic, [])), f"{sid}: {n} {part} samples, {len(bounds.get(btopic, []))} bounds messages")
        # The best fit: every /fit/ message of the sensor as a best_fit sample of some run.
        ftopic = f"/fit/{sid}/{quantity}"
        n = 0
        for root in roots:
            c = f"{root}/best_fit:Scalars:scalars"
            n += len(df[c].dropna()) if c in df.columns else 0
        check(n == len(fits.get(ftopic, [])), f"{sid}: {n} best-fit samples, {len(fits.get(ftopic, []))} fit messages")
    check("/world/bridge/undeformed" in entities, "3D entity /world/bridge/undeformed")
    for run in runs:
        for e in (f"/world/{run}/bridge_deflected", f"/world/{run}/truck/body", f"/world/{run}/truck/wheels", f"/world/{run}/sensors"):
            check(e in entities, f"3D entity {e}")
    check(any(e.startswith("/verdicts/") for e in entities), "verdict log entries")
    check(any(e.startswith("/road/") for e in entities), "road profile series")
    check(len(reader.blueprints()) >= 1, "a default blueprint")
    print(f"rrd read-back: {'all checks passed' if not failures else str(len(failures)) + ' failure(s)'}")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], sys.argv[2]))
