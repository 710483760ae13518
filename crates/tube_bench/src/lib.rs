//! The `tube-bench` CLI's library: the paper's Table 1 reproduced, the
//! release scenario, convergence orders and condition numbers, all from
//! `tube_spline`.

pub mod alloc;
pub mod baseline;
pub mod beam_race;
pub mod chain;
pub mod cond;
pub mod hash;
pub mod large;
pub mod orders;
pub mod release;
pub mod report;
pub mod run_file;
pub mod soak;
pub mod svg;
pub mod table;
pub mod timing;
