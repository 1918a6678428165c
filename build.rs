//! Build-time switch for the tests: `GPURT_NO_GPU=1 cargo test` compiles them with the cfg
//! `gpurt_no_gpu`, under which every test that needs a GPU is marked ignored with its reason
//! (libtest decides ignoring at compile time, not at run time).

fn main() {
    println!("cargo::rerun-if-env-changed=GPURT_NO_GPU");
    println!("cargo::rustc-check-cfg=cfg(gpurt_no_gpu)");
    if std::env::var("GPURT_NO_GPU").is_ok_and(|v| v == "1") {
        println!("cargo::rustc-cfg=gpurt_no_gpu");
    }
}
