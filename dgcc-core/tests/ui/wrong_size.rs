// Three UAVs need N = 18 state entries and M = 7 rows; N = 17 does not fit,
// and the node's size assertion must stop the build.
use dgcc_core::{Algorithm, Kinematic, Node, Params, Site};

fn main() {
    let site = Site::<f32, 6>::new(&[[0.0; 3]; 6], 0).unwrap();
    let n = Node::<f32, 3, 17, 6, 7>::new(
        0,
        Algorithm::DgccAkf,
        Params::default(),
        site,
        &[Kinematic::default(); 3],
    );
    assert!(n.is_ok());
}
