//! `relief conform`: every conformance case on the chosen device (or on every device, with
//! `--device all`) and on the CPU reference, compared as the CTS compares; a JUnit XML, a
//! JSON and an HTML report with the result, the reference, the error mask and a crop around
//! each failed pixel of each case. Exit status 1 on any Fail.

mod matrix;
mod report;

use std::path::PathBuf;

use anyhow::{bail, Context as _};
use relief::{
    conform::{self, Verdict},
    reference::{Faults, FillRule},
    DeviceInfo, DeviceSelector, Measure as _, RendererDesc,
};

use crate::scene_args::{check_validation, create_dir, new_renderer, progress_bar, DeviceArgs};
use report::{DeviceRun, Limits};

#[derive(clap::Args)]
pub(crate) struct ConformArgs {
    /// Directory for results.xml (JUnit), results.json, index.html and each case's images
    /// (created if missing).
    #[arg(long, value_name = "DIR")]
    pub(crate) out: PathBuf,
    /// Run only these cases (comma-separated); default: all. An unknown name is an error listing them.
    #[arg(long, value_delimiter = ',', value_name = "CASE,...")]
    pub(crate) case: Vec<String>,
    /// Inject a mistake a driver could make into the reference side, to see how the
    /// comparisons catch and report it (a self-test of the harness; every case that the
    /// mistake affects should then Fail).
    #[arg(long, value_enum, value_name = "FAULT")]
    pub(crate) inject_fault: Option<FaultArg>,
    /// `--device all` runs every usable device, one after another: one report with a matrix
    /// of cases by devices, each device's own report in a directory of its own.
    #[command(flatten)]
    pub(crate) gpu: DeviceArgs,
}

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub(crate) enum FaultArg {
    /// The normal map decoded as sRGB.
    SrgbNormalMap,
    /// The normal map's green channel flipped.
    FlipGreen,
    /// The tangent's handedness sign dropped.
    DropHandedness,
    /// The viewport shifted by half a pixel.
    HalfPixelOffset,
    /// Samples on a shared edge covered by neither triangle.
    Gap,
    /// Samples on a shared edge covered by both.
    DoubleHit,
    /// The level of detail one too high.
    LodPlusOne,
    /// No perspective correction.
    Affine,
    /// PBR: Fresnel without Schlick's term (f0 at every angle).
    FresnelWithoutSchlick,
    /// PBR: GGX's alpha the perceptual roughness, not its square.
    RoughnessNotSquared,
    /// PBR: the occlusion map applied to the lights too, not only the indirect light.
    OcclusionOnDirectLight,
    /// PBR: the emissive map read as linear, not sRGB.
    EmissiveAsLinear,
    /// PBR: the environment's specular cube read at level 0 whatever the roughness.
    EnvironmentWithoutLod,
}

impl FaultArg {
    fn faults(self) -> Faults {
        let none = Faults::default();
        match self {
            FaultArg::SrgbNormalMap => Faults {
                srgb_normal_map: true,
                ..none
            },
            FaultArg::FlipGreen => Faults {
                flip_green: true,
                ..none
            },
            FaultArg::DropHandedness => Faults {
                drop_handedness: true,
                ..none
            },
            FaultArg::HalfPixelOffset => Faults {
                half_pixel_offset: true,
                ..none
            },
            FaultArg::Gap => Faults {
                fill_rule: FillRule::Gap,
                ..none
            },
            FaultArg::DoubleHit => Faults {
                fill_rule: FillRule::DoubleHit,
                ..none
            },
            FaultArg::LodPlusOne => Faults {
                lod_bias: 1.0,
                ..none
            },
            FaultArg::Affine => Faults {
                affine_interpolation: true,
                ..none
            },
            FaultArg::FresnelWithoutSchlick => Faults {
                fresnel_without_schlick: true,
                ..none
            },
            FaultArg::RoughnessNotSquared => Faults {
                roughness_not_squared: true,
                ..none
            },
            FaultArg::OcclusionOnDirectLight => Faults {
                occlusion_on_direct_light: true,
                ..none
            },
            FaultArg::EmissiveAsLinear => Faults {
                emissive_as_linear: true,
                ..none
            },
            FaultArg::EnvironmentWithoutLod => Faults {
                environment_without_lod: true,
                ..none
            },
        }
    }
}

pub(crate) fn run(args: &ConformArgs) -> anyhow::Result<()> {
    let all = conform::cases();
    let chosen = choose_cases(&all, &args.case)?;
    // Everything that can be known before rendering is checked first.
    check_writable(&args.out)?;
    let every_device =
        matches!(&args.gpu.device, Some(DeviceSelector::Name(n)) if n.eq_ignore_ascii_case("all"));
    if !every_device {
        let run = run_on(&args.gpu, &chosen, args, &args.out)?;
        return verdict(&[run]);
    }
    let mut devices: Vec<DeviceInfo> = relief::list_devices()?
        .into_iter()
        .filter(|d| d.usable.is_ok())
        .collect();
    // The device RELIEF_DEVICE names (which `--device all` overrides) first: the one the
    // others are compared with.
    if let Some(first) = DeviceSelector::from_env()
        .ok()
        .filter(|s| *s != DeviceSelector::Default)
        .and_then(|s| s.position_in(&devices))
    {
        devices[..=first].rotate_right(1);
    }
    if devices.is_empty() {
        bail!("--device all: no usable Vulkan device (relief devices lists them)");
    }
    let mut runs = Vec::new();
    for device in &devices {
        let gpu = DeviceArgs {
            device: Some(DeviceSelector::Index(device.index)),
            ..args.gpu.clone()
        };
        let dir = args.out.join(slug(device));
        create_dir(&dir)?;
        runs.push(run_on(&gpu, &chosen, args, &dir)?);
    }
    matrix::write(&args.out, &runs)?;
    out!(
        "{} devices; matrix in {}",
        runs.len(),
        args.out.join("index.html").display()
    );
    verdict(&runs)
}

/// A directory name for a device: its index and name, lower case, dashes for the rest.
pub(super) fn slug(device: &DeviceInfo) -> String {
    let name: String = device
        .name
        .to_lowercase()
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '-' })
        .collect();
    let name = name
        .split('-')
        .filter(|part| !part.is_empty())
        .collect::<Vec<_>>()
        .join("-");
    format!("{}-{name}", device.index)
}

/// Every chosen case on one device, its report written to `dir` and summarised on stdout.
/// The validation layer's messages fail it, after the report is written.
fn run_on(
    gpu: &DeviceArgs,
    chosen: &[&conform::Case],
    args: &ConformArgs,
    dir: &std::path::Path,
) -> anyhow::Result<DeviceRun> {
    let mut renderer = new_renderer(gpu, RendererDesc::default())?;
    let log = renderer.validation_log();
    let (sub_texel_bits, mipmap_bits) = renderer.texel_precision_bits();
    let limits = Limits {
        sub_pixel_bits: renderer.sub_pixel_precision_bits(),
        sub_texel_bits,
        mipmap_bits,
    };
    let info = renderer.device_info().clone();
    let (results, seconds) = run_cases(&mut renderer, chosen, args, dir)?;
    drop(renderer);
    let run = DeviceRun {
        info,
        limits,
        results,
        seconds,
    };
    report::write_reports(dir, &run)?;
    out!(
        "{} cases on {} in {:.1} s: {} Pass, {} QualityWarning, {} NotSupported, {} Fail; report in {}",
        run.results.len(),
        run.line(),
        run.seconds,
        run.count(Verdict::Pass),
        run.count(Verdict::QualityWarning),
        run.count(Verdict::NotSupported),
        run.count(Verdict::Fail),
        dir.join("index.html").display()
    );
    // After the reports: they show what ran even when the validation layer objected.
    check_validation(&log).with_context(|| format!("on {}", run.info.name))?;
    Ok(run)
}

/// Exit status 1 (an error naming them) when any case failed on any device.
fn verdict(runs: &[DeviceRun]) -> anyhow::Result<()> {
    let failed: Vec<String> = runs
        .iter()
        .flat_map(|run| {
            let on = if runs.len() > 1 {
                format!(" on {}", run.info.name)
            } else {
                String::new()
            };
            run.failed()
                .into_iter()
                .map(move |name| format!("{name}{on}"))
        })
        .collect();
    if !failed.is_empty() {
        bail!("{} case(s) failed: {}", failed.len(), failed.join(", "));
    }
    Ok(())
}

/// The cases `--case` names, in its order (all of them when it names none); an unknown name
/// fails, listing the cases.
fn choose_cases<'a>(
    all: &'a [conform::Case],
    names: &[String],
) -> anyhow::Result<Vec<&'a conform::Case>> {
    let chosen: Vec<&conform::Case> = if names.is_empty() {
        all.iter().collect()
    } else {
        let mut chosen = Vec::new();
        for name in names {
            match all.iter().find(|c| c.name == name) {
                Some(case) => chosen.push(case),
                None => {
                    let names: Vec<&str> = all.iter().map(|c| c.name).collect();
                    bail!("unknown case {name:?}; the cases are: {}", names.join(", "));
                }
            }
        }
        chosen
    };
    Ok(chosen)
}

/// Creates the output directory and proves a file can be written into it.
fn check_writable(out: &std::path::Path) -> anyhow::Result<()> {
    create_dir(out)?;
    let probe = out.join(".relief-write-test");
    std::fs::write(&probe, b"")
        .with_context(|| format!("{}: the output directory cannot be written", out.display()))?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

/// Runs every chosen case with a progress bar, writing each case's images as it goes: the
/// results and the seconds they took.
fn run_cases(
    renderer: &mut relief::Renderer,
    chosen: &[&conform::Case],
    args: &ConformArgs,
    dir: &std::path::Path,
) -> anyhow::Result<(Vec<conform::CaseResult>, f64)> {
    let bar = progress_bar(chosen.len());
    let started = std::time::Instant::now();
    let mut results = Vec::new();
    for &case in chosen {
        bar.set_message(case.name);
        let faults = args.inject_fault.map(FaultArg::faults).unwrap_or_default();
        // A case that cannot run (an upload or a render failing) fails, and the others go on.
        let result = conform::run_case(renderer, case, faults).unwrap_or_else(|e| {
            conform::CaseResult::failed_to_run(case, format!("the case did not run: {e}"))
        });
        report::write_images(dir, &result)?;
        results.push(result);
        bar.inc(1);
    }
    bar.finish_and_clear();
    Ok((results, started.elapsed().as_secs_f64()))
}
