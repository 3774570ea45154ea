//! The workspace's integration tests: the `psi` binary end to end, and the interpolation core
//! on real meshes from `../shared/data` (skipped when that folder is absent).

mod cli;
mod fit;
mod real_data;
mod util;
