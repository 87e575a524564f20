// The same node with sizes that fit builds and runs. Besides checking that,
// this case makes trybuild run `cargo build` rather than `cargo check`: the
// size assertion is evaluated when the type is monomorphised, which a check
// build never does.
use dgcc_core::{Algorithm, Kinematic, Node, Params, SPEC_SITE_ENU, Site};

fn main() {
    let stations = SPEC_SITE_ENU.map(|p| p.map(|v| v as f32));
    let site = Site::<f32, 6>::new(&stations, 0).unwrap();
    let n = Node::<f32, 3, 18, 6, 7>::new(
        0,
        Algorithm::DgccAkf,
        Params::default(),
        site,
        &[Kinematic::default(); 3],
    );
    assert!(n.is_ok());
}
