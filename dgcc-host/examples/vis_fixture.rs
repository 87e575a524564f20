use dgcc_host::dataset::read_dataset;
use dgcc_host::fixtures::slice;
use dgcc_host::sim::visibility::Visibility;
fn main() {
    let dir = std::env::args().nth(1).unwrap();
    let ds = read_dataset(std::path::Path::new(&dir)).unwrap();
    println!("epochs >= 300: {}", Visibility::of(&ds, 300, 10.0).unwrap());
    println!("first 200 s: {}", Visibility::of(&slice(&ds, [0, 2000]), 0, 10.0).unwrap());
    println!("epochs >= 2000: {}", Visibility::of(&ds, 2000, 10.0).unwrap());
    println!("epochs >= 3000: {}", Visibility::of(&ds, 3000, 10.0).unwrap());
}
