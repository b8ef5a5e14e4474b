//! The file layer: model files (and, later, Nastran's OUTPUT4 files and exports). Only this
//! layer knows file formats; it builds an [`crate::system::AeroelasticSystem`].

pub mod array_file;
pub mod bdf;
pub(crate) mod control_columns;
pub mod controller_file;
pub mod export;
pub mod f06;
pub(crate) mod fortran;
pub mod model_export;
pub mod model_file;
pub mod nonlinear_block;
pub mod op4;
pub(crate) mod rfa_block;
