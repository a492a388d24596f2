//! The `bridgebounds` command line: parse arguments, call the library, map errors to exit codes.
//!
//! Exit codes: 0 success / every check passes, 1 a check failed, 2 bad input or internal error.
//! Nothing here computes physics or reads file formats; each sub-command lives in `cli/`.

mod cli;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "bridgebounds",
    version,
    about = "Interval bounds of vehicle-induced bridge responses for load-test campaigns"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Inspect a bridge model: natural frequencies, static deflections, FE export.
    #[command(subcommand)]
    Model(cli::model::ModelCommand),
    /// Replay a checked campaign in the Rerun viewer (.rrd file, live viewer or a new one).
    #[cfg(feature = "viz")]
    Export(cli::export::ExportArgs),
    /// Road profiles: synthesise one, or its IRI and ISO 8608 class.
    #[command(subcommand)]
    Road(cli::road::RoadCommand),
    /// Simulate one crossing of a vehicle over a bridge; time histories to CSV.
    Simulate(cli::simulate::SimulateArgs),
    /// Interval bounds of bridge responses for one crossing (IAM, subintervals, Monte Carlo).
    Bounds(cli::bounds::BoundsArgs),
    /// Reproduce the paper's Tables 2 (deflection), 3 (bending moment) or 4 (computing cost).
    Reproduce(cli::reproduce::ReproduceArgs),
    /// Ingest a campaign's raw files (CSV, TOA5, ERD) into one MCAP file.
    Ingest(cli::campaign::IngestArgs),
    /// Summarise an MCAP file: channels, counts, time range, attachments, metadata.
    Info(cli::campaign::InfoArgs),
    /// Predict the interval bounds of every sensor for every run of an ingested campaign.
    Predict(cli::pipeline::PredictArgs),
    /// Check measured responses against predicted bounds (exit 0 all pass, 1 any fail).
    Check(cli::pipeline::CheckArgs),
    /// Ingest, predict and check a campaign directory in one command.
    Run(cli::pipeline::RunArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Model(cmd) => cli::model::run(cmd),
        #[cfg(feature = "viz")]
        Command::Export(args) => cli::export::run(args),
        Command::Road(cmd) => cli::road::run(cmd),
        Command::Simulate(args) => cli::simulate::run(args),
        Command::Bounds(args) => cli::bounds::run(args),
        Command::Reproduce(args) => cli::reproduce::run(args),
        Command::Ingest(args) => cli::campaign::run_ingest(args),
        Command::Info(args) => cli::campaign::run_info(args),
        Command::Predict(args) => cli::pipeline::run_predict(args),
        Command::Check(args) => cli::pipeline::run_check(args),
        Command::Run(args) => cli::pipeline::run_run(args),
    };
    match result {
        Ok(code) => code,
        Err(err) => {
            eprintln!("error: {err:#}");
            ExitCode::from(2)
        }
    }
}
