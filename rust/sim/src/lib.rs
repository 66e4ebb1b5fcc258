//! admpcc's simulator core: the paper's car (`vehicle`), its discretisation with exact Jacobians
//! (`integrator`), tracks (`track`), friction surface maps (`surface`), one car (`sim`) and many
//! cars in parallel (`batch`, on the vector unit `simd` picks); the MPCC's reference path
//! (`reference`); for its smoothed problem `P_j`, the stage-wise KKT solve (`kkt`) and Newton's
//! method (`interior`) on its compiled CasADi functions (`casadi`). Pure Rust; the Python binding
//! (feature `python`) lives in `python/` alone and only converts arguments, results and errors.

pub mod batch;
pub mod casadi;
pub mod dual;
pub mod integrator;
pub mod interior;
pub mod kkt;
pub mod math;
pub mod reference;
pub mod sim;
pub mod simd;
pub mod spline;
pub mod surface;
pub mod track;
pub mod vehicle;

#[cfg(feature = "python")]
mod python;
