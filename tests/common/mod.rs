//! Helpers shared by the integration tests.
#![allow(dead_code)]

use std::path::PathBuf;

use fluttersim::Model;

/// Every model shipped in `models/`.
pub const SHIPPED_MODELS: [&str; 7] = [
    "hodges_pierce",
    "hodges_pierce_jones",
    "dimitriadis_book",
    "dimitriadis_dn",
    "wind_tunnel_wing",
    "ha145a_cg45",
    "ha145a_cg37",
];

pub fn repo_path(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(rel)
}

pub fn model(name: &str) -> Model {
    Model::from_path(repo_path(&format!("models/{name}.json")))
        .unwrap_or_else(|e| panic!("shipped model {name} must load: {e}"))
}

/// Relative difference |a − b| / |b|.
pub fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}
