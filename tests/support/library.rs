// Helpers that call the pipeline library (included by the binaries whose `bridgebounds` names
// the pipeline crate or the facade).

/// Ingests the pristine fixture into `dir/fixture.mcap` with the library and returns the path.
pub fn ingest_fixture(dir: &TempDir) -> PathBuf {
    let out = dir.join("fixture.mcap");
    bridgebounds::ingest::ingest(&fixture_dir(), &out, &bridgebounds::progress::Silent).expect("ingest fixture");
    out
}
