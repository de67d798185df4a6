//! `relief stability`: every failure case of normal mapping for every method; CSV and
//! contact sheets.

use std::path::PathBuf;

use relief::RendererDesc;

use crate::scene_args::{check_validation, create_dir, new_renderer, progress_bar, DeviceArgs};

#[derive(clap::Args)]
pub(crate) struct StabilityArgs {
    /// Directory for stability.csv and the contact sheets (created if missing).
    #[arg(long, value_name = "DIR")]
    pub(crate) out: PathBuf,
    /// Run only these cases (comma-separated); default: all.
    #[arg(long, value_delimiter = ',', value_name = "CASE,...")]
    pub(crate) case: Vec<String>,
    /// The BRDF: blinn-phong (the lesson's), ggx (glTF's metallic-roughness: the cases'
    /// grey as a dielectric of the matching roughness, rows named METHOD+ggx, no vertex
    /// method), or both (the default).
    #[arg(long, value_enum, default_value = "both")]
    pub(crate) brdf: SuiteBrdfArg,
    #[command(flatten)]
    pub(crate) gpu: DeviceArgs,
}

#[derive(Clone, Copy, clap::ValueEnum)]
pub(crate) enum SuiteBrdfArg {
    BlinnPhong,
    Ggx,
    Both,
}

impl SuiteBrdfArg {
    pub(crate) fn brdfs(self) -> Vec<relief::stability::Brdf> {
        use relief::stability::Brdf;
        match self {
            SuiteBrdfArg::BlinnPhong => vec![Brdf::BlinnPhong],
            SuiteBrdfArg::Ggx => vec![Brdf::Ggx],
            SuiteBrdfArg::Both => Brdf::ALL.to_vec(),
        }
    }
}

pub(crate) fn run(args: &StabilityArgs) -> anyhow::Result<()> {
    use relief::stability;
    let names: Vec<String> = if args.case.is_empty() {
        stability::case_names()
            .into_iter()
            .map(String::from)
            .collect()
    } else {
        args.case.clone()
    };
    create_dir(&args.out)?;
    let mut renderer = new_renderer(&args.gpu, RendererDesc::default())?;
    let log = renderer.validation_log();
    let brdfs = args.brdf.brdfs();
    let bar = progress_bar(names.len() * brdfs.len());
    let mut reports = Vec::new();
    for &shading in &brdfs {
        for name in &names {
            bar.set_message(format!("{name} ({})", shading.name()));
            let report = stability::run_case(&mut renderer, name, shading)?;
            let sheet = match shading {
                stability::Brdf::BlinnPhong => format!("{name}.png"),
                stability::Brdf::Ggx => format!("{name}-ggx.png"),
            };
            report.write_contact_sheet(&args.out.join(sheet))?;
            reports.push(report);
            bar.inc(1);
        }
    }
    bar.finish_and_clear();
    drop(renderer);
    check_validation(&log)?;
    relief::study::write_text(&args.out, "stability.csv", &stability::csv(&reports))?;
    for report in &reports {
        let mut failing: Vec<String> = report
            .rows
            .iter()
            .filter(|r| !r.pass())
            .map(|r| r.method.clone())
            .collect();
        failing.dedup();
        let default = format!(
            "{}{}",
            stability::DEFAULT_METHOD.name(),
            report.brdf.suffix()
        );
        let default_ok = report
            .rows
            .iter()
            .filter(|r| r.method == default)
            .all(|r| r.pass());
        out!(
            "{:<20} {:<11} default {}; failing: {}",
            report.case,
            report.brdf.name(),
            if default_ok { "passes" } else { "FAILS" },
            if failing.is_empty() {
                "none".to_owned()
            } else {
                failing.join(", ")
            }
        );
    }
    out!(
        "wrote {}/stability.csv and a contact sheet per case",
        args.out.display()
    );
    Ok(())
}
