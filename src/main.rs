//! The `eisph` command line: parse, run the command, exit with its code (0 done, 2 the
//! user's input, 1 a failed run).

use clap::Parser;
use eisph::cli::args::Cli;
use std::process::ExitCode;

/// An allocation that fails ends the process with exit 1 and the run's failure record
/// rather than an abort (`eisph::output::oom`).
#[global_allocator]
static ALLOCATOR: eisph::output::last_word::Guard = eisph::output::last_word::Guard;

fn main() -> ExitCode {
    {
        use tracing_subscriber::Layer;
        use tracing_subscriber::layer::SubscriberExt;
        use tracing_subscriber::util::SubscriberInitExt;
        let filter = tracing_subscriber::EnvFilter::try_from_default_env()
            .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn"));
        // The log goes through RUST_LOG's filter; the Table 2 layer sees every span.
        tracing_subscriber::registry()
            .with(
                tracing_subscriber::fmt::layer()
                    .with_writer(std::io::stderr)
                    .with_filter(filter),
            )
            .with(eisph::measure::trace::TimingLayer)
            .init();
    }
    let cli = Cli::parse();
    match eisph::cli::execute(cli.command) {
        Ok(code) => code,
        Err(e) => {
            eisph::error::say(&e);
            ExitCode::from(u8::try_from(e.exit_code()).unwrap_or(1))
        }
    }
}
