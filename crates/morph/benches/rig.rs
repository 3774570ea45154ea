//! Rig frames against two-model frames on the ICT-FaceKit rig (26,719 vertices, 55 targets).
//!
//! Run with `cargo bench -p psi-morph --bench rig` (and `runs=N` for more timed runs). The rig
//! is read from `../shared/data/ict-facekit-rig` beside the repository, or `$PSI_DATA`'s
//! `ict-facekit-rig`; the bench says so and stops when it is absent. Everything runs on one
//! thread.
//!
//! Printed: the set-up (the domain factored, then every target's per-face transforms extracted
//! with [`Interpolator::prepare_targets`]) in seconds and its memory per target (the growth of
//! the peak resident memory while the transforms are extracted, divided by the target count);
//! then per frame, in batches of [`psi_morph::FRAMES_PER_GROUP`] (32) frames as the pipeline
//! computes them (four panels, a rig's assembled together, each solved side by side): a
//! two-model frame (neutral → jawOpen), and rig frames with 2, 10 and all 55 targets active,
//! each with its ratio to the two-model frame. Timings are CPU time of the bench's thread (so
//! that other load on a shared machine does not count), the median of several runs of as many
//! batches as last 0.4 s with the best in parentheses; ratios are of the best runs.

use std::path::PathBuf;
use std::time::Instant;

use psi_morph::{FrameSpec, Interpolator, Mix, Model, MorphOptions};

/// Frames per call: a group, as the pipeline computes a rig's frames.
const BATCH: usize = psi_morph::FRAMES_PER_GROUP;

/// CPU time a timed run lasts at least: the thread's clock, which some kernels advance only at
/// scheduler ticks (4 ms), then resolves a run to about 1 %.
const RUN_MS: f64 = 400.0;

/// The targets active in the 10-target frames (the first two are the 2-target frames').
const ACTIVE: [&str; 10] = [
    "jawOpen",
    "mouthSmile_L",
    "mouthSmile_R",
    "eyeBlink_L",
    "eyeBlink_R",
    "browInnerUp_L",
    "browInnerUp_R",
    "cheekSquint_L",
    "cheekSquint_R",
    "eyeLookOut_L",
];

fn rig_folder() -> Option<PathBuf> {
    let folder = psi_testdata::location().join("ict-facekit-rig");
    folder
        .join("generic_neutral_mesh.obj")
        .is_file()
        .then_some(folder)
}

/// This thread's CPU time in nanoseconds (Linux `schedstat`: time on a CPU, so other
/// processes' load on a shared machine does not count), or the wall clock where unavailable.
fn cpu_ns(wall: Instant) -> f64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse::<f64>().ok())
        .unwrap_or_else(|| wall.elapsed().as_secs_f64() * 1e9)
}

/// Median and best CPU time of `runs` calls, in milliseconds.
fn time_ms(runs: usize, mut f: impl FnMut()) -> (f64, f64) {
    let wall = Instant::now();
    let mut times: Vec<f64> = (0..runs)
        .map(|_| {
            let start = cpu_ns(wall);
            f();
            (cpu_ns(wall) - start) / 1e6
        })
        .collect();
    times.sort_by(f64::total_cmp);
    (times[times.len() / 2], times[0])
}

/// Peak resident memory since the last reset, in MiB (Linux only).
fn peak_mib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
}

fn main() {
    let runs: usize = std::env::args()
        .find_map(|a| a.strip_prefix("runs=")?.parse().ok())
        .unwrap_or(5);
    let Some(folder) = rig_folder() else {
        println!(
            "the ICT-FaceKit rig is not at ../shared/data/ict-facekit-rig or $PSI_DATA: skipped"
        );
        return;
    };
    let mut names: Vec<String> = std::fs::read_dir(&folder)
        .expect("rig folder")
        .filter_map(|e| {
            let name = e.ok()?.file_name().into_string().ok()?;
            let stem = name.strip_suffix(".obj")?.to_string();
            (stem != "generic_neutral_mesh").then_some(stem)
        })
        .collect();
    names.sort();
    names.insert(0, "generic_neutral_mesh".into());
    let models: Vec<Model> = names
        .iter()
        .map(|name| Model {
            name: name.clone(),
            mesh: psi_io::read_mesh(folder.join(format!("{name}.obj")))
                .expect("rig mesh")
                .mesh,
        })
        .collect();
    let targets = models.len() - 1;
    let index = |name: &str| names.iter().position(|n| n == name).expect("target");
    let start = Instant::now();
    let interp = Interpolator::new(models, &MorphOptions::default()).expect("rig");
    let factored = start.elapsed().as_secs_f64();
    std::fs::write("/proc/self/clear_refs", "5").ok();
    let before = peak_mib();
    interp
        .prepare_targets(&(1..=targets).collect::<Vec<_>>())
        .expect("targets");
    let setup = start.elapsed().as_secs_f64();
    let per_target = before
        .zip(peak_mib())
        .map(|(a, b)| (b - a) / targets as f64);
    println!(
        "ICT rig: {} vertices, {} faces, {targets} targets",
        interp.models()[0].mesh.vertex_count(),
        interp.models()[0].mesh.face_count()
    );
    println!(
        "set-up {setup:.2} s (factorization {factored:.2} s, transforms {:.2} s); memory per target {}",
        setup - factored,
        per_target.map_or("n/a".into(), |m| format!("{m:.1} MiB"))
    );
    let ramp = |i: usize| 0.1 + 0.8 * i as f64 / (BATCH - 1) as f64;
    let jaw = index("jawOpen");
    let pair: Vec<FrameSpec> = (0..BATCH)
        .map(|i| FrameSpec::pair(0, jaw, ramp(i)))
        .collect();
    // Rig frames with the first `count` of `active` on, each at its own weight.
    let rig = |active: &[usize]| -> Vec<FrameSpec> {
        (0..BATCH)
            .map(|i| FrameSpec {
                mix: Mix::Rig {
                    weights: active
                        .iter()
                        .enumerate()
                        .map(|(j, &k)| (k, ramp((i + j) % BATCH) / active.len().min(4) as f64))
                        .collect(),
                },
                edit: None,
            })
            .collect()
    };
    let ten: Vec<usize> = ACTIVE.iter().map(|n| index(n)).collect();
    let all: Vec<usize> = (1..=targets).collect();
    let cases = [
        ("two-model frame (neutral → jawOpen)".to_string(), pair),
        ("rig, 2 targets active".to_string(), rig(&ten[..2])),
        ("rig, 10 targets active".to_string(), rig(&ten)),
        (format!("rig, all {targets} targets active"), rig(&all)),
    ];
    println!("| frame | ms per frame (batch of {BATCH}) | ratio to two-model |");
    println!("|---|---:|---:|");
    let mut reference = None;
    for (name, specs) in &cases {
        let batch = || {
            for frame in interp.frames(specs).expect("frames") {
                interp.recycle(frame);
            }
        };
        // Batches per run: as many as last RUN_MS, from the wall-clock time of one.
        let start = Instant::now();
        batch();
        let one = start.elapsed().as_secs_f64() * 1e3;
        let batches = (RUN_MS / one).ceil().clamp(1.0, 1000.0) as usize;
        let (median, best) = time_ms(runs, || (0..batches).for_each(|_| batch()));
        let frames = (BATCH * batches) as f64;
        let (median, best) = (median / frames, best / frames);
        let base = *reference.get_or_insert(best);
        println!("| {name} | {median:.2} ({best:.2}) | {:.2}× |", best / base);
    }
}
