//! The JSON Schemas of the engine's files (`schemas/fe-model.schema.json`,
//! `schemas/bridge.schema.json`, `schemas/vehicle.schema.json`) against what the program
//! writes and reads:
//!
//! - each schema parses as JSON and declares `$schema` (draft 2020-12) and a `title`;
//! - `bridgebounds model export examples/paper/bridge.toml --json FE` writes exactly the
//!   top-level keys of the `bridgebounds.fe-model` layout (and the element, node, support,
//!   unit and damping keys the schema lists), and every element's `vecxz` is a usable
//!   OpenSees orientation vector (not parallel to the member axis);
//! - when Python's `jsonschema` package is importable, `tests/python/test_engine_schemas.py`
//!   validates that export, the example bridge and vehicle files and a set of broken
//!   documents against the schemas. Without it the check is skipped with a message, unless
//!   `BRIDGEBOUNDS_REQUIRE_JSONSCHEMA=1` is set (as CI does after `pip install jsonschema`),
//!   in which case the skip is a failure.

use serde_json::Value;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;

const SCHEMAS: [&str; 3] = [
    "schemas/fe-model.schema.json",
    "schemas/bridge.schema.json",
    "schemas/vehicle.schema.json",
];

const DRAFT_2020_12: &str = "https://json-schema.org/draft/2020-12/schema";

/// Top-level keys of the `bridgebounds.fe-model` version 1 layout.
const FE_TOP_LEVEL: [&str; 9] = [
    "format",
    "version",
    "units",
    "vertical_axis",
    "nodes",
    "elements",
    "supports",
    "mass",
    "damping",
];

fn root() -> PathBuf {
    crate::support::root()
}

fn read_json(path: &Path) -> Value {
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    serde_json::from_str(&text)
        .unwrap_or_else(|e| panic!("{} is not valid JSON: {e}", path.display()))
}

fn keys(v: &Value, what: &str) -> BTreeSet<String> {
    v.as_object()
        .unwrap_or_else(|| panic!("{what} is not a JSON object: {v}"))
        .keys()
        .cloned()
        .collect()
}

fn set(names: &[&str]) -> BTreeSet<String> {
    names.iter().map(|s| s.to_string()).collect()
}

/// A scratch directory removed when the test ends (also on panic).
struct TempDir(PathBuf);

impl TempDir {
    fn new(tag: &str) -> TempDir {
        let dir = std::env::temp_dir().join(format!(
            "bridgebounds-{tag}-{}-{:?}",
            std::process::id(),
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_nanos())
                .unwrap_or(0)
        ));
        std::fs::create_dir_all(&dir)
            .unwrap_or_else(|e| panic!("cannot create {}: {e}", dir.display()));
        TempDir(dir)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Runs `bridgebounds model export examples/paper/bridge.toml --json <dir>/fe.json`.
fn export_paper_bridge(dir: &Path) -> PathBuf {
    let out = dir.join("fe.json");
    let status = Command::new(env!("CARGO_BIN_EXE_bridgebounds"))
        .current_dir(root())
        .args(["model", "export", "examples/paper/bridge.toml", "--json"])
        .arg(&out)
        .output()
        .expect("cannot run the bridgebounds binary");
    assert!(
        status.status.success(),
        "`bridgebounds model export examples/paper/bridge.toml --json {}` failed ({}):\n{}",
        out.display(),
        status.status,
        String::from_utf8_lossy(&status.stderr)
    );
    assert!(out.exists(), "the export did not write {}", out.display());
    out
}

fn vec3(v: &Value, what: &str) -> [f64; 3] {
    let a = v
        .as_array()
        .unwrap_or_else(|| panic!("{what} is not an array: {v}"));
    assert_eq!(a.len(), 3, "{what} must have 3 components, found {v}");
    let c = |i: usize| {
        a[i].as_f64()
            .unwrap_or_else(|| panic!("{what}[{i}] is not a number: {v}"))
    };
    [c(0), c(1), c(2)]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn norm(a: [f64; 3]) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

#[test]
fn schemas_parse_and_declare_draft_and_title() {
    for rel in SCHEMAS {
        let schema = read_json(&root().join(rel));
        assert_eq!(
            schema.get("$schema").and_then(Value::as_str),
            Some(DRAFT_2020_12),
            "{rel}: `$schema` must be \"{DRAFT_2020_12}\""
        );
        let title = schema.get("title").and_then(Value::as_str).unwrap_or("");
        assert!(
            !title.trim().is_empty(),
            "{rel}: missing a non-empty `title`"
        );
        assert!(
            schema
                .get("description")
                .and_then(Value::as_str)
                .is_some_and(|d| !d.trim().is_empty()),
            "{rel}: missing a non-empty `description`"
        );
        assert_eq!(
            schema.get("type").and_then(Value::as_str),
            Some("object"),
            "{rel}: the document must be an object"
        );
        assert_eq!(
            schema.get("additionalProperties"),
            Some(&Value::Bool(false)),
            "{rel}: unknown top-level keys must be rejected (the program denies them too)"
        );
    }
}

#[test]
fn export_has_the_documented_layout_and_usable_vecxz() {
    let dir = TempDir::new("schemas");
    let fe = read_json(&export_paper_bridge(&dir.0));

    // Exact top-level keys, in agreement with the schema's properties and required list.
    let top = keys(&fe, "the export");
    assert_eq!(
        top,
        set(&FE_TOP_LEVEL),
        "top-level keys of the FE export differ from the bridgebounds.fe-model layout"
    );
    let schema = read_json(&root().join("schemas/fe-model.schema.json"));
    assert_eq!(
        keys(&schema["properties"], "fe-model properties"),
        top,
        "fe-model.schema.json `properties` and the export disagree"
    );
    let required: BTreeSet<String> = schema["required"]
        .as_array()
        .expect("fe-model.schema.json `required` is an array")
        .iter()
        .map(|v| v.as_str().expect("required names are strings").to_string())
        .collect();
    assert_eq!(
        required, top,
        "fe-model.schema.json `required` and the export disagree"
    );

    assert_eq!(fe["format"], "bridgebounds.fe-model");
    assert_eq!(fe["version"], 1);
    assert_eq!(fe["vertical_axis"], "z");
    assert_eq!(
        fe["units"],
        serde_json::json!({"length": "m", "force": "N", "mass": "kg", "time": "s"})
    );
    assert!(
        fe["mass"] == "consistent" || fe["mass"] == "lumped",
        "mass form: {}",
        fe["mass"]
    );
    assert_eq!(
        keys(&fe["damping"], "damping"),
        set(&["rayleigh_alpha", "rayleigh_beta"])
    );

    // Nested keys agree with the schema's definitions.
    let defs = &schema["$defs"];
    let nodes = fe["nodes"].as_array().expect("`nodes` is an array");
    let elements = fe["elements"].as_array().expect("`elements` is an array");
    let supports = fe["supports"].as_array().expect("`supports` is an array");
    assert!(!nodes.is_empty() && !elements.is_empty() && !supports.is_empty());
    for (what, items, def) in [
        ("node", nodes, "node"),
        ("element", elements, "element"),
        ("support", supports, "support"),
    ] {
        // Exported objects carry exactly the schema's required keys (optional ones, such as
        // an element's polar_mass_per_length, are for input only).
        let expected: BTreeSet<String> = defs[def]["required"]
            .as_array()
            .unwrap_or_else(|| panic!("$defs/{def}/required is an array"))
            .iter()
            .map(|v| v.as_str().unwrap().to_string())
            .collect();
        assert!(expected.is_subset(&keys(
            &defs[def]["properties"],
            &format!("$defs/{def}/properties")
        )));
        for (k, item) in items.iter().enumerate() {
            assert_eq!(
                keys(item, &format!("{what} {k}")),
                expected,
                "{what} {k} has other keys than fe-model.schema.json $defs/{def} lists"
            );
        }
    }

    // The element layout of the issue, exactly.
    let issue_keys: BTreeSet<String> = [
        "id",
        "nodes",
        "group",
        "E",
        "G",
        "A",
        "Iy",
        "Iz",
        "J",
        "mass_per_length",
        "vecxz",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    assert_eq!(keys(&elements[0], "element 0"), issue_keys);

    // Node ids are positions; every element's vecxz gives a proper local frame.
    let xyz: Vec<[f64; 3]> = nodes
        .iter()
        .enumerate()
        .map(|(k, n)| {
            assert_eq!(
                n["id"].as_u64(),
                Some(k as u64),
                "node at position {k}: {n}"
            );
            vec3(&n["xyz"], &format!("node {k} xyz"))
        })
        .collect();
    for e in elements {
        let id = &e["id"];
        let ends: Vec<usize> = e["nodes"]
            .as_array()
            .unwrap_or_else(|| panic!("element {id}: `nodes` is not an array"))
            .iter()
            .map(|n| n.as_u64().expect("node ids are integers") as usize)
            .collect();
        assert_eq!(ends.len(), 2, "element {id}: expected 2 nodes");
        let (i, j) = (ends[0], ends[1]);
        assert!(
            i < xyz.len() && j < xyz.len(),
            "element {id}: node out of range"
        );
        let axis = [
            xyz[j][0] - xyz[i][0],
            xyz[j][1] - xyz[i][1],
            xyz[j][2] - xyz[i][2],
        ];
        let v = vec3(&e["vecxz"], &format!("element {id} vecxz"));
        let (la, lv) = (norm(axis), norm(v));
        assert!(la > 0.0, "element {id}: zero length");
        assert!(lv > 0.0, "element {id}: vecxz is the zero vector");
        let sin = norm(cross(v, axis)) / (la * lv);
        assert!(
            sin > 1e-6,
            "element {id}: vecxz {v:?} is parallel to the member axis {axis:?} (sin = {sin:e})"
        );
    }
    for s in supports {
        let fixed = s["fixed"].as_array().expect("`fixed` is an array");
        assert_eq!(fixed.len(), 6, "support {s}: fixed flags ux uy uz rx ry rz");
        assert!(fixed.iter().all(Value::is_boolean), "support {s}");
    }
}

fn jsonschema_available() -> bool {
    Command::new("python3")
        .args(["-c", "import jsonschema"])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false)
}

#[test]
fn python_jsonschema_validates_examples_export_and_rejects_broken_documents() {
    if !jsonschema_available() {
        let msg = "SKIPPED python schema validation: `python3 -c \"import jsonschema\"` failed; \
                   run `pip install jsonschema` to enable tests/python/test_engine_schemas.py";
        if std::env::var("BRIDGEBOUNDS_REQUIRE_JSONSCHEMA").is_ok_and(|v| v == "1") {
            panic!("{msg} (BRIDGEBOUNDS_REQUIRE_JSONSCHEMA=1 makes this a failure)");
        }
        eprintln!("{msg}");
        return;
    }
    let dir = TempDir::new("schemas-py");
    let fe = export_paper_bridge(&dir.0);
    let script = root().join("tests/python/test_engine_schemas.py");
    let out = Command::new("python3")
        .current_dir(root())
        .arg(&script)
        .arg(&fe)
        .output()
        .expect("cannot run python3");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    // Shown with `cargo test -- --nocapture`, and on failure.
    println!("{stdout}");
    assert!(
        out.status.success(),
        "{} failed ({}):\n{stdout}\n{stderr}",
        script.display(),
        out.status
    );
    assert!(
        stdout.contains("checks passed"),
        "unexpected summary from {}:\n{stdout}",
        script.display()
    );
}
