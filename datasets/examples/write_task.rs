//! Writes a task's demonstrations as CSV files (`t` then one column per dimension), the input
//! the `probs` tool reads, with the true cuts as `truth.csv` (`file,index`).
//!
//! `cargo run -p probseg-datasets --example write_task -- OUT_DIR [writing|chair|tennis|letters DATA_DIR]`
//!
//! `writing`, `chair` and `tennis` are the seeded built-in tasks (seed 1, no data needed);
//! `letters` composes the 27 words of real letters from UCI Character Trajectories found under
//! `DATA_DIR` (e.g. `../shared/datasets`).

use std::fmt::Write as _;
use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let out = PathBuf::from(
        args.next()
            .ok_or("usage: write_task OUT_DIR [TASK [DATA_DIR]]")?,
    );
    let task = match args.next().as_deref().unwrap_or("writing") {
        "writing" => probseg_datasets::writing(1),
        "chair" => probseg_datasets::chair_assembly(1),
        "tennis" => probseg_datasets::table_tennis_swings(1),
        "letters" => {
            let dir = PathBuf::from(args.next().ok_or("letters needs DATA_DIR")?);
            probseg_datasets::real_letter_words(&dir.join("character_trajectories"), 1)?
        }
        other => return Err(format!("unknown task `{other}`").into()),
    };
    std::fs::create_dir_all(&out)?;
    let mut truth = String::from("file,index\n");
    for demo in &task.demonstrations {
        let t = &demo.trajectory;
        let file = format!("{}.csv", t.name);
        let mut text = format!("t,{}\n", t.columns.join(","));
        for row in 0..t.len() {
            let _ = write!(text, "{}", row as f64 * t.dt);
            for d in 0..t.dims() {
                let _ = write!(text, ",{}", t.data[(row, d)]);
            }
            text.push('\n');
        }
        std::fs::write(out.join(&file), text)?;
        for cut in demo.true_cuts.iter().flatten() {
            let _ = writeln!(truth, "{file},{cut}");
        }
    }
    std::fs::write(out.join("truth.csv"), truth)?;
    println!(
        "{}: {} demonstrations written to {}",
        task.name,
        task.demonstrations.len(),
        out.display()
    );
    Ok(())
}
