//! One module per subcommand: each has `Args` (clap) and `run(Args) -> anyhow::Result<()>`.

pub mod common;
pub mod progress;
pub mod pose;
pub mod convert;
pub mod info;
pub mod describe;
pub mod live;
pub mod eval;
pub mod eval_synthesis;
pub mod eval_open;
pub mod train;
pub mod render;
pub mod simulate;
pub mod primitives;
pub mod bench;
pub mod bench_long;
pub mod bench_live;
pub mod concepts;
pub mod synthesize;
pub mod edit;
pub mod roundtrip;
pub mod plausibility;
pub mod serve;
