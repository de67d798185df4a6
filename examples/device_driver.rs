//! Prints "device name | driver" for the device relief picks (`RELIEF_DEVICE`, else the default): the string goldens
//! record (used by scripts/record-golden). With `--cpu`, the processor's fingerprint instead
//! (`relief::compare::cpu_fingerprint`: what a CPU driver compiles its shaders for).

fn main() -> relief::Result<()> {
    if std::env::args().any(|arg| arg == "--cpu") {
        println!("{}", relief::compare::cpu_fingerprint());
        return Ok(());
    }
    let device = relief::DeviceSelector::from_env().map_err(relief::Error::Unsupported)?;
    let renderer = relief::Renderer::new(&relief::RendererDesc {
        device,
        ..relief::RendererDesc::default()
    })?;
    let info = renderer.device_info();
    println!("{} | {}", info.name, info.driver);
    Ok(())
}
