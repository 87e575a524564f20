//! The `dgcc` command.
fn main() {}
