//! The `psi` command-line tool.

fn main() {}
