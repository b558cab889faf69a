//! Give each binary its own `memory.x` (cortex-m-rt's `link.x` includes it from the search path).
use std::path::PathBuf;

fn main() {
    let root = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap_or_default());
    for (bin, dir) in [("qemu-pil", "qemu"), ("stm32g474", "stm32g474")] {
        let d = root.join("memory").join(dir);
        println!("cargo:rustc-link-arg-bin={bin}=-L{}", d.display());
        println!("cargo:rerun-if-changed={}", d.join("memory.x").display());
    }
    println!("cargo:rerun-if-changed=weights/placeholder.bin");
}
