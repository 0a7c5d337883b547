//! Links Debian's MuJoCo 2.2.2 (`libmujoco-dev`) and OSMesa for headless rendering.
fn main() {
    println!("cargo:rustc-link-lib=dylib=mujoco");
    println!("cargo:rustc-link-lib=dylib=OSMesa");
    println!("cargo:rerun-if-changed=build.rs");
}
