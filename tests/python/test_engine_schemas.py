#!/usr/bin/env python3
# Validates the engine's input and output files against the JSON Schemas in schemas/:
#
#   pip install jsonschema          # (Python >= 3.11: tomllib is in the standard library)
#   python3 tests/python/test_engine_schemas.py [FE_EXPORT.json]
#
# Checks:
#   1. schemas/{fe-model,bridge,vehicle}.schema.json are valid draft 2020-12 schemas;
#   2. every examples/vehicles/*.toml and examples/paper/truck.toml validates against
#      vehicle.schema.json, examples/paper/bridge.toml against bridge.schema.json, and so do
#      recordings/**/bridge*.toml and recordings/**/vehicle*.toml when there are any;
#   3. a few hand-written variants the program accepts (mass_per_length instead of
#      weight_per_length, G instead of poisson, fractional diaphragm stations, an [explicit]
#      bridge, a small FE model) validate;
#   4. the FE export given as argv[1] (written by `bridgebounds model export ... --json`)
#      validates against fe-model.schema.json (skipped, with a notice, when no path is given);
#   5. deliberately broken documents (unknown key, negative stiffness, wrong format string,
#      both G and poisson, forces and bodies together, ...) are rejected.
#
# Prints one line per check and a summary; exits 0 when everything passes, 1 otherwise
# (2 when jsonschema is missing or the command line is wrong).
# tests/engine_schemas.rs runs this script on a fresh export when jsonschema is importable.

import copy
import json
import sys
import tomllib
from pathlib import Path

try:
    import jsonschema
    from jsonschema import Draft202012Validator
except ImportError:  # pragma: no cover - environment problem, not a test failure
    print("error: the `jsonschema` package is missing; run `pip install jsonschema`", file=sys.stderr)
    sys.exit(2)

ROOT = Path(__file__).resolve().parents[2]
SCHEMAS = ROOT / "schemas"

passed: list[str] = []
failed: list[str] = []


def rel(p: Path) -> str:
    try:
        return str(p.resolve().relative_to(ROOT))
    except ValueError:
        return str(p)


def ok(what: str) -> None:
    passed.append(what)
    print(f"  ok    {what}")


def fail(what: str, why: str) -> None:
    failed.append(what)
    print(f"  FAIL  {what}\n        {why}")


def describe(err: jsonschema.ValidationError) -> str:
    where = "/".join(str(p) for p in err.absolute_path) or "(top level)"
    message = err.message if len(err.message) <= 160 else err.message[:157] + "..."
    return f"at {where}: {message}"


def load_validator(name: str) -> Draft202012Validator | None:
    path = SCHEMAS / name
    what = f"schema {rel(path)} is a valid draft 2020-12 schema"
    try:
        schema = json.loads(path.read_text(encoding="utf-8"))
        Draft202012Validator.check_schema(schema)
    except (OSError, json.JSONDecodeError, jsonschema.SchemaError) as e:
        fail(what, str(e).splitlines()[0])
        return None
    ok(what)
    return Draft202012Validator(schema, format_checker=Draft202012Validator.FORMAT_CHECKER)


def expect_valid(v: Draft202012Validator | None, doc, what: str) -> None:
    if v is None:
        fail(what, "schema did not load")
        return
    errors = sorted(v.iter_errors(doc), key=lambda e: list(e.absolute_path))
    if errors:
        fail(what, "; ".join(describe(e) for e in errors[:3]))
    else:
        ok(what)


def expect_invalid(v: Draft202012Validator | None, doc, what: str) -> None:
    if v is None:
        fail(what, "schema did not load")
        return
    err = jsonschema.exceptions.best_match(v.iter_errors(doc))
    if err is None:
        fail(what, "the schema accepted a document it should reject")
    else:
        ok(f"{what}  [{describe(err)}]")


def read_toml(path: Path, what: str):
    try:
        with path.open("rb") as f:
            return tomllib.load(f)
    except (OSError, tomllib.TOMLDecodeError) as e:
        fail(what, f"cannot read TOML: {e}")
        return None


def validate_files(v, paths: list[Path], kind: str) -> None:
    for p in paths:
        what = f"{kind} {rel(p)}"
        doc = read_toml(p, what)
        if doc is not None:
            expect_valid(v, doc, what)


# A small FE model in the export layout: one 10 m girder, pinned / roller.
SMALL_FE = {
    "format": "bridgebounds.fe-model",
    "version": 1,
    "units": {"length": "m", "force": "N", "mass": "kg", "time": "s"},
    "vertical_axis": "z",
    "nodes": [{"id": 0, "xyz": [0.0, 0.0, 0.0]}, {"id": 1, "xyz": [10.0, 0.0, 0.0]}],
    "elements": [
        {
            "id": 0,
            "nodes": [0, 1],
            "group": "girder-1",
            "E": 3.45e10,
            "G": 1.4375e10,
            "A": 0.361,
            "Iy": 0.04012,
            "Iz": 0.005085,
            "J": 0.00665,
            "mass_per_length": 1932.7,
            "polar_mass_per_length": 242.0,
            "vecxz": [0.0, 0.0, 1.0],
        }
    ],
    "supports": [
        {"node": 0, "fixed": [True, True, True, True, False, False]},
        {"node": 1, "fixed": [False, True, True, True, False, False]},
    ],
    "mass": "consistent",
    "damping": {"rayleigh_alpha": 1.88, "rayleigh_beta": 1.37e-4},
}


def mutated(doc, change):
    d = copy.deepcopy(doc)
    change(d)
    return d


def main(argv: list[str]) -> int:
    if len(argv) > 2 or (len(argv) == 2 and argv[1] in ("-h", "--help")):
        print(f"usage: {argv[0]} [FE_EXPORT.json]", file=sys.stderr)
        return 2
    print(f"jsonschema {_version()}; repository {ROOT}")

    print("schemas:")
    fe_v = load_validator("fe-model.schema.json")
    bridge_v = load_validator("bridge.schema.json")
    vehicle_v = load_validator("vehicle.schema.json")
    params_v = load_validator("parameters.schema.json")

    print("example and recorded files:")
    vehicles = sorted((ROOT / "examples" / "vehicles").glob("*.toml"))
    if not vehicles:
        fail("examples/vehicles/*.toml", "no vehicle files found")
    paper_truck = ROOT / "examples" / "paper" / "truck.toml"
    if paper_truck.exists():
        vehicles.append(paper_truck)
    validate_files(vehicle_v, vehicles, "vehicle")
    paper_bridge = ROOT / "examples" / "paper" / "bridge.toml"
    if paper_bridge.exists():
        validate_files(bridge_v, [paper_bridge], "bridge")
    else:
        fail("bridge examples/paper/bridge.toml", "file not found")
    validate_files(params_v, sorted((ROOT / "examples").glob("**/parameters*.toml")), "parameters")
    params_path = ROOT / "examples" / "paper" / "parameters.toml"
    if params_path.exists():
        params = read_toml(params_path, "parameters examples/paper/parameters.toml")
        for label, mut in {
            "eta of 1": lambda d: d.update(eta=1.0),
            "unknown key": lambda d: d["parameter"][0].update(sigma=0.1),
            "lower without upper": lambda d: d["parameter"][0].update(lower=1.0),
            "lower with eta": lambda d: d["parameter"][0].update(lower=1.0, upper=2.0, eta=0.1),
        }.items():
            expect_invalid(params_v, mutated(params, mut), f"parameters: {label}")
    rec = ROOT / "recordings"
    rec_bridges = sorted(rec.glob("**/bridge*.toml")) if rec.is_dir() else []
    rec_vehicles = sorted(rec.glob("**/vehicle*.toml")) if rec.is_dir() else []
    validate_files(bridge_v, rec_bridges, "bridge")
    validate_files(vehicle_v, rec_vehicles, "vehicle")
    if not rec_bridges and not rec_vehicles:
        print("  note  no recordings/**/bridge*.toml or vehicle*.toml to check")

    # Reference documents for the variants below.
    bridge = read_toml(paper_bridge, "bridge examples/paper/bridge.toml") if paper_bridge.exists() else None
    truck_path = ROOT / "examples" / "vehicles" / "paper-5-axle.toml"
    truck = read_toml(truck_path, "vehicle paper-5-axle") if truck_path.exists() else None
    force_path = ROOT / "examples" / "vehicles" / "moving-force.toml"
    force = read_toml(force_path, "vehicle moving-force") if force_path.exists() else None

    print("accepted variants:")
    expect_valid(fe_v, SMALL_FE, "fe-model: one-girder model")
    expect_valid(
        fe_v,
        mutated(SMALL_FE, lambda d: d.update(mass="lumped")),
        "fe-model: lumped mass",
    )
    if bridge is not None:

        def mass_and_g(d):
            g = d["girder"]
            g["mass_per_length"] = g.pop("weight_per_length") / 9.81
            g["G"] = g["E"] / 2.4
            del g["poisson"]

        expect_valid(bridge_v, mutated(bridge, mass_and_g), "bridge: girder with mass_per_length and G")
        expect_valid(
            bridge_v,
            mutated(bridge, lambda d: d["diaphragms"].update(stations=[0.0, 0.25, 0.5, 0.75, 1.0])),
            "bridge: diaphragm stations as span fractions",
        )
        def exterior_mass_and_g(d):
            x = d["exterior_girder"]
            x["mass_per_length"] = x.pop("weight_per_length") / 9.81
            x["G"] = 1.4e10  # replaces the girder's poisson

        expect_valid(
            bridge_v,
            mutated(bridge, exterior_mass_and_g),
            "bridge: exterior girder overriding with mass_per_length and G",
        )
    expect_valid(
        bridge_v,
        {
            "name": "explicit",
            "deck_width": 3.0,
            "lanes": [{"name": "only", "center": 1.5}],
            "explicit": {"fe_model": "fe.json", "girder_lines": [[0, 1]], "neutral_axis_heights": [0.5]},
        },
        "bridge: [explicit] FE model",
    )

    print("FE export:")
    if len(argv) == 2:
        export_path = Path(argv[1])
        what = f"fe-model {export_path}"
        try:
            export = json.loads(export_path.read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError) as e:
            fail(what, f"cannot read JSON: {e}")
        else:
            expect_valid(fe_v, export, what)
    else:
        print("  note  no FE export given on the command line; pass the output of")
        print("        `bridgebounds model export examples/paper/bridge.toml --json FE.json` as argv[1]")

    print("rejected documents:")
    fe_bad = {
        "wrong format string": lambda d: d.update(format="bridgebounds.fe"),
        "wrong version": lambda d: d.update(version=2),
        "unknown top-level key": lambda d: d.update(extra=1),
        "unknown element key": lambda d: d["elements"][0].update(Ix=0.1),
        "negative E": lambda d: d["elements"][0].update(E=-3.45e10),
        "zero Iy": lambda d: d["elements"][0].update(Iy=0.0),
        "negative mass_per_length": lambda d: d["elements"][0].update(mass_per_length=-1.0),
        "negative polar_mass_per_length": lambda d: d["elements"][0].update(polar_mass_per_length=-1.0),
        "zero vecxz": lambda d: d["elements"][0].update(vecxz=[0, 0, 0]),
        "support with five flags": lambda d: d["supports"][0].update(fixed=[True] * 5),
        "mass form \"diagonal\"": lambda d: d.update(mass="diagonal"),
        "length unit mm": lambda d: d["units"].update(length="mm"),
        "missing damping": lambda d: d.pop("damping"),
    }
    for name, change in fe_bad.items():
        expect_invalid(fe_v, mutated(SMALL_FE, change), f"fe-model: {name}")

    if bridge is not None:
        bridge_bad = {
            "unknown top-level key": lambda d: d.update(girder_count=5),
            "unknown key in [girder]": lambda d: d["girder"].update(I=0.04),
            "negative girder E": lambda d: d["girder"].update(E=-3.45e10),
            "zero girder Iy": lambda d: d["girder"].update(Iy=0.0),
            "both G and poisson": lambda d: d["girder"].update(G=1.4e10),
            "both weight_per_length and mass_per_length": lambda d: d["girder"].update(mass_per_length=1500.0),
            "girder without mass": lambda d: d["girder"].pop("weight_per_length"),
            "girder without J": lambda d: d["girder"].pop("J"),
            "no span lengths": lambda d: d.update(span_lengths=[]),
            "negative span length": lambda d: d.update(span_lengths=[-12.19]),
            "one element per girder": lambda d: d.update(elements_per_girder=1),
            "several girders without spacing": lambda d: d.pop("girder_spacing"),
            "unknown diaphragm layout name": lambda d: d["diaphragms"].update(stations="ends-and-quarters"),
            "diaphragm stations as a bare number": lambda d: d["diaphragms"].update(stations=0.5),
            "diaphragm station outside the span": lambda d: d["diaphragms"].update(stations=[0.0, 1.5]),
            "midspan diaphragms without [diaphragm]": lambda d: d.pop("diaphragm"),
            "damping ratio 0.6": lambda d: d["damping"].update(ratio=0.6),
            "mass form \"diagonal\"": lambda d: d.update(mass="diagonal"),
            "lane without centre": lambda d: d["lanes"][0].pop("center"),
            "deck without thickness": lambda d: d["deck"].pop("thickness"),
        }
        for name, change in bridge_bad.items():
            expect_invalid(bridge_v, mutated(bridge, change), f"bridge: {name}")
    expect_invalid(
        bridge_v,
        {"name": "x", "deck_width": 3.0, "explicit": {"fe_model": "fe.json", "girder_lines": []}},
        "bridge: [explicit] without girder lines",
    )

    if truck is not None:
        truck_bad = {
            "unknown top-level key": lambda d: d.update(speed=20.0),
            "unknown key in [[axle]]": lambda d: d["axle"][0].update(tire={"k": 1.0}),
            "negative tyre stiffness": lambda d: d["axle"][0]["tyre"].update(k=-7.5e5),
            "zero suspension stiffness": lambda d: d["axle"][0]["suspension"].update(k=0.0),
            "negative damping": lambda d: d["axle"][0]["tyre"].update(c=-1.0),
            "zero body mass": lambda d: d["body"][0].update(mass=0.0),
            "three wheels": lambda d: d["axle"][0].update(wheels=3),
            "suspended axle without mass": lambda d: d["axle"][0].pop("mass"),
            "two wheels without track": lambda d: d["axle"][0].pop("track"),
            "axle ahead of the front axle": lambda d: d["axle"][0].update(x=-1.0),
            "no axles": lambda d: d.update(axle=[]),
            "forces and bodies together": lambda d: d.update(force=[{"magnitude": 1.0e5}]),
            "articulation without x": lambda d: d["articulation"].pop("x"),
        }
        for name, change in truck_bad.items():
            expect_invalid(vehicle_v, mutated(truck, change), f"vehicle: {name}")
    if force is not None:
        expect_invalid(
            vehicle_v,
            mutated(force, lambda d: d["force"][0].update(magnitude=-1.0e5)),
            "vehicle: negative moving force",
        )
        expect_invalid(
            vehicle_v,
            mutated(force, lambda d: d["force"][0].pop("magnitude")),
            "vehicle: moving force without magnitude",
        )
    expect_invalid(vehicle_v, {"name": "empty"}, "vehicle: neither bodies nor forces")
    sprung = {
        "name": "sprung",
        "body": [{"name": "b", "mass": 1000.0, "x": 0.0}],
        "axle": [{"name": "a", "body": "b", "x": 0.0, "wheels": 1, "tyre": {"k": 1.0e6}}],
    }
    expect_valid(vehicle_v, sprung, "vehicle: sprung mass on one tyre (control for the next check)")
    expect_invalid(
        vehicle_v,
        mutated(sprung, lambda d: d["axle"][0].update(mass=50.0)),
        "vehicle: unsuspended axle with its own mass",
    )

    print()
    total = len(passed) + len(failed)
    if failed:
        print(f"engine schemas: {len(failed)} of {total} checks FAILED:")
        for f in failed:
            print(f"  - {f}")
        return 1
    print(f"engine schemas: all {total} checks passed")
    return 0


def _version() -> str:
    try:
        from importlib.metadata import version

        return version("jsonschema")
    except Exception:  # noqa: BLE001 - informational only
        return "?"


if __name__ == "__main__":
    sys.exit(main(sys.argv))
