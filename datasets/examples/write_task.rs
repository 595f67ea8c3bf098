//! Writes a task's demonstrations as CSV files (`t` then one column per dimension), the input
//! the `probs` tool reads, with the true cuts as `truth/cuts.csv` (`file,index`, for `--cuts`
//! or `--initial-cuts`) and, where the task has labels, the labelled truth as
//! `truth/segmentation.csv` (for `--initial-segmentation`). Files are named as `probs segment
//! OUT_DIR/*.csv` names them.
//!
//! `cargo run -p probseg-datasets --example write_task -- OUT_DIR [writing|chair|tennis [SEED]|letters DATA_DIR]`
//!
//! `writing`, `chair` and `tennis` are the seeded built-in tasks (generator seed `SEED`, 1 by
//! default, as `cargo xtask score --seeds N` draws them; no data needed);
//! `letters` composes the 27 words of real letters from UCI Character Trajectories found under
//! `DATA_DIR` (e.g. `../shared/datasets`).

use std::fmt::Write as _;
use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let out = PathBuf::from(
        args.next()
            .ok_or("usage: write_task OUT_DIR [TASK [SEED | DATA_DIR]]")?,
    );
    let name = args.next().unwrap_or_else(|| "writing".into());
    let seed = |args: &mut std::iter::Skip<std::env::Args>| -> Result<u64, String> {
        args.next().map_or(Ok(1), |s| {
            s.parse()
                .map_err(|_| format!("SEED `{s}` is not a whole number"))
        })
    };
    let task = match name.as_str() {
        "writing" => probseg_datasets::writing(seed(&mut args)?),
        "chair" => probseg_datasets::chair_assembly(seed(&mut args)?),
        "tennis" => probseg_datasets::table_tennis(seed(&mut args)?),
        "letters" => {
            let dir = PathBuf::from(args.next().ok_or("letters needs DATA_DIR")?);
            probseg_datasets::real_letter_words(&dir.join("character_trajectories"), 1)?
        }
        other => return Err(format!("unknown task `{other}`").into()),
    };
    let truth_dir = out.join("truth");
    std::fs::create_dir_all(&truth_dir)?;
    let mut truth = String::from("file,index\n");
    let mut labelled = String::from("file,segment,start,end,primitive\n");
    for demo in &task.demonstrations {
        let t = &demo.trajectory;
        let file = format!("{}.csv", t.name);
        // Named as `probs segment OUT_DIR/*.csv` (or `probs segment OUT_DIR`) names it.
        let name = out.join(&file).display().to_string();
        let mut text = format!("t,{}\n", t.columns.join(","));
        for row in 0..t.len() {
            let _ = write!(text, "{}", row as f64 * t.dt);
            for d in 0..t.dims() {
                let _ = write!(text, ",{}", t.data[(row, d)]);
            }
            text.push('\n');
        }
        std::fs::write(out.join(&file), text)?;
        let cuts = demo.true_cuts.clone().unwrap_or_default();
        for cut in &cuts {
            let _ = writeln!(truth, "{name},{cut}");
        }
        if let Some(labels) = &demo.segment_labels {
            let mut bounds = vec![0];
            bounds.extend(&cuts);
            bounds.push(t.len() - 1);
            for (i, (pair, label)) in bounds.windows(2).zip(labels).enumerate() {
                let _ = writeln!(labelled, "{name},{i},{},{},{label}", pair[0], pair[1]);
            }
        }
    }
    std::fs::write(truth_dir.join("cuts.csv"), truth)?;
    let labels = task
        .demonstrations
        .iter()
        .all(|d| d.segment_labels.is_some());
    if labels {
        std::fs::write(truth_dir.join("segmentation.csv"), labelled)?;
    }
    println!(
        "{}: {} demonstrations written to {}, the true cuts to {}{}",
        task.name,
        task.demonstrations.len(),
        out.display(),
        truth_dir.join("cuts.csv").display(),
        if labels {
            format!(
                " and the labelled truth to {}",
                truth_dir.join("segmentation.csv").display()
            )
        } else {
            String::new()
        }
    );
    Ok(())
}
