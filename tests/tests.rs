//! The workspace's integration tests: the `psi` binary end to end, farm runs on a real Slurm
//! cluster, `psi fit`, and the interpolation core on real meshes from `../shared/data` (skipped when that
//! folder is absent).

mod cli;
mod farm;
mod fit;
mod real_data;
mod util;
