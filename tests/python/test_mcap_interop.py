#!/usr/bin/env python3
"""Reads an MCAP file written by `bridgebounds ingest` with the official Python `mcap`
package and checks it against the raw files of the campaign, parsed here independently.

Setup and run (the Rust test tests/ingest_python_interop.rs does this for you):

    pip install "mcap==1.6.0" "jsonschema==4.26.0"      # jsonschema is optional
    cargo build
    target/debug/bridgebounds ingest tests/fixtures/campaign -o /tmp/fixture.mcap
    python3 tests/python/test_mcap_interop.py /tmp/fixture.mcap tests/fixtures/campaign

Checks: CRCs (chunk CRCs with the seeking reader, chunk and data-section CRCs with the
non-seeking reader), header, channels and schemas (the schema text is the file in schemas/),
message counts (statistics and actual), every sample value, flag and time against the raw
TOA5 / CSV files, the road-profile tracks against the ERD / CSV files, attachments (byte for
byte), metadata records, and, when `jsonschema` is installed, every message against its
schema and the manifest against schemas/campaign.schema.json (a missing `jsonschema` is a
failure when BRIDGEBOUNDS_REQUIRE_JSONSCHEMA is set, as CI does).

Exit code 0 when every check passes, 1 otherwise.
"""

import csv
import datetime as dt
import json
import os
import pathlib
import sys
import tomllib

from mcap.reader import NonSeekingReader, make_reader

REPO = pathlib.Path(__file__).resolve().parents[2]
SCHEMA_FILES = {
    "bridgebounds.SensorSample": "sensor_sample.json",
    "bridgebounds.RoadProfileSample": "road_profile_sample.json",
    "bridgebounds.Run": "run.json",
    "bridgebounds.BoundsSample": "bounds_sample.json",
}
GAP, NAN, INF, OUT = 1, 2, 4, 8
LENGTH = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254, "ft": 0.3048}
STRAIN = {"strain": 1.0, "m/m": 1.0, "µε": 1e-6, "με": 1e-6, "ue": 1e-6, "microstrain": 1e-6}

failures = []


def check(cond, what):
    if not cond:
        failures.append(what)
        print("FAIL:", what)


def unit_factor(u):
    u = u.strip().lower()
    return LENGTH.get(u, STRAIN.get(u))


def length_si(v):
    if isinstance(v, (int, float)):
        return float(v)
    num, unit = v.split()
    return float(num) * LENGTH[unit.lower()]


def offset_seconds(s):
    if s in ("Z", "z"):
        return 0
    sign = -1 if s[0] == "-" else 1
    h, m = s[1:].split(":")
    return sign * (int(h) * 3600 + int(m) * 60)


def to_ns(t):
    """Exact ns since the epoch of an aware datetime."""
    delta = t - dt.datetime(1970, 1, 1, tzinfo=dt.timezone.utc)
    return (delta.days * 86400 + delta.seconds) * 1_000_000_000 + delta.microseconds * 1000


def parse_start(v):
    if isinstance(v, dt.datetime):
        return v
    return dt.datetime.fromisoformat(v)


def local_to_ns(text, offset_s):
    t = dt.datetime.fromisoformat(text.strip().replace(" ", "T"))
    if t.tzinfo is None:
        t = t.replace(tzinfo=dt.timezone(dt.timedelta(seconds=offset_s)))
    return to_ns(t)


def rel_to_ns(text):
    whole, _, frac = text.strip().partition(".")
    return int(whole) * 1_000_000_000 + int((frac + "000000000")[:9])


def convert(sensor, cell):
    """Expected (value SI or None, flags) of one raw cell."""
    cell = cell.strip()
    if cell == "" or cell.upper() == "NAN":
        return None, NAN
    if cell.upper() in ("INF", "+INF", "-INF"):
        return None, INF
    cal = sensor.get("scale", 1.0) * float(cell) + sensor.get("offset", 0.0)
    flags = 0
    rng = sensor.get("valid_range")
    if rng and not (rng[0] <= cal <= rng[1]):
        flags |= OUT
    return cal * unit_factor(sensor["unit"]), flags


def expected_samples(campaign_dir, manifest):
    """sensor id -> list of (log_time ns, value or None, flags), from the raw files."""
    sensors = {s["id"]: s for s in manifest["sensor"]}
    default_off = offset_seconds(manifest["campaign"].get("utc_offset", "Z"))
    out = {sid: [] for sid in sensors}
    for run in sorted(manifest["run"], key=lambda r: to_ns(parse_start(r["start"]))):
        start_ns = to_ns(parse_start(run["start"]))
        per_run = {sid: [] for sid in sensors}
        for f in run["file"]:
            path = campaign_dir / f["path"]
            columns = f.get("columns", {})
            name_to_id = {v: k for k, v in columns.items()} if columns else {s: s for s in sensors}
            off = offset_seconds(f["utc_offset"]) if "utc_offset" in f else default_off
            fmt = f["format"]
            tformat = f.get("time_format", "datetime" if fmt == "toa5" else "relative-s")

            def tns(text):
                if tformat == "datetime":
                    return local_to_ns(text, off)
                if tformat == "relative-s":
                    return start_ns + rel_to_ns(text)
                raise AssertionError("time format not handled by this test: " + tformat)

            with open(path, newline="", encoding="utf-8") as fh:
                lines = fh.read().splitlines()
            if fmt == "toa5":
                rows = list(csv.reader(lines))
                header, data = rows[1], rows[4:]
                tcol = header.index(f.get("time_column", "TIMESTAMP"))
            else:
                rows = list(csv.reader(lines[f.get("skip_lines", 0):]))
                header, data = rows[0], rows[1:]
                tcol = header.index(f.get("time_column", "time"))
            if fmt in ("toa5", "csv-wide"):
                for row in data:
                    t = tns(row[tcol])
                    for j, name in enumerate(header):
                        if name in name_to_id:
                            sid = name_to_id[name]
                            v, fl = convert(sensors[sid], row[j])
                            per_run[sid].append([t, v, fl])
            else:
                scol = header.index(f.get("sensor_column", "sensor"))
                vcol = header.index(f.get("value_column", "value"))
                for row in data:
                    sid = name_to_id[row[scol]]
                    v, fl = convert(sensors[sid], row[vcol])
                    per_run[sid].append([tns(row[tcol]), v, fl])
        for sid, samples in per_run.items():
            nominal = 1e9 / sensors[sid]["sample_rate_hz"]
            for i in range(1, len(samples)):
                if samples[i][0] - samples[i - 1][0] > 1.5 * nominal:
                    samples[i][2] |= GAP
            out[sid].extend(samples)
    return out


def expected_profile(campaign_dir, manifest):
    """track name -> list of (x m, elevation m or None), sorted by x."""
    out = {}
    for p in manifest.get("road_profile", []):
        path = campaign_dir / p["path"]
        x0 = length_si(p["x_start"])
        sign = -1.0 if p.get("direction") == "decreasing-x" else 1.0
        if p["format"] == "erd":
            lines = path.read_text().splitlines()
            desc = [s for s in lines[1].replace(",", " ").split()]
            nchan, nsamp, dx = int(desc[0]), int(desc[1]), float(desc[5])
            keys = {}
            end = 2
            while lines[end].strip().upper() != "END":
                keys[lines[end][:8].strip()] = lines[end][8:]
                end += 1
            units = [keys["UNITSNAM"][i:i + 8].strip() for i in range(0, 8 * nchan, 8)]
            xunit = LENGTH[keys["XUNITS"].strip().lower()]
            vals = [float(v) for line in lines[end + 1:] for v in line.replace(",", " ").split()]
            for tr in p["track"]:
                c = tr["channel"] - 1
                fac = LENGTH[(p.get("unit") or units[c]).lower()]
                pts = [(x0 + sign * i * dx * xunit, vals[i * nchan + c] * fac) for i in range(nsamp)]
                out[tr["name"]] = sorted(pts)
        else:
            rows = list(csv.reader(path.read_text().splitlines()))
            header, data = rows[0], rows[1:]
            xcol = header.index(p.get("x_column", "x"))
            xfac = LENGTH[p.get("x_unit", "m").lower()]
            fac = LENGTH[p["unit"].lower()]
            xs = [float(r[xcol]) for r in data]
            for tr in p["track"]:
                col = header.index(tr.get("column", tr["name"]))
                pts = [(x0 + sign * abs(xs[i] - xs[0]) * xfac, float(r[col]) * fac) for i, r in enumerate(data)]
                out[tr["name"]] = sorted(pts)
    return out


def close(a, b):
    return abs(a - b) <= 1e-12 * max(1.0, abs(a), abs(b))


def main(mcap_path, campaign_dir):
    mcap_path = pathlib.Path(mcap_path)
    campaign_dir = pathlib.Path(campaign_dir)
    manifest_text = (campaign_dir / "campaign.toml").read_text(encoding="utf-8")
    manifest = tomllib.loads(manifest_text)

    # 1. Seeking reader with chunk CRC validation: summary, channels, messages.
    with open(mcap_path, "rb") as fh:
        reader = make_reader(fh, validate_crcs=True)
        header = reader.get_header()
        check(header.library.startswith("bridgebounds"), f"header library {header.library!r}")
        check(header.profile == "", f"header profile {header.profile!r}")
        summary = reader.get_summary()
        check(summary is not None, "file has a summary")
        check(len(summary.chunk_indexes) >= 1, "file has chunk indexes")
        check(all(ci.compression == "zstd" for ci in summary.chunk_indexes), "chunks are zstd-compressed")
        check(all(len(ci.message_index_offsets) > 0 for ci in summary.chunk_indexes), "chunks have message indexes")
        topics = {c.topic: c for c in summary.channels.values()}
        expected_topics = {f"/sensor/{s['id']}/{s['kind']}" for s in manifest["sensor"]}
        expected_topics |= {f"/road/profile/{t['name']}" for p in manifest.get("road_profile", []) for t in p["track"]}
        expected_topics |= {f"/run/{r['id']}" for r in manifest["run"]}
        check(set(topics) == expected_topics, f"topics {sorted(topics)} == {sorted(expected_topics)}")
        for ch in summary.channels.values():
            schema = summary.schemas[ch.schema_id]
            check(ch.message_encoding == "json", f"{ch.topic}: message encoding json")
            check(schema.encoding == "jsonschema", f"{ch.topic}: schema encoding jsonschema")
            text = (REPO / "schemas" / SCHEMA_FILES[schema.name]).read_bytes()
            check(schema.data == text, f"{ch.topic}: schema {schema.name} is the text of schemas/{SCHEMA_FILES[schema.name]}")
        messages = {t: [] for t in topics}
        schemas_by_topic = {}
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            messages[channel.topic].append(message)
            schemas_by_topic[channel.topic] = schema
        attachments = {a.name: a for a in reader.iter_attachments()}
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}

    # 2. Non-seeking reader: chunk CRCs and the data-section CRC.
    with open(mcap_path, "rb") as fh:
        n_stream = sum(1 for _ in NonSeekingReader(fh, validate_crcs=True).iter_messages())
    total = sum(len(v) for v in messages.values())
    check(n_stream == total, f"non-seeking reader read {n_stream} messages, seeking reader {total}")
    check(summary.statistics.message_count == total, f"statistics count {summary.statistics.message_count} == {total}")
    for t, msgs in messages.items():
        cid = topics[t].id
        check(summary.statistics.channel_message_counts.get(cid, 0) == len(msgs), f"{t}: statistics count")

    # 3. Sensor samples against the raw files.
    expected = expected_samples(campaign_dir, manifest)
    for s in manifest["sensor"]:
        topic = f"/sensor/{s['id']}/{s['kind']}"
        got = sorted(messages[topic], key=lambda m: m.log_time)
        exp = expected[s["id"]]
        check(len(got) == len(exp), f"{topic}: {len(got)} messages, raw files have {len(exp)} samples")
        md = topics[topic].metadata
        check(md.get("unit") == ("m" if s["kind"] == "deflection" else "m/m"), f"{topic}: unit metadata {md.get('unit')}")
        bad = 0
        for m, (t, v, fl) in zip(got, exp):
            d = json.loads(m.data)
            ok = m.log_time == t and m.publish_time == t and d["flags"] == fl
            ok = ok and ((v is None and d["value"] is None) or (v is not None and d["value"] is not None and close(d["value"], v)))
            if not ok:
                bad += 1
                if bad <= 3:
                    print(f"  {topic}: got t={m.log_time} {d}, expected t={t} value={v} flags={fl}")
        check(bad == 0, f"{topic}: {bad} samples differ from the raw files")
        q = metadata["quality"]
        check(int(q[f"{s['id']}.samples"]) == len(exp), f"{s['id']}: quality.samples")
        check(int(q[f"{s['id']}.gaps"]) == sum(1 for e in exp if e[2] & GAP), f"{s['id']}: quality.gaps")
        check(int(q[f"{s['id']}.nan"]) == sum(1 for e in exp if e[2] & NAN), f"{s['id']}: quality.nan")
        check(int(q[f"{s['id']}.inf"]) == sum(1 for e in exp if e[2] & INF), f"{s['id']}: quality.inf")
        check(int(q[f"{s['id']}.out_of_range"]) == sum(1 for e in exp if e[2] & OUT), f"{s['id']}: quality.out_of_range")

    # 4. Road profile.
    for name, pts in expected_profile(campaign_dir, manifest).items():
        topic = f"/road/profile/{name}"
        got = sorted((json.loads(m.data) for m in messages[topic]), key=lambda d: d["x"])
        check(len(got) == len(pts), f"{topic}: {len(got)} samples, file has {len(pts)}")
        bad = sum(1 for d, (x, e) in zip(got, pts) if not (abs(d["x"] - x) < 1e-9 and close(d["elevation"], e)))
        check(bad == 0, f"{topic}: {bad} samples differ from the profile file")

    # 5. Runs.
    for r in manifest["run"]:
        msgs = messages[f"/run/{r['id']}"]
        check(len(msgs) == 1, f"/run/{r['id']}: one message")
        d = json.loads(msgs[0].data)
        check(d["id"] == r["id"] and d["direction"] == r["direction"], f"/run/{r['id']}: id and direction")
        check(msgs[0].log_time == to_ns(parse_start(r["start"])), f"/run/{r['id']}: log_time is the run start")
        check(set(d["sensors"]) == {s["id"] for s in manifest["sensor"]} - set(r.get("missing_sensors", [])),
              f"/run/{r['id']}: per-sensor quality for every sensor")

    # 6. Attachments and metadata.
    check(attachments["campaign.toml"].data.decode("utf-8") == manifest_text, "campaign.toml attached verbatim")
    files = [manifest["bridge"]["model"], manifest["vehicle"]["model"]]
    files += [f["path"] for r in manifest["run"] for f in r["file"]]
    files += [p["path"] for p in manifest.get("road_profile", [])]
    for f in files:
        check(f in attachments and attachments[f].data == (campaign_dir / f).read_bytes(), f"attachment {f} is the file, byte for byte")
    for name in ("campaign", "ingest", "quality"):
        check(name in metadata, f"metadata record {name}")
    check(metadata["ingest"].get("layout") == "1", "ingest.layout = 1")
    check(metadata["campaign"].get("name") == manifest["campaign"]["name"], "campaign.name")

    # 7. JSON Schema validation, when jsonschema is available.
    try:
        import jsonschema
    except ImportError:
        if os.environ.get("BRIDGEBOUNDS_REQUIRE_JSONSCHEMA"):
            check(False, "BRIDGEBOUNDS_REQUIRE_JSONSCHEMA is set but jsonschema is not installed")
        else:
            print("SKIP: jsonschema is not installed; messages and manifest not validated against their schemas")
    else:
        for topic, msgs in messages.items():
            validator = jsonschema.Draft202012Validator(json.loads(schemas_by_topic[topic].data))
            errors = sum(1 for m in msgs if not validator.is_valid(json.loads(m.data)))
            check(errors == 0, f"{topic}: {errors} messages do not match their JSON schema")

        def jsonable(v):
            if isinstance(v, dict):
                return {k: jsonable(x) for k, x in v.items()}
            if isinstance(v, list):
                return [jsonable(x) for x in v]
            if isinstance(v, (dt.datetime, dt.date, dt.time)):
                return v.isoformat()
            return v

        schema = json.loads((REPO / "schemas" / "campaign.schema.json").read_text(encoding="utf-8"))
        errs = list(jsonschema.Draft202012Validator(schema).iter_errors(jsonable(manifest)))
        for e in errs[:3]:
            print("  manifest:", e.message)
        check(not errs, "campaign.toml matches schemas/campaign.schema.json")

    n_checks = "all" if not failures else f"{len(failures)} failed"
    print(f"python mcap interop: {total} messages read with validate_crcs=True; checks: {n_checks}")
    return 0 if not failures else 1


if __name__ == "__main__":
    if len(sys.argv) != 3:
        print(__doc__)
        sys.exit(2)
    sys.exit(main(sys.argv[1], sys.argv[2]))
