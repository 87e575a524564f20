//! A `Node` whose const sizes do not fit (`N = 6 L`, `M = L + B - 2`, ...)
//! must not build: its size assertion is a compile-time error, with the
//! message in `tests/ui/wrong_size.stderr`. Run with `TRYBUILD=overwrite`
//! to re-bless the message after an intended change.

#[test]
fn a_node_whose_sizes_do_not_fit_does_not_build() {
    let t = trybuild::TestCases::new();
    t.pass("tests/ui/right_size.rs");
    t.compile_fail("tests/ui/wrong_size.rs");
}
