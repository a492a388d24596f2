//! The integration tests of the bridgebounds binary, one test binary: every command as a user
//! meets it (outputs, exit codes, errors on bad input), the pipeline end to end on the bundled
//! and fixture campaigns, the Rerun replay read back, the HTML report in a browser, the
//! interoperability with the official MCAP reader, JSON Schema, OpenSeesPy and rerun-sdk, the
//! reliability rules (outputs, kills) and the watch.
//!
//! The tests of one binary run in parallel threads: every test works in its own temporary
//! directory (`support::TempDir`).

mod support {
    #![allow(dead_code)]
    include!("../support/common.rs");
    include!("../support/library.rs");
    include!("../support/command.rs");
}

mod cli_engine;
mod cli_interval;
mod cli_profile;
mod engine_schemas;
mod export_rrd;
mod field_data_predict;
mod ingest_bad_input;
mod ingest_deck_positions;
mod ingest_loggers;
mod ingest_python_interop;
mod model_opensees;
mod pipeline_campaign;
mod pipeline_mirror;
mod progress_output;
mod reliability_kill;
mod reliability_outputs;
mod report_html;
mod verdict_bench;
mod watch_live;

/// Every test source under tests/ belongs to one of the workspace's test binaries: with
/// `autotests = false` a new tests/*.rs would otherwise never be compiled.
#[test]
fn every_test_module_is_declared_by_a_binary() {
    let tests = support::root().join("tests");
    let mut stray = Vec::new();
    for binary in ["physics", "pipeline", "cli"] {
        let main = std::fs::read_to_string(tests.join(binary).join("main.rs")).unwrap();
        for e in std::fs::read_dir(tests.join(binary)).unwrap() {
            let name = e.unwrap().file_name().to_string_lossy().into_owned();
            if let Some(module) = name.strip_suffix(".rs") {
                if module != "main" && !main.contains(&format!("mod {module};")) {
                    stray.push(format!("tests/{binary}/{name}"));
                }
            }
        }
    }
    for e in std::fs::read_dir(&tests).unwrap() {
        let name = e.unwrap().file_name().to_string_lossy().into_owned();
        if name.ends_with(".rs") {
            stray.push(format!("tests/{name}"));
        }
    }
    assert!(stray.is_empty(), "test files no binary compiles: {stray:?}");
}
