//! Prints "device name | driver" for the device relief picks by default: the string goldens
//! record (used by scripts/record-golden). With `--cpu`, the processor's fingerprint instead
//! (`relief::compare::cpu_fingerprint`: what a CPU driver compiles its shaders for).

fn main() -> relief::Result<()> {
    if std::env::args().any(|arg| arg == "--cpu") {
        println!("{}", relief::compare::cpu_fingerprint());
        return Ok(());
    }
    let renderer = relief::Renderer::new(&relief::RendererDesc::default())?;
    let info = renderer.device_info();
    println!("{} | {}", info.name, info.driver);
    Ok(())
}
