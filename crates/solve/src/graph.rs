//! Graph utilities of the solver modules: the workspace's one
//! implementation, [`sncircuit_model::graph`], re-exported so that
//! `crate::graph::UnionFind` names it here.

pub use sncircuit_model::graph::{bfs_forest, blocks, Blocks, Forest, UnionFind};
