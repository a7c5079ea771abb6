//! Placeholder entry point until guia-mesh lands.
fn main() {}
