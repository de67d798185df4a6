//! `relief study`: speed against accuracy on analytic surfaces; CSV and charts.

use std::{path::PathBuf, time::Instant};

use relief::RendererDesc;

use crate::scene_args::{
    check_validation, create_dir, new_renderer, parse_map_bits, progress_bar, DeviceArgs,
};

#[derive(clap::Args)]
pub(crate) struct StudyArgs {
    /// The small sweep (128² frames, maps up to 256², geometry up to 33k triangles): under a
    /// minute; what CI runs. Without it, the full sweep (256², maps to 2048², 1M triangles).
    #[arg(long)]
    pub(crate) quick: bool,
    /// Directory for study.csv, convergence.txt and the charts (created if missing).
    #[arg(long, value_name = "DIR")]
    pub(crate) out: PathBuf,
    /// Bits per channel of the baked normal maps (UNORM).
    #[arg(long, value_name = "8|16", default_value_t = 8, value_parser = parse_map_bits)]
    pub(crate) map_bits: u8,
    /// The BRDF: blinn-phong (the lesson's), ggx (glTF's metallic-roughness: the study's
    /// grey as a dielectric of the matching roughness, lights in glTF's units, PBR Neutral;
    /// no vertex method), or both (the default; the speed chart shows both).
    #[arg(long, value_enum, default_value = "both")]
    pub(crate) brdf: crate::stability::SuiteBrdfArg,
    #[command(flatten)]
    pub(crate) gpu: DeviceArgs,
}

pub(crate) fn run(args: &StudyArgs) -> anyhow::Result<()> {
    use relief::study;
    let plan = study::Plan {
        map_bits: args.map_bits,
        brdfs: args.brdf.brdfs(),
        ..if args.quick {
            study::Plan::quick()
        } else {
            study::Plan::full()
        }
    };
    create_dir(&args.out)?;
    let mut renderer = new_renderer(&args.gpu, RendererDesc::default())?;
    let log = renderer.validation_log();
    let total = plan.configs().len() + 2 * plan.scenes.len();
    let bar = progress_bar(total);
    let started = Instant::now();
    let (rows, convergences) = study::run(&mut renderer, &plan, |message| {
        bar.inc(1);
        bar.set_message(message.to_owned());
    })?;
    bar.finish_and_clear();
    drop(renderer);
    check_validation(&log)?;
    study::write_text(&args.out, "study.csv", &study::csv(&rows))?;
    let mut convergence_text = String::new();
    for c in &convergences {
        let line = format!(
            "{} ({}): reference {}² cells vs {}² cells: FLIP mean {:.5} (bound {}), PSNR {:.2} dB, normal error of the coarser {:.4}°",
            c.scene.name(), c.brdf.name(), c.cells_high, c.cells_low, c.flip_mean, study::CONVERGENCE_FLIP_BOUND, c.psnr_db, c.normal_err_mean_deg
        );
        out!("convergence: {line}");
        convergence_text.push_str(&line);
        convergence_text.push('\n');
    }
    study::write_text(&args.out, "convergence.txt", &convergence_text)?;
    for (i, &scene) in plan.scenes.iter().enumerate() {
        let scene_rows: Vec<_> = rows
            .iter()
            .copied()
            .filter(|r| r.config.scene == scene)
            .collect();
        let prefix = if i == 0 {
            String::new()
        } else {
            format!("{}-", scene.name())
        };
        relief::chart::write_charts(&args.out, &prefix, scene.name(), &scene_rows)?;
    }
    out!(
        "{} configurations in {:.1} s; wrote {}/study.csv, speed-accuracy.svg/.png, error-triangles.svg/.png",
        rows.len(),
        started.elapsed().as_secs_f64(),
        args.out.display()
    );
    Ok(())
}
