//! Studies over many runs: parameter sweeps and ensembles ([`sweep`]), comparison of runs
//! with each other and with a finite-element reference ([`compare`]), the benchmark
//! ([`mod@bench`]) and the speed/accuracy estimate ([`accuracy`]).

pub mod accuracy;
pub mod bench;
pub mod compare;
pub mod sweep;
