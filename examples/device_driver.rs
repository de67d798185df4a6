//! Prints "device name | driver" for the device relief picks by default: the string goldens
//! record (used by scripts/record-golden).

fn main() -> relief::Result<()> {
    let renderer = relief::Renderer::new(&relief::RendererDesc::default())?;
    let info = renderer.device_info();
    println!("{} | {}", info.name, info.driver);
    Ok(())
}
