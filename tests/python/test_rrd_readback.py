"""Reads a .rrd written by `bridgebounds export` with Rerun's own reader and checks it
against the bounds MCAP it came from.

    pip install "rerun-sdk[datafusion]==0.36.3" "mcap==1.6.0"
    python3 tests/python/test_rrd_readback.py OUT.rrd campaign.bounds.mcap

Checks: one recording; for every run and sensor the entities
/runs/<run>/<quantity>/<id>/{measured,lower,midpoint,upper,best_fit} exist and, summed over the runs,
hold as many samples as the MCAP has messages on /sensor/<id>/<quantity> and
/bounds/<id>/<quantity>; measured values equal the MCAP's (converted to mm or µε); the
3D scene (/world/bridge/{slab,girders}, per run the deflected deck, measured points, truck
and sensors, with frames), the peak overview per run and quantity (/overview/<run>/<q>),
the colour legend and the road profile exist; every sensor's verdict is in the log at the
start of the timeline; and the blueprint has one time-series view per run and sensor
(origin /runs/<run>/<q>/<id>) with its legend off, a 3D view per run with its eye set, and
a 2D overview per run and quantity. Exits 1 on any failure.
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
    for e in ("/world/bridge/slab", "/world/bridge/girders", "/legend"):
        check(e in entities, f"entity {e}")
    for run in runs:
        for e in (f"/world/{run}/bridge_deflected", f"/world/{run}/measured", f"/world/{run}/truck/body", f"/world/{run}/truck/wheels", f"/world/{run}/sensors"):
            check(e in entities, f"3D entity {e}")
        col = f"/world/{run}/bridge_deflected:LineStrips3D:strips"
        frames = len(df[col].dropna()) if col in df.columns else 0
        check(frames >= 20, f"{run}: {frames} frames of the deflected deck")
        quantities = sorted({t.split("/")[3] for t in measured})
        for q in quantities:
            for part in ("bounds", "measured"):
                check(f"/overview/{run}/{q}/{part}" in entities, f"overview entity /overview/{run}/{q}/{part}")
    check_verdicts(store, entities, measured, runs)
    check(any(e.startswith("/road/") for e in entities), "road profile series")
    check_blueprint(reader, measured, runs)
    print(f"rrd read-back: {'all checks passed' if not failures else str(len(failures)) + ' failure(s)'}")
    return 1 if failures else 0


def check_verdicts(store, entities, measured, runs):
    """Every sensor's verdict at the start of the since-entry timeline and again later."""
    df = store.reader(index="since_entry").to_pandas()
    first = df["since_entry"].min()
    for run in runs:
        for topic in sorted(measured):
            sid = topic.split("/")[2]
            col = f"/verdicts/{run}/{sid}:TextLog:text"
            rows = df[["since_entry", col]].dropna() if col in df.columns else df.iloc[0:0]
            check(len(rows) >= 2 and rows["since_entry"].min() == first,
                  f"verdict log {run}/{sid}: {len(rows)} entries, the first at the start of the timeline")


def check_blueprint(reader, measured, runs):
    """One time-series view per run and sensor with its legend off; 3D eye; overviews."""
    bps = reader.blueprints()
    check(len(bps) >= 1, "a default blueprint")
    if not bps:
        return
    bp = reader.stream(store=bps[0]).collect()
    df = bp.reader(index="blueprint").to_pandas()
    cols = list(df.columns)

    def flat(v):
        if isinstance(v, (list, tuple, np.ndarray)):
            return [x for e in v for x in flat(e)]
        return [v.item() if hasattr(v, "item") else v]

    def values(col):
        out = []
        if col in df.columns:
            for v in df[col].dropna():
                out.extend(flat(v))
        return out

    views = {}
    for c in cols:
        if c.endswith(":ViewBlueprint:class_identifier"):
            path = c.split(":")[0]
            cls = values(c)
            origin = values(f"{path}:ViewBlueprint:space_origin")
            views[path] = (cls[0] if cls else None, origin[0] if origin else None)
    series = {o: p for p, (k, o) in views.items() if k == "TimeSeries"}
    for run in runs:
        for topic in sorted(measured):
            _, _, sid, q = topic.split("/")
            origin = f"/runs/{run}/{q}/{sid}"
            path = series.get(origin)
            check(path is not None, f"blueprint: a time-series view with origin {origin}")
            if path is not None:
                legend = values(f"{path}/PlotLegend:PlotLegend:visible")
                check(legend == [False], f"blueprint: legend of {origin} off ({legend})")
        spatial3d = [p for p, (k, o) in views.items() if k == "3D"]
        check(len(spatial3d) == len(runs), f"blueprint: {len(spatial3d)} 3D views, one per run")
        for p in spatial3d:
            check(len(values(f"{p}/EyeControls3D:EyeControls3D:position")) == 3, f"blueprint: 3D view {p} has an eye position")
        overviews = [o for p, (k, o) in views.items() if k == "2D" and o and o.startswith(f"/overview/{run}/")]
        check(len(overviews) == len({t.split("/")[3] for t in measured}), f"blueprint: {run} overviews {overviews}")
    n_series = sum(1 for o in series if o.startswith("/runs/"))
    check(n_series == len(runs) * len(measured), f"blueprint: {n_series} sensor panels = {len(runs)} runs × {len(measured)} sensors")


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], sys.argv[2]))
