//! One generation: reload what changed, update the session, write the frames that differ.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::time::Instant;

use psi_config::Plan;
use psi_pipeline::{PipelineError, Prepared, Reporter, RunReport, Update, prepare};

use crate::Event;
use crate::filter::Filter;

/// Reads and validates the config at `path`, returning the plan and the text it was built from
/// (the manifest hashes the text).
pub(crate) fn load_config(path: &Path) -> Result<(Plan, String), PipelineError> {
    let config = psi_config::load(path)?;
    Ok((config.plan, config.text))
}

/// What the watch loop keeps between generations, besides the session itself.
pub(crate) struct State<'a> {
    /// The config text of the session's plan.
    pub text: String,
    /// The paths that matter for the session's plan.
    pub filter: Filter,
    /// The output folder and the files written there by the last successful generation
    /// (relative), to remove those a new plan no longer writes.
    outputs: (PathBuf, BTreeSet<PathBuf>),
    /// The session's warnings, to show only new ones.
    warnings: Vec<String>,
    /// The config changed but could not be used yet: reload it at every generation.
    config_pending: bool,
    /// Frames a failed run may have left half-updated: write them at the next generation.
    retry: BTreeSet<usize>,
    threads: usize,
    reporter: &'a dyn Reporter,
}

impl<'a> State<'a> {
    /// The state after the first run of `session`, which wrote `report`.
    pub fn new(
        session: &Prepared,
        text: String,
        report: &RunReport,
        threads: usize,
        reporter: &'a dyn Reporter,
    ) -> Self {
        Self {
            text,
            filter: Filter::new(&session.plan),
            outputs: (session.plan.output.dir.clone(), written(report)),
            warnings: session.warnings.clone(),
            config_pending: false,
            retry: BTreeSet::new(),
            threads,
            reporter,
        }
    }

    /// Runs one generation for the files in `changed` and says what happened. The session comes
    /// back updated on success and as it was on failure (outputs untouched), except when writing
    /// the frames failed half-way: then the new session is kept and its frames are written again
    /// at the next generation.
    pub fn generation(
        &mut self,
        session: Prepared,
        changed: &BTreeSet<PathBuf>,
    ) -> (Prepared, Event) {
        let start = Instant::now();
        let files: Vec<PathBuf> = changed.iter().cloned().collect();
        let config_path = session.plan.config_path.clone();
        let reload = self.config_pending || changed.iter().any(|p| self.filter.reloads(p));
        let (plan, text) = if reload {
            match load_config(&config_path) {
                Ok(loaded) => loaded,
                Err(error) => {
                    self.config_pending = true;
                    return (session, Event::Failed { files, error });
                }
            }
        } else {
            (session.plan.clone(), self.text.clone())
        };
        let plan_changed = plan != session.plan;
        // A region's vertex list is not among the inputs the update compares: start afresh.
        let extras: Vec<PathBuf> = files
            .iter()
            .filter(|p| self.filter.is_extra(p))
            .cloned()
            .collect();
        let update = if extras.is_empty() {
            match session.update(&plan, self.threads) {
                Ok(update) => update,
                Err(pair) => {
                    let (session, error) = *pair;
                    self.config_pending |= reload;
                    return (session, Event::Failed { files, error });
                }
            }
        } else {
            match prepare(&plan, self.threads) {
                Ok(fresh) => Update {
                    session: fresh,
                    frames: (0..plan.sequence.frames).collect(),
                    plan_changed,
                    changed: Vec::new(),
                },
                Err(error) => {
                    self.config_pending |= reload;
                    return (session, Event::Failed { files, error });
                }
            }
        };
        let Update {
            session,
            frames,
            changed: inputs,
            ..
        } = update;
        self.config_pending = false;
        let mut changed: Vec<PathBuf> = if plan_changed {
            vec![config_path.clone()]
        } else {
            inputs
        };
        changed.extend(extras);
        if text != self.text && !plan_changed {
            // Only the text changed (a comment, spacing): the manifest hashes it.
            changed.push(config_path);
        }
        let total = session.plan.sequence.frames;
        let frames: Vec<usize> = frames
            .into_iter()
            .chain(self.retry.iter().copied().filter(|&f| f < total))
            .collect::<BTreeSet<_>>()
            .into_iter()
            .collect();
        if changed.is_empty() && frames.is_empty() {
            return (session, Event::Unchanged { files });
        }
        for warning in &session.warnings {
            if !self.warnings.contains(warning) {
                self.reporter.warn(warning);
            }
        }
        self.warnings = session.warnings.clone();
        self.text = text;
        self.filter = Filter::new(&session.plan);
        match session.run_frames(&frames, self.threads, &self.text, self.reporter) {
            Ok(report) => {
                self.retry.clear();
                self.remove_stale(&session.plan.output.dir, &report);
                let event = Event::Regenerated {
                    changed,
                    frames,
                    elapsed: start.elapsed(),
                };
                (session, event)
            }
            Err(error) => {
                self.retry = frames.into_iter().collect();
                (session, Event::Failed { files, error })
            }
        }
    }

    /// Removes the files the previous generation wrote into `dir` that `report` no longer
    /// lists (frames past a shortened sequence, formats no longer asked for).
    fn remove_stale(&mut self, dir: &Path, report: &RunReport) {
        let now = written(report);
        if self.outputs.0 == dir {
            for stale in self.outputs.1.difference(&now) {
                let path = dir.join(stale);
                match std::fs::remove_file(&path) {
                    Err(e) if e.kind() != std::io::ErrorKind::NotFound => self.reporter.warn(
                        &format!("cannot remove the stale output {}: {e}", path.display()),
                    ),
                    _ => {}
                }
            }
        }
        self.outputs = (dir.to_path_buf(), now);
    }
}

/// Every file a run wrote, relative to its output folder, the manifest included.
fn written(report: &RunReport) -> BTreeSet<PathBuf> {
    report
        .files
        .iter()
        .chain(std::iter::once(&report.manifest))
        .cloned()
        .collect()
}
