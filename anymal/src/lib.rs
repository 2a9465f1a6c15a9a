//! The ANYmal C robot and its MDPs (locomotion, self-righting, standing up, the behaviour
//! selector with its learned height estimator), the trained
//! policies that ship with it, built on the workspace's `dynamics`, `contact`, `actuator` and `rl` crates.

// Joint-indexed numeric loops read better with the index.
#![allow(clippy::needless_range_loop)]

pub mod config;
pub mod costs;
pub mod env;
pub mod estimator;
pub mod eval;
pub mod export;
pub mod locomotion;
pub mod plot;
pub mod randomization;
pub mod record;
pub mod recovery;
pub mod resources;
pub mod robot;
pub mod rough;
pub mod scenarios;
pub mod schema;
pub mod selector;
pub mod shipped;
pub mod sim;
pub mod task;
pub mod tasks;
pub mod teacher;
pub mod terrain;
pub mod viewer;
